"""The run store hardened (issue 22), on the real store, real LIGGGHTS runs and the CLI: no wait
on its own or a vanished host's claim for ever, gc that keeps what it did not plan to remove,
failed runs rerun from their folders, damaged folders rerun rather than read, short histories
failed."""

from __future__ import annotations

import json
import sqlite3
import threading
from pathlib import Path

from click.testing import CliRunner

from tomatodem.case import load_case
from tomatodem.cli import cli
from tomatodem.runner import RunStore, run_all
from tomatodem.simulate import PackingCache, deck_request

from test_runner_deck import needs_liggghts, settle_request

pytestmark = needs_liggghts

TINY = Path(__file__).resolve().parent.parent / "reference" / "measured" / "tiny-case.toml"


def launches(counter: Path) -> int:
    return len(counter.read_text().splitlines()) if counter.exists() else 0


def within(seconds: float, fn):
    """fn()'s result, failing the test if it has not returned after ``seconds`` (a hang)."""
    out = {}
    thread = threading.Thread(target=lambda: out.setdefault("value", fn()), daemon=True)  # fn opens its own store
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), f"still waiting after {seconds} s"
    return out["value"]


def tiny_shear(store_path: Path, **kwargs):
    """A real blade shear request on the tiny case, over a 1 mm stroke (a second or two)."""
    case = load_case(TINY).with_values({"test.stroke_m": 1e-3})
    return deck_request(case, "liggghts", PackingCache(store_path).specimen(case), **kwargs)


def test_own_claim_left_by_a_vanished_folder_is_released_and_redone(tmp_path):
    counter = tmp_path / "launches"
    store = RunStore(tmp_path / "store")
    req = settle_request(counter=str(counter))
    # What a folder deleted between its commit and its judging leaves: this live process's claim.
    assert store.claim(req) == "run" and store.get(req.run_id)["status"] == "running"
    [res] = within(60, lambda: run_all(store.path, [req], jobs=1, progress=False))  # (a store per thread)
    assert res.ok and not res.from_store and launches(counter) == 1
    assert store.get(req.run_id)["status"] == "done"


def test_gc_removes_only_what_its_plan_found_still_as_found(tmp_path):
    store = RunStore(tmp_path / "store")
    slow = settle_request(steps=20000)
    [failed] = run_all(store, [settle_request(steps=20000, timeout_s=0.2)], jobs=1, progress=False,
                       allow_failed=True)
    assert failed.failure == "timeout"
    orphan = store.runs_dir / "ab" / ("ab" + "0" * 62)
    orphan.mkdir(parents=True)
    (orphan / "deck.lmp").write_bytes(b"x")
    plan = store.gc_plan()
    assert failed.run_id in plan["failed"] and orphan in plan["orphans"]
    # After the plan, another campaign reruns the failed run with more time, and runs a new one.
    [rerun] = run_all(store, [type(slow)(slow.files, slow.template, slow.profile, timeout_s=600)], jobs=1,
                      progress=False)
    [fresh] = run_all(store, [settle_request(steps=300)], jobs=1, progress=False)
    assert rerun.run_id == failed.run_id and rerun.ok
    removed = store.gc_apply(plan)
    assert removed["orphans"] == [str(orphan.relative_to(store.path))] and not orphan.exists()
    assert removed["failed"] == []
    for res in (rerun, fresh):
        assert store.get(res.run_id)["status"] == "done" and store.intact(res.run_id) is not None


def test_a_claim_of_another_host_is_waited_on_with_a_limit_then_released_by_hand(tmp_path):
    path = tmp_path / "store"
    store = RunStore(path)
    req = settle_request()
    assert store.claim(req) == "run"
    with sqlite3.connect(store.index_path) as db:  # as the shared index shows another machine's claim
        db.execute("UPDATE runs SET owner_host = 'node-that-died', owner_pid = 4242 WHERE run_id = ?", (req.run_id,))
    [res] = within(60, lambda: run_all(path, [req], jobs=1, progress=False, allow_failed=True,
                                       foreign_wait_s=1.0))
    assert res.failure == "claimed" and not res.ok
    assert "pid 4242 on host 'node-that-died'" in res.reason
    assert f"tomatodem runs release {req.run_id[:12]}" in res.reason
    out = CliRunner().invoke(cli, ["runs", "release", req.run_id[:12], "--store", str(path)])
    assert out.exit_code == 0 and "node-that-died" in out.output
    [again] = within(60, lambda: run_all(path, [req], jobs=1, progress=False))
    assert again.ok and not again.from_store
    # A live claim of this host is not released by hand.
    other = settle_request(steps=300)
    assert store.claim(other) == "run"
    out = CliRunner().invoke(cli, ["runs", "release", other.run_id, "--store", str(path)])
    assert out.exit_code == 2 and "alive" in out.output


def test_rerun_failed_runs_the_decks_in_their_folders_again(tmp_path):
    path = tmp_path / "store"
    req = tiny_shear(path, timeout_s=0.05)
    [res] = run_all(path, [req], jobs=1, progress=False, allow_failed=True)
    assert res.failure == "timeout"
    out = CliRunner().invoke(cli, ["runs", "rerun-failed", "--store", str(path), "--timeout-s", "600",
                                   "--no-progress", "--json"])
    assert out.exit_code == 0, out.output
    doc = json.loads(out.output)
    assert doc["rerun"] == [{"run_id": req.run_id, "status": "done", "reason": None}] and doc["skipped"] == []
    assert RunStore(path).get(req.run_id)["status"] == "done"
    listed = json.loads(CliRunner().invoke(cli, ["runs", "list", "--store", str(path), "--json"]).output)
    assert listed["counts"]["failed"] == 0 and listed["counts"]["done"] == 1


def test_a_damaged_folder_is_run_again_not_read_into_a_failure(tmp_path):
    counter = tmp_path / "launches"
    store = RunStore(tmp_path / "store")
    req = settle_request(counter=str(counter))
    [first] = run_all(store, [req], jobs=1, progress=False)
    marker = json.loads((first.folder / "tomatodem-run.json").read_text())
    assert marker["files"]["hist.txt"] == (first.folder / "hist.txt").stat().st_size and "deck.lmp" in marker["deck"]
    history = (first.folder / "hist.txt").read_bytes()
    (first.folder / "hist.txt").write_bytes(history[: len(history) // 2])   # a partly deleted folder
    assert store.intact(req.run_id) is None
    [second] = run_all(store, [req], jobs=1, progress=False)
    assert second.ok and not second.from_store and launches(counter) == 2
    assert (second.folder / "hist.txt").read_bytes() == history


def test_a_history_shorter_than_its_run_is_a_failed_run_with_that_reason(tmp_path):
    full = tiny_shear(tmp_path / "store")
    deck = full.files["deck.lmp"].decode()
    steps = json.loads(full.files["run.json"])["n_steps"]
    assert f"\nrun             {steps}\n" in deck
    # The solver stops at half the run but exits 0, as after an error it does not report.
    short = dict(full.files, **{"deck.lmp": deck.replace(f"\nrun             {steps}\n",
                                                         f"\nrun             {steps // 2}\n").encode()})
    req = type(full)(short, full.template, full.profile, limits=full.limits)
    [res] = run_all(tmp_path / "store", [req], jobs=1, progress=False, allow_failed=True)
    assert res.failure == "read" and res.reason.count("the run ended early") == 1
    assert f"stops at step {steps // 2} of the run's {steps}" in res.reason
    [ok] = run_all(tmp_path / "store", [full], jobs=1, progress=False)
    assert ok.ok
