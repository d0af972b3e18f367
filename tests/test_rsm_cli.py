"""`tomatodem rsm fit|solve` on the paper's Table 5."""

import json

import pytest
from click.testing import CliRunner

from tomatodem import reference
from tomatodem.cli import cli

TABLE5 = str(reference.path("box_behnken"))


def run(*args):
    return CliRunner().invoke(cli, list(args))


def test_fit_shows_eq11_beside_the_fit_with_both_residual_ss():
    r = run("rsm", "fit", TABLE5, "--response", "force_N")
    assert r.exit_code == 0, r.output
    assert "fitted: force_N = 29.8 + 1.9*X3 - 0.1375*X8 + 0.4875*X21" in r.output
    assert "paper Eq. 11: force_N = 29.8 + 1.9*X3 + 0.0625*X8 + 0.2875*X21" in r.output
    assert "residual SS on these 15 runs: fitted 0.3775, paper Eq. 11 2.2975" in r.output
    assert "disagree by more than 0.005: X8, X21, X8:X21, X3^2, X8^2, X21^2" in r.output
    assert "row 8 has force_N = 30.7; with 29.1" in r.output
    assert "lack-of-fit F is undefined" in r.output
    assert "not all orthogonal" in r.output


def test_fit_json_and_plots(tmp_path):
    r = run("rsm", "fit", TABLE5, "--response", "force_N", "--json", "--plot-dir", str(tmp_path))
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["coefficients"]["X21"] == pytest.approx(0.4875, abs=1e-12)
    assert doc["statistics"]["r2"] == pytest.approx(0.98803, abs=1e-5)
    assert doc["comparison"]["single_run_explanation"]["would_be"] == pytest.approx(29.1, abs=1e-9)
    lof = [row for row in doc["anova"] if row["term"] == "Lack of Fit"][0]
    assert lof["F"] is None  # undefined, not infinite
    assert len(doc["plots"]) == 3 and all((tmp_path / p.split("/")[-1]).stat().st_size > 5000 for p in doc["plots"])


def test_fit_compare_none_and_sequential():
    r = run("rsm", "fit", TABLE5, "--response", "force_N", "--compare", "none", "--ss-type", "sequential")
    assert r.exit_code == 0, r.output
    assert "Eq. 11" not in r.output and "sequential SS" in r.output
    assert "not all orthogonal" not in r.output  # sequential SS add up to the model SS


def test_solve_for_measured_force_with_paper_bounds():
    r = run("rsm", "solve", TABLE5, "--response", "force_N", "--target", "28.9", "--paper-bounds", "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["reachable"] is True
    nat = doc["nearest_centre_natural"]
    assert nat["X3"] == pytest.approx(2.214e8, rel=1e-3)
    check = doc["checks"]["paper optimum"]
    assert check["prediction_at_point"] == pytest.approx(27.93, abs=0.01)
    assert check["distance"] > 0.5


def test_unreachable_target_and_bad_input():
    r = run("rsm", "solve", TABLE5, "--response", "force_N", "--target", "50")
    assert r.exit_code == 0 and "not reachable" in r.output
    r = run("rsm", "solve", TABLE5, "--response", "force_N", "--target", "28.9", "--point", "X3=0")
    assert r.exit_code == 2 and "point" in r.output
    r = run("rsm", "fit", TABLE5, "--response", "force_N", "--factors", "X3,X99")
    assert r.exit_code == 2 and "factors" in r.output
    r = run("rsm", "solve", TABLE5, "--response", "force_N", "--target", "nan")
    assert r.exit_code == 2 and "target" in r.output


def test_optimise_meets_two_targets(tmp_path):
    import numpy as np

    df = reference.table("box_behnken")
    # A second response that is a plane: first_peak_N = 18 + 2 X8, targets met on X8 = -0.3.
    df["first_peak_N"] = 18 + 2 * df["X8"]
    path = tmp_path / "two.csv"
    df.to_csv(path, index=False)
    r = run("rsm", "optimise", str(path), "--goal", "force_N:target:27:32:28.9",
            "--goal", "first_peak_N:target:15:21:17.4", "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["desirability"] == pytest.approx(1.0, abs=1e-5)
    assert doc["predictions"]["force_N"] == pytest.approx(28.9, abs=1e-3)
    assert np.isclose(doc["x"][1], -0.3, atol=1e-3)
    r = run("rsm", "optimise", str(path), "--goal", "force_N:target:27:32")
    assert r.exit_code == 2 and "goals.force_N.target" in r.output
