"""Ensemble statistics against hand computations (numbers worked out on paper below)."""

import math

import numpy as np
import pandas as pd
import pytest

from tomatodem.campaign import ensemble
from tomatodem.doe.anova import analyse_screen
from tomatodem.rsm.fit import fit_second_order


def test_summary_is_mean_and_sample_sd_of_the_finite_packings():
    # 28, 30, 35: mean 31; deviations -3, -1, 4; SS 26; sd sqrt(26 / 2) = sqrt(13).
    s = ensemble.summary([28.0, 30.0, float("nan"), 35.0])
    assert (s["mean"], s["n"]) == (31.0, 3) and s["sd"] == pytest.approx(math.sqrt(13))
    one = ensemble.summary([29.0])
    assert one["n"] == 1 and math.isnan(one["sd"])
    assert ensemble.standard_error(math.sqrt(13), 3) == pytest.approx(math.sqrt(13 / 3))
    assert ensemble.standard_error(float("nan"), 1) == 0.0


def test_pure_error_sums_squares_within_points_with_n_minus_1_per_point():
    # Point A: 1, 3 (mean 2, SS 2); point B: 4, 6, 8 (mean 6, SS 8); point C: 5 and a failure (SS 0, df 0).
    ss, df = ensemble.pure_error([[1.0, 3.0], [4.0, 6.0, 8.0], [5.0, float("nan")]])
    assert ss == pytest.approx(10.0) and df == 1 + 2 + 0


def test_lack_of_fit_F_is_the_ratio_of_the_two_mean_squares():
    # Residual SS 30 on 10 df of which pure error 10 on 8: lack of fit 20 on 2, MS 10; MS(pe) 1.25; F = 8.
    lof = ensemble.lack_of_fit(30.0, 10, 10.0, 8)
    assert (lof["lof_ss"], lof["lof_df"], lof["lof_ms"], lof["pe_ms"]) == (20.0, 2, 10.0, 1.25)
    assert lof["F"] == pytest.approx(8.0)
    # F(2, 8) survival at 8: (1 + 2 F / 8)^(-4) for 2 numerator df = (1 + 2)^-4 = 1/81.
    assert lof["p"] == pytest.approx(1 / 81)
    assert math.isnan(ensemble.lack_of_fit(10.0, 8, 10.0, 8)["F"])


def test_effect_standard_error_of_a_two_level_design():
    # 8 runs on 3 packings: each level's mean averages 12 responses; var(effect) = 2 sigma^2 / 12.
    assert ensemble.effect_standard_error(1.5, 8, 3) == pytest.approx(math.sqrt(2 * 1.5 / 12))


def test_objective_is_the_sum_of_standardised_squares():
    # Force 24 against 20.8 with u = 1 and se = 0.75: s = 1.25, z = 2.56; time 2.0 against 2.63, u 0.1, se 0: z = -6.3.
    z = ensemble.standardised_residuals([24.0, 2.0], [20.8, 2.63], [1.0, 0.1], [0.75, 0.0])
    assert z == pytest.approx([2.56, -6.3])
    assert ensemble.objective([24.0, 2.0], [20.8, 2.63], [1.0, 0.1], [0.75, 0.0]) == pytest.approx(2.56**2 + 6.3**2)
    assert ensemble.objective([float("nan")], [20.8], [1.0], [0.0]) == math.inf


