"""The pure steps of the campaign against hand computations."""

import pytest

from tomatodem.campaign.steps import (CONFIRMATION_REACH, MIN_FRACTION_OF_CENTRE, ascent_step, bracket,
                                      bracketing_step, centre_replicate_index, coded_floor, confirmation_step,
                                      response_surface_design, screen_design, validation_table)
from tomatodem.case import load_case
from tomatodem.errors import CaseError


def test_bracket_is_the_closest_point_and_its_neighbours():
    # The paper's Table 4: trial 2 (29.8 N) is closest to 28.9 N, trials 1 and 3 bound it.
    b = bracket([27.4, 29.8, 32.3, 33.9, 36.2, 38.5], 28.9)
    assert (b["closest"], b["low"], b["high"], b["reached"]) == (1, 0, 2, True)


def test_bracket_at_the_end_of_a_path_that_never_reaches():
    b = bracket([1.0, 2.0, 3.0], 10.0)
    assert (b["closest"], b["low"], b["high"], b["reached"]) == (2, 1, 2, False)


def test_ascent_step_is_the_papers_unit_when_the_target_is_near():
    assert ascent_step({"X3": 2.45, "X8": 0.48}, 27.4, 28.9, 6, 0.2) == 1.0


def test_ascent_step_grows_to_reach_a_far_target_halfway():
    coef = {"X3": 0.2, "X21": 0.1}
    step = ascent_step(coef, 1.0, 29.0, 6, 0.2)
    # The plane's response per coded unit of X3 along the path is (0.2^2 + 0.1^2) / 0.2.
    per_unit = (0.04 + 0.01) / 0.2
    assert 1.0 + per_unit * step * 2.5 == pytest.approx(29.0)


def test_ascent_step_keeps_falling_factors_positive():
    coef = {"X3": 1.0, "X8": -0.5}
    step = ascent_step(coef, 0.0, 1e6, 6, 0.2)
    # X8 moves by -0.5 * step per point: after 5 points it sits at the floor.
    x8_last = -0.5 * step * 5
    assert 1 + 0.2 * x8_last == pytest.approx(MIN_FRACTION_OF_CENTRE)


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


def test_validation_errors_in_percent():
    table = validation_table({"m": {"first_peak_force_N": 10.4, "first_peak_time_s": 2.63,
                                    "max_force_N": 28.9 * 1.1, "max_force_time_s": 3.93}},
                             {"first_force_N": 20.8, "first_time_s": 2.63, "second_force_N": 28.9,
                              "second_time_s": 3.93})
    row = table.iloc[0]
    assert row["first_force_N_error_pct"] == pytest.approx(50.0)
    assert row["second_force_N_error_pct"] == pytest.approx(10.0)
    assert row["second_time_s_error_pct"] == pytest.approx(0.0)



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
