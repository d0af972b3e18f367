"""A cubic lattice of equal spheres bonded to their 6 neighbours, as a LIGGGHTS deck folder.

Used by the bond-cost benchmark (touching spheres, Hertz contacts active) and by the test
that bond state survives atom sorting (spheres apart, bonds only).
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np

from ..render import render
from .bondfile import write_bond_file
from .profile import DECK
from .template import write_particles

RADIUS_M = 3.75e-4
DENSITY_KG_M3 = 960.5
DT_S = 1e-6


def lattice(n: int, spacing_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Positions (n^3, 3) and bonded ID pairs of the 6-neighbour lattice."""
    idx = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    ids = np.arange(n**3).reshape(n, n, n) + 1
    pairs = np.concatenate([
        np.stack([ids[:-1, :, :].ravel(), ids[1:, :, :].ravel()], axis=1),
        np.stack([ids[:, :-1, :].ravel(), ids[:, 1:, :].ravel()], axis=1),
        np.stack([ids[:, :, :-1].ravel(), ids[:, :, 1:].ravel()], axis=1),
    ])
    return idx * spacing_m, pairs


def write_lattice_deck(directory: Path, n: int, steps: int, *, bonded: bool, gap_fraction: float,
                       sort_every: int = 1000, dump_every: int = 0, ramp_velocity_m_s: float = 1e-2,
                       second_run_steps: int = 0, sort_before_second_run: bool = False) -> int:
    """Write the folder; ``gap_fraction`` of a diameter separates neighbours (negative:
    overlap). A second run may follow, after sorting the atoms. Return the number of bonds."""
    positions, pairs = lattice(n, 2 * RADIUS_M * (1 + gap_fraction))
    lo, hi = float(positions.min()), float(positions.max())
    margin = 10 * RADIUS_M
    specimen = SimpleNamespace(radii=np.full(len(positions), RADIUS_M), positions=positions,
                               layer=np.zeros(len(positions), dtype=np.int64), layer_names=["xylem"])
    # In ID order: the lattice's IDs already run along its rows, and its deck may sort atoms.
    write_particles(directory / "particles.data", specimen, [lo - margin] * 3, [hi + margin] * 3, DENSITY_KG_M3,
                    np.arange(len(positions)))
    m = len(pairs)
    write_bond_file(directory / "bonds.txt", pairs[:, 0], pairs[:, 1], np.full(m, 3), np.full(m, 2e8),
                    np.full(m, 1.3e8), np.full(m, 4e7), np.full(m, 3.2e7), np.full(m, 3.25e-4))
    deck = render("liggghts/bond_lattice.lmp.j2", skin=0.5 * RADIUS_M, bonded=bonded, sort_every=sort_every,
                  sort_bin=0.0, ramp_velocity=ramp_velocity_m_s, lattice_lo=lo, lattice_hi=hi, dt=DT_S,
                  steps=steps, dump_every=dump_every, second_run_steps=second_run_steps,
                  sort_before_second_run=sort_before_second_run)
    (directory / DECK).write_text(deck)
    return m
