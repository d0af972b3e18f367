"""Each LIGGGHTS benchmark script runs on a tiny size and prints its figures (not timed)."""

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


def test_campaign_benchmark_projects_both_fidelities():
    out = run_quick("bench_campaign.py")
    for fidelity in ("paper", "quick"):
        assert f"{fidelity}:" in out
    assert out.count("runs / 2 slots") == 2
