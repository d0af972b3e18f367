"""YADE-specific parts of the two-particle bond model (the closed forms themselves are in
tests/test_bond_closed_forms.py, parametrised by solver).

YADE's CohFrict law applies the force limits itself, every step; the EDEM stress criterion
(moments count) is evaluated from the script every ``check_every`` steps, so a bond broken
by a moment lets go up to check_every - 1 steps late. These tests pin down that cost.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tomatodem.errors import CaseError
from tomatodem.solvers import twobody_scenarios as tb
from tomatodem.solvers.liggghts.twobody import run_two_particle as run_liggghts
from tomatodem.solvers.yade.twobody import run_two_particle, write_deck

pytestmark = pytest.mark.solver


def break_load_error(kind: str, criterion: str, check_every: int, workdir) -> float:
    """Relative excess of the largest load the bond held over the load that breaks it."""
    s = tb.to_break(kind, criterion)
    r = run_two_particle(s, workdir, check_every=check_every)
    assert r.bonds_intact[0] == 1 and r.bonds_intact[-1] == 0
    b = s.bond
    if kind == "bend":
        load, limit = r.torque_N_m[:, 0, 2], b.sigma_max_Pa * b.polar_m4 / (2 * b.radius_m)
    elif kind == "tension":
        load, limit = r.force_N[:, 0, 0], b.sigma_max_Pa * b.area_m2
    else:
        raise ValueError(kind)
    return float(np.abs(load[r.bonds_intact == 1]).max() / limit - 1.0)


def test_stress_check_interval_costs_at_most_its_steps_of_load(tmp_path):
    # to_break reaches the strength after 2,000 steps at a constant rate, so a check every
    # K steps can overshoot by at most (K - 1) / 2000 of the break moment.
    every_step = break_load_error("bend", "stress", 1, tmp_path / "k1")
    every_ten = break_load_error("bend", "stress", 10, tmp_path / "k10")
    # Measured: 0.20 % at K = 1 (rolling about the contact point shortens the centre
    # distance, so the bond is slightly compressed), 0.50 % at K = 10.
    assert 0.0 <= every_step < 0.003
    assert 0.0 < every_ten - every_step <= 9 / 2000 + 1e-6


def test_force_limits_act_every_step_whatever_the_check_interval(tmp_path):
    # Tension alone breaks through YADE's own normalAdhesion, not through the Python check.
    assert abs(break_load_error("tension", "force", 50, tmp_path)) < 1e-3


def breaking_step_force(result) -> np.ndarray:
    """Force on the held particle in the step its bond broke, and that it held the step before."""
    k = int(np.argmax(result.bonds_intact == 0))
    assert k > 0 and result.bonds_intact[k - 1] == 1
    return result.force_N[k, 0], result.force_N[k - 1, 0]


def test_a_shear_break_applies_no_force_in_its_step_when_the_pass_runs_every_step(tmp_path):
    # Pressed while it is sheared, so that YADE's law has something to apply as the bond fails:
    # the spring's compression and the shear force capped at friction.
    s = tb.to_break("shear", "force")
    v = s.driven.velocity_m_s[1]
    s = replace(s, name="break-shear-pressed", driven=replace(s.driven, velocity_m_s=(-0.5 * v, v, 0.0)))
    own, held = breaking_step_force(run_two_particle(s, tmp_path / "k50", check_every=50))
    assert own[0] < 0.5 * held[0] < 0.0                      # still pushed, by the spring's compression
    assert 0.0 < own[1] < 0.6 * held[1]                      # the shear force, capped
    taken_back, _ = breaking_step_force(run_two_particle(s, tmp_path / "k1", check_every=1))
    liggghts, _ = breaking_step_force(run_liggghts(s, tmp_path / "liggghts"))
    assert np.all(taken_back == 0.0) and np.all(liggghts == 0.0)


def test_two_particle_deck_is_deterministic(tmp_path):
    s = tb.bend()
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        write_deck(s, tmp_path / folder)
    for name in ("script.py", "bonds.npy"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


def test_bond_damping_is_refused(tmp_path):
    from dataclasses import replace

    with pytest.raises(CaseError, match="damping"):
        write_deck(replace(tb.axial(), damping_ratio=0.1), tmp_path)


def test_same_scenario_same_result(tmp_path):
    s = tb.free_pair(steps=2000)
    first, second = (run_two_particle(s, tmp_path / name) for name in ("a", "b"))
    for field in ("position_m", "velocity_m_s", "angular_velocity_rad_s", "force_N", "torque_N_m", "bond_energy_J"):
        np.testing.assert_array_equal(getattr(first, field), getattr(second, field))
