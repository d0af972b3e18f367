"""Each benchmark script runs on a tiny size and prints its figures (not timed)."""

from __future__ import annotations

import subprocess
import sys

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
