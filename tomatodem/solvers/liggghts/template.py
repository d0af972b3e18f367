"""The LIGGGHTS shear-test deck: writes a runnable folder, reads its outputs back.

Folder contents: deck.lmp (rendered from templates/liggghts/shear.lmp.j2), particles.data
(read_data format of atom_style sphere), bonds.txt (fix tomatodem/bond), blade.stl and
anvil.stl (from tomatodem.rig), run.json (metadata). Outputs: history.txt (fix print),
breaks.csv (bond break events), log.liggghts.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ... import history as hist
from ...errors import SolverError
from ...contact_law import pair_stiffness, youngs_modulus
from ...experiments import experiment
from ...rig import BOX_MARGIN_M, write_stl
from ...timestep import time_step
from ..render import num, num_column, render
from ...frames import frame_every, write_frame_setup
from ...specimen.bonds import separation_factors
from .bondfile import write_bond_file

LIGGGHTS_SOFT_LIMIT_PA = 5e6   # global_properties.cpp: youngsModulus >= 5e6 required for SI units

HISTORY_FILE = "history.txt"
BREAKS_FILE = "breaks.csv"


def pair_matrix(n_stem: int, stem_stem: float, stem_steel: float) -> list[float]:
    """Row-major per-type-pair values: stem types 1..n_stem, steel last."""
    n = n_stem + 1
    return [stem_steel if (i == n - 1 or j == n - 1) else stem_stem for i in range(n) for j in range(n)]


HILBERT_BITS = 16  # per axis: cells far smaller than a particle, so ties are rare


def hilbert_index(cells: np.ndarray, bits: int = HILBERT_BITS) -> np.ndarray:
    """Index along the 3-D Hilbert curve of integer cells (m, 3), each coordinate in
    [0, 2^bits); Skilling's transpose algorithm (AIP Conf. Proc. 707, 381, 2004)."""
    x = [np.asarray(cells[:, k], dtype=np.int64).copy() for k in range(3)]
    q = 1 << (bits - 1)
    while q > 1:
        p = q - 1
        for i in range(3):
            hit = (x[i] & q) != 0
            t = np.where(hit, 0, (x[0] ^ x[i]) & p)
            x[0] = np.where(hit, x[0] ^ p, x[0] ^ t)
            x[i] = x[i] ^ t
        q >>= 1
    for i in range(1, 3):
        x[i] = x[i] ^ x[i - 1]
    t = np.zeros_like(x[0])
    q = 1 << (bits - 1)
    while q > 1:
        t = np.where((x[2] & q) != 0, t ^ (q - 1), t)
        q >>= 1
    index = np.zeros_like(x[0])
    for b in range(bits - 1, -1, -1):
        for i in range(3):
            index = (index << 1) | (((x[i] ^ t) >> b) & 1)
    return index


def hilbert_order(positions) -> np.ndarray:
    """The atoms (rows of positions) in the order of the Hilbert curve through a cube around
    them, ties by row: atoms near each other in space come near each other in the list."""
    pos = np.asarray(positions, float)
    lo = pos.min(axis=0)
    extent = float((pos.max(axis=0) - lo).max())
    scale = ((1 << HILBERT_BITS) - 1) / extent if extent > 0 else 0.0
    cells = np.floor((pos - lo) * scale).astype(np.int64)
    return np.argsort(hilbert_index(cells), kind="stable")


def write_particles(path: Path, specimen, box_lo, box_hi, density: float, rows) -> None:
    """The atoms in the order ``rows`` (indices into the specimen), under their own IDs."""
    n = len(specimen.radii)
    n_types = len(specimen.layer_names) + 1
    lines = ["LIGGGHTS data file written by tomatodem", "",
             f"{num(n)} atoms", f"{num(n_types)} atom types", ""]
    for lo, hi, axis in zip(box_lo, box_hi, "xyz"):
        lines.append(f"{num(float(lo))} {num(float(hi))} {axis}lo {axis}hi")
    lines += ["", "Atoms", ""]
    rows = np.asarray(rows, np.int64)
    pos = np.asarray(specimen.positions, float)[rows]
    columns = (num_column(rows + 1), num_column(np.asarray(specimen.layer, np.int64)[rows] + 1),
               num_column(2.0 * np.asarray(specimen.radii, float)[rows]), [num(density)] * n,
               num_column(pos[:, 0]), num_column(pos[:, 1]), num_column(pos[:, 2]))
    lines += map(" ".join, zip(*columns))
    path.write_text("\n".join(lines) + "\n")


def bonds_in_row_order(bonds, rows) -> np.ndarray:
    """The order of the bonds (pairs of specimen indices) by the data-file row of the earlier
    of their two atoms, then of the other: a unique key, so the order is fully determined."""
    rank = np.empty(len(rows), np.int64)
    rank[np.asarray(rows, np.int64)] = np.arange(len(rows))
    r = rank[np.asarray(bonds, np.int64)]
    return np.lexsort((r.max(axis=1), r.min(axis=1)))


def container_planes(rig) -> list[tuple[str, float, float]]:
    """Walls halfway between the rig and the box faces: (axis, low, high)."""
    inset = BOX_MARGIN_M / 2
    return [(axis, lo + inset, hi - inset) for axis, lo, hi in zip("xyz", rig.box_lo, rig.box_hi)]



def separation_overrides(case) -> list[tuple[int, float]]:
    """(bond type 1.., factor) for the fix's ``separation/type``: only the types whose factor
    differs from the deck's global ``separation``, so a case without its own separation factors
    (or with them equal to the contact radius factor) writes the same deck as before they existed."""
    default = case.bonds.contact_radius_factor if case.bonds.break_on_separation else 0.0
    return [(t + 1, float(f)) for t, f in enumerate(separation_factors(case)) if f != default]

