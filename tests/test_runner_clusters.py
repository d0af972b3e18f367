"""Clusters: the batch job scripts tomatodem asks SLURM and PBS for, a batch cluster whose jobs
are started as local processes (dask-jobqueue's own test pattern) running real solver runs into
the store, and what the runner's Dask side listens on."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tomatodem.errors import CaseError
from tomatodem.runner import RunStore, run_all
from tomatodem.runner.clusters import batch_cluster, job_script, load_options

from test_runner_deck import needs_liggghts, settle_features, settle_request

distributed = pytest.importorskip("distributed")
pytest.importorskip("dask_jobqueue")

OPTIONS = dict(queue="short", account="plants", cores=4, memory="8GB", walltime="02:00:00", jobs=3)
ROOT = Path(__file__).resolve().parents[1]


def _worker_line(script: str) -> str:
    [line] = [ln for ln in script.splitlines() if "distributed.cli.dask_worker" in ln]
    return line


def test_slurm_job_script_for_an_option_set():
    script = job_script(load_options(kind="slurm", **OPTIONS))
    directives = [ln for ln in script.splitlines() if ln.startswith("#SBATCH")]
    assert directives == ["#SBATCH -J tomatodem", "#SBATCH -p short", "#SBATCH -A plants", "#SBATCH -n 1",
                          "#SBATCH --cpus-per-task=4", "#SBATCH --mem=8G", "#SBATCH -t 02:00:00"]
    worker = _worker_line(script)
    assert worker.startswith(f"{sys.executable} -m distributed.cli.dask_worker tcp://127.0.0.1:")
    # One single-threaded worker per core: one solver run per core, 8 GB shared by four.
    assert "--nthreads 1" in worker and "--nworkers 4" in worker and "--memory-limit 1.86GiB" in worker
    assert "--interface lo" in worker


def test_pbs_job_script_for_an_option_set():
    script = job_script(load_options(kind="pbs", **OPTIONS))
    directives = [ln for ln in script.splitlines() if ln.startswith("#PBS")]
    assert directives == ["#PBS -N tomatodem", "#PBS -q short", "#PBS -A plants",
                          "#PBS -l select=1:ncpus=4:mem=7630MB", "#PBS -l walltime=02:00:00"]
    worker = _worker_line(script)
    assert "--nthreads 1" in worker and "--nworkers 4" in worker and "--interface lo" in worker


def test_a_config_file_gives_the_options_and_flags_override_it(tmp_path):
    config = tmp_path / "cluster.toml"
    config.write_text('[cluster]\nkind = "pbs"\nqueue = "long"\ncores = 8\nwalltime = "12:00:00"\n')
    options = load_options(config, walltime="01:00:00")
    assert (options.kind, options.queue, options.cores, options.walltime) == ("pbs", "long", 8, "01:00:00")
    assert options.python == sys.executable


@pytest.mark.parametrize("field, value", [("queue", "short\nrm -rf ~"), ("walltime", "2h"), ("memory", "8 GB; id"),
                                          ("cores", 0), ("jobs", 10**6), ("interface", "eth0 --x"),
                                          ("dashboard", "0.0.0.0:80 x"), ("kind", "sge")])
def test_a_bad_option_names_its_field_and_nothing_reaches_a_script(field, value):
    with pytest.raises(CaseError) as err:
        load_options(**{field: value})
    assert err.value.field == f"cluster.{field}" and "expected" in err.value.message


def test_an_unknown_config_key_is_refused(tmp_path):
    config = tmp_path / "cluster.toml"
    config.write_text('[cluster]\nqueu = "long"\n')
    with pytest.raises(CaseError, match=r"cluster\.queu: unknown key"):
        load_options(config)


def test_dry_run_prints_the_script_and_exits_without_submitting(tmp_path):
    tomatodem = ROOT / ".venv" / "bin" / "tomatodem"
    proc = subprocess.run([str(tomatodem), "calibrate", "--cluster", "slurm", "--queue", "short", "--cores-per-job", "2",
                           "--memory", "4GB", "--walltime", "00:30:00", "--cluster-jobs", "5", "--dry-run"],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "#SBATCH -p short" in proc.stdout and "#SBATCH -t 00:30:00" in proc.stdout
    assert "--nworkers 2" in proc.stdout and "5 jobs" in proc.stdout
    assert list(tmp_path.iterdir()) == []   # no campaign folder, no store
    bad = subprocess.run([str(tomatodem), "calibrate", "--cluster", "pbs", "--walltime", "3 days", "--dry-run"],
                         capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert bad.returncode == 2 and "cluster.walltime" in bad.stderr and "Traceback" not in bad.stderr


@needs_liggghts
def test_runs_through_a_batch_cluster_with_locally_started_jobs_are_each_done_once(tmp_path, monkeypatch):
    from dask_jobqueue.local import LocalJob

    # The job's worker is a fresh interpreter: it must import this test deck's profile as a
    # cluster node imports tomatodem's (LocalCluster's workers inherit pytest's sys.path instead).
    monkeypatch.setenv("PYTHONPATH", str(Path(__file__).resolve().parent))
    store = RunStore(tmp_path / "store")
    requests = [settle_request(steps=1500 + 100 * i, label={"i": i}) for i in range(4)]
    options = load_options(kind="slurm", cores=1, memory="1GB", jobs=2)
    with batch_cluster(options, job_cls=LocalJob) as cluster:
        cluster.scale(jobs=options.jobs)
        with distributed.Client(cluster.scheduler_address) as client:
            # Batch workers start in their own time (here: two Python processes on a busy machine).
            client.wait_for_workers(2, timeout=300)
            worker_pids = set(client.run(os.getpid).values())
        results = run_all(store, requests + requests[:1], backend="dask", scheduler=cluster.scheduler_address,
                          features=settle_features, progress=False)
        again = run_all(store, requests, backend="dask", scheduler=cluster.scheduler_address,
                        features=settle_features, progress=False)
    assert [r.status for r in results] == ["done"] * 5 and not any(r.from_store for r in results[:4])
    assert results[4].run_id == results[0].run_id
    rows = store.rows()
    assert sorted(r["run_id"] for r in rows) == sorted(r.run_id for r in requests)   # each run once
    assert all(r["status"] == "done" and r["attempts"] == 1 for r in rows)
    pids = {store.marker(r.run_id)["runner_pid"] for r in results}
    assert pids <= worker_pids and os.getpid() not in pids
    assert [r.features["samples"] for r in results[:4]] == [(1500 + 100 * i) // 100 for i in range(4)]
    assert all(r.from_store for r in again)


def _listening(pids) -> set[tuple[int, str]]:
    import psutil

    out = set()
    for pid in pids:
        for c in psutil.Process(pid).net_connections(kind="inet"):
            if c.status == psutil.CONN_LISTEN:
                out.add((pid, c.laddr.ip))
    return out


def test_the_runners_own_local_cluster_listens_on_loopback_only_and_serves_no_dashboard():
    import psutil

    from tomatodem.runner.dask_backend import DaskExecutor

    me = psutil.Process()
    before = _listening([me.pid])
    executor = DaskExecutor(None, 1)
    try:
        pids = [me.pid] + [c.pid for c in me.children(recursive=True)]
        new = _listening(pids) - before
        assert new and {ip for _, ip in new} == {"127.0.0.1"}
    finally:
        executor.close()


def test_the_dashboard_is_served_only_when_asked_and_on_the_address_given():
    import urllib.request

    from tomatodem.runner.dask_backend import local_cluster

    with local_cluster(1) as quiet:
        port = quiet.scheduler.http_server.port
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(f"http://127.0.0.1:{port}/status", timeout=10)
        assert err.value.code == 404
    with local_cluster(1, dashboard="127.0.0.1:0") as shown:
        assert shown.scheduler.http_server.address == "127.0.0.1"
        port = shown.scheduler.http_server.port
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/status", timeout=10) as page:
            assert page.status == 200


def _bad_answer(name):
    return {"ended": "exit", "exit_code": 0}, {"solver.out": b"ok", name: b"written by a worker"}


@pytest.mark.parametrize("name", ["../escaped.txt", "ABSOLUTE", "sub/../../escaped.txt", "tomatodem-run.json"])
def test_a_worker_file_name_outside_the_run_folder_fails_the_run_and_writes_nothing(tmp_path, name):
    from tomatodem.runner.dask_backend import DaskExecutor, _Handle, local_cluster

    workdir = tmp_path / "store" / "work"
    workdir.mkdir(parents=True)
    if name == "ABSOLUTE":
        name = str(tmp_path / "absolute.txt")
    with local_cluster(1) as cluster, distributed.Client(cluster) as client:
        future = client.submit(_bad_answer, name, pure=False)
        distributed.wait(future)
        marker = DaskExecutor.collect(_Handle(future, None), workdir)
    assert marker["ended"] == "worker" and "bad file name" in marker["error"] and repr(name) in marker["error"]
    assert list(workdir.iterdir()) == [] and not (tmp_path / "store" / "escaped.txt").exists()
    assert not (tmp_path / "absolute.txt").exists()


def test_the_campaign_estimate_divides_by_the_clusters_workers_not_this_machines_cores(tmp_path):
    from tomatodem.campaign.run import Campaign, CampaignConfig
    from tomatodem.runner.dask_backend import local_cluster

    def slots(**config):
        return Campaign(CampaignConfig(**config), store=tmp_path / "store", folder=tmp_path / "c",
                        progress=False).parallel_slots()

    cores = os.cpu_count() or 1
    assert slots(jobs=64) == cores          # this machine's pool: more jobs than cores run no faster
    assert slots(jobs=1, slots=24) == 24    # batch jobs x cores per job, counted before they start
    with local_cluster(3) as cluster:       # a scheduler elsewhere: its workers now
        assert slots(jobs=1, backend="dask", scheduler=cluster.scheduler_address) == 3


def test_a_cluster_whose_workers_all_die_fails_its_runs_instead_of_waiting_for_ever(tmp_path, monkeypatch):
    from dask_jobqueue.local import LocalJob

    from tomatodem.runner import dask_backend

    # No PYTHONPATH to this folder: the job's worker cannot unpickle the test deck's profile and
    # dies on its first task, as a cluster node without tomatodem installed would.
    monkeypatch.delenv("PYTHONPATH", raising=False)
    monkeypatch.setattr(dask_backend, "WORKERLESS_LIMIT_S", 5.0)
    store = RunStore(tmp_path / "store")
    request = settle_request(steps=1500, label={"i": 0})
    options = load_options(kind="slurm", cores=1, memory="1GB", jobs=1)
    with batch_cluster(options, job_cls=LocalJob) as cluster:
        cluster.scale(jobs=options.jobs)
        with distributed.Client(cluster.scheduler_address) as client:
            client.wait_for_workers(1, timeout=300)
        [result] = run_all(store, [request], backend="dask", scheduler=cluster.scheduler_address,
                           features=settle_features, progress=False, allow_failed=True)
    assert result.status == "failed" and "no Dask worker left" in result.reason
    assert store.get(request.run_id)["status"] == "failed"
