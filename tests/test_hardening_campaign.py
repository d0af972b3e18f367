"""Campaign hardening (issue 22): factor steps clamped to the case schema's ranges, one campaign
per folder, and no temporary files left by a failed or interrupted write."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tomatodem.campaign import steps
from tomatodem.campaign.lock import LOCK_NAME
from tomatodem.case.schema import rule_at
from tomatodem.errors import CaseError

ROOT = Path(__file__).resolve().parent.parent
TINY = ROOT / "reference" / "measured" / "tiny-case.toml"
TOMATODEM = Path(sys.executable).with_name("tomatodem")


def test_valid_ranges_are_the_schemas_with_open_ends_moved_inward():
    assert steps.valid_range("x21") == (np.nextafter(0.0, 1.0), 0.01)   # bonds.radius_m: (0, 0.01] m
    assert steps.valid_range("x3") == (np.nextafter(0.0, 1.0), 1e16)    # bonds.xylem_xylem.kn_N_m3: (0, 1e16]
    assert steps.valid_range("x23") == (1.0, 1.95)                      # an extra factor's own range
    assert rule_at("bonds.pith_xylem.tau_max_Pa").hi == 1e13 and rule_at("fidelity.speedup").lo == 1.0
    with pytest.raises(CaseError, match="no such field"):
        rule_at("bonds.radius")


def test_a_step_past_a_bound_is_held_there_and_reported_and_the_others_go_on():
    # The tiny case's path as reproduced in issue 22: the bond radius rising to 0.01106 m.
    wanted = {"bonds.radius_m": 0.011057834185563517, "bonds.xylem_xylem.kn_N_m3": 2.4e8}
    clamped = steps.clamp_to_valid(wanted, ["x21", "x3"])
    assert clamped == {"bonds.radius_m": 0.01, "bonds.xylem_xylem.kn_N_m3": 2.4e8}
    held = steps.held_at_bound(wanted, clamped, ["x21", "x3"], point=6)
    assert held == [{"point": 6, "factor": "X21", "wanted": 0.011057834185563517, "held_at": 0.01}]
    assert steps.held_note(held) == "; held at a bound of its valid range: X21 at 0.01 (its valid bound) from point 6"
    assert steps.held_note([]) == ""
    low = steps.clamp_to_valid({"bonds.radius_m": -1e-5}, ["x21"])["bonds.radius_m"]
    assert 0 < low < 1e-300


def test_a_region_pinned_at_a_bound_reaches_back_to_the_paths_last_free_level():
    radii = [3.25e-4, 0.0026, 0.0052, 0.0078, 0.01, 0.01]          # the last two held at the bound
    stiff = [2e8, 3e8, 4e8, 5e8, 6e8, 7e8]
    path = pd.DataFrame({"point": range(1, 7), "x21_m": radii, "x3_N_m3": stiff})
    pinned = {"closest": 4, "low": 4, "high": 5, "reached": False}
    bounds = steps.region_bounds(path, pinned, ["X21", "X3"], {"X21": 6.5e-5, "X3": 4e7})
    assert bounds == {"X21": (0.0078, 0.01), "X3": (6e8, 7e8)}
    # A factor the path never moves gets one coded unit each way.
    flat = path.assign(x3_N_m3=2e8)
    assert steps.region_bounds(flat, pinned, ["X3"], {"X3": 4e7})["X3"] == (1.6e8, 2.4e8)


def test_a_second_campaign_in_a_held_folder_exits_2_and_writes_nothing(tmp_path):
    folder, store = tmp_path / "campaign", tmp_path / "store"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom tomatodem.campaign.lock import campaign_lock\n"
         f"with campaign_lock({str(folder)!r}):\n    print('held', flush=True)\n    time.sleep(120)\n"],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        res = subprocess.run([str(TOMATODEM), "calibrate", "--case", str(TINY), "--no-recentre", "--jobs", "1",
                              "--store", str(store), "--folder", str(folder)], capture_output=True, text=True,
                             timeout=120)
        assert res.returncode == 2, res.stderr
        assert f"folder: {folder} is in use by another campaign (pid {holder.pid} since" in res.stderr
        assert "Traceback" not in res.stderr
        assert not store.exists() and sorted(p.name for p in folder.iterdir()) == [LOCK_NAME]
    finally:
        holder.kill()
        holder.wait()
    # The holder's death released the lock: the folder can be taken again.
    from tomatodem.campaign.lock import campaign_lock

    with campaign_lock(folder):
        pass


def test_an_interrupted_deck_write_leaves_no_partial_folder_or_temp_specimen(tmp_path):
    """Ctrl-C while the specimen file and then while the deck folder is written: each time the
    command stops with nothing half-written left behind."""
    landed = {"*.tmp.npz": 0, "*.partial": 0}
    for attempt in range(12):
        if all(landed.values()):
            break
        wanted = "*.tmp.npz" if not landed["*.tmp.npz"] else "*.partial"
        root = tmp_path / f"try{attempt}"
        root.mkdir()
        proc = subprocess.Popen([str(TOMATODEM), "deck", "--solver", "liggghts", "--case", str(TINY),
                                 "--out", str(root / "deck"), "--store", str(root / "store")],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 120
        while proc.poll() is None and time.monotonic() < deadline:
            if any(root.rglob(wanted)):
                os.kill(proc.pid, signal.SIGINT)
                break
            time.sleep(0.001)
        proc.wait(60)
        if proc.returncode != 0 and not (root / "deck").exists():
            landed[wanted] += 1   # interrupted while that file was being written
        assert not list(root.rglob("*.partial")) and not list(root.rglob("*.tmp.npz"))
    assert all(landed.values()), f"no interrupt landed during the write: {landed}"
