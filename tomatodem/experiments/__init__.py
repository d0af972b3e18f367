"""Test kinds by name (after LAMMPS's style classes: one kind per module, registered here).

A test kind is what a run measures on a specimen: the rig the decks build (``rig``: case,
specimen, time step -> ``tomatodem.rig.Rig``, whose moving tool both solvers' decks push along
-z and whose force they record), the limits beyond
which its history is a numerical explosion, and the features read off its curve. Everything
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


def experiment(name: str) -> Experiment:
    if name not in KINDS:
        raise CaseError("test", f"expected one of {', '.join(KINDS)}, got {name!r}")
    return importlib.import_module(f".{KINDS[name]}", __name__).KIND


__all__ = ["Experiment", "KINDS", "experiment"]