class LiggghtsTemplate:
    solver = "liggghts"

    def write(self, case, specimen, directory: Path, bonded: bool = True, test: str = "blade_shear") -> list[str]:
        kind = experiment(test)
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        step = time_step(case, specimen)
        rig = kind.rig(case, specimen, step["dt_s"])
        mat, steel, contact = case.material, case.steel, case.contact
        n_stem = len(specimen.layer_names)
        # Atoms in Hilbert order and bonds in the order of their atoms' rows, IDs unchanged (the
        # bond file and break log name the same atoms as the specimen). The deck turns LIGGGHTS'
        # atom sort off, so the atoms stay in the file's order in memory, and the bond fix, which
        # works through its list in the file's order, and the pair style both read neighbouring
        # atoms from nearby memory: in ID order most of a large specimen's bond-pass reads miss
        # the caches. The specimen barely moves, so the order holds for the whole run.
        rows = hilbert_order(specimen.positions)
        write_particles(directory / "particles.data", specimen, rig.box_lo, rig.box_hi, mat.density_kg_m3, rows)
        files = ["particles.data"]
        if bonded:
            b = bonds_in_row_order(specimen.bonds, rows)
            ids = specimen.bonds.astype(np.int64)[b] + 1
            write_bond_file(directory / "bonds.txt", ids[:, 0], ids[:, 1], specimen.bond_type.astype(np.int64)[b] + 1,
                            specimen.bond_kn[b], specimen.bond_ks[b], specimen.bond_sigma[b], specimen.bond_tau[b],
                            specimen.bond_radius[b])
            files.append("bonds.txt")
        write_stl(directory / "blade.stl", rig.blade, "blade")
        write_stl(directory / "anvil.stl", rig.anvil, "anvil")
        files += ["blade.stl", "anvil.stl"]
        e_stem = youngs_modulus(mat.shear_modulus_Pa, mat.poisson_ratio)
        e_steel = youngs_modulus(steel.shear_modulus_Pa, steel.poisson_ratio)
        linear = case.contact.law == "linear"
        kn, kt = pair_stiffness(case, specimen) if linear else (np.zeros(0), np.zeros(0))
        deck = render(
            "liggghts/shear.lmp.j2", title=kind.description,
            n_stem_types=n_stem, steel_type=n_stem + 1, n_types=n_stem + 1,
            youngs=[e_stem] * n_stem + [e_steel],
            # LIGGGHTS refuses a Young's modulus below 5e6 Pa in SI units unless told (a guard, not
            # physics; the step is ours, docs/architecture.md §2): a contact modulus G of 1.9 MPa and
            # less (the log-scaled x22's path, issue 19).
            soft=min(e_stem, e_steel) < LIGGGHTS_SOFT_LIMIT_PA,
            poisson=[mat.poisson_ratio] * n_stem + [steel.poisson_ratio],
            restitution=pair_matrix(n_stem, contact.stem_stem.restitution, contact.stem_steel.restitution),
            friction=pair_matrix(n_stem, contact.stem_stem.static_friction, contact.stem_steel.static_friction),
            rolling=pair_matrix(n_stem, contact.stem_stem.rolling_friction, contact.stem_steel.rolling_friction),
            # A validated Choice, never the user's string as such.
            rolling_model={"epsd2": "epsd2", "cdt": "cdt"}[contact.rolling_model],
            linear=linear, kn=kn.ravel().tolist(), kt=kt.ravel().tolist(),
            skin=float(specimen.radii.min()),
            dt=step["dt_s"], blade_velocity=rig.blade_velocity_m_s,
            bonded=bonded, criterion=case.bonds.criterion, damping=case.bonds.damping_ratio,
            separation=case.bonds.contact_radius_factor if case.bonds.break_on_separation else 0.0,
            separation_types=separation_overrides(case),
            bonded_contact=case.bonds.contact_while_bonded,
            bond_point_middle=case.fidelity.liggghts_bond_point == "middle",
            container=container_planes(rig),
            output_every=rig.output_every, thermo_every=max(rig.n_steps // 20, 1), n_steps=rig.n_steps,
            frame_every=frame_every(rig.n_steps, case.output.frames),
        )
        (directory / "deck.lmp").write_text(deck)
        files.append("deck.lmp")
        meta = hist.run_meta(case, specimen, step, rig)
        meta.update(solver=self.solver, bonded=bonded)
        files += write_frame_setup(directory, case, specimen, rig, meta)
        files.append(hist.write_meta(directory, meta))
        return files

    def read(self, directory: Path) -> hist.History:
        meta, data = hist.read_samples(directory, HISTORY_FILE)
        atoms = data[:, 4]
        if np.any(atoms != meta["particles"]):
            raise SolverError(f"particles lost: {meta['particles']} at start, {int(atoms.min())} at the end")
        return hist.from_steps(meta, data[:, 0], data[:, 1], data[:, 2], data[:, 3])

    @staticmethod
    def read_breaks(directory: Path) -> pd.DataFrame:
        return hist.read_breaks(directory, BREAKS_FILE)

    @classmethod
    def break_events(cls, directory: Path) -> pd.DataFrame:
        """Breaks as (step, type 0-based, criterion); the fix logs the bond type 1-based."""
        raw = cls.read_breaks(directory)
        return hist.break_events(raw, raw["type"].to_numpy(int) - 1 if len(raw) else [])
