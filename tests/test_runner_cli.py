"""``tomatodem runs list|show|gc`` on a store filled by real LIGGGHTS runs."""

from __future__ import annotations

import json
import socket

import pytest
from click.testing import CliRunner

from tomatodem.cli import cli
from tomatodem.runner import RunStore, run_all

from test_runner_deck import needs_liggghts, settle_features, settle_request

pytestmark = needs_liggghts


def fill(path):
    good = settle_request(label={"point": "centre"})
    bad = settle_request(label={"point": "broken"}, extra="no_such_command")
    run_all(path, [good, bad], jobs=2, features=settle_features, progress=False, allow_failed=True)
    return path, good.run_id, bad.run_id


@pytest.fixture(scope="module")
def filled(tmp_path_factory):
    return fill(tmp_path_factory.mktemp("cli") / "store")


def invoke(*args, env=None):
    return CliRunner().invoke(cli, list(args), env=env, catch_exceptions=False)


def test_list_shows_each_run_with_status_and_reason(filled):
    path, good, bad = filled
    res = invoke("runs", "list", "--store", str(path))
    assert res.exit_code == 0
    assert good[:12] in res.output and bad[:12] in res.output
    assert "Unknown command" in res.output and '"point": "centre"' in res.output
    assert "2 runs in" in res.output and "1 done" in res.output and "1 failed" in res.output

    doc = json.loads(invoke("runs", "list", "--json", "--status", "done", env={"TOMATODEM_STORE": str(path)}).output)
    assert [r["run_id"] for r in doc["runs"]] == [good]
    assert doc["counts"]["done"] == 1 and doc["runs"][0]["label"] == {"point": "centre"}


def test_show_by_prefix_with_files_features_and_log(filled):
    path, good, bad = filled
    doc = json.loads(invoke("runs", "show", good[:8], "--store", str(path), "--json").output)
    assert doc["run_id"] == good and doc["complete"] and doc["features"]["samples"] == 20
    assert {"deck.lmp", "hist.txt", "log.lammps", "solver.out", "tomatodem-run.json"} <= set(doc["files"])
    text = invoke("runs", "show", bad, "--store", str(path)).output
    assert "failure: crash" in text and "log tail:" in text and "no_such_command" in text


def test_bad_store_and_id_are_refused_by_name(filled, tmp_path):
    path, _, _ = filled
    res = CliRunner().invoke(cli, ["runs", "list", "--store", str(tmp_path / "nowhere")])
    assert res.exit_code == 2 and "store:" in res.output and "no run store" in res.output
    res = CliRunner().invoke(cli, ["runs", "show", "zz", "--store", str(path)])
    assert res.exit_code == 2 and "run_id:" in res.output
    res = CliRunner().invoke(cli, ["runs", "show", "0" * 64, "--store", str(path)])
    assert res.exit_code == 2 and "no run" in res.output


def test_gc_removes_failed_orphan_and_dead_temp_folders_only(tmp_path):
    path, good, bad = fill(tmp_path / "store")
    store = RunStore(path)
    orphan = store.runs_dir / "ab" / ("ab" + "0" * 62)
    orphan.mkdir(parents=True)
    (orphan / "deck.lmp").write_bytes(b"x" * 1000)
    dead = store.tmp_dir / f"{'cd' * 32}.{socket.gethostname()}.999999999.1.deadbeef"
    dead.mkdir()
    mine = store.new_workdir("ef" * 32)  # this live process's: must survive

    dry = json.loads(invoke("runs", "gc", "--store", str(path), "--dry-run", "--json").output)
    assert dry["failed"] == [bad] and orphan.exists() and store.get(bad)["status"] == "failed"

    res = invoke("runs", "gc", "--store", str(path))
    assert res.exit_code == 0
    assert "removed 1 failed run(s), 1 orphan folder(s), 1 temp folder(s)" in res.output
    assert bad in res.output and orphan.name in res.output and dead.name in res.output
    assert not orphan.exists() and not dead.exists() and mine.exists()
    assert not store.folder(bad).exists() and store.get(bad) is None
    assert store.folder(good).exists() and store.get(good)["status"] == "done"
