"""Campaign processes killed with SIGKILL and started again; two campaigns sharing one store."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

from click.testing import CliRunner

from tomatodem.cli import cli

from test_runner_deck import needs_liggghts
from test_runner import launches, processes_under

pytestmark = needs_liggghts

TESTS = Path(__file__).resolve().parent

# Six ~1-2 s runs (729 spheres, distinct drop heights) on two slots, as a campaign would.
CAMPAIGN = f"""
import json, signal, sys
# Ctrl-C as in a terminal: a suite started in the background (`make test &` in a script) hands
# its children SIGINT ignored, and Python then installs no KeyboardInterrupt handler.
signal.signal(signal.SIGINT, signal.default_int_handler)
sys.path.insert(0, {str(TESTS)!r})
from test_runner_deck import settle_request, settle_features
from tomatodem.runner import run_all

store, counter, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
reqs = [settle_request(counter=counter, label={{"i": i}}, n_side=9, steps=12000, every=1000,
                       height_m=0.01 + 0.001 * i) for i in range(n)]
results = run_all(store, reqs, jobs=2, features=settle_features, progress=False)
print(json.dumps([{{"run_id": r.run_id, "status": r.status, "from_store": r.from_store}} for r in results]))
"""


def start(tmp_path: Path, n: int = 6) -> subprocess.Popen:
    script = tmp_path / "campaign.py"
    script.write_text(CAMPAIGN)
    return subprocess.Popen([sys.executable, str(script), str(tmp_path / "store"), str(tmp_path / "launches"), str(n)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def index(tmp_path: Path) -> list[tuple]:
    path = tmp_path / "store" / "index.sqlite"
    if not path.exists():
        return []
    db = sqlite3.connect(path, timeout=30)
    try:
        return db.execute("SELECT run_id, status, started_at FROM runs ORDER BY run_id").fetchall()
    except sqlite3.OperationalError:  # the schema is being created right now
        return []
    finally:
        db.close()


def kill_when(proc: subprocess.Popen, tmp_path: Path, ready, deadline_s: float = 60.0) -> list[tuple]:
    t_end = time.monotonic() + deadline_s
    while not ready(index(tmp_path)):
        assert proc.poll() is None, f"campaign ended before the kill point: {proc.communicate()}"
        assert time.monotonic() < t_end, "kill point never reached"
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    return index(tmp_path)


def no_solvers_left(path: Path) -> bool:
    # The parent-death signal reaches the solvers within milliseconds of the kill.
    for _ in range(100):
        if not processes_under(path):
            return True
        time.sleep(0.02)
    return False


def test_campaign_killed_twice_resumes_with_every_run_once_and_done(tmp_path):
    # First kill: as soon as the first run is claimed (solvers just started, nothing finished).
    proc = start(tmp_path)
    rows = kill_when(proc, tmp_path, lambda rows: any(s == "running" for _, s, _ in rows))
    assert not any(s == "done" for _, s, _ in rows)
    assert no_solvers_left(tmp_path / "store")
    # The index still says running; `runs list` tells that its owner is gone.
    listing = json.loads(CliRunner().invoke(cli, ["runs", "list", "--json", "--store", str(tmp_path / "store")]).output)
    assert {r["state"] for r in listing["runs"] if r["status"] == "running"} == {"stale"}

    # Second kill: mid-way, with some runs done and others running.
    proc = start(tmp_path)
    rows = kill_when(proc, tmp_path, lambda rows: sum(s == "done" for _, s, _ in rows) >= 2
                     and any(s == "running" for _, s, _ in rows))
    done_before = {rid: started for rid, s, started in rows if s == "done"}
    assert no_solvers_left(tmp_path / "store")
    launched_before = launches(tmp_path / "launches")

    proc = start(tmp_path)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    results = json.loads(out)
    assert len(results) == 6 and all(r["status"] == "done" for r in results)

    rows = index(tmp_path)
    assert len(rows) == 6 and len({rid for rid, _, _ in rows}) == 6
    assert {rid for rid, _, _ in rows} == {r["run_id"] for r in results}
    assert all(s == "done" for _, s, _ in rows)
    # Runs finished before the kill were reused as they were, not redone.
    by_id = {r["run_id"]: r for r in results}
    for rid, started in done_before.items():
        assert by_id[rid]["from_store"]
        assert dict((r, s) for r, _, s in rows)[rid] == started
    # The last campaign launched exactly the runs it did not answer from the store.
    assert launches(tmp_path / "launches") - launched_before == sum(not r["from_store"] for r in results)
    store = tmp_path / "store"
    assert sorted(p.name for p in (store / "runs").glob("*/*")) == sorted(rid for rid, _, _ in rows)
    assert list((store / "tmp").iterdir()) == []  # the killed runs' work folders went with their takeover


def test_two_campaigns_sharing_a_store_run_each_deck_once(tmp_path):
    a, b = start(tmp_path, n=4), start(tmp_path, n=4)
    outs = [p.communicate(timeout=120) for p in (a, b)]
    assert a.returncode == 0 and b.returncode == 0, [e for _, e in outs]
    ra, rb = (json.loads(o) for o, _ in outs)
    assert [r["run_id"] for r in ra] == [r["run_id"] for r in rb]
    assert all(r["status"] == "done" for r in ra + rb)
    # Each deck ran in exactly one of them; the other waited for it and took it from the store.
    assert launches(tmp_path / "launches") == 4
    assert all(x["from_store"] != y["from_store"] for x, y in zip(ra, rb))
    assert len(index(tmp_path)) == 4


def test_interrupted_campaign_stops_its_solvers_and_gives_runs_back(tmp_path):
    proc = start(tmp_path, n=4)
    t_end = time.monotonic() + 60
    while not any(s == "running" for _, s, _ in index(tmp_path)):
        assert proc.poll() is None and time.monotonic() < t_end
        time.sleep(0.02)
    time.sleep(0.3)  # let the solvers start
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode != 0 and "KeyboardInterrupt" in err, err[-3000:]
    rows = index(tmp_path)
    assert rows and not any(s == "running" for _, s, _ in rows)
    assert any(s == "pending" for _, s, _ in rows)
    assert processes_under(tmp_path / "store") == []
    assert list((tmp_path / "store" / "tmp").iterdir()) == []
    out, err = start(tmp_path, n=4).communicate(timeout=120)
    assert all(r["status"] == "done" for r in json.loads(out)), err
