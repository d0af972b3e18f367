"""Second-order fit on the paper's Table 5, against numpy/statsmodels, and against Eq. 11 / Table 6."""

import numpy as np
import pandas as pd
import pytest
import statsmodels.api as sm
from statsmodels.formula.api import ols

from tomatodem import reference
from tomatodem.errors import CaseError
from tomatodem.rsm.fit import compare_coefficients, fit_second_order, pure_error, residual_ss

FACTORS = ["X3", "X8", "X21"]


@pytest.fixture(scope="module")
def table5():
    return reference.table("box_behnken")


@pytest.fixture(scope="module")
def model(table5):
    return fit_second_order(table5, "force_N", FACTORS)


def _design_matrix(df):
    a, b, c = (df[f].to_numpy(float) for f in FACTORS)
    return np.column_stack([np.ones(len(df)), a, b, c, a * b, a * c, b * c, a * a, b * b, c * c])


def test_coefficients_match_numpy_lstsq(table5, model):
    beta = np.linalg.lstsq(_design_matrix(table5), table5["force_N"].to_numpy(), rcond=None)[0]
    np.testing.assert_allclose(list(model.coefficients.values()), beta, atol=1e-9, rtol=0)
    assert model.terms == ("X3", "X8", "X21", "X3:X8", "X3:X21", "X8:X21", "X3^2", "X8^2", "X21^2")


def test_partial_ss_are_statsmodels_type_iii(table5, model):
    fit = ols("force_N ~ X3 + X8 + X21 + X3:X8 + X3:X21 + X8:X21 + I(X3**2) + I(X8**2) + I(X21**2)", data=table5).fit()
    ref = sm.stats.anova_lm(fit, typ=3)
    ours = model.anova("partial").set_index("term")
    names = {"X3^2": "I(X3 ** 2)", "X8^2": "I(X8 ** 2)", "X21^2": "I(X21 ** 2)"}
    for term in model.terms:
        np.testing.assert_allclose(ours.loc[term, "sum_sq"], ref.loc[names.get(term, term), "sum_sq"], atol=1e-10)
        np.testing.assert_allclose(ours.loc[term, "p"], ref.loc[names.get(term, term), "PR(>F)"], rtol=1e-6)
    assert ours.loc["Residual", "df"] == 5
    # Sequential SS differ from partial only for the (non-orthogonal) squared terms.
    seq = model.anova("sequential").set_index("term")
    np.testing.assert_allclose(seq.loc[list(model.terms[:6]), "sum_sq"], ours.loc[list(model.terms[:6]), "sum_sq"], atol=1e-10)
    assert abs(seq.loc["X3^2", "sum_sq"] - ours.loc["X3^2", "sum_sq"]) > 1e-3
    np.testing.assert_allclose(seq.loc[list(model.terms), "sum_sq"].sum(), ours.loc["Model", "sum_sq"], atol=1e-10)


def test_statistics_and_press_by_leave_one_out(table5, model):
    s = model.statistics()
    y = table5["force_N"].to_numpy()
    x = _design_matrix(table5)
    press = 0.0
    for i in range(len(y)):
        keep = np.arange(len(y)) != i
        beta = np.linalg.lstsq(x[keep], y[keep], rcond=None)[0]
        press += (y[i] - x[i] @ beta) ** 2
    assert s["press"] == pytest.approx(press, rel=1e-9)
    sst = ((y - y.mean()) ** 2).sum()
    assert s["r2"] == pytest.approx(1 - s["residual_ss"] / sst, rel=1e-12)
    assert s["adj_r2"] == pytest.approx(1 - (s["residual_ss"] / 5) / (sst / 14), rel=1e-12)
    assert s["r2"] == pytest.approx(0.98803, abs=1e-5)


def test_three_identical_centre_points_give_zero_pure_error_and_undefined_lof_f(model):
    assert pure_error(model.x, model.fit.y) == (0.0, 2)
    lof = model.anova().set_index("term").loc["Lack of Fit"]
    assert lof["df"] == 3 and np.isnan(lof["F"])
    assert "undefined" in model.lack_of_fit_note()


