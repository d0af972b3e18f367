"""The split every solver backend follows (after ASE's file-based calculators).

A *template* knows the solver's file formats: it writes a deck folder from a case and a
specimen, and reads the folder's outputs back into the project's history table. A *profile*
knows the executable: how to run a deck folder, with which environment, and what identifies
the build (version and binary hash go into the run id, so an upgraded solver never serves an
old result). Neither knows about the other; the runner joins them.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Protocol


class Template(Protocol):
    solver: str

    def write(self, case, specimen, directory: Path) -> list[str]:
        """Write the deck folder; return the file names written, relative to ``directory``."""

    def read(self, directory: Path):
        """Parse a finished run folder into a ``tomatodem.history.History``."""

    def break_events(self, directory: Path):
        """The run's bond breaks as ``history.break_events`` gives them: (step, type 0-based, criterion)."""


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
