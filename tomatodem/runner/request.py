"""One solver run as data: the rendered deck files, what runs them, and how to judge the output.

The run id is a content address (after signac's job ids): sha256 over everything that decides
the solver's output -- the deck files, the solver build (profile identity) and the thread
count -- and nothing that does not (label, timeout, blow-up limits), so the same deck on the
same build is found again however it was described or scheduled.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path, PurePosixPath
from typing import Any, Mapping

from ..errors import CaseError

# Bumped when the hashed encoding changes, so an old store never answers for a new scheme.
_ID_SCHEME = b"tomatodem-run-v1\0"

# History columns a blow-up limit may name: the two that run away when a step is unstable.
LIMIT_COLUMNS = ("force_N", "kinetic_energy_J")

# Names the runner itself writes into every run folder; a deck file may not take them.
MARKER_NAME = "tomatodem-run.json"   # written last: its presence means the run finished
OUTPUT_NAME = "solver.out"           # the solver's stdout and stderr
RESERVED_NAMES = (MARKER_NAME, OUTPUT_NAME)


def _check_name(name: str, reserved=RESERVED_NAMES) -> str:
    """``name`` if it is a plain relative path inside a run folder and not one of ``reserved``.

    Deck files are checked against every name the runner writes; the files a Dask worker sends
    back may hold the solver output the worker's runner wrote, but never the marker.
    """
    p = PurePosixPath(name) if isinstance(name, str) else None
    if p is None or not name or p.is_absolute() or ".." in p.parts or "\\" in name or "\0" in name or str(p) != name:
        raise CaseError("files", f"deck file names must be plain relative paths inside the run folder, got {name!r}")
    if name in reserved:
        raise CaseError("files", f"{name!r} is reserved for the runner's own records")
    return name


# eq=False: requests compare by identity; "the same run" is ``a.run_id == b.run_id``.
@dataclass(frozen=True, eq=False)
class RunRequest:
    """A deck ready to run.

    ``files``: {relative posix name: bytes}. ``template`` reads the finished folder (it is only
    used where the store lives); ``profile`` runs it (it travels to Dask workers, so it must be
    picklable). ``limits`` caps |force_N| and kinetic_energy_J: a history beyond a cap, or with
    any non-finite value, is a blow-up. The caller sets them from the physics it knows (e.g. the
    energy the blade can put in), because the runner cannot know a specimen's energy scale.
    """

    files: Mapping[str, bytes]
    template: Any
    profile: Any
    label: Mapping[str, Any] = field(default_factory=dict)
    timeout_s: float = 3600.0
    threads: int = 1
    limits: Mapping[str, float] = field(default_factory=dict)
    identity: Mapping[str, str] = field(default=None)  # filled from profile.identity()

    def __post_init__(self):
        if not self.files:
            raise CaseError("files", "a run needs at least one deck file")
        files = {}
        for name, data in self.files.items():
            if not isinstance(data, (bytes, bytearray)):
                raise CaseError(f"files.{name}", f"expected bytes, got {type(data).__name__}")
            files[_check_name(name)] = bytes(data)
        object.__setattr__(self, "files", dict(sorted(files.items())))
        if not (isinstance(self.timeout_s, (int, float)) and math.isfinite(self.timeout_s) and self.timeout_s > 0):
            raise CaseError("timeout_s", f"expected a finite number of seconds > 0, got {self.timeout_s!r}")
        if not (isinstance(self.threads, int) and 1 <= self.threads <= 1024):
            raise CaseError("threads", f"expected an integer in 1..1024, got {self.threads!r}")
        for key, value in self.limits.items():
            if key not in LIMIT_COLUMNS:
                raise CaseError(f"limits.{key}", f"expected one of {', '.join(LIMIT_COLUMNS)}")
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise CaseError(f"limits.{key}", f"expected a finite number > 0, got {value!r}")
        try:
            json.dumps(dict(self.label))
        except TypeError as exc:
            raise CaseError("label", f"must be JSON-serialisable: {exc}") from None
        object.__setattr__(self, "label", dict(self.label))
        object.__setattr__(self, "limits", dict(self.limits))
        if self.identity is None:
            object.__setattr__(self, "identity", dict(self.profile.identity()))
        if not self.identity.get("solver"):
            raise CaseError("identity.solver", "the profile identity must name its solver")

    @property
    def solver(self) -> str:
        return self.identity["solver"]

    @cached_property
    def run_id(self) -> str:
        h = hashlib.sha256(_ID_SCHEME)
        for name, data in self.files.items():
            encoded = name.encode()
            h.update(len(encoded).to_bytes(8, "little") + encoded)
            h.update(len(data).to_bytes(8, "little"))
            h.update(data)
        h.update(json.dumps({"identity": dict(self.identity), "threads": self.threads}, sort_keys=True).encode())
        return h.hexdigest()

    @classmethod
    def from_directory(cls, directory: Path, names, template, profile, **kwargs) -> "RunRequest":
        """The request for a deck folder written by ``template.write`` (``names`` as it returned)."""
        directory = Path(directory)
        return cls({n: (directory / n).read_bytes() for n in names}, template, profile, **kwargs)