def test_pure_error_with_real_replicates():
    x1 = np.array([-1, -1, 0, 0, 0, 1, 1, 0.5])
    y = np.array([1.0, 1.2, 2.1, 1.9, 2.0, 3.0, 2.8, 2.6])
    ss, dof = pure_error(x1[:, None], y)
    assert dof == 4
    assert ss == pytest.approx(0.06)
    lof = fit_second_order(pd.DataFrame({"X1": x1, "y": y}), "y").anova().set_index("term").loc["Lack of Fit"]
    x = np.column_stack([np.ones(8), x1, x1**2])
    r = y - x @ np.linalg.lstsq(x, y, rcond=None)[0]
    assert lof["df"] == 1
    assert lof["F"] == pytest.approx((r @ r - 0.06) / (0.06 / 4), rel=1e-9)
    assert 0 < lof["p"] < 1


def test_eq11_does_not_reproduce_table5_as_printed(model):
    eq11 = reference.eq11()
    cmp = compare_coefficients(model, eq11, tolerance=0.005)
    assert cmp["disagreeing_terms"] == ["X8", "X21", "X8:X21", "X3^2", "X8^2", "X21^2"]
    assert cmp["residual_ss_fitted"] == pytest.approx(0.3775, abs=1e-9)
    assert cmp["residual_ss_published"] == pytest.approx(2.2975, abs=1e-9)
    assert residual_ss(eq11, model) > 6 * model.fit.sse
    # One run explains all of it: run 8 (X8 = -1, X21 = +1) at 29.1 N instead of 30.7 N.
    ex = cmp["single_run_explanation"]
    assert ex["run_index"] == 7 and ex["printed"] == 30.7
    assert ex["would_be"] == pytest.approx(29.1, abs=1e-9)


def test_table6_is_reproduced_by_17_runs_with_run8_at_29_1(table5):
    """Table 6's df (residual 7, pure error 4) need 5 centre points, Design-Expert's default."""
    df = table5.copy()
    df.loc[7, "force_N"] = 29.1
    df = pd.concat([df, df.iloc[[1, 1]]], ignore_index=True)
    m = fit_second_order(df, "force_N", FACTORS)
    eq11 = reference.eq11()
    for term, c in m.coefficients.items():
        assert c == pytest.approx(eq11[term], abs=1e-9), term
    ours = m.anova().set_index("term")
    paper = reference.table("bbd_anova").set_index("term")
    for term in paper.index:
        assert ours.loc[term, "df"] == paper.loc[term, "df"], term
        assert ours.loc[term, "sum_sq"] == pytest.approx(paper.loc[term, "sum_sq_N2"], abs=1.1e-3), term
        if np.isfinite(paper.loc[term, "F"]):
            assert ours.loc[term, "F"] == pytest.approx(paper.loc[term, "F"], rel=1.5e-3, abs=1e-3), term
            printed = float(paper.loc[term, "p_reported"])
            if printed == 0.0001:  # Design-Expert's "< 0.0001"
                assert ours.loc[term, "p"] < 1e-4, term
            else:
                assert ours.loc[term, "p"] == pytest.approx(printed, abs=6e-3), term
    assert m.statistics()["r2"] == pytest.approx(reference.value("bbd.r_squared"), abs=5e-4)


def test_bad_input_names_the_field(table5):
    with pytest.raises(CaseError) as exc:
        fit_second_order(table5, "force_N", ["X3", "X9"])
    assert exc.value.field == "factors"
    with pytest.raises(CaseError) as exc:
        fit_second_order(table5.head(8), "force_N", FACTORS)  # fewer runs than terms
    assert exc.value.field == "factors"
    bad = table5.astype({"force_N": object})
    bad.loc[0, "force_N"] = "1e3; shell"
    with pytest.raises(CaseError) as exc:
        fit_second_order(bad, "force_N", FACTORS)
    assert exc.value.field == "response"
