"""The pure steps of the campaign against hand computations."""

import pytest

from tomatodem.campaign.steps import (CONFIRMATION_REACH, MIN_FRACTION_OF_CENTRE, between_bounds, bracket,
                                      bracketing_step, centre_replicate_index, clamp_to_valid, coded_floor,
                                      coded_level, confirmation_step, extra_mids, factor_scale, natural_level,
                                      optimised_meta, path_step, region_bounds, response_surface_design,
                                      scales_note, screen_design, validation_features, within_bounds)
from tomatodem.campaign.targets import load_targets
from tomatodem.case import load_case
from tomatodem.case.factors import Factor, factor
from tomatodem.errors import CaseError


def test_bracket_is_the_least_objective_and_its_neighbours():
    # The paper's Table 4 as an objective ((F - 28.9) / 1)^2: trial 2 (29.8 N) is least, trials 1 and 3 bound it.
    b = bracket([(f - 28.9) ** 2 for f in [27.4, 29.8, 32.3, 33.9, 36.2, 38.5]])
    assert (b["closest"], b["low"], b["high"], b["reached"]) == (1, 0, 2, True)


def test_bracket_at_the_end_of_a_path_that_never_reaches():
    b = bracket([(f - 10.0) ** 2 for f in [1.0, 2.0, 3.0]])
    assert (b["closest"], b["low"], b["high"], b["reached"]) == (2, 1, 2, False)


def test_path_step_is_the_papers_unit_when_the_minimum_is_near():
    assert path_step(1.5, [1.0, 0.2], [True, True], 6, 0.2) == 1.0


def test_path_step_grows_to_reach_a_far_minimum_halfway():
    # The objective's minimum 10 key units away on a 6-point path: halfway is 2.5 steps.
    assert path_step(10.0, [1.0, 0.5], [True, True], 6, 0.2) == pytest.approx(4.0)


def test_path_step_keeps_falling_paper_factors_positive_and_ignores_extras():
    step = path_step(1e6, [1.0, -0.5], [True, True], 6, 0.2)
    # The falling factor moves by -0.5 * step per point: after 5 points it sits at the floor.
    assert 1 + 0.2 * (-0.5 * step * 5) == pytest.approx(MIN_FRACTION_OF_CENTRE)
    # An extra factor falling is clamped to its valid range instead, so it does not cap the step.
    assert path_step(100.0, [1.0, -0.5], [True, False], 6, 0.2) == pytest.approx(40.0)


def test_extra_factors_have_their_own_ranges_and_are_clamped_to_valid_ones():
    case = load_case("paper-enhanced")
    assert factor_scale(case, "x23", 0.2) == pytest.approx((1.5, 0.25))          # contact radius factor 1.25..1.75
    assert factor_scale(case, "x3", 0.2) == pytest.approx((2.0e8, 0.4e8))        # +-20 % of Table 1's 2e8
    assert extra_mids(["x3", "x24"]) == {"effects.void_pith.void_radius_m": 5e-4}
    clamped = clamp_to_valid({"bonds.contact_radius_factor": 2.4, "effects.void_pith.void_radius_m": -1e-4}, ["x23", "x24"])
    assert clamped == {"bonds.contact_radius_factor": 1.95, "effects.void_pith.void_radius_m": 0.0}


# The contact modulus x22 on its log scale, 3.4e6..3.4e7 Pa, by hand: log10 3.4e6 = 6.531479,
# log10 3.4e7 = 7.53148, so the middle is 7.03148 (10 ** 7.03148 = sqrt(3.4e6 x 3.4e7) = 1.07517e7 Pa)
# and the half-width 0.5 decade: X = 0.5 is 10 ** 7.28148 = 1.91196e7 Pa; 2.2e7 Pa is
# X = (log10 2.2e7 - 7.03148) / 0.5 = (7.34242 - 7.03148) / 0.5 = 0.62188.
def test_log_factor_coded_and_natural_levels_by_hand():
    case = load_case("paper-enhanced")
    assert factor("x22").scale == "log" and factor("x23").scale == "linear"
    mid, half = factor_scale(case, "x22", 0.2)
    assert (mid, half) == pytest.approx((7.03148, 0.5), abs=1e-5)
    levels = [natural_level(case, "x22", x, 0.2) for x in (-1, 0, 0.5, 1)]
    assert levels == pytest.approx([3.4e6, 1.07517e7, 1.91196e7, 3.4e7], rel=1e-5)
    assert coded_level(case, "x22", 2.2e7, 0.2) == pytest.approx(0.62188, abs=1e-5)
    assert coded_level(case, "x22", natural_level(case, "x22", -0.3, 0.2), 0.2) == pytest.approx(-0.3)
    assert extra_mids(["x22"]) == {"material.shear_modulus_Pa": pytest.approx(1.07517e7, rel=1e-5)}
    # The screen runs the range's ends; the linear factors keep their arithmetic middle.
    _, df = screen_design(case, ["x21", "x22", "x23", "x24"], 8, 0.2)
    assert sorted(set(df["X22_natural"])) == pytest.approx([3.4e6, 3.4e7])
    note = scales_note(["x3", "x22", "x23"])
    assert set(note) == {"X22", "X23"} and note["X22"].startswith("log: X = (log10 material.shear_modulus_Pa")


