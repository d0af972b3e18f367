"""The stable step of a damped bond network (tomatodem/timestep.py), against closed forms, a
brute-force stability analysis of the integrator, and the real LIGGGHTS fix."""

import math
from pathlib import Path

import numpy as np
import pytest

from tomatodem import timestep as ts
from tomatodem.case import load_case
from tomatodem.runner.core import run_all
from tomatodem.experiments import experiment
from tomatodem.simulate import PackingCache, deck_request
from tomatodem.solvers.liggghts import TEMPLATE
from tomatodem.specimen import build_specimen

RHO = 1000.0
OPTIMUM = Path(__file__).parents[1] / "docs/examples/diagnose-paper-peaks/case.toml"


def two_spheres(r=1e-4, kn=2e8, ks=1e8, rb=1e-4):
    positions = np.array([[0.0, 0.0, 0.0], [2 * r, 0.0, 0.0]])
    return positions, np.array([r, r]), np.array([[0, 1]]), [kn], [ks], [rb]


def critical_step(omega, zeta):
    return 2.0 / omega * (math.sqrt(1.0 + zeta * zeta) - zeta)


def test_two_equal_spheres_have_the_closed_form_damped_step():
    r, kn, ks, rb, zeta = 1e-4, 2e8, 1e8, 1e-4, 0.3
    m = RHO * 4 / 3 * math.pi * r**3
    inertia = 0.4 * m * r * r
    area, polar = math.pi * rb**2, math.pi * rb**4 / 2
    # The pair's modes: stretch, twist, bend, and shear with the two spheres turning the same way,
    # whose spring and dashpot both act through the contact point r from each centre, so
    # omega^2 = ks A (2/m + 2 r^2/I) = 7 ks A/m and its damping ratio is zeta sqrt(m/2 * 7/m).
    modes = [
        (math.sqrt(2 * kn * area / m), zeta),
        (math.sqrt(2 * ks * polar / inertia), zeta),
        (math.sqrt(2 * (kn * polar / 2) / inertia), zeta),
        (math.sqrt(7 * ks * area / m), zeta * math.sqrt(3.5)),
    ]
    undamped = min(2.0 / w for w, _ in modes)
    damped = min(critical_step(w, z) for w, z in modes)
    got = ts.bond_damping_factor(*two_spheres(r, kn, ks, rb), RHO, zeta)
    assert got == pytest.approx(damped / undamped, rel=1e-6)
    assert ts.bond_damping_factor(*two_spheres(r, kn, ks, rb), RHO, 0.0) == 1.0


def spectral_radius_step(stiffness, damping):
    """Largest dt at which velocity Verlet with the damping force taken at the half-step
    velocity keeps every mode bounded: bisection on the spectral radius of its update matrix."""
    n = stiffness.shape[0]
    eye = np.eye(n)

    def radius(dt):
        # x' = x + dt v;  v' = v - dt (K x' + C v)  (mass-normalised)
        update = np.block([[eye, dt * eye], [-dt * stiffness, eye - dt * dt * stiffness - dt * damping]])
        return np.abs(np.linalg.eigvals(update)).max()

    lo, hi = 0.0, 2.0 / math.sqrt(np.linalg.eigvalsh(stiffness).max()) * 1.001
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        # 1e-6, not 0: the free rigid-body modes are a double eigenvalue 1 the solver splits slightly.
        lo, hi = (mid, hi) if radius(mid) <= 1.0 + 1e-6 else (lo, mid)
    return lo


def test_network_step_matches_the_integrators_own_stability_limit():
    specimen = build_specimen(load_case("paper-enhanced").with_values({"fidelity.segment_length_m": 2e-3}))
    keep = specimen.positions[:, 2] > 0.00375 + 0.0025    # a cap of the section: a few dozen particles
    index = np.cumsum(keep) - 1
    inside = keep[specimen.bonds[:, 0]] & keep[specimen.bonds[:, 1]]
    bonds = index[specimen.bonds[inside]]
    stiffness, damping = ts.bond_network_matrices(
        specimen.positions[keep], specimen.radii[keep], bonds, specimen.bond_kn[inside], specimen.bond_ks[inside],
        specimen.bond_radius[inside], 960.5, 0.5)
    assert 10 <= keep.sum() <= 40 and len(bonds) >= keep.sum()
    _, got = ts.stable_network_steps(stiffness, damping)
    assert got == pytest.approx(spectral_radius_step(stiffness.toarray(), damping.toarray()), rel=1e-5)


def test_undamped_cases_keep_their_step_and_metadata():
    case = load_case(str(OPTIMUM)).with_values({"fidelity.segment_length_m": 2e-3})
    specimen = build_specimen(case)
    plain = ts.time_step(case, specimen)
    assert "bond_damping_factor" not in plain and plain["limited_by"] == "bond_spring"
    damped_case = case.with_values({"bonds.damping_ratio": 0.5})
    damped = ts.time_step(damped_case, specimen)
    assert 0.0 < damped["bond_damping_factor"] < 1.0
    assert damped["dt_s"] == pytest.approx(plain["dt_s"] * damped["bond_damping_factor"], rel=1e-12)
    assert damped == ts.time_step(damped_case, specimen)


@pytest.mark.solver
def test_critically_damped_bonds_run_at_the_default_safety(tmp_path):
    # The diagnosis example's optimum (stiffness x 28.8) at damping 1: with the step of the
    # undamped bonds the fix lost atoms within a few hundred steps (measured on this 2 mm stem).
    case = load_case(str(OPTIMUM)).with_values(
        {"bonds.damping_ratio": 1.0, "fidelity.segment_length_m": 2e-3, "test.stroke_m": 2e-3})
    assert case.fidelity.timestep_safety == 0.2
    specimen = PackingCache(tmp_path).specimen(case)
    (result,) = run_all(tmp_path, [deck_request(case, "liggghts", specimen)], jobs=1, features=experiment("blade_shear").features,
                        progress=False)
    assert result.ok, result.reason
    history = TEMPLATE.read(result.folder).table
    assert np.isfinite(history["force_N"]).all() and history["force_N"].max() > 0.1
    assert history["bonds_intact"].iloc[-1] < len(specimen.bonds)
