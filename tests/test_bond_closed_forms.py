"""The bond model against closed forms, two particles, run by the real solver.

Particle 1 is held; particle 2 is moved as a rigid body; the reaction on particle 1 is the
bond's force or moment. Stiffnesses: k_n A (axial), k_s A (shear), k_s J (twist), k_n J/2
(bending). Strengths: the load at which the bond lets go, against sigma_max and tau_max.
A free pair checks conservation. Every check is to 1 % unless stated.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tomatodem.errors import CaseError
from tomatodem.solvers import twobody_scenarios as tb
from tomatodem.solvers.twobody_scenarios import run_two_particle

pytestmark = pytest.mark.solver

SOLVERS = ["liggghts", "yade"]
REL = 0.01


def through_origin_slope(x: np.ndarray, y: np.ndarray) -> float:
    return float(np.dot(x, y) / np.dot(x, x))


def rotation_angle(result, scenario) -> np.ndarray:
    return float(np.linalg.norm(scenario.driven.angular_velocity_rad_s)) * result.time_s


@pytest.mark.parametrize("solver", SOLVERS)
def test_axial_stiffness_is_kn_A(solver, tmp_path):
    s = tb.axial()
    r = run_two_particle(solver, s, tmp_path)
    stretch = r.position_m[:, 1, 0] - r.position_m[0, 1, 0]
    pull_on_held = r.force_N[:, 0, 0]  # tension pulls particle 1 towards particle 2 (+x)
    expected = s.bond.kn_N_m3 * s.bond.area_m2
    assert stretch[-1] > 0
    assert through_origin_slope(stretch, pull_on_held) == pytest.approx(expected, rel=REL)
    assert np.abs(r.force_N[:, 0, 1:]).max() < 1e-6 * np.abs(pull_on_held).max()


@pytest.mark.parametrize("solver", SOLVERS)
def test_shear_stiffness_is_ks_A(solver, tmp_path):
    s = tb.shear()
    r = run_two_particle(solver, s, tmp_path)
    slide = r.position_m[:, 1, 1] - r.position_m[0, 1, 1]
    drag_on_held = r.force_N[:, 0, 1]
    expected = s.bond.ks_N_m3 * s.bond.area_m2
    assert slide[-1] > 0
    assert through_origin_slope(slide, drag_on_held) == pytest.approx(expected, rel=REL)
    # The shear force acts at the contact point, half a centre distance from particle 1.
    arm = s.contact_point_m[0]
    assert r.torque_N_m[-1, 0, 2] == pytest.approx(arm * drag_on_held[-1], rel=REL)


# An epidermis particle on a xylem one (the stem's radii), bonded across a gap of half the smaller
# radius: the two contact points lie 0.021 mm apart, 10 % of the arm.
UNEQUAL = {"particle_radius_m": 1.875e-4, "radius2_m": 5.0e-4, "gap_m": 9.375e-5,
           "bond": replace(tb.PAPER_BOND, radius_m=1.5e-4)}


@pytest.mark.parametrize("solver,point", [("liggghts", "split"), ("liggghts", "middle"), ("yade", "middle")])
def test_the_bond_acts_at_its_contact_point_between_unequal_spheres(solver, point, tmp_path):
    s = replace(tb.shear(), **UNEQUAL, bond_point=point)
    r1, r2 = s.radii_m
    d = s.centre_distance_m
    arm = {"split": d * r1 / (r1 + r2), "middle": 0.5 * (d + r1 - r2)}
    assert arm["middle"] > 1.05 * arm["split"]
    r = run_two_particle(solver, s, tmp_path)
    drag_on_held = r.force_N[:, 0, 1]
    assert through_origin_slope(r.position_m[:, 1, 1] - r.position_m[0, 1, 1], drag_on_held) == pytest.approx(
        s.bond.ks_N_m3 * s.bond.area_m2, rel=REL)
    assert r.torque_N_m[-1, 0, 2] == pytest.approx(arm[point] * drag_on_held[-1], rel=1e-3)


def test_yade_refuses_a_contact_point_split_by_radius(tmp_path):
    with pytest.raises(CaseError, match="bond_point"):
        run_two_particle("yade", replace(tb.shear(), **UNEQUAL), tmp_path)


@pytest.mark.parametrize("solver", SOLVERS)
def test_twisting_stiffness_is_ks_J(solver, tmp_path):
    s = tb.twist()
    r = run_two_particle(solver, s, tmp_path)
    angle = rotation_angle(r, s)
    expected = s.bond.ks_N_m3 * s.bond.polar_m4
    assert through_origin_slope(angle, r.torque_N_m[:, 0, 0]) == pytest.approx(expected, rel=REL)
    assert np.abs(r.force_N[:, 0, :]).max() < 1e-12


@pytest.mark.parametrize("solver", SOLVERS)
def test_bending_stiffness_is_kn_J_over_2(solver, tmp_path):
    s = tb.bend()
    r = run_two_particle(solver, s, tmp_path)
    angle = rotation_angle(r, s)
    expected = 0.5 * s.bond.kn_N_m3 * s.bond.polar_m4
    assert through_origin_slope(angle, r.torque_N_m[:, 0, 2]) == pytest.approx(expected, rel=REL)


def peak_before_release(series: np.ndarray, intact: np.ndarray) -> float:
    """Largest load while the bond held; the run must end with the bond broken and unloaded."""
    assert intact[0] == 1 and intact[-1] == 0, "bond did not break"
    assert np.all(np.abs(series[intact == 0]) == 0.0), "load left after breakage"
    return float(np.abs(series[intact == 1]).max())


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("criterion", tb.CRITERIA)
def test_tension_breaks_at_sigma_max(solver, criterion, tmp_path):
    s = tb.to_break("tension", criterion)
    r = run_two_particle(solver, s, tmp_path)
    peak = peak_before_release(r.force_N[:, 0, 0], r.bonds_intact)
    assert peak == pytest.approx(s.bond.sigma_max_Pa * s.bond.area_m2, rel=REL)


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("criterion", tb.CRITERIA)
def test_shear_breaks_at_tau_max(solver, criterion, tmp_path):
    s = tb.to_break("shear", criterion)
    r = run_two_particle(solver, s, tmp_path)
    peak = peak_before_release(r.force_N[:, 0, 1], r.bonds_intact)
    assert peak == pytest.approx(s.bond.tau_max_Pa * s.bond.area_m2, rel=REL)


@pytest.mark.parametrize("solver", SOLVERS)
def test_bending_breaks_at_sigma_max_under_stress_criterion(solver, tmp_path):
    s = tb.to_break("bend", "stress")
    r = run_two_particle(solver, s, tmp_path)
    peak = peak_before_release(r.torque_N_m[:, 0, 2], r.bonds_intact)
    # 2 M R_b / J = sigma_max
    assert peak == pytest.approx(s.bond.sigma_max_Pa * s.bond.polar_m4 / (2 * s.bond.radius_m), rel=REL)


@pytest.mark.parametrize("solver", SOLVERS)
def test_twisting_breaks_at_tau_max_under_stress_criterion(solver, tmp_path):
    s = tb.to_break("twist", "stress")
    r = run_two_particle(solver, s, tmp_path)
    peak = peak_before_release(r.torque_N_m[:, 0, 0], r.bonds_intact)
    # M R_b / J = tau_max
    assert peak == pytest.approx(s.bond.tau_max_Pa * s.bond.polar_m4 / s.bond.radius_m, rel=REL)


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("kind", ["bend", "twist"])
def test_force_criterion_ignores_moments(solver, kind, tmp_path):
    s = tb.to_break(kind, "force")  # loaded to twice the moment the stress rule breaks at
    r = run_two_particle(solver, s, tmp_path)
    assert np.all(r.bonds_intact == 1)
    axis = 2 if kind == "bend" else 0
    stiffness = 0.5 * s.bond.kn_N_m3 * s.bond.polar_m4 if kind == "bend" else s.bond.ks_N_m3 * s.bond.polar_m4
    assert r.torque_N_m[-1, 0, axis] == pytest.approx(stiffness * rotation_angle(r, s)[-1], rel=REL)


# Unequal spheres: the LIGGGHTS fix keeps each bond's limit F (r1 + r2) in a parameter record
# keyed by the two radii, so a wrong record would show here.
PARTING = {"equal": {"separation_factor": 1.1},
           "unequal": {**UNEQUAL, "bond_point": "middle", "separation_factor": 1.2}}


@pytest.mark.parametrize("spheres", PARTING)
@pytest.mark.parametrize("solver", SOLVERS)
def test_bond_breaks_when_its_contact_spheres_part(solver, spheres, tmp_path):
    """With a separation factor F the bond also breaks once the centre distance exceeds
    F (r1 + r2), long before its strength is reached."""
    s = replace(tb.axial(displacement_m=5e-5, steps=2000), output_every=1, **PARTING[spheres])
    r = run_two_particle(solver, s, tmp_path)
    distance = np.linalg.norm(r.position_m[:, 1] - r.position_m[:, 0], axis=1)
    limit = s.separation_factor * sum(s.radii_m)
    assert distance[0] < limit
    peak = peak_before_release(r.force_N[:, 0, 0], r.bonds_intact)
    assert distance[r.bonds_intact == 1].max() <= limit < distance[r.bonds_intact == 0].min()
    assert peak < 0.01 * s.bond.sigma_max_Pa * s.bond.area_m2


@pytest.mark.parametrize("own_type", [True, False])
@pytest.mark.parametrize("solver", SOLVERS)
def test_a_bond_types_own_separation_factor_sets_its_break_distance(solver, own_type, tmp_path):
    """``bonds.<type>.separation_factor``: a factor for the bond's own type moves its break to
    that factor times r1 + r2; one for another type leaves it at the global factor."""
    pulled = tb.axial(displacement_m=5e-5, steps=2000)
    other = pulled.bond.bond_type if own_type else pulled.bond.bond_type % 5 + 1
    s = replace(pulled, output_every=1, separation_factor=1.1, separation_of_type=(other, 1.125))
    r = run_two_particle(solver, s, tmp_path)
    distance = np.linalg.norm(r.position_m[:, 1] - r.position_m[:, 0], axis=1)
    limit = (1.125 if own_type else 1.1) * sum(s.radii_m)
    assert s.parting_factor * sum(s.radii_m) == limit
    assert distance[r.bonds_intact == 1].max() <= limit < distance[r.bonds_intact == 0].min()
    assert distance.max() > 1.125 * sum(s.radii_m)   # the pull goes past both limits


@pytest.mark.parametrize("solver", SOLVERS)
def test_free_pair_conserves_momentum_and_energy(solver, tmp_path):
    s = tb.free_pair()
    r = run_two_particle(solver, s, tmp_path)
    assert np.all(r.bonds_intact == 1)
    # The bond really works during the run: it stores a good share of the energy.
    total = r.kinetic_energy_J() + r.bond_energy_J
    assert r.bond_energy_J.max() > 0.1 * total[0]

    p = r.linear_momentum()
    p_scale = float(np.sum(r.mass_kg * np.linalg.norm(r.velocity_m_s[0], axis=1)))
    assert np.abs(p - p[0]).max() < 1e-12 * p_scale  # round-off: forces are equal and opposite

    # Measured with LIGGGHTS: 1.4e-14 relative over 20,000 steps (both particles receive
    # the force at one point, so only integration round-off remains).
    L = r.angular_momentum()
    assert np.linalg.norm(L - L[0], axis=1).max() < 1e-10 * np.linalg.norm(L[0])

    # Velocity Verlet with the incremental bond: measured 8.7e-5 relative drift.
    assert np.abs(total - total[0]).max() < 1e-3 * total[0]


def rotated(v: np.ndarray, axis, angle: float) -> np.ndarray:
    k = np.asarray(axis, dtype=float)
    return v * np.cos(angle) + np.cross(k, v) * np.sin(angle) + k * np.dot(k, v) * (1 - np.cos(angle))


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize(
    "first, axis",
    [(tb.shear, (0.0, 0.0, 1.0)), (tb.shear, (1.0, 0.0, 0.0)), (tb.bend, (1.0, 0.0, 0.0))],
    ids=["shear-swing", "shear-spin", "bend-spin"],
)
def test_loaded_bond_turns_with_the_pair(solver, first, axis, tmp_path):
    """Load the bond (shear: force; bend: moment), then turn both particles 90 degrees
    together about +z (the bond axis swings) or +x (the pair spins about its own axis):
    the reaction on particle 1 must turn by the same rotation and keep its size."""
    s = tb.then_turned(first(), axis)
    r = run_two_particle(solver, s, tmp_path)
    loaded = list(r.step).index(s.steps)
    for load in (r.force_N, r.torque_N_m):
        before, after = load[loaded, 0], load[-1, 0]
        assert np.linalg.norm(after - rotated(before, axis, 0.5 * np.pi)) < REL * np.linalg.norm(before)


# mode: (scenario, stiffness, translational?, component of the reaction on particle 1)
DAMPED_MODES = {
    "axial": (tb.axial, lambda b: b.kn_N_m3 * b.area_m2, True, 0),
    "shear": (tb.shear, lambda b: b.ks_N_m3 * b.area_m2, True, 1),
    "twist": (tb.twist, lambda b: b.ks_N_m3 * b.polar_m4, False, 0),
    "bend": (tb.bend, lambda b: 0.5 * b.kn_N_m3 * b.polar_m4, False, 2),
}


@pytest.mark.parametrize("solver", ["liggghts"])  # YADE's CohFrict law has no viscous bond damping
@pytest.mark.parametrize("mode", DAMPED_MODES)
def test_damping_adds_the_stated_viscous_term(solver, mode, tmp_path):
    """At constant imposed rate the damping term is a constant offset on the elastic line:
    2 beta sqrt(m* k) v for the forces, 2 beta sqrt(I* k) w for the moments, with
    m* = m1 m2/(m1+m2), I* likewise and I = 2/5 m r^2."""
    beta = 0.5
    make, stiffness_of, translational, axis = DAMPED_MODES[mode]
    s = replace(make(), damping_ratio=beta)
    r = run_two_particle(solver, s, tmp_path)
    stiffness = stiffness_of(s.bond)
    if translational:
        rate = s.driven.velocity_m_s[axis]
        (m1, m2), load = r.mass_kg, r.force_N[:, 0, axis]
        amount = r.position_m[:, 1, axis] - r.position_m[0, 1, axis]
    else:
        rate = s.driven.angular_velocity_rad_s[axis]
        (m1, m2), load = r.inertia_kg_m2, r.torque_N_m[:, 0, axis]
        amount = rotation_angle(r, s)
    moving = r.step > 0  # the imposed rate acts from the first step on
    offset = load[moving] - stiffness * amount[moving]
    expected = 2 * beta * np.sqrt(m1 * m2 / (m1 + m2) * stiffness) * rate
    assert offset.mean() == pytest.approx(expected, rel=REL)
    assert offset.std() < REL * expected