def test_objective_gradient_and_path_minimum_of_the_linearised_objective():
    # Two responses, two factors: m = (22, 3), y = (20, 4), s = (1, 0.5); slopes [[1, 2], [0, 1]].
    # dJ/dX = 2 * [(2 / 1) * (1, 2) + (-1 / 0.25) * (0, 1)] = 2 * (2, 4 - 4) = (4, 0).
    g = ensemble.objective_gradient([22.0, 3.0], [20.0, 4.0], [1.0, 0.5], [[1.0, 2.0], [0.0, 1.0]])
    assert g == pytest.approx([4.0, 0.0])
    # Along a path with rates a = (-1, 0.5): J(s) = (2 - s)^2 + ((-1 + 0.5 s) / 0.5)^2 = (2 - s)^2 + (s - 2)^2: min at 2.
    assert ensemble.path_minimum([22.0, 3.0], [20.0, 4.0], [1.0, 0.5], [-1.0, 0.5]) == pytest.approx(2.0)
    assert math.isnan(ensemble.path_minimum([1.0], [2.0], [1.0], [0.0]))


def test_band_is_the_mean_and_sd_of_curves_on_a_common_grid():
    # Two curves on t = 0..2: f = t and f = 3t; a third only up to t = 1: f = 2t.
    curves = [([0.0, 2.0], [0.0, 2.0]), ([0.0, 2.0], [0.0, 6.0]), ([0.0, 1.0], [0.0, 2.0])]
    b = ensemble.band(curves, [0.5, 1.0, 2.0])
    assert b["n"].tolist() == [3, 3, 2]
    assert b["mean"] == pytest.approx([1.0, 2.0, 4.0])               # (0.5 + 1.5 + 1) / 3; (1 + 3 + 2) / 3; (2 + 6) / 2
    assert b["sd"] == pytest.approx([0.5, 1.0, math.sqrt(8)])


def _replicated_screen():
    """A 2^2 design, each point on 3 packings, y = 10 + 2 X1 - X2 + the packing's offset + noise."""
    rng = np.random.default_rng(4)
    offsets = np.array([-1.0, 0.5, 0.5])
    rows = []
    for x1 in (-1, 1):
        for x2 in (-1, 1):
            for k in range(3):
                rows.append({"X1": x1, "X2": x2, "packing": k,
                             "y": 10 + 2 * x1 - x2 + offsets[k] + 0.1 * rng.standard_normal()})
    return pd.DataFrame(rows)


def test_screen_anova_against_the_packings_pure_error():
    df = _replicated_screen()
    groups = [g["y"].to_numpy() for _, g in df.groupby(["X1", "X2"])]
    ss, dof = ensemble.pure_error(groups)
    assert dof == (3 - 1) * 4
    analysis = analyse_screen(df, "y", ["X1", "X2"], error=(ss, dof))
    row = analysis.table.set_index("term").loc["X1"]
    # SS of an effect of a balanced two-level design: N * b^2 over all 12 responses; F against MS(pe).
    b = df.loc[df.X1 == 1, "y"].mean() / 2 - df.loc[df.X1 == -1, "y"].mean() / 2
    assert row["sum_sq"] == pytest.approx(12 * b**2)
    assert row["F"] == pytest.approx(12 * b**2 / (ss / dof))
    assert analysis.residual["pure_error_df"] == dof


def test_surface_pure_error_comes_from_packings_at_every_point():
    # A 3^2 grid on 2 packings: pure error df = (2 - 1) x 9, SS = sum over points of (a - b)^2 / 2.
    rng = np.random.default_rng(1)
    rows = []
    for x1 in (-1, 0, 1):
        for x2 in (-1, 0, 1):
            for k in range(2):
                rows.append({"X1": x1, "X2": x2, "y": 5 + x1 + x1 * x2 + x2**2 + rng.standard_normal()})
    df = pd.DataFrame(rows)
    model = fit_second_order(df, "y", ["X1", "X2"])
    stats = model.statistics()
    pairs = df["y"].to_numpy().reshape(9, 2)
    assert stats["pure_error_df"] == 9
    assert stats["pure_error_ss"] == pytest.approx(float(((pairs[:, 0] - pairs[:, 1]) ** 2 / 2).sum()))
    anova = model.anova(error="pure_error").set_index("term")
    lof = ensemble.lack_of_fit(model.fit.sse, model.fit.df_residual, stats["pure_error_ss"], 9)
    assert anova.loc["Lack of Fit", "F"] == pytest.approx(lof["F"])
    assert anova.loc["X1", "F"] == pytest.approx(anova.loc["X1", "mean_sq"] / (stats["pure_error_ss"] / 9))


