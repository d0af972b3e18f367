"""Test kinds by name (after LAMMPS's style classes: one kind per module, registered here).

A test kind is what a run measures on a specimen: the rig the decks build (``rig``: case,
specimen, time step -> ``tomatodem.rig.Rig``, whose moving tool both solvers' decks push along
-z and whose force they record), the limits beyond
which its history is a numerical explosion, the features read off its curve (a model's or a
measured one's alike), the case section holding the tool's speed and stroke, and where a
testing machine's recorded travel starts (what the diagnosis compares measured curves on). Everything
else (packing, physical effects, decks, the run store) is common and lives in
``tomatodem.simulate``; adding a test is adding one module here and its rig.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Callable

from ..errors import CaseError

# name -> module of this package that defines ``KIND``
KINDS = {"blade_shear": "blade_shear", "three_point_bending": "three_point_bending"}


@dataclass(frozen=True)
class Experiment:
    name: str
    description: str
    features: Callable      # History -> {feature: value}
    blowup_limits: Callable  # case -> {history column: cap}
    rig: Callable            # (case, specimen, dt_s) -> Rig
    curve_features: Callable  # (table with time_s, displacement_m, force_N; peak window or None) -> {feature: value}
    compared: tuple          # the features a diagnosis reports before and after, in order
    tool_section: str        # the case section with the tool's speed_m_s, stroke_m, initial_gap_m
    recorder_zero_m: Callable  # case -> the tool's travel at which the recorded travel reads zero
    tool_name: str           # what pushes: "blade", "nose"


def tool(case, test: str):
    """The case section holding the tool's speed, stroke and gap for ``test``."""
    return getattr(case, experiment(test).tool_section)


def experiment(name: str) -> Experiment:
    if name not in KINDS:
        raise CaseError("test", f"expected one of {', '.join(KINDS)}, got {name!r}")
    return importlib.import_module(f".{KINDS[name]}", __name__).KIND


__all__ = ["Experiment", "KINDS", "experiment", "tool"]
