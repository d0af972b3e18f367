"""Runs solver decks: in parallel, content-addressed, resumable, locally or on Dask.

    store = RunStore("runs")
    requests = [RunRequest(files, template, profile, label={"point": i}, limits={...}), ...]
    results = run_all(store, requests, jobs=2, features=my_features)   # or backend="dask"

What a caller can rely on:

* a request is found again by what produced it (``run_id``: deck bytes, solver build, threads);
  a second identical request starts no solver;
* a failed run (crash after one retry, timeout, blow-up, unreadable output) never passes
  silently: ``run_all`` raises ``RunFailures`` unless ``allow_failed=True``;
* a batch killed at any point (SIGKILL included) and started again reuses what finished and
  redoes what did not; the index holds each run id once. Processes on one machine may share a
  store; Dask workers need no access to it.
"""

from .core import BACKENDS, RunFailures, RunResult, check_history, judge, run_all
from .request import LIMIT_COLUMNS, RunRequest
from .store import STATUSES, RunStore

__all__ = ["BACKENDS", "LIMIT_COLUMNS", "STATUSES", "RunFailures", "RunRequest", "RunResult",
           "RunStore", "check_history", "judge", "run_all"]
