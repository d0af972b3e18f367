"""Screen ANOVA against statsmodels, Lenth's PSE against a hand computation, the half-normal PNG."""

import numpy as np
import pytest
import statsmodels.api as sm
from statsmodels.formula.api import ols

from tomatodem.doe.anova import analyse_screen, lenth
from tomatodem.doe.plots import half_normal_plot, half_normal_quantiles
from tomatodem.doe.screen import FractionalFactorial
from tomatodem.errors import CaseError

# Coded coefficients of the paper's screen implied by Table 3: |b| = sqrt(SS / 32).
TRUE = {"X3": np.sqrt(191.590 / 32), "X8": np.sqrt(7.315 / 32), "X21": np.sqrt(9.790 / 32)}


@pytest.fixture(scope="module")
def screen_data():
    df = FractionalFactorial.standard(21, 32).frame()
    rng = np.random.default_rng(20240611)
    y = 30.0 + sum(b * df[name] for name, b in TRUE.items()) + rng.normal(0, 0.6, len(df))
    df["force_N"] = y
    return df


def test_screen_anova_matches_statsmodels(screen_data):
    result = analyse_screen(screen_data, "force_N", threshold=0.01)
    assert result.method == "anova"
    assert result.residual["df"] == 10
    factors = [f"X{i}" for i in range(1, 22)]
    model = ols("force_N ~ " + " + ".join(factors), data=screen_data).fit()
    reference = sm.stats.anova_lm(model, typ=2)
    table = result.table.set_index("term")
    np.testing.assert_allclose(table["sum_sq"], reference.loc[factors, "sum_sq"], rtol=1e-9)
    np.testing.assert_allclose(table["F"], reference.loc[factors, "F"], rtol=1e-9)
    np.testing.assert_allclose(table["p"], reference.loc[factors, "PR(>F)"], rtol=1e-7)
    np.testing.assert_allclose(table["coefficient"], model.params[factors], rtol=1e-9)
    assert result.residual["sum_sq"] == pytest.approx(model.ssr, rel=1e-9)
    assert result.model["F"] == pytest.approx(model.fvalue, rel=1e-9)


def test_orthogonal_screen_ss_is_n_times_coefficient_squared(screen_data):
    table = analyse_screen(screen_data, "force_N").table
    np.testing.assert_allclose(table["sum_sq"], 32 * table["coefficient"] ** 2, rtol=1e-9)
    means = screen_data.groupby("X3")["force_N"].mean()
    assert table.set_index("term").loc["X3", "effect"] == pytest.approx(means[1] - means[-1], rel=1e-12)


def test_significant_factors_are_the_ones_carrying_effects(screen_data):
    result = analyse_screen(screen_data, "force_N", threshold=0.01)
    assert result.significant == ["X3", "X8", "X21"]


def test_lenth_pse_by_hand():
    # |e| = 10 8 1 1 .5 .8 .6: s0 = 1.5 * 1 = 1.5; below 3.75 the median is 0.8; PSE = 1.2.
    out = lenth(np.array([10, -8, 1, -1, 0.5, 0.8, -0.6]))
    assert out["pse"] == pytest.approx(1.2)
    assert out["df"] == pytest.approx(7 / 3)
    assert out["t"][0] == pytest.approx(10 / 1.2)
    assert out["p"][0] < 0.05 < out["p"][2]


def test_saturated_design_falls_back_to_lenth():
    d = FractionalFactorial.standard(7, 8)
    df = d.frame()
    df["y"] = 5 + 3 * df["X1"] - 2 * df["X4"] + 0.05 * df["X2"] - 0.04 * df["X3"] + 0.03 * df["X5"] + 0.02 * df["X6"] - 0.01 * df["X7"]
    result = analyse_screen(df, "y", threshold=0.05)
    assert result.method == "lenth"
    assert result.lenth["pse"] > 0 and result.lenth["sme"] > result.lenth["me"] > result.lenth["pse"]
    assert result.significant == ["X1", "X4"]


def test_bad_inputs_name_the_field(screen_data):
    with pytest.raises(CaseError) as exc:
        analyse_screen(screen_data, "nope")
    assert exc.value.field == "response"
    with pytest.raises(CaseError) as exc:
        analyse_screen(screen_data, "force_N", threshold=2)
    assert exc.value.field == "threshold"
    bad = screen_data.astype({"X1": float})
    bad.loc[0, "X1"] = 0.5
    with pytest.raises(CaseError, match="-1 and \\+1"):
        analyse_screen(bad, "force_N")


def test_half_normal_quantiles_are_increasing_positive():
    q = half_normal_quantiles(21)
    assert (np.diff(q) > 0).all() and q[0] > 0
    assert q[-1] == pytest.approx(2.2602, abs=1e-4)  # norm.ppf(0.5 + 0.5 * 20.5/21)


def test_half_normal_png_is_written_and_deterministic(screen_data, tmp_path):
    result = analyse_screen(screen_data, "force_N")
    t = result.table
    a = half_normal_plot(list(t["term"]), t["effect"], result.significant, tmp_path / "a.png")
    b = half_normal_plot(list(t["term"]), t["effect"], result.significant, tmp_path / "b.png")
    data = a.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
    assert data == b.read_bytes()


@pytest.mark.parametrize("m,t_me,t_sme", [(7, 3.76, 9.01), (15, 2.57, 5.22)])
def test_lenth_margins_match_lenths_published_multipliers(m, t_me, t_sme):
    # Lenth (1989), Technometrics 31, Table 1: ME and SME as multiples of PSE.
    out = lenth(np.linspace(0.1, 1.0, m))
    assert out["me"] / out["pse"] == pytest.approx(t_me, abs=0.01)
    assert out["sme"] / out["pse"] == pytest.approx(t_sme, abs=0.01)
