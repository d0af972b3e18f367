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
import pytest

from tomatodem.campaign import steps
from tomatodem.campaign.lock import LOCK_NAME
from tomatodem.case.schema import rule_at
from tomatodem.doe.ascent import ascent_path
from tomatodem.errors import CaseError

ROOT = Path(__file__).resolve().parent.parent
TINY = ROOT / "reference" / "measured" / "tiny-case.toml"
TOMATODEM = Path(sys.executable).with_name("tomatodem")


def test_factor_ranges_are_the_schemas_with_open_ends_moved_inward():
    ranges = steps.factor_ranges(["X21", "X3"])
    assert ranges["X21"] == (np.nextafter(0.0, 1.0), 0.01)          # bonds.radius_m: (0, 0.01] m
    assert ranges["X3"] == (np.nextafter(0.0, 1.0), 1e16)           # bonds.xylem_xylem.kn_N_m3: (0, 1e16]
    assert rule_at("bonds.pith_xylem.tau_max_Pa").hi == 1e13 and rule_at("fidelity.speedup").lo == 1.0
    with pytest.raises(CaseError, match="no such field"):
        rule_at("bonds.radius")


def test_clamp_values_holds_a_factor_at_its_bound_and_leaves_the_others():
    values, held = steps.clamp_values({"X21": 0.011, "X3": 2.4e8}, steps.factor_ranges(["X21", "X3"]))
    assert values == {"X21": 0.01, "X3": 2.4e8} and held == {"X21": 0.01}
    values, held = steps.clamp_values({"X21": -1e-5}, steps.factor_ranges(["X21"]))
    assert values["X21"] > 0 and held == {"X21": values["X21"]}


def test_an_ascent_past_a_bound_stops_there_and_the_other_factor_goes_on():
    # The tiny case's path as reproduced in issue 22: the bond radius rising past 0.01 m.
    centres = {"X21": 3.25e-4, "X3": 2e8}
    path = ascent_path({"X21": 1.0, "X3": 0.5}, centres, points=6, half_range=0.2, key_step=40.0)
    assert path["x21_m"].max() > 0.01
    clamped, held = steps.clamp_path(path, centres, steps.factor_ranges(["X21", "X3"]), 0.2)
    over = path["x21_m"] > 0.01
    assert (clamped.loc[over, "x21_m"] == 0.01).all() and (clamped.loc[~over, "x21_m"] == path.loc[~over, "x21_m"]).all()
    # Coded levels follow the level actually run: X = (x / centre - 1) / half_range.
    assert clamped.loc[over, "X21"].to_numpy() == pytest.approx((0.01 / 3.25e-4 - 1) / 0.2)
    assert (clamped["x3_N_m3"] == path["x3_N_m3"]).all()
    assert [h["point"] for h in held] == path.loc[over, "point"].tolist() and {h["factor"] for h in held} == {"X21"}
    note = steps.held_note(held)
    assert f"X21 at 0.01 (its valid bound) from point {held[0]['point']}" in note and steps.held_note([]) == ""


def test_a_region_pinned_at_a_bound_reaches_back_to_the_paths_last_free_level():
    centres = {"X21": 3.25e-4, "X3": 2e8}
    path = ascent_path({"X21": 1.0, "X3": 0.5}, centres, points=6, half_range=0.2, key_step=40.0)
    clamped, _ = steps.clamp_path(path, centres, steps.factor_ranges(["X21", "X3"]), 0.2)
    last_free = float(clamped.loc[clamped["x21_m"] < 0.01, "x21_m"].max())
    pinned = {"closest": 4, "low": 4, "high": 5, "reached": False}   # two points both at the bound
    bounds = steps.region_bounds(clamped, pinned, ["X21", "X3"], steps.factor_ranges(["X21", "X3"]), 0.2)
    assert bounds["X21"] == (last_free, 0.01)
    assert bounds["X3"] == (clamped["x3_N_m3"].iloc[4], clamped["x3_N_m3"].iloc[5])
    # A factor the path never moves gets one half-range around its level, inside its range.
    flat = clamped.assign(x3_N_m3=2e8)
    assert steps.region_bounds(flat, pinned, ["X3"], steps.factor_ranges(["X3"]), 0.2)["X3"] == (1.6e8, 2.4e8)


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
