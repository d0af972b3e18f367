"""The split every solver backend follows (after ASE's file-based calculators).

A *template* knows the solver's file formats: it writes a deck folder from a case and a
specimen, and reads the folder's outputs back into the project's history table. A *profile*
knows the executable: how to run a deck folder, with which environment, and what identifies
the build (version and binary hash go into the run id, so an upgraded solver never serves an
old result). Neither knows about the other; the runner joins them.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import pandas as pd

def youngs_modulus(shear_modulus_Pa: float, poisson_ratio: float) -> float:
    """The paper's Eq. 1 solved for E, as both decks take it."""
    return 2.0 * shear_modulus_Pa * (1.0 + poisson_ratio)


# The history table both solvers produce, one row per output sample.
HISTORY_COLUMNS = (
    "time_s",             # physical test time: blade travel / real test speed (speed-up undone)
    "displacement_m",     # blade travel since t = 0
    "force_N",            # blade force along its motion, positive when the stem resists
    "bonds_intact",       # count of unbroken bonds
    "kinetic_energy_J",   # total kinetic energy of the particles
)


@dataclass
class History:
    """A force history plus what produced it."""

    table: pd.DataFrame
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        missing = [c for c in HISTORY_COLUMNS if c not in self.table.columns]
        if missing:
            raise ValueError(f"history lacks columns {missing}")


class Template(Protocol):
    solver: str

    def write(self, case, specimen, directory: Path) -> list[str]:
        """Write the deck folder; return the file names written, relative to ``directory``."""

    def read(self, directory: Path) -> History:
        """Parse a finished run folder."""


class Profile(Protocol):
    solver: str

    def argv(self, directory: Path) -> list[str]:
        """The command that runs the deck folder (the runner sets cwd to it)."""

    def env(self, threads: int = 1) -> dict[str, str]:
        """Environment additions for one run with ``threads`` threads."""

    def identity(self) -> dict[str, str]:
        """Solver name, version and executable hash: part of every run id."""


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
