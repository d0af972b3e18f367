"""The transcribed paper data: loaders, units, and the paper's internal consistency."""

import math

import numpy as np
import pytest
from scipy import stats

from tomatodem import reference


def test_every_table_loads_with_a_source_for_every_row():
    for name in reference.TABLES:
        df = reference.table(name)
        assert len(df) > 0, name
        assert df["source"].notna().all(), name


def test_unknown_table_is_refused_by_name():
    with pytest.raises(ValueError, match="unknown table"):
        reference.table("table99")


def test_scalars_have_value_unit_source():
    def leaves(node, prefix=""):
        for key, sub in node.items():
            if isinstance(sub, dict) and "value" in sub:
                yield prefix + key, sub
            else:
                yield from leaves(sub, prefix + key + ".")

    found = dict(leaves(reference.scalars()))
    assert len(found) > 30
    for key, leaf in found.items():
        assert set(leaf) == {"value", "unit", "source"}, key
        assert math.isfinite(leaf["value"]), key


def test_youngs_modulus_is_eq1_of_g_and_nu():
    g = reference.value("intrinsic.shear_modulus")
    nu = reference.value("intrinsic.poisson_ratio")
    assert reference.value("intrinsic.youngs_modulus") == pytest.approx(2 * g * (1 + nu), rel=1e-12)


def test_table1_has_21_factors_in_the_papers_layout():
    df = reference.table("factors")
    assert list(df["code"]) == [f"X{i}" for i in range(1, 22)]
    pairs = ["pith_pith", "pith_xylem", "xylem_xylem", "xylem_epidermis", "epidermis_epidermis"]
    for block, quantity in enumerate(["kn", "ks", "sigma_max", "tau_max"]):
        rows = df.iloc[5 * block: 5 * block + 5]
        assert list(rows["quantity"]) == [quantity] * 5
        assert list(rows["layer_pair"]) == pairs
    centres = reference.factor_centres()
    assert centres["X3"] == 2.0e8 and centres["X8"] == 1.3e8 and centres["X21"] == 3.25e-4


def test_ascent_trials_are_equal_steps_and_bbd_bounds_are_trials_1_and_3():
    df = reference.table("ascent")
    steps = reference.scalars()["ascent"]["step"]
    for col, key in [("x3_N_m3", "x3"), ("x8_N_m3", "x8"), ("x21_m", "x21")]:
        np.testing.assert_allclose(np.diff(df[col]), steps[key]["value"], rtol=1e-9)
    bounds = reference.bbd_bounds()
    assert bounds["X3"] == (df["x3_N_m3"][0], df["x3_N_m3"][2])
    assert bounds["X8"] == (df["x8_N_m3"][0], df["x8_N_m3"][2])
    assert bounds["X21"] == (df["x21_m"][0], df["x21_m"][2])


def test_table3_rows_imply_one_residual_mean_square_on_10_df():
    df = reference.table("screen_anova").set_index("term")
    implied = df["mean_sq_N2"] / df["F"]
    np.testing.assert_allclose(implied, implied.mean(), rtol=2e-3)
    np.testing.assert_allclose(df.loc["Model", "sum_sq_N2"] / 21, df.loc["Model", "mean_sq_N2"], rtol=1e-4)
    # 32 runs - 21 effects - intercept = 10 residual df; X8's F then gives p = 0.0012, which the
    # paper prints as "< 0.001" (README note 3).
    p_x8 = stats.f.sf(df.loc["X8", "F"], 1, 10)
    assert 0.001 < p_x8 < 0.0013
    for term in ("Model", "X3", "X21"):
        dfn = df.loc[term, "df"]
        assert stats.f.sf(df.loc[term, "F"], dfn, 10) < 0.001


def test_table6_ms_column_is_really_sums_of_squares():
    df = reference.table("bbd_anova").set_index("term")
    ms_residual = df.loc["Residual", "sum_sq_N2"] / df.loc["Residual", "df"]
    model_ms = df.loc["Model", "sum_sq_N2"] / df.loc["Model", "df"]
    assert model_ms / ms_residual == pytest.approx(df.loc["Model", "F"], rel=2e-3)
    # Read as a mean square the model row would give F = 476, not the printed 52.88.
    assert df.loc["Model", "sum_sq_N2"] / ms_residual > 400


def test_table5_is_a_three_factor_box_behnken_with_three_centre_points():
    df = reference.table("box_behnken")
    coded = df[["X3", "X8", "X21"]].to_numpy()
    centre = (coded == 0).all(axis=1)
    assert centre.sum() == 3
    edges = coded[~centre]
    assert len(edges) == 12
    assert ((edges != 0).sum(axis=1) == 2).all()
    assert len({tuple(r) for r in edges}) == 12


def test_eq11_and_table6_agree_with_each_other():
    # For a 3-factor BBD with 3 centre points: SS of a linear term = 8 b^2, of an interaction 4 b^2.
    eq = reference.eq11()
    anova = reference.table("bbd_anova").set_index("term")
    for term in ("X3", "X8", "X21"):
        assert 8 * eq[term] ** 2 == pytest.approx(anova.loc[term, "sum_sq_N2"], abs=6e-4)
    for term in ("X3:X8", "X3:X21", "X8:X21"):
        assert 4 * eq[term] ** 2 == pytest.approx(anova.loc[term, "sum_sq_N2"], abs=6e-4)


def test_fig9_peaks_and_measured_force():
    df = reference.table("peaks").set_index(["model", "peak"])
    assert df.loc[("physical", "second"), "force_N"] == reference.value("test.measured_shear_force")
    assert df.loc[("optimised", "first"), "time_s"] == 2.77
    assert (df.xs("first", level="peak")["time_s"] < df.xs("second", level="peak")["time_s"]).all()


def test_optimum_lies_inside_the_bbd_region():
    bounds = reference.bbd_bounds()
    for name, x in reference.optimum().items():
        low, high = bounds[name]
        assert low <= x <= high, name