def test_log_factor_between_surface_bounds_is_a_geometric_spacing():
    # A region 1e6..1e8 Pa on x22 and 1.0..1.5 on x23: X = -1, 0, 1 give 1e6, 1e7, 1e8 and 1.0, 1.25, 1.5.
    bounds = [(1e6, 1e8), (1.0, 1.5)]
    nat = between_bounds(["x22", "x23"], [[-1, -1], [0, 0], [1, 1], [0.5, 0.5]], bounds)
    assert nat[:, 0] == pytest.approx([1e6, 1e7, 1e8, 10 ** 7.5])
    assert nat[:, 1] == pytest.approx([1.0, 1.25, 1.5, 1.375])
    assert within_bounds(["x22", "x23"], [10 ** 7.5, 1.375], bounds) == pytest.approx([0.5, 0.5])
    df = response_surface_design(["X22", "X23", "X24"], [1e6, 1.0, 0.0], [1e8, 1.5, 1e-3], centre_points=1, seed=1)
    assert sorted(set(df["X22_natural"].round(-3))) == pytest.approx([1e6, 1e7, 1e8])
    # The path held at its bound widens by one coded unit on the design axis: a decade for x22 from 1e7.
    import pandas as pd
    path = pd.DataFrame({"X22_natural": [1e7, 1e7]})
    assert region_bounds(path, {"low": 0, "high": 1}, ["X22"], {"X22": 1.0})["X22"] == pytest.approx((1e6, 1e8))


def test_a_log_factor_refuses_what_its_scale_cannot_hold():
    with pytest.raises(ValueError, match="positive"):
        Factor("x99", "material.shear_modulus_Pa", "G", "Pa", low=0.0, high=1.0, valid=(0.0, 1.0), scale="log")
    with pytest.raises(ValueError, match="scale"):
        Factor("x99", "material.shear_modulus_Pa", "G", "Pa", low=1.0, high=2.0, scale="ln")
    with pytest.raises(CaseError) as err:
        factor("x22").to_design(-5.0)
    assert err.value.field == "material.shear_modulus_Pa"
    # Steps stay in the valid range whatever the scale.
    assert clamp_to_valid({"material.shear_modulus_Pa": 1.0}, ["x22"]) == {"material.shear_modulus_Pa": 1e3}


def test_optimised_meta_says_what_it_was_calibrated_to_and_how():
    targets = load_targets("fig9", 0.002)
    meta = optimised_meta("paper-enhanced-calibrated", "fig9", targets, 3, "liggghts", "quick", "ascent point 2")
    assert meta["meta.name"] == "paper-enhanced-calibrated-fig9"
    text = meta["meta.description"]
    for t in targets:
        assert f"{t.feature} {t.measured:g} {t.unit}" in text
    assert "ascent point 2" in text and "3 packings" in text and len(text) <= 200
    case = load_case("paper-enhanced-calibrated").with_values(meta)   # the schema takes both
    assert case.get("meta.name") == meta["meta.name"] and "28.9 N" not in text.split("max_force_N")[0]
    long = optimised_meta("x" * 80, "/tmp/My Peaks.csv", targets * 3, 3, "liggghts", "quick", "the surface's optimum")
    assert long["meta.name"] == ("x" * 80 + "-my-peaks")[:64] and len(long["meta.description"]) == 200


def test_screen_design_natural_levels_are_plus_minus_twenty_percent():
    case = load_case("paper-enhanced")
    design, df = screen_design(case, ["x3", "x8", "x21"], 4, 0.2)
    assert set(df["x3_N_m3"].round(-3)) == {1.6e8, 2.4e8}
    assert design.n_runs == 4


def test_two_factor_surface_design_is_the_3x3_grid_plus_centres():
    df = response_surface_design(["X3", "X21"], [1.0, 10.0], [3.0, 30.0], centre_points=3, seed=1)
    assert len(df) == 9 + 2
    assert sorted(set(df["X3_natural"] if "X3_natural" in df else df["x3_N_m3"])) == [1.0, 2.0, 3.0]
    idx = centre_replicate_index(df, ["X3", "X21"])
    assert sorted(idx[idx >= 0]) == [0, 1, 2]


