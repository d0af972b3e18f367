"""The runner with real LIGGGHTS processes: store hits, crashes, timeouts, blow-ups, failure policy."""

from __future__ import annotations

import math
import os
from pathlib import Path

import pandas as pd
import pytest

from tomatodem.errors import CaseError
from tomatodem.runner import RunFailures, RunStore, check_history, run_all
from tomatodem.runner.request import MARKER_NAME

from test_runner_deck import (SettleTemplate, needs_liggghts, potential_energy_J,
                              settle_features, settle_request)

pytestmark = needs_liggghts


def launches(counter: Path) -> int:
    return len(counter.read_text().splitlines()) if counter.exists() else 0


def processes_under(path: Path) -> list[int]:
    """Live processes whose working directory is inside ``path`` (solvers left behind)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if str(Path(os.readlink(entry / "cwd"))).startswith(str(path)):
                    found.append(int(entry.name))
            except OSError:
                pass
    return found


def test_identical_request_is_answered_from_the_store_without_a_solver(tmp_path):
    counter = tmp_path / "launches"
    store = RunStore(tmp_path / "store")
    req = settle_request(counter=str(counter), label={"point": 1})
    [first] = run_all(store, [req], jobs=1, features=settle_features, progress=False)
    assert first.status == "done" and not first.from_store
    assert counter.read_text() == "launched OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1\n"  # one core per run
    row = store.get(first.run_id)
    assert row["status"] == "done" and row["exit_code"] == 0 and row["attempts"] == 1
    assert row["features"] == first.features and first.features["samples"] == 20
    # One single-threaded solver: it cannot have used more CPU than the time it ran.
    assert 0 < row["cpu_s"] <= row["wall_s"] * 1.05

    # Same deck and build, different label and timeout: the same run.
    again = settle_request(counter=str(counter), label={"point": "renamed"}, timeout_s=5.0)
    second, twin = run_all(store, [again, again], jobs=2, features=settle_features, progress=False)
    assert second.from_store and second.status == "done" and twin == second
    assert launches(counter) == 1
    assert store.get(first.run_id)["started_at"] == row["started_at"]
    assert second.features == first.features
    assert (second.folder / "hist.txt").read_bytes() == (first.folder / "hist.txt").read_bytes()
    assert len(store.rows()) == 1


def test_identical_requests_in_one_call_run_once(tmp_path):
    counter = tmp_path / "launches"
    reqs = [settle_request(counter=str(counter), label={"copy": i}) for i in range(3)]
    results = run_all(tmp_path / "store", reqs, jobs=2, progress=False)
    assert launches(counter) == 1
    assert len({r.run_id for r in results}) == 1 and all(r.ok for r in results)


def test_crashing_deck_is_retried_once_and_recorded_with_the_solvers_error(tmp_path):
    counter = tmp_path / "launches"
    store = RunStore(tmp_path / "store")
    good = settle_request(counter=str(counter), label={"kind": "good"})
    bad = settle_request(counter=str(counter), label={"kind": "bad"}, extra="no_such_command 1 2 3")
    with pytest.raises(RunFailures) as err:
        run_all(store, [good, bad], jobs=2, progress=False)
    message = str(err.value)
    assert "1 of 2 runs failed" in message and bad.run_id[:12] in message and "allow_failed" in message
    assert "Unknown command" in message  # LIGGGHTS's own words, from its log file
    assert launches(counter) == 3        # good once, bad twice (one retry)
    assert [r.status for r in err.value.results] == ["done", "failed"]

    row = store.get(bad.run_id)
    assert row["status"] == "failed" and row["failure"] == "crash" and row["attempts"] == 2
    assert row["exit_code"] != 0 and "no_such_command" in row["log_tail"]
    assert "after 2 attempts" in row["reason"]

    # A crash repeats: asked again, the store answers; asked to rerun, it runs (and fails) again.
    results = run_all(store, [good, bad], jobs=2, progress=False, allow_failed=True)
    assert [r.from_store for r in results] == [True, True] and launches(counter) == 3
    results = run_all(store, [bad], jobs=1, progress=False, allow_failed=True, rerun_failed=True)
    assert not results[0].from_store and launches(counter) == 5


def test_timeout_kills_the_solver_and_a_longer_timeout_reruns_it(tmp_path):
    counter = tmp_path / "launches"
    store = RunStore(tmp_path / "store")
    # ~40 s of solver work against a 1 s limit.
    slow = settle_request(counter=str(counter), timeout_s=1.0, n_side=9, steps=500_000, every=10_000)
    [res] = run_all(store, [slow], jobs=1, progress=False, allow_failed=True)
    assert res.status == "failed" and res.failure == "timeout" and "timeout_s=1" in res.reason
    # Cut short: of the 50 samples a full run prints, the killed solver got to a few at most.
    assert len((res.folder / "hist.txt").read_text().splitlines()) < 10
    assert launches(counter) == 1  # a timeout is not retried
    assert processes_under(store.path) == []
    assert store.get(res.run_id)["failure"] == "timeout"

    [again] = run_all(store, [slow], jobs=1, progress=False, allow_failed=True)
    assert again.from_store and launches(counter) == 1
    longer = settle_request(counter=str(counter), timeout_s=1.5, n_side=9, steps=500_000, every=10_000)
    # The state a campaign SIGKILLed right after claiming the rerun leaves: the row says running,
    # its owner is gone, and the old (timed-out) folder is still in place.
    assert store.claim(longer) == "run"
    store._db.execute("UPDATE runs SET owner_pid = 999999999 WHERE run_id = ?", (longer.run_id,))
    [third] = run_all(store, [longer], jobs=1, progress=False, allow_failed=True)
    assert third.run_id == res.run_id and not third.from_store and launches(counter) == 2
    assert len(store.rows()) == 1


def test_blow_up_in_real_output_fails_the_run_with_its_reason(tmp_path):
    # A 1 ms step is ~10x the Hertz contact time: the block explodes out of the box. The limit
    # is physical: settling can turn at most the block's potential energy into motion.
    pe = potential_energy_J(3, 0.01)
    limits = {"kinetic_energy_J": 10 * pe}
    stable = settle_request(limits=limits, steps=4000, dt=1e-5, label={"dt": 1e-5})
    unstable = settle_request(limits=limits, steps=200, dt=1e-3, every=1, label={"dt": 1e-3})
    results = run_all(tmp_path / "store", [stable, unstable], jobs=2, progress=False, allow_failed=True)
    assert results[0].ok
    bad = results[1]
    assert bad.status == "failed" and bad.failure == "blowup"
    assert "kinetic_energy_J" in bad.reason and "limit" in bad.reason
    # The solver itself exited cleanly: only the parsed history shows the blow-up.
    assert RunStore(tmp_path / "store").get(bad.run_id)["exit_code"] == 0

    # Limits judge, they do not produce: without them the same stored run is done, no rerun.
    [lenient] = run_all(tmp_path / "store", [settle_request(steps=200, dt=1e-3, every=1)],
                        jobs=1, progress=False)
    assert lenient.run_id == bad.run_id and lenient.from_store and lenient.ok


def test_check_history_names_non_finite_values_and_passes_clean_ones():
    clean = pd.DataFrame({"time_s": [0.0, 1.0], "displacement_m": [0, 0], "force_N": [1.0, 2.0],
                          "bonds_intact": [3, 3], "kinetic_energy_J": [0.0, 1e-3]})
    assert check_history(clean, {}) is None
    assert check_history(clean, {"force_N": 2.0}) is None
    assert "force_N" in check_history(clean, {"force_N": 1.5})
    for bad in (math.nan, math.inf):
        t = clean.copy()
        t.loc[1, "kinetic_energy_J"] = bad
        reason = check_history(t, {})
        assert reason.startswith("blow-up: kinetic_energy_J is") and "time_s=1" in reason
    assert "no samples" in check_history(clean.iloc[:0], {})


def test_reader_failure_is_a_failed_run_not_a_crash_of_the_batch(tmp_path):
    class NoHistory(SettleTemplate):
        def read(self, directory):
            raise FileNotFoundError("hist.txt missing")

    req = settle_request()
    broken = type(req)(req.files, NoHistory(), req.profile)
    [res] = run_all(tmp_path / "store", [broken], jobs=1, progress=False, allow_failed=True)
    assert res.failure == "read" and "hist.txt missing" in res.reason


def test_folder_of_a_done_run_is_complete_and_a_lost_folder_is_rerun(tmp_path):
    counter = tmp_path / "launches"
    store = RunStore(tmp_path / "store")
    req = settle_request(counter=str(counter))
    [res] = run_all(store, [req], jobs=1, progress=False)
    assert res.folder == store.path / "runs" / req.run_id[:2] / req.run_id
    assert {p.name for p in res.folder.iterdir()} >= {"deck.lmp", "hist.txt", "log.lammps", "solver.out", MARKER_NAME}
    assert list(store.tmp_dir.iterdir()) == []
    (res.folder / MARKER_NAME).unlink()  # e.g. a folder restored by hand from a partial copy
    [again] = run_all(store, [req], jobs=1, progress=False)
    assert not again.from_store and launches(counter) == 2 and len(store.rows()) == 1


def test_progress_lines_and_bad_arguments(tmp_path):
    import io

    stream = io.StringIO()
    reqs = [settle_request(steps=1000 + i) for i in range(3)]
    run_all(tmp_path / "store", reqs, jobs=2, progress=True, progress_stream=stream)
    lines = stream.getvalue().splitlines()
    assert lines[-1].startswith("runs: 3/3 done, 0 failed, 0 running, 0 remaining, ETA 0:00")
    assert any("2 running" in ln for ln in lines)  # both slots were busy at some point
    with pytest.raises(CaseError, match="jobs"):
        run_all(tmp_path / "store", reqs, jobs=0)
    with pytest.raises(CaseError, match="backend"):
        run_all(tmp_path / "store2", [settle_request(steps=999)], backend="slurm")


def test_a_store_from_before_the_cpu_column_is_migrated(tmp_path):
    import sqlite3

    (tmp_path / "old").mkdir()
    db = sqlite3.connect(tmp_path / "old" / "index.sqlite")
    db.execute("CREATE TABLE runs (run_id TEXT PRIMARY KEY, solver TEXT NOT NULL, status TEXT NOT NULL,"
               " label TEXT NOT NULL DEFAULT '{}', identity TEXT NOT NULL DEFAULT '{}', created_at REAL NOT NULL,"
               " started_at REAL, finished_at REAL, wall_s REAL, timeout_s REAL, exit_code INTEGER,"
               " attempts INTEGER NOT NULL DEFAULT 0, failure TEXT, reason TEXT, log_tail TEXT, features TEXT,"
               " owner_host TEXT, owner_pid INTEGER, owner_start TEXT)")
    db.commit()
    db.close()
    [res] = run_all(tmp_path / "old", [settle_request()], jobs=1, progress=False)
    assert RunStore(tmp_path / "old").get(res.run_id)["cpu_s"] > 0


def test_progress_rewrites_one_line_on_a_terminal_and_estimates_from_the_run_rate():
    import io

    from tomatodem.runner.progress import Progress

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    term = Terminal()
    bar = Progress(10, stream=term)
    # 2 runs executed in 10 s: the 8 left (2 running + 6 waiting) need 40 s more.
    assert bar.line(2, 0, 2, 0, 2, now=bar._t0 + 10) == \
        "runs: 2/10 done, 0 failed, 2 running, 6 remaining, ETA 0:40"
    assert "(3 from store)" in bar.line(3, 1, 0, 3, 0) and bar.line(3, 1, 0, 3, 0).endswith("ETA ?")
    bar.update(1, 0, 2, 3, 1)
    bar.update(9, 1, 0, 0, 10)
    bar.close()
    first, last = term.getvalue().split("\r")[1:]
    assert "(3 from store)" in first and "\n" not in first
    # The shorter last line is padded over the longer first one, then ended once.
    assert last.rstrip() == "runs: 9/10 done, 1 failed, 0 running, 0 remaining, ETA 0:00"
    assert last.endswith(" \n") and len(last) == len(first) + 1


def test_a_solver_that_cannot_start_fails_the_run_and_is_retried_next_time(tmp_path):
    from test_runner_deck import LiggghtsProfile

    class Missing(LiggghtsProfile):
        def argv(self, directory):
            return ["/nonexistent/liggghts", "-in", "deck.lmp"]

    req = settle_request()
    missing = type(req)(req.files, req.template, Missing())
    [res] = run_all(tmp_path / "store", [missing], jobs=1, progress=False, allow_failed=True)
    assert res.failure == "launch" and "could not start /nonexistent/liggghts" in res.reason
    [again] = run_all(tmp_path / "store", [req], jobs=1, progress=False)
    assert again.ok and not again.from_store
