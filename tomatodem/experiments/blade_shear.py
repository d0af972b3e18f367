"""The blade shear test (the paper's texture-analyser test): a bevelled blade descends
through the stem into a slotted anvil. Its rig is ``tomatodem.rig``; its features are the
force curve's peaks (``tomatodem.features``)."""

from __future__ import annotations

import math

from ..features import features as peak_features
from ..rig import build_rig
from . import Experiment

COMPARED = ("first_peak_force_N", "first_peak_time_s", "max_force_N", "max_force_time_s", "initial_slope_N_m", "work_J")


def blowup_limits(case) -> dict[str, float]:
    """Caps beyond which a history is a numerical explosion, not a stem: a force 100 times a
    generous strength of the whole section, and the kinetic energy of the whole specimen
    moving at 100 times the blade speed."""
    area = math.pi * (case.stem.diameter_m / 2) ** 2
    strongest = max(case.bonds[t].sigma_max_Pa for t in case.bond_type_names)
    mass = case.material.density_kg_m3 * area * case.stem.length_m
    speed = 100 * case.test.speed_m_s * case.fidelity.speedup
    return {"force_N": 100 * strongest * area, "kinetic_energy_J": 0.5 * mass * speed**2}


def curve_features(table, window: int | None = None) -> dict:
    return peak_features(table, window=window)


def features(history) -> dict:
    return curve_features(history.table)



def recorder_zero_m(case) -> float:
    """The paper's texture analyser records from the blade's start, its approach included."""
    return 0.0


KIND = Experiment("blade_shear", "blade shear test", features, blowup_limits, build_rig, curve_features, COMPARED,
                  "test", recorder_zero_m, "blade")