def test_validation_features_are_mean_sd_n_and_the_error_of_the_mean():
    out = validation_features({"max_force_N": [27.0, 31.0, float("nan")], "first_peak_time_s": [2.63]},
                              {"max_force_N": 28.9, "first_peak_time_s": 2.63})
    m = out["max_force_N"]
    assert (m["measured"], m["mean"], m["n"]) == (28.9, 29.0, 2)
    assert m["sd"] == pytest.approx(8 ** 0.5) and m["error_pct"] == pytest.approx(100 * 0.1 / 28.9)
    assert out["first_peak_time_s"]["error_pct"] == 0.0 and out["first_peak_time_s"]["n"] == 1


def test_confirmation_step_is_newton_along_the_gradient_and_stays_near_the_region():
    # A plane F = 20 + 4a + 3b measured 2 N low at the origin: the step meets the target on it.
    nxt = confirmation_step([0.0, 0.0], [4.0, 3.0], 26.9, 28.9)
    assert 20 + 4 * nxt[0] + 3 * nxt[1] == pytest.approx(20 + 2.0)
    assert nxt == pytest.approx([2.0 * 4 / 25, 2.0 * 3 / 25])
    far = confirmation_step([0.0, 0.0], [0.01, 0.0], 0.0, 28.9)
    assert far[0] == CONFIRMATION_REACH


def test_confirmation_step_keeps_each_factor_above_a_tenth_of_its_centre():
    # A bond radius on a region [0.5, 3] x 1e-4 m around a 2.5e-4 m centre: a tenth of it, 2.5e-5 m,
    # is coded -1.2; a step that wants 1.5 units below the region stops there.
    lowest = coded_floor([2.5e-4, 1e8], [(0.5e-4, 3e-4), (0.5e8, 1.5e8)])
    assert lowest == pytest.approx([(2.5e-5 - 1.75e-4) / 1.25e-4, (1e7 - 1e8) / 5e7])
    nxt = confirmation_step([0.0, 0.0], [1.0, 0.0], 40.0, 28.9, lowest)
    assert nxt[0] == pytest.approx(lowest[0]) and nxt[0] > -CONFIRMATION_REACH
    assert (0.5e-4 + 3e-4) / 2 + nxt[0] * 1.25e-4 == pytest.approx(2.5e-5)


def test_bracketing_step_interpolates_between_the_closest_runs_on_either_side():
    assert bracketing_step([[0.0, 0.0], [1.0, 2.0]], [26.0, 27.0], 28.9) is None    # both below
    # Runs at 25 (far below), 26.9 (closest below) and 30.9 (the only one above): half-way from the
    # 26.9 N run to the 30.9 N run.
    nxt = bracketing_step([[-1.0, 0.0], [0.0, 0.0], [1.0, 2.0]], [25.0, 26.9, 30.9], 28.9)
    assert nxt == pytest.approx([0.5, 1.0])


def test_confirmation_refuses_a_flat_surface():
    with pytest.raises(CaseError, match="confirmation"):
        confirmation_step([0.0], [0.0], 1.0, 28.9)


def test_the_reports_verdict_per_fig9_number_and_the_packings_its_scatter_needs():
    from tomatodem.campaign.report import _verdict_lines, packings_for_se

    # (2.5 / (0.02 x 20.8))^2 = 6.0096^2 = 36.1 -> 37 packings; (0.11 / (0.02 x 2.63))^2 = 4.37 -> 5.
    assert packings_for_se(2.5, 20.8) == 37 and packings_for_se(0.11, 2.63) == 5
    assert packings_for_se(float("nan"), 20.8) is None
    feats = {"first_peak_force_N": dict(measured=20.8, mean=25.31, sd=2.5, n=5, error_pct=21.7),
             "first_peak_time_s": dict(measured=2.63, mean=2.60, sd=0.11, n=5, error_pct=1.14),
             "max_force_N": dict(measured=28.9, mean=29.0, sd=0.5, n=5, error_pct=0.35),
             "max_force_time_s": dict(measured=3.93, mean=1.936, sd=0.11, n=5, error_pct=50.7)}
    text = "\n".join(_verdict_lines(feats))
    assert "first_peak_force_N: **not met**: the mean misses by 21.7 %" in text and "(37 packings" in text
    # se = 0.11 / sqrt(5) = 0.0492 s = 1.87 % of 2.63 s: met; 0.5 / sqrt(5) = 0.224 N = 0.77 %: met.
    assert "first_peak_time_s: **met**" in text and "max_force_N: **met**" in text
    assert "max_force_time_s: **not met**: the mean misses by 50.7 % (> 5 %)\n" in text + "\n"
