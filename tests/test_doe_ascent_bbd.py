"""Steepest ascent (the paper's Table 4) and Box-Behnken designs (Table 5's structure)."""

import numpy as np
import pytest

from tomatodem import reference
from tomatodem.doe.ascent import ascent_path
from tomatodem.doe.bbd import box_behnken
from tomatodem.doe.levels import bounded_to_natural, natural_column_name, natural_to_bounded
from tomatodem.errors import CaseError

FACTORS = ["X3", "X8", "X21"]
# Coded screen coefficients implied by Table 3 (|b| = sqrt(SS / 32)); signs: force rises with each.
COEF = {"X3": np.sqrt(191.590 / 32), "X8": np.sqrt(7.315 / 32), "X21": np.sqrt(9.790 / 32)}


@pytest.fixture(scope="module")
def centres():
    c = reference.factor_centres()
    return {f: c[f] for f in FACTORS}


def test_explicit_natural_steps_reproduce_table4(centres):
    steps = {f: reference.scalars()["ascent"]["step"][f.lower()]["value"] for f in FACTORS}
    path = ascent_path(COEF, centres, points=6, natural_steps=steps)
    table4 = reference.table("ascent")
    for col in ("x3_N_m3", "x8_N_m3", "x21_m"):
        np.testing.assert_allclose(path[col], table4[col], rtol=1e-12)
    np.testing.assert_allclose(path.attrs["coded_step"]["X21"], 0.05e-4 / (0.2 * 3.25e-4))


def test_proportional_path_follows_the_gradient(centres):
    path = ascent_path(COEF, centres, points=6, key="X3", key_step=1.0)
    coded = path[FACTORS].to_numpy()
    b = np.array(list(COEF.values()))
    for row in coded[1:]:
        np.testing.assert_allclose(np.cross(row, b), 0, atol=1e-12)  # parallel to b
    np.testing.assert_allclose(coded[:, 0], np.arange(6))
    # Table 4 steps X8 by a full coded unit; the gradient asks for b8 / b3 = 0.195 only.
    assert coded[1, 1] == pytest.approx(COEF["X8"] / COEF["X3"]) and coded[1, 1] < 0.2


def test_natural_key_step_and_descent(centres):
    up = ascent_path(COEF, centres, key="X3", key_step_natural=0.4e8)
    down = ascent_path(COEF, centres, key="X3", key_step_natural=0.4e8, descent=True)
    np.testing.assert_allclose(up["x3_N_m3"].diff().dropna(), 0.4e8)
    np.testing.assert_allclose(down[FACTORS].to_numpy(), -up[FACTORS].to_numpy())


@pytest.mark.parametrize("kwargs,field", [
    (dict(points=1), "points"),
    (dict(key="X9"), "key"),
    (dict(key_step=-1.0), "step"),
    (dict(natural_steps={"X3": 1.0}), "step"),
    (dict(half_range=0.0), "half_range"),
])
def test_ascent_bad_input(centres, kwargs, field):
    with pytest.raises(CaseError) as exc:
        ascent_path(COEF, centres, **kwargs)
    assert exc.value.field == field


def test_ascent_refuses_non_finite_coefficient(centres):
    with pytest.raises(CaseError) as exc:
        ascent_path({**COEF, "X8": float("nan")}, centres)
    assert exc.value.field == "coef.X8"


@pytest.fixture(scope="module")
def bounds():
    b = reference.bbd_bounds()
    return [b[f][0] for f in FACTORS], [b[f][1] for f in FACTORS]


def test_bbd_has_table5s_runs_and_natural_levels(bounds):
    df = box_behnken(FACTORS, *bounds, centre_points=3, seed=1)
    assert len(df) == 15
    table5 = reference.table("box_behnken")
    assert sorted(map(tuple, df[FACTORS].to_numpy())) == sorted(map(tuple, table5[FACTORS].to_numpy()))
    assert sorted(df["std_order"]) == list(range(1, 16))
    for f, lo, hi in zip(FACTORS, *bounds):
        nat = df[natural_column_name(f)]
        np.testing.assert_allclose(nat[df[f] == -1], lo)
        np.testing.assert_allclose(nat[df[f] == 1], hi)
    centre = (df[FACTORS] == 0).all(axis=1)
    np.testing.assert_allclose(df.loc[centre, "x3_N_m3"], 2.4e8)
    np.testing.assert_allclose(df.loc[centre, "x8_N_m3"], 1.56e8)
    np.testing.assert_allclose(df.loc[centre, "x21_m"], 3.30e-4)


def test_bbd_order_is_seeded(bounds):
    a = box_behnken(FACTORS, *bounds, seed=3)
    b = box_behnken(FACTORS, *bounds, seed=3)
    c = box_behnken(FACTORS, *bounds, seed=4)
    assert a.equals(b)
    assert not a["std_order"].equals(c["std_order"])
    # Sorting by standard order gives pydoe's standard design back, whatever the seed.
    assert a.sort_values("std_order")[FACTORS].reset_index(drop=True).equals(
        c.sort_values("std_order")[FACTORS].reset_index(drop=True))


def test_bounded_mapping_round_trips_the_paper_optimum():
    b = reference.bbd_bounds()
    bnds = [b[f] for f in FACTORS]
    opt = np.array([reference.optimum()[f] for f in FACTORS])
    coded = natural_to_bounded(opt, bnds)
    np.testing.assert_allclose(coded, [-0.875, 0.6 / 2.6, -0.8], atol=1e-9)
    np.testing.assert_allclose(bounded_to_natural(coded, bnds), opt, rtol=1e-12)


@pytest.mark.parametrize("args,field", [
    ((["X3", "X8"], [0, 0], [1, 1]), "factors"),
    ((FACTORS, [0, 0, 1], [1, 1, 1]), "low.X21"),
    ((FACTORS, [0, 0, float("inf")], [1, 1, 1]), "low.X21"),
    ((FACTORS, [0, 0], [1, 1, 1]), "low"),
])
def test_bbd_bad_input(args, field):
    with pytest.raises(CaseError) as exc:
        box_behnken(*args)
    assert exc.value.field == field


def test_natural_column_names_carry_units():
    assert natural_column_name("X3") == "x3_N_m3"
    assert natural_column_name("X13") == "x13_Pa"
    assert natural_column_name("X21") == "x21_m"
    assert natural_column_name("speed") == "speed_natural"
