"""Two-particle bond scenarios in YADE (see ``tomatodem.solvers.twobody_scenarios``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import CaseError, SolverError
from ..render import render
from ..twobody_scenarios import TwoParticleResult, TwoParticleScenario, kinematics_context
from .bonds import bond_table, write_bond_table
from .profile import PROFILE, SCRIPT


def write_deck(scenario: TwoParticleScenario, workdir: Path, check_every: int = 1) -> None:
    if scenario.damping_ratio:
        raise CaseError("bonds.damping_ratio", "YADE's CohFrict law has no viscous bond damping; use 0")
    r1, r2 = scenario.radii_m
    if scenario.bond_point == "split" and r1 != r2:
        raise CaseError("bond_point", "YADE's bond acts in the middle of the gap (its ScGeom6D); use \"middle\" "
                        "for unequal spheres")
    b = scenario.bond
    parting = scenario.parting_factor * (r1 + r2)
    write_bond_table(workdir / "bonds.npy", bond_table(np.array([[0, 1]]), r1 + r2, b.bond_type, b.kn_N_m3, b.ks_N_m3,
                                                       b.sigma_max_Pa, b.tau_max_Pa, b.radius_m,
                                                       parting_distance_m=parting))
    text = render(
        "yade/two_particle.py.j2",
        **kinematics_context(scenario),
        stress_criterion=int(scenario.criterion == "stress"),
        check_every=check_every,
        bonded_contact=1,
        radii=scenario.radii_m,
    )
    (workdir / SCRIPT).write_text(text)


def run_two_particle(scenario: TwoParticleScenario, workdir: Path, check_every: int = 1) -> TwoParticleResult:
    """``check_every``: steps between evaluations of the stress criterion (YADE itself
    applies the force limits every step)."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    write_deck(scenario, workdir, check_every)
    PROFILE.run(workdir, timeout_s=120)
    path = workdir / "samples.npz"
    if not path.exists():
        raise SolverError(f"{path} is missing: the script stopped before writing its samples")
    with np.load(path, allow_pickle=False) as s:
        step = s["step"].astype(np.int64)
        return TwoParticleResult(
            step=step,
            time_s=step * scenario.timestep_s,
            position_m=s["position"],
            velocity_m_s=s["velocity"],
            angular_velocity_rad_s=s["angular_velocity"],
            force_N=s["force"],
            torque_N_m=s["torque"],
            mass_kg=s["mass"],
            radius_m=s["radius"],
            bonds_intact=s["intact"],
            bond_energy_J=s["bond_energy"],
        )
