"""Each benchmark script runs on a tiny size and prints its figures (not timed)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from tomatodem import REPO_ROOT

pytestmark = pytest.mark.solver

BENCH = REPO_ROOT / "benchmarks"


def run_quick(script: str) -> str:
    # The benchmarks' packing store is shared on purpose: the campaign projection needs the
    # 50 mm packing (about a minute to build), which later runs then find.
    proc = subprocess.run([sys.executable, str(BENCH / script), "--quick"], capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


def test_specimen_benchmark_prints_both_rates_and_the_slowdown():
    out = run_quick("bench_liggghts_specimen.py")
    assert "bonded M p-steps/s" in out and "slowdown" in out
    assert out.splitlines()[2].startswith("current")
    assert "limp bonds" in out and "the bond fix's own cost" in out
    # Each deck's loop over plain's is 1 plus its timers' excesses, in plain loops.
    rows = {line.split()[0]: line.split() for line in out.splitlines()
            if line.split()[:1] in (["bonded"], ["limp"], ["plain"]) and "=" in line}
    assert set(rows) == {"bonded", "limp", "plain"}
    for row in rows.values():
        slowdown = float(row[row.index("=") - 1].rstrip("x"))
        parts = [float(v) for v in row[row.index("=") + 2::2]]
        assert len(parts) == 4 and slowdown == pytest.approx(1 + sum(parts), abs=0.03)


def test_scaling_benchmark_prints_the_fitted_exponent():
    out = run_quick("bench_scaling.py")
    assert "fit: cost per step" in out and "particles^" in out


def test_memory_benchmark_prints_the_latency_curve_and_cache_counts():
    out = run_quick("bench_memory.py")
    assert "usable cache: about" in out
    rows = [line.split() for line in out.splitlines() if line.split()[:1] in (["2"], ["4"])]
    assert len(rows) == 2
    for row in rows:
        instructions, misses_small, misses_large = float(row[2]), float(row[4]), float(row[5])
        # A 32 MB cache holds a 4 mm deck whole; a 0.5 MB one does not.
        assert instructions > 1000 and misses_small > 1.0 > misses_large


def test_campaign_benchmark_projects_both_fidelities():
    out = run_quick("bench_campaign.py")
    for fidelity in ("paper", "quick"):
        assert f"{fidelity}:" in out
    assert out.count("runs / 2 slots") == 2


def test_yade_benchmark_times_both_scripts_on_the_same_rig():
    # A small stem and few steps; the stock script must run the rig the deck writes (it once
    # could not: CohFrict's law takes no polyhedron contact).
    proc = subprocess.run([sys.executable, str(BENCH / "bench_yade.py"), "--length", "2e-3", "--steps", "300",
                           "--check-every", "50", "--repeat", "1"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = {line.split()[0] + " " + line.split()[1]: line.split() for line in proc.stdout.splitlines()[2:]}
    assert set(rows) == {"tomatodem K=50", "stock CohFrict"}
    assert all(float(row[2]) > 0 for row in rows.values())


def test_limp_bonds_do_the_fix_work_and_leave_the_plain_stem_motion_unchanged(tmp_path):
    """The premise of the specimen benchmark's "limp" deck: bonds of 1e-30 N/m3 stay intact and
    change none of the plain stem's printed force and kinetic energy, so the limp run is the
    plain run plus the bond fix's whole pass."""
    sys.path.insert(0, str(BENCH))
    try:
        from benchlib import limp_case, segment_case, specimen_of, write_deck
    finally:
        sys.path.remove(str(BENCH))
    from tomatodem.solvers.liggghts import PROFILE

    case = segment_case(3e-3)
    limp = limp_case(case)
    histories = {}
    for label, c, bonded in (("plain", case, False), ("limp", limp, True)):
        deck = write_deck(tmp_path, label, c, specimen_of(c), 900, bonded=bonded)
        PROFILE.run(deck.long)
        histories[label] = np.loadtxt(deck.long / "history.txt", skiprows=1)
    plain, limp_h = histories["plain"], histories["limp"]
    assert plain.shape == limp_h.shape and plain[-1, 0] >= 900
    assert np.all(limp_h[:, 2] == len(specimen_of(limp).bonds))  # every bond intact to the end
    assert plain[:, 1].max() > 0  # the blade reached the stem
    np.testing.assert_allclose(limp_h[:, [1, 3]], plain[:, [1, 3]], rtol=1e-9, atol=1e-15)


def test_root_bending_benchmark_prints_cpu_seconds_against_the_target():
    out = run_quick("bench_root_bending.py")
    lines = out.splitlines()
    assert lines[0].startswith("tiny-bending-root:") and "particles" in lines[0]
    cpu = float(lines[1].split()[1])
    assert cpu > 0 and lines[2].startswith("target: 120 s on one core: met")
