"""Runs solver decks: in parallel, content-addressed, resumable, locally or on Dask.

    store = RunStore("runs")
    results = run_all(store, [RunRequest(files, template, profile, label={...}), ...], jobs=2)
"""

from .core import BACKENDS, RunFailures, RunResult, check_history, judge, run_all
from .request import LIMIT_COLUMNS, RunRequest
from .store import STATUSES, RunStore

__all__ = ["BACKENDS", "LIMIT_COLUMNS", "STATUSES", "RunFailures", "RunRequest", "RunResult",
           "RunStore", "check_history", "judge", "run_all"]
