"""The YADE executable: Debian's YADE 2023.02a used as a Python library.

A deck folder holds ``script.py``; it runs under Debian's ``/usr/bin/python3.11`` (the only
interpreter that can import Debian's yade package) with cwd = the folder. The ``yade``
launcher is not used because it always opens a Python TCP prompt and an XMLRPC server.
"""

from __future__ import annotations

import os
import re
import subprocess
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from ...errors import SolverError
from ..base import file_sha256

PYTHON = Path("/usr/bin/python3.11")
YADE_DIR = Path("/usr/lib/x86_64-linux-gnu/yade-double")
# The core and the two plugin libraries holding every engine and law the scripts use.
LIBRARIES = ("libyade.so", "libpkg_common.so", "libpkg_dem.so")
SCRIPT = "script.py"
LOG = "yade.log"


@dataclass(frozen=True)
class YadeProfile:
    solver: str = "yade"
    python: Path = PYTHON
    yade_dir: Path = YADE_DIR

    def argv(self, directory: Path) -> list[str]:
        # -I: isolated mode, so no user site-packages or PYTHON* variables change the run.
        return [str(self.python), "-I", SCRIPT]

    def env(self, threads: int = 1) -> dict[str, str]:
        # YADE's OpenMP loops (O.numThreads) take their thread count from here.
        return {"OMP_NUM_THREADS": str(threads)}

    @cached_property
    def version(self) -> str:
        config = (self.yade_dir / "py" / "yade" / "config.py").read_text()
        found = re.search(r"^version='([^']+)'$", config, re.MULTILINE)
        if not found:
            raise SolverError(f"no version in {self.yade_dir / 'py/yade/config.py'}")
        return found.group(1)

    @cached_property
    def _hashes(self) -> dict[str, str]:
        return {f"{name}_sha256": file_sha256(self.yade_dir / name) for name in LIBRARIES}

    def identity(self) -> dict[str, str]:
        return {"solver": self.solver, "version": self.version,
                "python_sha256": file_sha256(self.python.resolve()), **self._hashes}

    def run(self, directory: Path, threads: int = 1, timeout_s: float | None = None) -> None:
        """Run the deck folder to completion (stdout and stderr to yade.log); a non-zero exit raises."""
        env = {**os.environ, **self.env(threads)}
        with open(Path(directory) / LOG, "w") as log:
            proc = subprocess.run(self.argv(directory), cwd=directory, env=env, stdout=log,
                                  stderr=subprocess.STDOUT, timeout=timeout_s)
        if proc.returncode != 0:
            tail = (Path(directory) / LOG).read_text(errors="replace")[-3000:]
            raise SolverError(f"YADE failed in {directory} (exit {proc.returncode}):\n{tail}")


PROFILE = YadeProfile()
