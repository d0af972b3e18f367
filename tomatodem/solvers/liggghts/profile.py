"""The LIGGGHTS executable: Debian's libliggghts.so plus the project's fixes.

``build/liggghts-tomatodem`` is built from ``liggghts-fix/`` by ``make`` (seconds); it
takes the same command line as ``liggghts`` and answers ``--version`` with the hash of the
sources it was built from. Runs are serial: one process per run, parallelism comes from
running many decks at once.
"""

from __future__ import annotations

import os
import subprocess
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from ... import REPO_ROOT
from ...errors import SolverError
from ..base import file_sha256

SOURCE_DIR = REPO_ROOT / "liggghts-fix"
EXECUTABLE = REPO_ROOT / "build" / "liggghts-tomatodem"
# Dynamically linked: results depend on Debian's library as much as on our binary.
LIBRARY = Path("/usr/lib/x86_64-linux-gnu/libliggghts.so.3")

DECK = "deck.lmp"
LOG = "log.liggghts"


def build() -> Path:
    """Bring the executable up to date with its sources (make decides what is stale)."""
    proc = subprocess.run(["make", "-s", "-C", str(SOURCE_DIR)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise SolverError(f"building {EXECUTABLE.name} failed:\n{proc.stdout}{proc.stderr}")
    return EXECUTABLE


@dataclass(frozen=True)
class LiggghtsProfile:
    solver: str = "liggghts"
    executable: Path = EXECUTABLE

    def argv(self, directory: Path) -> list[str]:
        # The runner sets cwd to the deck folder; the deck names its files relative to it.
        # Not "-screen none": Debian's 3.8.0 then segfaults reading an STL mesh (it prints to a
        # NULL screen in InputMeshTri::meshtrifile).
        return [str(self.executable), "-in", DECK, "-log", LOG, "-screen", os.devnull]

    def env(self, threads: int = 1) -> dict[str, str]:
        # One MPI singleton per run; OpenMP is not used by the fixes, pin it anyway so a
        # pool of runs does not oversubscribe the cores.
        return {"OMP_NUM_THREADS": str(threads)}

    def _require(self) -> None:
        if not self.executable.exists():
            raise SolverError(f"{self.executable} is missing: run `make launcher` (or `make -C liggghts-fix`)")

    @cached_property
    def version(self) -> str:
        self._require()
        proc = subprocess.run([str(self.executable), "--version"], capture_output=True, text=True)
        if proc.returncode != 0:
            raise SolverError(f"{self.executable} --version failed: {proc.stderr}")
        return proc.stdout.strip()

    def identity(self) -> dict[str, str]:
        return {
            "solver": self.solver,
            "version": self.version,
            "executable_sha256": file_sha256(self.executable),
            "library_sha256": file_sha256(LIBRARY.resolve()),
        }

    def run(self, directory: Path, timeout_s: float | None = None) -> None:
        """Run the deck folder to completion; a non-zero exit or an ERROR line raises."""
        self._require()
        env = {**os.environ, **self.env()}
        proc = subprocess.run(self.argv(directory), cwd=directory, env=env, capture_output=True,
                              text=True, timeout=timeout_s)
        log = Path(directory) / LOG
        text = log.read_text(errors="replace") if log.exists() else ""
        errors = [ln for ln in text.splitlines() if ln.startswith("ERROR")]
        if proc.returncode != 0 or errors:
            detail = "\n".join(errors) or (proc.stderr or proc.stdout)[-2000:]
            raise SolverError(f"liggghts-tomatodem failed in {directory} (exit {proc.returncode}):\n{detail}")


PROFILE = LiggghtsProfile()
