"""Failed runs rebuilt from their own folders, to run them again (``tomatodem runs rerun-failed``).

A committed folder's marker names its deck files and blow-up limits; with the solver's current
build they make the request again. Its run id must come out the same: if the build changed,
the old run cannot be redone under its id, and the command that made it must be run again.
"""

from __future__ import annotations

from ..errors import CaseError
from ..solvers import backend
from .request import RunRequest
from .store import RunStore


def failed_requests(store: RunStore, failure: str | None = None,
                    timeout_s: float | None = None) -> tuple[list[RunRequest], list[tuple[str, str]]]:
    """(requests to rerun, [(run id, why it cannot be rerun)]) for the store's failed runs, each
    with its own timeout or ``timeout_s`` (the timeout is not part of a run's id)."""
    requests, skipped = [], []
    for row in store.rows("failed"):
        if failure is not None and row["failure"] != failure:
            continue
        rid = row["run_id"]
        marker = store.marker(rid)
        if marker is None or "deck" not in marker:
            skipped.append((rid, "its folder does not record its deck (missing, or from an older version): "
                                 "run the command that made it again"))
            continue
        folder = store.folder(rid)
        try:
            files = {name: (folder / name).read_bytes() for name in marker["deck"]}
        except OSError as exc:
            skipped.append((rid, f"a deck file is gone ({exc.filename}): run the command that made it again"))
            continue
        template, profile = backend(row["solver"])
        try:
            req = RunRequest(files, template, profile, label=row["label"], timeout_s=float(timeout_s or row["timeout_s"]),
                             threads=int(marker.get("threads", 1)), limits=marker.get("limits", {}))
        except CaseError as exc:
            skipped.append((rid, f"its deck is not a valid request: {exc}"))
            continue
        if req.run_id != rid:
            skipped.append((rid, f"the {row['solver']} build changed since it ran: run the command that made it again"))
            continue
        requests.append(req)
    return requests, skipped


def rerun_failed(store: RunStore, failure: str | None = None, timeout_s: float | None = None, jobs: int = 1,
                 progress: bool = True) -> tuple[list, list[tuple[str, str]]]:
    """(results of the failed runs run again, [(run id, why it could not be)])."""
    from .core import run_all

    requests, skipped = failed_requests(store, failure, timeout_s)
    results = run_all(store, requests, jobs=jobs, rerun_failed=True, allow_failed=True,
                      progress=progress) if requests else []
    return results, skipped
