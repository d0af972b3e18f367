"""Derringer-Suich desirability: the ramps by hand, the geometric mean, the optimiser."""

import numpy as np
import pandas as pd
import pytest

from tomatodem.errors import CaseError
from tomatodem.rsm.desirability import Goal, optimise, overall
from tomatodem.rsm.fit import fit_second_order


def test_ramps_by_hand():
    up = Goal("a", "max", low=10, high=20)
    np.testing.assert_allclose(up.d([5, 10, 15, 20, 25]), [0, 0, 0.5, 1, 1])
    down = Goal("a", "min", low=10, high=20, s=2)
    np.testing.assert_allclose(down.d([10, 15, 20]), [1, 0.25, 0])
    tgt = Goal("a", "target", low=20, high=30, target=28.9, s=1, t=1)
    np.testing.assert_allclose(tgt.d([20, 28.9, 29.45, 30, 31]), [0, 1, 0.5, 0, 0])


def test_overall_is_weighted_geometric_mean_and_zero_if_any_zero():
    g = [Goal("a", "max", 0, 1), Goal("b", "max", 0, 1, weight=3)]
    d = overall(g, {"a": np.array([0.25, 0.0]), "b": np.array([0.5, 1.0])})
    assert d[0] == pytest.approx((0.25 * 0.5**3) ** (1 / 4))
    assert d[1] == 0.0


def test_optimiser_finds_two_targets_of_two_planes():
    # y1 = 10 + 2 X1, y2 = 5 + X2: both targets (11, 4.5) are met at X1 = 0.5, X2 = -0.5.
    g = np.linspace(-1, 1, 3)
    x1, x2 = (a.ravel() for a in np.meshgrid(g, g))
    df = pd.DataFrame({"X1": x1, "X2": x2, "y1": 10 + 2 * x1, "y2": 5 + x2})
    models = {"y1": fit_second_order(df, "y1"), "y2": fit_second_order(df, "y2")}
    goals = [Goal("y1", "target", 8, 12, target=11), Goal("y2", "target", 4, 6, target=4.5)]
    res = optimise(models, goals)
    assert res["desirability"] == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(res["x"], [0.5, -0.5], atol=1e-4)


@pytest.mark.parametrize("kwargs,field", [
    (dict(kind="best", low=0, high=1), "goals.y.kind"),
    (dict(kind="max", low=1, high=0), "goals.y.low"),
    (dict(kind="target", low=0, high=1, target=2), "goals.y.target"),
    (dict(kind="max", low=float("nan"), high=1), "goals.y.low"),
])
def test_bad_goals_name_the_field(kwargs, field):
    with pytest.raises(CaseError) as exc:
        Goal("y", **kwargs)
    assert exc.value.field == field
