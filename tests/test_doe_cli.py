"""`tomatodem doe ...` through click's runner and once through the installed command."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from tomatodem import reference
from tomatodem.cli import cli


def run(*args):
    return CliRunner().invoke(cli, list(args))


def test_screen_json_lists_generators_resolution_and_all_alias_sets(tmp_path):
    out = tmp_path / "screen.csv"
    r = run("doe", "screen", "--factors", "21", "--runs", "32", "--aliases", "--out", str(out), "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["resolution"] == 3 and doc["orthogonal"] is True and doc["runs"] == 32
    assert set(doc["aliases"]) == {f"X{i}" for i in range(1, 22)}
    assert all(doc["aliases"][f] for f in doc["aliases"])
    df = pd.read_csv(out)
    x = df[[f"X{i}" for i in range(1, 22)]].to_numpy()
    np.testing.assert_array_equal(x.T @ x, 32 * np.eye(21))


def test_screen_is_byte_identical_on_repeat(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    run("doe", "screen", "--out", str(a), "--case", "paper-enhanced")
    run("doe", "screen", "--out", str(b), "--case", "paper-enhanced")
    assert a.read_bytes() == b.read_bytes()
    df = pd.read_csv(a)
    np.testing.assert_allclose(sorted(set(df["x3_N_m3"])), [1.6e8, 2.4e8])
    np.testing.assert_allclose(sorted(set(df["x21_m"])), [2.6e-4, 3.9e-4])


def test_ascent_with_table4_steps(tmp_path):
    r = run("doe", "ascent", "--coef", "X3=2.447,X8=0.478,X21=0.553",
            "--natural-steps", "X3=0.4e8,X8=0.26e8,X21=0.05e-4", "--points", "6", "--json")
    assert r.exit_code == 0, r.output
    pts = pd.DataFrame(json.loads(r.output)["points"])
    t4 = reference.table("ascent")
    for col in ("x3_N_m3", "x8_N_m3", "x21_m"):
        np.testing.assert_allclose(pts[col], t4[col], rtol=1e-12)


def test_bbd_writes_15_runs(tmp_path):
    out = tmp_path / "bbd.csv"
    r = run("doe", "bbd", "--factors", "X3,X8,X21", "--low", "2e8,1.3e8,3.25e-4",
            "--high", "2.8e8,1.82e8,3.35e-4", "--centre-points", "3", "--seed", "2", "--out", str(out))
    assert r.exit_code == 0, r.output
    df = pd.read_csv(out)
    assert len(df) == 15 and {"run_order", "std_order", "X3", "x3_N_m3"} <= set(df.columns)


def test_anova_finds_the_planted_factors_and_writes_png(tmp_path):
    design = tmp_path / "screen.csv"
    run("doe", "screen", "--out", str(design))
    df = pd.read_csv(design)
    rng = np.random.default_rng(5)
    df["force_N"] = 30 + 2.45 * df["X3"] + 0.48 * df["X8"] + 0.55 * df["X21"] + rng.normal(0, 0.6, 32)
    df.to_csv(design, index=False)
    png = tmp_path / "hn.png"
    r = run("doe", "anova", str(design), "--response", "force_N", "--threshold", "0.01", "--plot", str(png), "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["significant"] == ["X3", "X8", "X21"]
    assert doc["residual"]["df"] == 10
    assert png.read_bytes()[:4] == b"\x89PNG"
    r = run("doe", "anova", str(design), "--response", "shear_N")
    assert r.exit_code == 2 and "response" in r.output


@pytest.mark.parametrize("args,needle", [
    (["doe", "screen", "--runs", "30"], "runs"),
    (["doe", "bbd", "--factors", "X3,X8,X21", "--low", "1,2", "--high", "3,4,5"], "low"),
    (["doe", "bbd", "--factors", "X3,X8,X21", "--low", "1,2,x", "--high", "3,4,5"], "low"),
    (["doe", "ascent", "--coef", "X3=1;rm"], "coef"),
    (["doe", "ascent", "--coef", "X3=inf"], "coef.X3"),
    (["doe", "anova", "reference/table5_box_behnken.csv", "--response", "force_N"], "factors: two-level"),
])
def test_bad_input_exits_2_naming_the_field(args, needle):
    args = [str(reference.REFERENCE_DIR / Path(a).name) if a.startswith("reference/") else a for a in args]
    r = run(*args)
    assert r.exit_code == 2
    assert needle in r.output


def test_installed_command_runs():
    exe = Path(sys.executable).parent / "tomatodem"
    p = subprocess.run([str(exe), "doe", "screen", "--json"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["resolution"] == 3


def test_ascent_from_a_screen_csv_uses_its_significant_factors(tmp_path):
    design = tmp_path / "screen.csv"
    run("doe", "screen", "--out", str(design))
    df = pd.read_csv(design)
    df["force_N"] = 30 + 2.45 * df["X3"] + 0.48 * df["X8"] + 0.55 * df["X21"] + np.random.default_rng(5).normal(0, 0.6, 32)
    df.to_csv(design, index=False)
    r = run("doe", "ascent", "--screen", str(design), "--response", "force_N", "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert list(doc["coefficients"]) == ["X3", "X8", "X21"]
    b = doc["coefficients"]
    assert doc["coded_step"]["X8"] == pytest.approx(b["X8"] / b["X3"])
    assert doc["points"][1]["x3_N_m3"] == pytest.approx(2.4e8)  # key X3 moves one coded unit (20 %)
    r = run("doe", "ascent")
    assert r.exit_code == 2 and "coef" in r.output
