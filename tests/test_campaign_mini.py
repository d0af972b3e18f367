"""A miniature ensemble calibration campaign end to end on the real LIGGGHTS: a 2 mm stem segment
at a 6 mm stroke, every point on 2 packings (common seeds 1 and 2), the whole Fig. 9 test as the
target, three factors (one of them an extra, x23) in a 4-point screen, a 2-point path, a 3-point
surface, validation on 2 held-out packings of a 2.5 mm segment and the report. 27 runs."""

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from tomatodem.campaign.run import Campaign, CampaignConfig
from tomatodem.campaign.targets import FEATURES
from tomatodem.case import load_case
from tomatodem.case.factors import factor
from tomatodem.cli.calibrate import result_document

pytestmark = pytest.mark.solver

TINY = {"fidelity.segment_length_m": 2e-3, "fidelity.speedup": 2000.0, "test.stroke_m": 6e-3}


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    root = tmp_path_factory.mktemp("campaign")
    cfg = CampaignConfig(factors=["x3", "x21", "x23"], screen_runs=4, ascent_points=2, threshold=0.2, max_factors=1,
                         jobs=2, recentre_runs=1, packings=2, validation_packings=2,
                         validation_segment_length_m=2.5e-3, overrides=TINY)
    camp = Campaign(cfg, store=root / "store", folder=root / "campaign", progress=False)
    return camp, camp.run()


def test_every_step_lands_as_csv(campaign):
    camp, summary = campaign
    for name in ("recentre.csv", "centre.toml", "screen.csv", "screen_packings.csv", "main_effects.csv",
                 "ascent.csv", "surface.csv", "surface_packings.csv", "surface_anova.csv", "confirmation.csv",
                 "optimised.toml", "validation.csv", "validation_packings.csv", "validation_band.csv",
                 "campaign.json", "report.md", "validation_curves.png"):
        assert (camp.folder / name).is_file(), name
    for feat in FEATURES:
        assert (camp.folder / f"screen_anova_{feat}.csv").is_file()


def test_every_point_runs_on_the_same_packings(campaign):
    camp, _ = campaign
    for step, points in (("screen", 4), ("ascent", 2), ("surface", 3)):
        packings = pd.read_csv(camp.folder / f"{step}_packings.csv")
        assert len(packings) == 2 * points
        assert packings["packing_seed"].tolist() == [1, 2] * points   # common random numbers
        means = pd.read_csv(camp.folder / f"{step}.csv")
        # The response is the ensemble mean of the packings, reported with its sd and n.
        force = packings["max_force_N"].to_numpy().reshape(points, 2)
        assert means["max_force_N"].to_numpy() == pytest.approx(force.mean(axis=1))
        assert means["max_force_N_sd"].to_numpy() == pytest.approx(force.std(axis=1, ddof=1))
        assert (means["max_force_N_n"] == 2).all()


def test_pure_error_comes_from_the_packings(campaign):
    camp, summary = campaign
    packings = pd.read_csv(camp.folder / "screen_packings.csv")
    y = packings["max_force_N"].to_numpy().reshape(4, 2)
    ss = float(((y - y.mean(axis=1, keepdims=True)) ** 2).sum())
    assert summary["screen"]["pure_error_df"] == (2 - 1) * 4
    assert summary["screen"]["pure_error_ms"]["max_force_N"] == pytest.approx(ss / 4)
    anova = pd.read_csv(camp.folder / "screen_anova_max_force_N.csv").set_index("term")
    assert anova["F"].to_numpy() == pytest.approx(anova["mean_sq"].to_numpy() / (ss / 4))
    surface = pd.read_csv(camp.folder / "surface_packings.csv")
    z = surface["max_force_N"].to_numpy().reshape(3, 2)
    pe = pd.read_csv(camp.folder / "surface_anova.csv")
    row = pe[(pe["response"] == "max_force_N") & (pe["term"] == "Pure Error")].iloc[0]
    assert row["df"] == 3 and row["sum_sq"] == pytest.approx(float(((z[:, 0] - z[:, 1]) ** 2 / 2).sum()))


