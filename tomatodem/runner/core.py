"""``run_all``: answer a list of run requests from the store, running only what it lacks.

Every run, fresh or stored, is judged from its folder the same way (exit status, then the
parsed history: finite, within the request's limits, then the caller's features), so a stored
run is never trusted more than a fresh one and a changed reader or features function applies
to old runs too. Only the solver process is skipped for a stored run.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from ..errors import CaseError, SolverError
from .progress import Progress
from .request import LIMIT_COLUMNS, RunRequest
from .store import RunStore, owned_by_me, this_host

BACKENDS = ("local", "dask")
_WAIT_RECHECK_S = 1.0   # how often to ask whether another process finished a run we wait for
_REDRAW_S = 0.5         # progress refresh (the ETA moves) while nothing finishes
_VANISHED_RETRIES = 3   # a run whose committed folder keeps disappearing is failed after this
# A run claimed by a process on another host cannot be checked for life from here. Its owner's
# own timeout ends it within the request's timeout_s; past that plus this grace it is presumed
# dead (its host down) and the wait ends with a failure that says so.
FOREIGN_GRACE_S = 300.0

# Run ids that some run_all of this process is executing right now. A claim by this process on
# a run that is not among them was abandoned (its folder vanished after the commit, or a call
# died before giving it back): waiting on it would be waiting on ourselves for ever.
_RUNNING_HERE: set[str] = set()
_RUNNING_LOCK = threading.Lock()


@dataclass(frozen=True)
class RunResult:
    run_id: str
    status: str                 # "done" or "failed"
    folder: Path
    features: dict | None
    reason: str | None          # why it failed; None when done
    from_store: bool            # answered without starting a solver process in this call
    failure: str | None = None  # crash / timeout / blowup / read / features / worker / launch
    label: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "done"


class RunFailures(SolverError):
    """Some runs failed; ``results`` holds every result (in request order), ``failed`` the failures."""

    def __init__(self, results: list[RunResult]):
        self.results = results
        self.failed = [r for r in results if not r.ok]
        lines = [f"{len(self.failed)} of {len(results)} runs failed "
                 "(pass allow_failed=True to continue without them):"]
        for r in self.failed[:20]:
            label = f" {json.dumps(r.label, sort_keys=True)}" if r.label else ""
            lines.append(f"  {r.run_id[:12]}{label}: {r.reason}")
        if len(self.failed) > 20:
            lines.append(f"  ... and {len(self.failed) - 20} more (tomatodem runs list --store ...)")
        super().__init__("\n".join(lines))


def check_history(table, limits) -> str | None:
    """Why a parsed history is a blow-up, or None if it is not.

    A non-finite force or kinetic energy is always a blow-up; a value beyond the request's
    limit for that column is one too (an unstable time step makes both run away).
    """
    if len(table) == 0:
        return "the history has no samples"
    time_s = table["time_s"].to_numpy(dtype=float)
    for col in LIMIT_COLUMNS:
        values = table[col].to_numpy(dtype=float)
        bad = ~np.isfinite(values)
        if bad.any():
            i = int(np.argmax(bad))
            return f"blow-up: {col} is {values[i]} at time_s={time_s[i]:.6g}"
        limit = limits.get(col)
        if limit is not None:
            over = np.abs(values) > limit
            if over.any():
                i = int(np.argmax(over))
                return (f"blow-up: |{col}| reached {abs(values[i]):.4g} > limit {limit:.4g} "
                        f"at time_s={time_s[i]:.6g} (peak {np.abs(values).max():.4g})")
    return None


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if obj is None or isinstance(obj, (str, int, float, bool)):
        return obj
    raise TypeError(f"feature value of type {type(obj).__name__} is not JSON-serialisable")


def judge(request: RunRequest, folder: Path, marker: dict,
          features: Callable | None) -> tuple[str, str | None, str | None, dict | None]:
    """(status, failure kind, reason, features) of a finished run folder."""
    ended = marker.get("ended")
    if ended == "timeout":
        return "failed", "timeout", f"timed out after {marker['wall_s']:.1f} s (timeout_s={marker['timeout_s']:g})", None
    if ended in ("worker", "launch"):
        return "failed", ended, marker["error"], None
    if marker.get("exit_code") != 0:
        tries = marker.get("attempts", 1)
        return ("failed", "crash",
                f"exit code {marker.get('exit_code')} after {tries} attempt{'s' if tries != 1 else ''}: "
                f"{marker.get('error')}", None)
    try:
        history = request.template.read(folder)
    except Exception as exc:  # any reader failure is this run's failure, not the batch's
        return "failed", "read", f"reading the output failed: {type(exc).__name__}: {exc}", None
    blowup = check_history(history.table, request.limits)
    if blowup:
        return "failed", "blowup", blowup, None
    if features is None:
        return "done", None, None, None
    try:
        return "done", None, None, _jsonable(dict(features(history)))
    except Exception as exc:
        return "failed", "features", f"computing features failed: {type(exc).__name__}: {exc}", None


def _executor(backend: str, jobs: int, scheduler):
    if backend == "local":
        from .local import LocalExecutor

        return LocalExecutor(jobs)
    from .dask_backend import DaskExecutor

    return DaskExecutor(scheduler, jobs)


def _check_solver_unchanged(request: RunRequest, store: RunStore, rid: str) -> None:
    """Refuse to start a run whose solver build changed after its id was computed: its result
    would be stored under the id of a build that did not produce it (seen when the launcher is
    rebuilt while a campaign is queued). Starting again computes ids for the new build."""
    now = dict(request.profile.identity())
    if now != dict(request.identity):
        store.release(rid)
        changed = sorted(k for k in set(now) | set(request.identity) if now.get(k) != request.identity.get(k))
        raise SolverError(f"the {request.solver} build changed since these runs were requested "
                          f"({', '.join(changed)}); nothing was run under the old ids: start again")


def _foreign_wait_over(row: dict | None, request: RunRequest, since: dict, now: float,
                       limit_s: float | None) -> str | None:
    """Why waiting for another host's claim on a run ends now, or None to keep waiting."""
    if row is None or row["status"] != "running" or row["owner_host"] == this_host():
        return None   # our host's owners are checked for life by the store itself
    rid = row["run_id"]
    first = since.setdefault(rid, now)
    limit = request.timeout_s + FOREIGN_GRACE_S if limit_s is None else limit_s
    if now - first < limit:
        return None
    return (f"claimed by pid {row['owner_pid']} on host {row['owner_host']!r}, which has not finished it after "
            f"{now - first:.0f} s of waiting (limit {limit:g} s); if that process is gone, release the claim "
            f"with `tomatodem runs release {rid[:12]}` and start again")