def test_least_squares_optimum_of_two_surfaces():
    # y1 = 10 + 2 X1 and y2 = 5 + X2 (fitted exactly on a 3^2 grid); targets 11 and 4.5 at
    # sigma 1 and 0.5: J = 0 at X = (0.5, -0.5).
    from tomatodem.rsm.solve import least_squares_optimum

    grid = [(a, b) for a in (-1, 0, 1) for b in (-1, 0, 1)]
    df = pd.DataFrame({"X1": [g[0] for g in grid], "X2": [g[1] for g in grid]})
    df["y1"], df["y2"] = 10 + 2 * df["X1"], 5 + df["X2"]
    models = [fit_second_order(df, "y1", ["X1", "X2"]), fit_second_order(df, "y2", ["X1", "X2"])]
    opt = least_squares_optimum(models, [11.0, 4.5], [1.0, 0.5])
    assert opt["point"] == pytest.approx([0.5, -0.5], abs=1e-4) and opt["objective"] < 1e-8 and opt["inside"]
    # One target only: the level set X1 = 0.5 of y1, of which (0.5, 0) is nearest the centre.
    one = least_squares_optimum(models[:1], [11.0], [1.0])
    assert one["point"] == pytest.approx([0.5, 0.0], abs=1e-3)


def test_targets_from_the_peaks_file_a_curve_and_max_force(tmp_path):
    from tomatodem.campaign.targets import DEFAULT_FORCE_U_N, DEFAULT_TIME_U_S, load_targets
    from tomatodem.errors import CaseError

    from tomatodem import REFERENCE_DIR

    peaks = load_targets(REFERENCE_DIR / "measured" / "fig9_physical_peaks.csv", 2e-3)
    assert [(t.feature, t.measured, t.u) for t in peaks] == [
        ("first_peak_force_N", 20.8, DEFAULT_FORCE_U_N), ("first_peak_time_s", 2.63, DEFAULT_TIME_U_S),
        ("max_force_N", 28.9, DEFAULT_FORCE_U_N), ("max_force_time_s", 3.93, DEFAULT_TIME_U_S)]
    assert load_targets("fig9", 2e-3) == peaks
    own = tmp_path / "peaks.csv"
    own.write_text("peak,force_N,time_s,force_u_N,time_u_s\nsecond,30,4,2.5,0.2\nfirst,20,2.5,1.5,0.05\n")
    assert {t.feature: t.u for t in load_targets(own, 2e-3)} == {
        "first_peak_force_N": 1.5, "first_peak_time_s": 0.05, "max_force_N": 2.5, "max_force_time_s": 0.2}
    # A curve with a first peak of 10 N at 1 s and its largest, 20 N, at 3 s (triangles on a 2 mm/s test).
    t = np.linspace(0, 4, 801)
    f = np.interp(t, [0, 1, 1.5, 3, 4], [0, 10, 5, 20, 0])
    curve = tmp_path / "curve.csv"
    pd.DataFrame({"time_s": t, "force_N": f}).to_csv(curve, index=False)
    got = {x.feature: x.measured for x in load_targets(curve, 2e-3)}
    assert got["first_peak_force_N"] == pytest.approx(10, rel=0.02) and got["first_peak_time_s"] == pytest.approx(1, abs=0.02)
    assert got["max_force_N"] == pytest.approx(20, rel=0.02) and got["max_force_time_s"] == pytest.approx(3, abs=0.02)
    (one,) = load_targets("max-force", 2e-3)
    assert (one.feature, one.measured) == ("max_force_N", 28.9)
    with pytest.raises(CaseError, match="targets"):
        load_targets(tmp_path / "missing.csv", 2e-3)