def test_the_objective_is_the_standardised_least_squares_over_the_fig9_numbers(campaign):
    camp, summary = campaign
    assert [t["feature"] for t in summary["targets"]] == list(FEATURES)
    row = pd.read_csv(camp.folder / "screen.csv").iloc[0]
    j = 0.0
    for t in summary["targets"]:
        se2 = row[f"{t['feature']}_sd"] ** 2 / 2
        j += (row[t["feature"]] - t["measured"]) ** 2 / (t["u"] ** 2 + se2)
    assert row["objective"] == pytest.approx(j)
    effects = pd.read_csv(camp.folder / "main_effects.csv")
    assert set(effects["response"]) == set(FEATURES) and set(effects["factor"]) == {"X3", "X21", "X23"}
    # Every force scatters over the packings; a time can come out the same on both (a largest force at the
    # stroke's end), a pure error of 0.
    forces = effects["response"].str.endswith("_N")
    assert (effects.loc[forces, "se"] > 0).all() and (effects["se"] >= 0).all()
    assert "Main effects per Fig. 9 number" in (camp.folder / "report.md").read_text()


def test_validation_runs_on_held_out_packings_of_the_longer_segment(campaign):
    camp, summary = campaign
    val = summary["validation"]
    assert val["seeds"] == [3, 4] and not set(val["seeds"]) & set(camp.seeds)
    runs = pd.read_csv(camp.folder / "validation_packings.csv")
    assert runs["packing_seed"].tolist() == [3, 4]
    optimised = load_case(camp.folder / "optimised.toml")
    for n, v in summary["confirmation"]["optimum"].items():
        assert optimised.get(factor(n.lower()).field) == pytest.approx(v)
    # It says what it was calibrated to, not the centre case's words.
    assert optimised.get("meta.name") == "paper-enhanced-fig9"
    assert "first_peak_force_N 20.8 N" in optimised.get("meta.description")
    assert "max_force_time_s 3.93 s" in optimised.get("meta.description")
    assert summary["screen"]["scales"]["X23"].startswith("linear: X = (bonds.contact_radius_factor - 1.5) / 0.25")
    doc = json.loads(json.dumps(result_document({**summary, "report": "report.md"})))
    measured = {"first_peak_force_N": 20.8, "first_peak_time_s": 2.63, "max_force_N": 28.9, "max_force_time_s": 3.93}
    for name, value in measured.items():
        f = doc["validation"]["features"][name]
        col = runs[name].dropna()
        assert f["measured"] == value and f["n"] == len(col) == 2
        assert f["mean"] == pytest.approx(col.mean()) and f["sd"] == pytest.approx(col.std(ddof=1))
        assert f["error_pct"] == pytest.approx(100 * abs(col.mean() - value) / value)
    assert doc["validation"]["segment_length_m"] == 2.5e-3
    table = pd.read_csv(camp.folder / "validation.csv")
    assert table["model"].tolist()[:4] == ["measured (Fig. 9)", "traditional", "pre_optimised", "optimised"]
    band = pd.read_csv(camp.folder / "validation_band.csv")
    assert (band["n"] == 2).all() and np.isfinite(band["force_sd_N"]).all()


def test_a_second_run_is_served_from_the_store_and_shows_a_baseline(campaign):
    camp, first = campaign
    # The finished campaign as the baseline of the next (in use: a --targets max-force campaign's folder).
    again = Campaign(replace(camp.config, baseline=str(camp.folder)), store=camp.store, folder=camp.folder,
                     progress=False)
    second = again.run()
    assert first["ran"] > 0 and second["ran"] == 0
    assert second["runs"] == first["runs"] and second["surface"]["optimum"] == first["surface"]["optimum"]
    table = pd.read_csv(camp.folder / "validation.csv").set_index("model")
    row = table.loc["max-force campaign (baseline)"]
    for name in FEATURES:
        assert row[name] == pytest.approx(first["validation"]["features"][name]["mean"])


def _calibrate(*args):
    return subprocess.run([sys.executable, "-c", "from tomatodem.cli import main; main()", "calibrate", *map(str, args)],
                          capture_output=True, text=True)


def test_bad_targets_and_packings_are_refused_naming_the_field(tmp_path):
    folder, store = tmp_path / "c", tmp_path / "s"
    result = _calibrate("--targets", tmp_path / "none.csv", "--folder", folder, "--store", store)
    assert result.returncode == 2 and "targets" in result.stderr and "Traceback" not in result.stderr
    bad = tmp_path / "peaks.csv"
    bad.write_text("peak,force_N,time_s,force_u_N\nfirst,20.8,2.63,-1\nsecond,28.9,3.93,1\n")
    result = _calibrate("--targets", bad, "--folder", folder, "--store", store)
    assert result.returncode == 2 and "force_u_N, row 1" in result.stderr
    result = _calibrate("--packings", "0", "--folder", folder, "--store", store)
    assert result.returncode == 2 and "packings" in result.stderr
    result = _calibrate("--baseline", tmp_path / "no-campaign", "--folder", folder, "--store", store)
    assert result.returncode == 2 and "baseline" in result.stderr
    assert not folder.exists() and not store.exists()
