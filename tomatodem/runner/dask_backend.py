"""Runs on Dask workers: each run executes in a temp folder on the worker and sends the folder's
files back as bytes, so workers need no filesystem shared with the store.

``scheduler`` may be an address ("tcp://host:8786"), a ``distributed.Client``, a cluster object
(``local_cluster(...)``, a dask-jobqueue cluster from ``runner.clusters``), or None for
``local_cluster(jobs)``. The workers need tomatodem and the solvers installed; the profile
object is pickled to them.

The file names a worker sends back pass the store's own name check before anything is written:
a worker is another machine, and its answer must not write outside the run's folder.
"""

from __future__ import annotations

import shutil
import tempfile
import time
import uuid
from pathlib import Path

from ..errors import CaseError
from .local import run_deck
from .request import MARKER_NAME, _check_name

_SLOTS_REFRESH_S = 5.0
_CANCEL_POLL_S = 1.0
# A cluster that had workers and has none for this long will not finish the runs it holds: its
# workers died (one that cannot import tomatodem or a run's profile dies on its first task) or
# their batch jobs ended. Before any worker is seen, batch jobs may sit in a queue for hours, and
# waiting is right.
WORKERLESS_LIMIT_S = 300.0


class _RemoteCancel:
    """A cancel flag the runner sets from its process and a worker polls (a Dask ``Event``)."""

    def __init__(self, name: str):
        self.name = name
        self._checked = 0.0
        self._set = False

    def is_set(self) -> bool:
        # run_deck checks several times a second; one scheduler round trip per second is plenty.
        now = time.monotonic()
        if not self._set and now - self._checked > _CANCEL_POLL_S:
            from distributed import Event

            self._checked = now
            self._set = Event(self.name).is_set()
        return self._set


def _execute_remote(files, profile, timeout_s, threads, cancel_name):
    """On the worker: run the deck in a private temp folder and return (marker, {name: bytes}).

    The folder lives in the worker's own scratch directory, which Dask purges when a worker
    dies: a run on a killed worker leaves nothing behind.
    """
    from distributed import get_worker

    directory = Path(tempfile.mkdtemp(prefix="tomatodem-run-", dir=get_worker().local_directory))
    try:
        marker = run_deck(files, profile, directory, timeout_s, threads, _RemoteCancel(cancel_name))
        out = {str(p.relative_to(directory)): p.read_bytes() for p in sorted(directory.rglob("*")) if p.is_file()}
        return marker, out
    finally:
        shutil.rmtree(directory, ignore_errors=True)


def local_cluster(jobs: int, dashboard: str | None = None):
    """A LocalCluster of ``jobs`` single-threaded worker processes, listening on 127.0.0.1 only.

    ``dashboard``: None (the default) starts no dashboard; "127.0.0.1:8787" serves it on this
    machine only, ":8787" on every interface (anyone who reaches the port sees the runs).
    """
    from distributed import LocalCluster

    return LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, host="127.0.0.1",
                        dashboard_address=dashboard)


def worker_threads(scheduler: str, timeout_s: float = 10.0) -> int:
    """Worker threads the scheduler at ``scheduler`` has now (one run each)."""
    from distributed import Client

    with Client(scheduler, timeout=timeout_s) as client:
        return sum(client.nthreads().values())


def _failed(error: str) -> dict:
    now = time.time()
    return {"ended": "worker", "exit_code": None, "attempts": 0, "started_at": now,
            "finished_at": now, "wall_s": 0.0, "log_tail": "", "error": error}


class _Handle:
    """A run's future, done also when the cluster has lost every worker (the future never will be)."""

    def __init__(self, future, executor: "DaskExecutor | None"):
        self.future, self._executor = future, executor

    def lost(self) -> str | None:
        return self._executor.workers_lost() if self._executor is not None else None

    def done(self) -> bool:
        return self.future.done() or self.lost() is not None

    def add_done_callback(self, callback) -> None:
        self.future.add_done_callback(callback)


class DaskExecutor:
    def __init__(self, scheduler, jobs: int):
        from distributed import Client

        self._owned = []
        if scheduler is None:
            cluster = local_cluster(jobs)
            self._owned.append(cluster)
            scheduler = cluster
        if isinstance(scheduler, Client):
            self._client = scheduler
        else:
            self._client = Client(scheduler)
            self._owned.insert(0, self._client)
        self._cancel_name = f"tomatodem-cancel-{uuid.uuid4().hex}"
        self._futures = []
        self._threads, self._threads_at = 0, -_SLOTS_REFRESH_S
        self._seen_workers, self._workerless_since = False, None

    def _worker_threads(self) -> int:
        now = time.monotonic()
        if now - self._threads_at > _SLOTS_REFRESH_S:
            self._threads = sum(self._client.nthreads().values())
            self._threads_at = now
            if self._threads:
                self._seen_workers, self._workerless_since = True, None
            elif self._seen_workers and self._workerless_since is None:
                self._workerless_since = now
        return self._threads

    @property
    def slots(self) -> int:
        """Worker threads in the cluster now (it may grow or shrink): one run per thread."""
        return max(1, self._worker_threads())

    def workers_lost(self) -> str | None:
        """Why the cluster will not finish its runs, or None while it may."""
        self._worker_threads()
        if self._workerless_since is None or time.monotonic() - self._workerless_since < WORKERLESS_LIMIT_S:
            return None
        return (f"no Dask worker left for {WORKERLESS_LIMIT_S:g} s after the cluster had some: the workers died "
                "(one that cannot import tomatodem or the run's profile dies on its first task; see the workers' "
                "logs) or their batch jobs ended; `tomatodem runs rerun-failed` runs it again")

    def submit(self, request, workdir: Path):
        fut = self._client.submit(_execute_remote, request.files, request.profile, request.timeout_s,
                                  request.threads, self._cancel_name, pure=False,
                                  key=f"tomatodem-run-{request.run_id[:16]}-{uuid.uuid4().hex[:8]}")
        self._futures.append(fut)
        self._worker_threads()   # a cluster with workers now has been seen with workers
        return _Handle(fut, self)

    @staticmethod
    def collect(handle, workdir: Path) -> dict:
        """Unpack a finished future's folder into ``workdir``; a lost worker, or a cluster left
        without workers, becomes a failed run."""
        if not handle.future.done():
            handle.future.cancel()
            return _failed(f"dask: {handle.lost()}")
        try:
            marker, files = handle.future.result()
        except Exception as exc:
            return _failed(f"dask: {type(exc).__name__}: {exc}")
        try:
            for name in files:
                _check_name(name, reserved=(MARKER_NAME,))
        except CaseError as exc:  # nothing written: the run fails with the worker's bad name
            return _failed(f"the worker sent a bad file name: {exc}")
        for name, data in files.items():
            path = Path(workdir) / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
        return marker

    def cancel_all(self) -> None:
        from distributed import Event

        Event(self._cancel_name, client=self._client).set()
        self._client.cancel(self._futures)

    def close(self) -> None:
        for obj in self._owned:
            obj.close()
