"""The three-point bending rig: its geometry (supports and nose where the case puts them, convex
for YADE), its kinematics, and the case rules of its [bending] section."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tomatodem.bending_rig import build_bending_rig, nose_profile, specimen_height_m
from tomatodem.case import load_case
from tomatodem.errors import CaseError
from tomatodem.experiments import experiment
from tomatodem.rig import convex_pieces
from tomatodem.specimen import build_specimen

BENDING = {"span_m": 10e-3, "support_radius_m": 1e-3, "nose_radius_m": 1.5e-3, "speed_m_s": 1e-3 / 60,
           "stroke_m": 0.3e-3, "initial_gap_m": 0.05e-3}
CASE = load_case("paper-traditional").with_values({
    "stem.diameter_m": 2e-3, "layers.uniform.outer_radius_m": 1e-3, "layers.uniform.particle_diameter_m": 0.5e-3,
    "stem.length_m": 14e-3, "fidelity.segment_length_m": 14e-3, "fidelity.speedup": 2e4,
}).with_section("bending", BENDING)


@pytest.fixture(scope="module")
def specimen():
    return build_specimen(CASE)


@pytest.fixture(scope="module")
def rig(specimen):
    return build_bending_rig(CASE, specimen, 1e-6)


def test_supports_touch_z0_at_the_span_and_are_round(rig):
    r, half_span = BENDING["support_radius_m"], BENDING["span_m"] / 2
    points = rig.anvil.reshape(-1, 3)
    assert points[:, 2].max() == pytest.approx(0.0, abs=1e-12)
    for side in (-1, 1):
        mine = points[np.sign(points[:, 0]) == side]
        dist = np.hypot(mine[:, 0] - side * half_span, mine[:, 2] + r)
        # Every vertex lies on the cylinder (shell) or on its base through the axis.
        on_shell = np.isclose(dist, r, atol=1e-12)
        on_base = np.isclose(mine[:, 2], -r, atol=1e-12) & (dist <= r + 1e-12)
        assert np.all(on_shell | on_base)
        top = mine[np.argmax(mine[:, 2])]
        assert top[0] == pytest.approx(side * half_span, abs=1e-12)


def test_nose_is_a_cylinder_above_the_specimen_top(rig, specimen):
    radius = BENDING["nose_radius_m"]
    points = rig.blade.reshape(-1, 3)
    tip = specimen_height_m(specimen) + BENDING["initial_gap_m"]
    assert rig.tip_z0_m == pytest.approx(tip)
    assert points[:, 2].min() == pytest.approx(tip, abs=1e-12)
    arc = points[points[:, 2] < tip + radius - 1e-12]
    assert np.allclose(np.hypot(arc[:, 0], arc[:, 2] - tip - radius), radius, atol=1e-12)
    # The flanks rise past the stroke: the nose never pushes the specimen with an open edge.
    assert points[:, 2].max() - tip >= BENDING["stroke_m"]
    # The specimen fits across the tools along y.
    assert points[:, 1].min() < specimen.positions[:, 1].min() - specimen.radii.max()


def test_three_convex_pieces_for_yade(rig):
    pieces = convex_pieces(np.concatenate([rig.anvil, rig.blade]))
    assert len(pieces) == 3


def test_kinematics_cover_the_stroke_in_whole_output_intervals(rig):
    assert rig.blade_velocity_m_s == pytest.approx(BENDING["speed_m_s"] * 2e4)
    travel = rig.n_steps * rig.dt_s * rig.blade_velocity_m_s
    per_sample = rig.output_every * rig.dt_s * rig.blade_velocity_m_s
    assert BENDING["stroke_m"] <= travel < BENDING["stroke_m"] + per_sample
    assert rig.n_steps % rig.output_every == 0
    assert rig.test_speed_m_s == BENDING["speed_m_s"] and rig.initial_gap_m == BENDING["initial_gap_m"]


def test_the_box_holds_specimen_and_tools(rig, specimen):
    every = np.concatenate([rig.anvil.reshape(-1, 3), rig.blade.reshape(-1, 3), specimen.positions])
    assert np.all(every >= np.array(rig.box_lo)) and np.all(every <= np.array(rig.box_hi))


def test_case_rules(specimen):
    with pytest.raises(CaseError) as err:
        build_bending_rig(load_case("paper-traditional"), specimen, 1e-6)
    assert err.value.field == "bending"
    with pytest.raises(CaseError) as err:
        build_bending_rig(CASE.with_values({"bending.span_m": 13e-3}), specimen, 1e-6)
    assert err.value.field == "bending.span_m"
    with pytest.raises(CaseError) as err:
        CASE.with_values({"bending.nose_radius_m": 0.2})
    assert err.value.field == "bending.nose_radius_m"
    with pytest.raises(CaseError) as err:
        CASE.with_section("bending", {**BENDING, "spam_m": 1.0})
    assert err.value.field == "bending.spam_m"
    # A shear case without the section is the case it always was.
    assert "bending" not in load_case("paper-traditional")


def test_registered_with_its_features():
    kind = experiment("three_point_bending")
    assert kind.rig is build_bending_rig
    limits = kind.blowup_limits(CASE)
    assert limits["force_N"] > 0 and limits["kinetic_energy_J"] > 0
    assert math.isfinite(nose_profile(1e-3, 2e-3)[:, 1].max())
