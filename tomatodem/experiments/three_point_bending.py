"""Three-point bending: a cylindrical nose pushes the specimen down at midspan between two
cylindrical supports (the [bending] section of a case). Its rig is ``tomatodem.bending_rig``;
its features are those of a bending curve (``tomatodem.bending_features``), read off the nose's
force against its travel exactly as off a measured curve."""

from __future__ import annotations

import math

from ..bending_features import BENDING_FEATURE_UNITS, bending_features
from ..bending_rig import build_bending_rig
from . import Experiment


def blowup_limits(case) -> dict[str, float]:
    """Caps beyond which a history is a numerical explosion, not a beam: 100 times the force that
    breaks the whole section in tension over the span (M = F L / 4 at the strongest bond's stress
    on the section modulus of a solid rod), and the kinetic energy of the whole specimen moving at
    100 times the nose speed."""
    r = case.stem.diameter_m / 2
    strongest = max(case.bonds[t].sigma_max_Pa for t in case.bond_type_names)
    breaking = 4 * strongest * (math.pi * r**3 / 4) / case.bending.span_m
    mass = case.material.density_kg_m3 * math.pi * r**2 * case.stem.length_m
    speed = 100 * case.bending.speed_m_s * case.fidelity.speedup
    return {"force_N": 100 * breaking, "kinetic_energy_J": 0.5 * mass * speed**2}


def curve_features(table, window: int | None = None) -> dict:
    """The bending features of a curve; ``window`` (the shear's peak smoothing) does not apply."""
    return bending_features(table["displacement_m"].to_numpy(float), table["force_N"].to_numpy(float))


def features(history) -> dict:
    return curve_features(history.table)



def recorder_zero_m(case) -> float:
    """A testing machine's extension is zeroed with the nose on the specimen (the brace-root files
    start at a preload, the nose already pressing): the model's deflection counts from the end
    of its nose's approach, ``bending.initial_gap_m``."""
    return case.bending.initial_gap_m


KIND = Experiment("three_point_bending", "three-point bending test", features, blowup_limits, build_bending_rig,
                  curve_features, tuple(BENDING_FEATURE_UNITS), "bending", recorder_zero_m, "nose")
