"""Two-particle bond scenarios in LIGGGHTS (see ``tomatodem.solvers.twobody_scenarios``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import SolverError
from ..render import render
from ..twobody_scenarios import TwoParticleResult, TwoParticleScenario, kinematics_context
from .bondfile import write_bond_file
from .profile import DECK, LOG, PROFILE

# Deck keywords by scenario value: only these literals ever reach the deck.
_CRITERION_KEYWORD = {"stress": "stress", "force": "force"}
# Hertz contact of the two spheres (acts only where they overlap).
CONTACT = {"youngs": 1.0e7, "poisson": 0.3, "restitution": 0.5, "friction": 0.5}
_DUMP_COLUMNS = ("id", "mass", "radius", "x", "y", "z", "vx", "vy", "vz", "omegax", "omegay",
                 "omegaz", "fx", "fy", "fz", "tqx", "tqy", "tqz")


def write_deck(scenario: TwoParticleScenario, workdir: Path) -> None:
    b = scenario.bond
    write_bond_file(workdir / "bonds.txt", [1], [2], [b.bond_type], [b.kn_N_m3], [b.ks_N_m3],
                    [b.sigma_max_Pa], [b.tau_max_Pa], [b.radius_m])
    text = render(
        "liggghts/two_particle.lmp.j2",
        **kinematics_context(scenario),
        box=10.0 * scenario.centre_distance_m,
        diameters=[2.0 * r for r in scenario.radii_m],
        skin=0.5 * min(scenario.radii_m),
        contact=CONTACT,
        criterion=_CRITERION_KEYWORD[scenario.criterion],
        broken_of_type=3 + b.bond_type,
        damping=scenario.damping_ratio,
        separation=scenario.separation_factor,
        separation_of_type=scenario.separation_of_type,
        point_middle=scenario.bond_point == "middle",
    )
    (workdir / DECK).write_text(text)


def read_dump(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(steps, per-atom table of shape (samples, atoms, len(_DUMP_COLUMNS)))."""
    lines = path.read_text().splitlines()
    steps, frames = [], []
    k = 0
    while k < len(lines):
        if lines[k].startswith("ITEM: TIMESTEP"):
            steps.append(int(lines[k + 1]))
            natoms = int(lines[k + 3])
            header = lines[k + 8].split()[2:]
            if tuple(header) != _DUMP_COLUMNS:
                raise SolverError(f"{path}: unexpected dump columns {header}")
            rows = [lines[k + 9 + a].split() for a in range(natoms)]
            frames.append(np.array(rows, dtype=float))
            k += 9 + natoms
        else:
            k += 1
    return np.array(steps, dtype=np.int64), np.array(frames)


def read_thermo(path: Path) -> np.ndarray:
    """The deck's thermo blocks as rows (step, atoms, intact, broken, bond energy J,
    broken of the bond's type); a run's first row repeats the previous run's last."""
    rows, inside = {}, False
    for line in path.read_text().splitlines():
        fields = line.split()
        if fields[:2] == ["Step", "Atoms"]:
            inside = True
        elif inside and line.startswith("Loop time"):
            inside = False
        elif inside:
            rows.setdefault(int(fields[0]), [float(x) for x in fields])
    if not rows:
        raise SolverError(f"{path}: no thermo output")
    return np.array(list(rows.values()))


def run_two_particle(scenario: TwoParticleScenario, workdir: Path) -> TwoParticleResult:
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    write_deck(scenario, workdir)
    PROFILE.run(workdir, timeout_s=120)

    steps, table = read_dump(workdir / "particles.dump")
    if table.shape[1] != 2:
        raise SolverError(f"{workdir}: expected 2 particles, dump has {table.shape[1]}")
    thermo = read_thermo(workdir / LOG)
    if not np.array_equal(thermo[:, 0], steps):
        raise SolverError(f"{workdir}: thermo and dump sample different steps")
    if np.any(thermo[:, 1] != 2):
        raise SolverError(f"{workdir}: a particle left the box")
    col = {c: k for k, c in enumerate(_DUMP_COLUMNS)}

    def vec(first: str) -> np.ndarray:
        return table[:, :, col[first]:col[first] + 3]

    return TwoParticleResult(
        step=steps,
        time_s=steps * scenario.timestep_s,
        position_m=vec("x"),
        velocity_m_s=vec("vx"),
        angular_velocity_rad_s=vec("omegax"),
        force_N=vec("fx"),
        torque_N_m=vec("tqx"),
        mass_kg=table[0, :, col["mass"]],
        radius_m=table[0, :, col["radius"]],
        bonds_intact=thermo[:, 2],
        bond_energy_J=thermo[:, 4],
    )
