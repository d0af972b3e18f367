"""Solving the fitted Table 5 model for the measured 28.9 N, and what that says about the paper's optimum."""

import numpy as np
import pandas as pd
import pytest

from tomatodem import reference
from tomatodem.errors import CaseError
from tomatodem.rsm.fit import fit_second_order
from tomatodem.rsm.solve import distance_to_level_set, level_set_samples, response_range, solve_target

FACTORS = ["X3", "X8", "X21"]
TARGET = 28.9


@pytest.fixture(scope="module")
def model():
    return fit_second_order(reference.table("box_behnken"), "force_N", FACTORS)


@pytest.fixture(scope="module")
def paper_optimum_coded():
    bounds, opt = reference.bbd_bounds(), reference.optimum()
    return np.array([(opt[f] - (lo + hi) / 2) / ((hi - lo) / 2) for f, (lo, hi) in ((f, bounds[f]) for f in FACTORS)])


@pytest.fixture(scope="module")
def solution(model):
    return solve_target(model, TARGET)


def test_range_over_the_cube_matches_a_dense_grid(model):
    r = response_range(model)
    g = np.linspace(-1, 1, 61)
    pts = np.array(np.meshgrid(g, g, g, indexing="ij")).reshape(3, -1).T
    vals = model.predict(pts)
    assert r["min"] <= vals.min() + 1e-12 and r["max"] >= vals.max() - 1e-12
    assert r["min"] == pytest.approx(vals.min(), abs=5e-3)
    assert r["max"] == pytest.approx(vals.max(), abs=5e-3)


def test_nearest_centre_solution_is_on_the_target_and_nearest(model, solution):
    assert solution["reachable"]
    x = solution["nearest_centre"]
    assert model.predict(x)[0] == pytest.approx(TARGET, abs=1e-8)
    # No sampled solution is closer to the centre.
    samples = level_set_samples(model, TARGET, n=20000, seed=7)
    assert np.sqrt((samples**2).sum(axis=1)).min() >= solution["nearest_centre_distance"] - 1e-6
    # X3 dominates (b = 1.9), so the nearest solution mostly lowers X3.
    assert -0.5 < x[0] < -0.4 and abs(x[1]) < 0.1 and abs(x[2]) < 0.2


def test_extent_of_the_solution_set(model, solution):
    ext = solution["extent"]
    assert ext["X8"] == pytest.approx((-1.0, 1.0), abs=1e-9) and ext["X21"] == pytest.approx((-1.0, 1.0), abs=1e-9)
    lo, hi = ext["X3"]
    assert -0.9 < lo < -0.85 and -0.25 < hi < -0.2
    samples = solution["samples"]
    assert samples[:, 0].min() >= lo - 1e-9 and samples[:, 0].max() <= hi + 1e-9


def test_paper_optimum_is_not_on_the_28_9_level_set(model, paper_optimum_coded):
    """The published optimum predicts ~27.9 N on Table 5's fit and ~28.1 N on Eq. 11, not 28.9 N."""
    np.testing.assert_allclose(paper_optimum_coded, [-0.875, 0.6 / 2.6, -0.8], atol=1e-9)
    d = distance_to_level_set(model, TARGET, paper_optimum_coded)
    assert d["prediction_at_point"] == pytest.approx(27.93, abs=0.01)
    assert model.predict(d["nearest_solution"])[0] == pytest.approx(TARGET, abs=1e-8)
    assert 0.5 < d["distance"] < 0.65
    eq11 = reference.eq11()
    a, b, c = paper_optimum_coded
    eq11_value = (eq11["Intercept"] + eq11["X3"] * a + eq11["X8"] * b + eq11["X21"] * c + eq11["X3:X8"] * a * b
                  + eq11["X3:X21"] * a * c + eq11["X8:X21"] * b * c + eq11["X3^2"] * a * a + eq11["X8^2"] * b * b
                  + eq11["X21^2"] * c * c)
    assert eq11_value == pytest.approx(28.08, abs=0.01)
    # Its x3 (2.05e8) is at the low end of the solution set's x3 extent (2.05e8 .. 2.31e8).
    lo_x3 = 2.4e8 + 0.4e8 * solve_target(model, TARGET)["extent"]["X3"][0]
    assert lo_x3 == pytest.approx(2.05e8, rel=0.01)


def test_unreachable_target_is_said_so(model):
    r = solve_target(model, 40.0)
    assert not r["reachable"]
    assert "not reachable" in r["message"]
    assert r["closest_value"] == pytest.approx(r["range_max"])
    assert model.predict(r["closest_point"])[0] == pytest.approx(r["range_max"])


def test_solve_is_deterministic(model):
    a, b = solve_target(model, TARGET), solve_target(model, TARGET)
    np.testing.assert_array_equal(a["nearest_centre"], b["nearest_centre"])
    np.testing.assert_array_equal(a["samples"], b["samples"])


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), "28.9"])
def test_non_finite_target_is_refused(model, bad):
    with pytest.raises(CaseError) as exc:
        solve_target(model, bad)
    assert exc.value.field == "target"


def test_one_factor_solution_is_the_root_of_the_quadratic():
    x1 = np.array([-1.0, 0.0, 1.0, 0.0])
    df = pd.DataFrame({"X1": x1, "y": 1 + 2 * x1 + x1**2})
    m = fit_second_order(df, "y")
    r = solve_target(m, 2.0)
    assert r["nearest_centre"][0] == pytest.approx(np.sqrt(2) - 1, abs=1e-8)  # x^2 + 2x - 1 = 0


def test_eq11_model_solved_for_28_9_also_misses_the_paper_optimum(paper_optimum_coded):
    """Eq. 11 is the fit of Table 5 with run 8 at 29.1 N (test_rsm_fit); solve that model too."""
    df = reference.table("box_behnken").copy()
    df.loc[7, "force_N"] = 29.1
    m = fit_second_order(df, "force_N", FACTORS)
    r = solve_target(m, TARGET)
    np.testing.assert_allclose(r["nearest_centre"], [-0.512, -0.032, -0.102], atol=1e-3)
    d = distance_to_level_set(m, TARGET, paper_optimum_coded)
    assert d["prediction_at_point"] == pytest.approx(28.08, abs=0.01)
    assert d["distance"] == pytest.approx(0.549, abs=2e-3)


def test_natural_factor_columns_are_refused_for_solving():
    df = reference.table("box_behnken").copy()
    df["X3"] = 2.4e8 + 0.4e8 * df["X3"]
    m = fit_second_order(df, "force_N", FACTORS)
    with pytest.raises(CaseError) as exc:
        solve_target(m, TARGET)
    assert exc.value.field == "factors"