def run_all(store: RunStore | str | Path, requests: Iterable[RunRequest], *, jobs: int | None = None,
            backend: str = "local", scheduler: Any = None, features: Callable | None = None,
            progress: bool = True, allow_failed: bool = False, rerun_failed: bool = False,
            progress_stream=None, foreign_wait_s: float | None = None) -> list[RunResult]:
    """Results for ``requests``, in their order; runs only what the store cannot answer.

    ``jobs``: solver processes at a time (default: the machine's cores); with the Dask backend,
    the number of workers of a LocalCluster started when ``scheduler`` is None (otherwise the
    cluster's own thread count decides). Identical requests run once. Raises ``RunFailures``
    if any run failed, unless ``allow_failed``. ``rerun_failed`` runs failed runs again even
    when the failure would repeat. ``foreign_wait_s``: how long to wait for a run another host
    has claimed (default: the request's timeout_s plus ``FOREIGN_GRACE_S``); then it fails.
    """
    if not isinstance(store, RunStore):
        with RunStore(store) as opened:
            return run_all(opened, requests, jobs=jobs, backend=backend, scheduler=scheduler, features=features,
                           progress=progress, allow_failed=allow_failed, rerun_failed=rerun_failed,
                           progress_stream=progress_stream, foreign_wait_s=foreign_wait_s)
    requests = list(requests)
    if jobs is None:
        jobs = os.cpu_count() or 1
    if not (isinstance(jobs, int) and not isinstance(jobs, bool) and jobs >= 1):
        raise CaseError("jobs", f"expected an integer >= 1, got {jobs!r}")
    if backend not in BACKENDS:
        raise CaseError("backend", f"expected one of {', '.join(BACKENDS)}, got {backend!r}")
    by_id: dict[str, RunRequest] = {}
    for req in requests:
        if not isinstance(req, RunRequest):
            raise CaseError("requests", f"expected RunRequest items, got {type(req).__name__}")
        by_id.setdefault(req.run_id, req)

    done: dict[str, RunResult] = {}
    queue = deque(by_id)
    waiting: dict[str, float] = {}   # run id -> when to ask the store again
    foreign_since: dict[str, float] = {}   # run id -> when we first found another host's claim on it
    inflight: dict[str, tuple[Any, Path]] = {}
    ran = 0
    bar = Progress(len(by_id), stream=progress_stream, enabled=progress)

    vanished: dict[str, int] = {}

    def finish(rid: str, from_store: bool):
        req = by_id[rid]
        folder = store.folder(rid)
        marker = store.intact(rid)
        if marker is None:
            # Removed or damaged since the claim (a concurrent `runs gc`, a hand deletion): give
            # our claim back, or our own claim would be waited on forever, and ask again.
            vanished[rid] = vanished.get(rid, 0) + 1
            if vanished[rid] > _VANISHED_RETRIES:
                done[rid] = RunResult(rid, "failed", folder, None,
                                      f"its folder vanished {vanished[rid]} times after being committed "
                                      "(something keeps deleting runs in this store)", from_store, "read",
                                      dict(req.label))
                return
            store.release(rid)
            queue.append(rid)
            return
        status, failure, reason, feats = judge(req, folder, marker, features)
        store.record(rid, marker, status, failure, reason, feats)
        done[rid] = RunResult(rid, status, folder, feats, reason, from_store, failure, dict(req.label))

    def draw():
        n_failed = sum(1 for r in done.values() if not r.ok)
        n_stored = sum(1 for r in done.values() if r.from_store)
        bar.update(len(done) - n_failed, n_failed, len(inflight), n_stored, ran)

    executor = None
    # Set by a finishing run, so the next one starts at once rather than at the next poll.
    wake = threading.Event()
    try:
        while queue or inflight or waiting:
            wake.clear()
            # Finished runs first, so the slots they free are refilled in this same pass.
            for rid, (handle, workdir) in list(inflight.items()):
                if handle.done():
                    marker = executor.collect(handle, workdir)
                    # What the run was, so `runs rerun-failed` can rebuild it from its folder.
                    req = by_id[rid]
                    store.commit(rid, workdir, dict(marker, deck=sorted(req.files), limits=dict(req.limits)))
                    del inflight[rid]
                    with _RUNNING_LOCK:
                        _RUNNING_HERE.discard(rid)
                    ran += 1
                    finish(rid, from_store=False)
            now = time.monotonic()
            for rid in [r for r, t in waiting.items() if t <= now]:
                del waiting[rid]
                queue.append(rid)
            while queue and (executor is None or len(inflight) < executor.slots):
                rid = queue.popleft()
                action = store.claim(by_id[rid], rerun_failed=rerun_failed)
                if action == "stored":
                    finish(rid, from_store=True)
                elif action == "wait":
                    row = store.get(rid)
                    with _RUNNING_LOCK:
                        abandoned = row is not None and owned_by_me(row) and rid not in _RUNNING_HERE
                    if abandoned:
                        store.release(rid)
                        queue.append(rid)
                        continue
                    reason = _foreign_wait_over(row, by_id[rid], foreign_since, now, foreign_wait_s)
                    if reason:
                        done[rid] = RunResult(rid, "failed", store.folder(rid), None, reason, True, "claimed",
                                              dict(by_id[rid].label))
                    else:
                        waiting[rid] = now + _WAIT_RECHECK_S
                else:
                    _check_solver_unchanged(by_id[rid], store, rid)
                    if executor is None:
                        executor = _executor(backend, jobs, scheduler)
                    workdir = store.new_workdir(rid)
                    with _RUNNING_LOCK:
                        _RUNNING_HERE.add(rid)
                    handle = executor.submit(by_id[rid], workdir)
                    handle.add_done_callback(lambda _: wake.set())
                    inflight[rid] = (handle, workdir)
            draw()
            if inflight or waiting:
                wake.wait(_REDRAW_S)
    except BaseException:
        # Interrupted (Ctrl-C, an error): stop our solvers and give their runs back as pending.
        if executor is not None:
            executor.cancel_all()
            executor.close()
            executor = None
        for rid, (_, workdir) in inflight.items():
            store.release(rid)
            shutil.rmtree(workdir, ignore_errors=True)
        raise
    finally:
        with _RUNNING_LOCK:
            _RUNNING_HERE.difference_update(inflight)
        if executor is not None:
            executor.close()
        bar.close()

    results = [done[r.run_id] for r in requests]
    if not allow_failed and any(not r.ok for r in results):
        raise RunFailures(results)
    return results
