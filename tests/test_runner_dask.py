"""The Dask backend on a real LocalCluster: worker processes on loopback run real solver runs
in their own temp folders and send the folders back to the store as bytes."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tomatodem.runner import RunStore, run_all
from tomatodem.runner.dask_backend import local_cluster

from test_runner_deck import needs_liggghts, settle_features, settle_request

distributed = pytest.importorskip("distributed")
pytestmark = needs_liggghts


@pytest.fixture(scope="module")
def cluster():
    with local_cluster(2) as c:
        yield c


def test_runs_on_dask_workers_land_in_the_store(cluster, tmp_path):
    store = RunStore(tmp_path / "store")
    good = [settle_request(steps=1500 + 100 * i, label={"i": i}) for i in range(4)]
    bad = settle_request(extra="no_such_command", label={"i": "bad"})
    results = run_all(store, good + [bad], backend="dask", scheduler=cluster.scheduler_address,
                      features=settle_features, progress=False, allow_failed=True)
    assert [r.status for r in results] == ["done"] * 4 + ["failed"]
    with distributed.Client(cluster) as client:
        worker_pids = set(client.run(os.getpid).values())
    assert len(worker_pids) == 2 and os.getpid() not in worker_pids
    used = set()
    for req, res in zip(good, results):
        marker = store.marker(res.run_id)
        assert marker["runner_pid"] in worker_pids
        used.add(marker["runner_pid"])
        # The worker's own temp folder, gone after the bytes were sent: nothing is shared.
        assert not Path(marker["workdir"]).exists() and str(store.path) not in marker["workdir"]
        assert res.folder.parent.parent == store.runs_dir
        assert res.features["samples"] == (1500 + 100 * req.label["i"]) // 100
        assert store.get(res.run_id)["status"] == "done"
    assert used == worker_pids  # both workers took runs
    failed = store.get(bad.run_id)
    assert failed["failure"] == "crash" and failed["attempts"] == 2 and "Unknown command" in failed["reason"]

    # Asked again through the cluster object, the store answers and no task is submitted.
    again = run_all(store, good, backend="dask", scheduler=cluster, progress=False)
    assert all(r.from_store for r in again)


class Interrupted(Exception):
    pass


def test_interrupt_stops_the_solvers_on_the_workers(cluster, tmp_path):
    import signal
    import time

    from test_runner import processes_under

    def interrupt(signum, frame):
        raise Interrupted()

    previous = signal.signal(signal.SIGALRM, interrupt)
    signal.setitimer(signal.ITIMER_REAL, 2.0)  # a real signal into the batch, like Ctrl-C
    try:
        with pytest.raises(Interrupted):
            run_all(tmp_path / "store", [settle_request(n_side=9, steps=10**6 + i) for i in range(2)],
                    backend="dask", scheduler=cluster, progress=False)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    store = RunStore(tmp_path / "store")
    assert [r["status"] for r in store.rows()] == ["pending", "pending"]
    with distributed.Client(cluster) as client:
        scratch = list(client.run(lambda dask_worker: dask_worker.local_directory).values())
    t_end = time.monotonic() + 10
    while any(processes_under(Path(d)) for d in scratch) and time.monotonic() < t_end:
        time.sleep(0.1)
    assert not any(processes_under(Path(d)) for d in scratch)  # the workers killed their solvers


def test_a_lost_worker_fails_the_run_with_its_reason_and_the_next_batch_reruns_it(tmp_path):
    import dask

    from test_runner_deck import WorkerKiller

    req = settle_request()
    # Same deck and build, but the launch kills its Dask worker (as an OOM kill or a lost node would).
    doomed = type(req)(req.files, req.template, WorkerKiller())
    assert doomed.run_id == req.run_id
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), \
            local_cluster(1) as c:
        [lost] = run_all(tmp_path / "store", [doomed], backend="dask", scheduler=c, progress=False, allow_failed=True)
        assert lost.status == "failed" and lost.failure == "worker" and "KilledWorker" in lost.reason
        [redone] = run_all(tmp_path / "store", [req], backend="dask", scheduler=c, progress=False)
    assert redone.ok and not redone.from_store
