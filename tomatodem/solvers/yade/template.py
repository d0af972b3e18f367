"""The YADE shear-test deck: writes a runnable folder, reads its outputs back.

Folder contents: script.py (rendered from templates/yade/shear.py.j2), particles.npy,
bonds.npy (see ``bonds.py``), blade.npy and anvil.npy (the corners of the rig's convex pieces,
``rig_corners``), run.json (metadata). Outputs: history.csv (one row per output sample), breaks.csv (bond
break events), yade.log.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from ... import history as hist
from ...frames import frame_every, write_frame_setup
from ...errors import CaseError
from ...contact_law import FACET_RADIUS_FACTOR, stiffness, youngs_modulus
from ...experiments import experiment
from ...rig import convex_pieces
from ...timestep import time_step
from ...specimen.bonds import separation_factors
from ..render import render
from .bonds import bond_table, write_bond_table
from .profile import SCRIPT

HISTORY_FILE = "history.csv"
BREAKS_FILE = "breaks.csv"

# Overlap, as a fraction of the smaller radius, at which the linear contact spring of a
# touching bonded pair matches Hertz (see bonded_contact_stiffness).
BONDED_CONTACT_OVERLAP = 0.02

PARTICLE_DTYPE = np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("r", "<f8"), ("layer", "<i8")])
CORNER_DTYPE = np.dtype([("piece", "<i8"), ("x", "<f8"), ("y", "<f8"), ("z", "<f8")])


def rig_corners(triangles: np.ndarray) -> np.ndarray:
    """One row per corner of each convex piece the rig's triangles bound (templates/yade/rig.py.j2
    makes each piece a YADE polyhedron)."""
    pieces = convex_pieces(triangles)
    table = np.zeros(sum(len(p) for p in pieces), dtype=CORNER_DTYPE)
    table["piece"] = np.repeat(np.arange(len(pieces)), [len(p) for p in pieces])
    table["x"], table["y"], table["z"] = np.concatenate(pieces).T
    return table


def bonded_contact_stiffness(radius_a, radius_b, youngs_Pa: float, poisson: float) -> np.ndarray:
    """The linear spring standing in for Hertz while bonded particles overlap: the Hertz
    secant 4/3 E* sqrt(R* delta) at delta = BONDED_CONTACT_OVERLAP x the smaller radius
    (DEM practice keeps overlaps near 1-5 % of the radius)."""
    e_star = youngs_Pa / (2.0 * (1.0 - poisson**2))
    r_star = radius_a * radius_b / (radius_a + radius_b)
    delta = BONDED_CONTACT_OVERLAP * np.minimum(radius_a, radius_b)
    return 4.0 / 3.0 * e_star * np.sqrt(r_star * delta)


def rolling_stiffness(specimen, density: float, limit_dt_s: float) -> float:
    """YADE's Mindlin law resists rolling with an elastic-plastic spring (limit eta R F_n)
    where EDEM applies a constant torque. The stiffest spring the time step allows for the
    lightest particle, I / dt_limit^2, makes it plastic soonest."""
    r = float(specimen.radii.min())
    inertia = 0.4 * density * 4.0 / 3.0 * math.pi * r**3 * r**2
    return inertia / limit_dt_s**2


class YadeTemplate:
    solver = "yade"

    def write(self, case, specimen, directory: Path, bonded: bool = True, test: str = "blade_shear") -> list[str]:
        kind = experiment(test)
        if case.bonds.damping_ratio:
            raise CaseError("bonds.damping_ratio", "YADE's CohFrict law has no viscous bond damping; use 0 with --solver yade")
        linear = case.contact.law == "linear"
        if case.contact.rolling_model != "epsd2" and not linear:
            raise CaseError("contact.rolling_model", "YADE's Mindlin law resists rolling with an elastic-plastic "
                                                     "spring only; use \"epsd2\" with --solver yade")
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        step = time_step(case, specimen)
        rig = kind.rig(case, specimen, step["dt_s"])
        mat, steel, contact = case.material, case.steel, case.contact
        e_stem = youngs_modulus(mat.shear_modulus_Pa, mat.poisson_ratio)

        particles = np.zeros(len(specimen.radii), dtype=PARTICLE_DTYPE)
        particles["x"], particles["y"], particles["z"] = specimen.positions.T
        particles["r"], particles["layer"] = specimen.radii, specimen.layer
        np.save(directory / "particles.npy", particles, allow_pickle=False)
        pairs = specimen.bonds.astype(np.int64) if bonded else np.zeros((0, 2), np.int64)
        keep = slice(None) if bonded else slice(0)
        ra, rb = specimen.radii[pairs[:, 0]], specimen.radii[pairs[:, 1]]
        write_bond_table(directory / "bonds.npy", bond_table(
            pairs, ra + rb, specimen.bond_type[keep], specimen.bond_kn[keep], specimen.bond_ks[keep],
            specimen.bond_sigma[keep], specimen.bond_tau[keep], specimen.bond_radius[keep],
            # Under the linear law an overlapping bonded pair gets the law's own spring.
            contact_kn_N_m=(stiffness(e_stem, mat.poisson_ratio, ra, e_stem, mat.poisson_ratio, rb)[0] if linear
                            else bonded_contact_stiffness(ra, rb, e_stem, mat.poisson_ratio)),
            parting_distance_m=separation_factors(case)[specimen.bond_type[keep]] * (ra + rb)))
        np.save(directory / "blade.npy", rig_corners(rig.blade), allow_pickle=False)
        np.save(directory / "anvil.npy", rig_corners(rig.anvil), allow_pickle=False)

        friction = {k: math.atan(contact[k].static_friction) for k in ("stem_stem", "stem_steel")}
        script = render(
            "yade/shear.py.j2", title=kind.description,
            stress_criterion=int(case.bonds.criterion == "stress"),
            # The Python bond check's interval (docs/case.md: the default's cost and error).
            check_every=case.fidelity.yade_check_interval,
            bonded_contact=int(case.bonds.contact_while_bonded),
            rig_radius_factor=FACET_RADIUS_FACTOR[case.fidelity.yade_facet_hertzian],
            linear=linear,
            dt=step["dt_s"], n_steps=rig.n_steps, output_every=rig.output_every,
            blade_velocity=rig.blade_velocity_m_s,
            stem={"young": e_stem, "poisson": mat.poisson_ratio, "density": mat.density_kg_m3,
                  "friction_angle": friction["stem_stem"]},
            steel={"young": youngs_modulus(steel.shear_modulus_Pa, steel.poisson_ratio),
                   "poisson": steel.poisson_ratio, "density": steel.density_kg_m3,
                   "friction_angle": friction["stem_steel"]},
            restitution={k: contact[k].restitution for k in ("stem_stem", "stem_steel")},
            friction_angle=friction,
            # One rolling coefficient for every contact: YADE's Ip2 takes a single eta.
            rolling={"coefficient": contact.stem_stem.rolling_friction,
                     "stiffness": rolling_stiffness(specimen, mat.density_kg_m3, step["dt_s"] / step["safety"])},
            friction_tan=contact.stem_stem.static_friction,
            frame_every=frame_every(rig.n_steps, case.output.frames),
        )
        (directory / SCRIPT).write_text(script)
        meta = hist.run_meta(case, specimen, step, rig)
        meta.update(solver=self.solver, bonded=bonded)
        frames = write_frame_setup(directory, case, specimen, rig, meta)
        return ["particles.npy", "bonds.npy", "blade.npy", "anvil.npy", SCRIPT, *frames, hist.write_meta(directory, meta)]

    def read(self, directory: Path) -> hist.History:
        meta, data = hist.read_samples(directory, HISTORY_FILE, delimiter=",")
        return hist.from_steps(meta, data[:, 0], data[:, 1], data[:, 2], data[:, 3])

    @staticmethod
    def read_breaks(directory: Path) -> pd.DataFrame:
        return hist.read_breaks(directory, BREAKS_FILE)

    @classmethod
    def break_events(cls, directory: Path) -> pd.DataFrame:
        """Breaks as (step, type 0-based, criterion); the script logs the bond's row in
        bonds.npy, whose bond_type is 0-based."""
        raw = cls.read_breaks(directory)
        if not len(raw):
            return hist.break_events(raw, [])
        table = np.load(Path(directory) / "bonds.npy", allow_pickle=False)
        return hist.break_events(raw, table["bond_type"][raw["bond"].to_numpy(int)])


TEMPLATE = YadeTemplate()
