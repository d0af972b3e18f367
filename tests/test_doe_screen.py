"""The two-level screen: orthogonality, aliases and resolution against brute force on the columns."""

import itertools

import numpy as np
import pandas as pd
import pytest

from tomatodem import reference
from tomatodem.doe.levels import coded_to_natural
from tomatodem.doe.screen import Effect, FractionalFactorial, default_generators
from tomatodem.errors import CaseError


@pytest.fixture(scope="module")
def paper():
    return FractionalFactorial.standard(21, 32)


def _brute_force_aliases(matrix, i, max_order):
    """Products of 2..max_order columns equal to +-column i, found numerically."""
    n = matrix.shape[1]
    found = set()
    for order in range(2, max_order + 1):
        for combo in itertools.combinations(range(n), order):
            prod = np.prod(matrix[:, combo], axis=1)
            dot = prod @ matrix[:, i]
            if abs(dot) == len(matrix):
                found.add((combo, int(np.sign(dot))))
    return found


def test_paper_screen_is_32_runs_orthogonal_main_effects(paper):
    x = paper.matrix
    assert x.shape == (32, 21)
    np.testing.assert_array_equal(x.T @ x, 32 * np.eye(21))
    assert set(np.unique(x)) == {-1.0, 1.0}
    # Balanced and orthogonal to the intercept too.
    np.testing.assert_array_equal(x.sum(axis=0), np.zeros(21))


def test_paper_screen_generators_are_all_interactions_of_order_three_or_more(paper):
    gens = paper.generators
    assert gens[:5] == tuple("abcde")
    assert sorted(gens[5:]) == sorted(
        "".join(c) for r in (3, 4, 5) for c in itertools.combinations("abcde", r)
    )


def test_resolution_from_defining_relation_matches_shortest_product_of_columns(paper):
    masks, _ = paper.defining_relation
    assert len(masks) == 2**16 - 1
    assert paper.resolution == 3
    x = paper.matrix
    # Independent: no product of two columns is constant, some product of three is.
    assert not any(abs(np.sum(x[:, i] * x[:, j])) == 32 for i, j in itertools.combinations(range(21), 2))
    assert any(abs(np.sum(np.prod(x[:, c], axis=1))) == 32 for c in itertools.combinations(range(21), 3))
    assert paper.word_length_pattern()[3] == sum(
        abs(np.sum(np.prod(x[:, c], axis=1))) == 32 for c in itertools.combinations(range(21), 3)
    )


def test_every_main_effect_alias_set_matches_brute_force_up_to_order_3(paper):
    x = paper.matrix
    for i, name in enumerate(paper.factors):
        algebra = {
            (tuple(j for j in range(21) if a.mask >> j & 1), a.sign)
            for a in paper.aliases(Effect(1 << i), max_order=3)
            if a.order > 1
        }
        assert algebra == _brute_force_aliases(x, i, 3), name
    listing = paper.main_effect_aliases(2)
    assert set(listing) == set(paper.factors)
    assert all(len(v) >= 5 for v in listing.values())  # resolution III: every main effect has 2fi aliases


def test_negative_generator_gives_negative_alias():
    d = FractionalFactorial(("A", "B", "C", "D"), ("a", "b", "c", "-abc"))
    np.testing.assert_array_equal(d.matrix[:, 3], -np.prod(d.matrix[:, :3], axis=1))
    assert d.resolution == 4
    (alias,) = [a for a in d.aliases(Effect(1 << 3), max_order=3) if a.order == 3]
    assert alias.name(d.factors) == "-A:B:C"


def test_small_design_resolution_matches_known_2_7_4_design():
    d = FractionalFactorial(tuple(f"X{i}" for i in range(1, 8)), ("a", "b", "c", "ab", "ac", "bc", "abc"))
    assert d.resolution == 3
    assert d.word_length_pattern() == {3: 7, 4: 7, 7: 1}


def test_frame_has_std_order_and_coded_columns(paper):
    df = paper.frame()
    assert list(df.columns) == ["std_order"] + [f"X{i}" for i in range(1, 22)]
    assert df["std_order"].tolist() == list(range(1, 33))


@pytest.mark.parametrize("factors,runs,field", [(21, 30, "runs"), (32, 32, "factors"), (0, 8, "factors"),
                                                (3, 32, "runs")])
def test_bad_sizes_are_refused_by_field(factors, runs, field):
    with pytest.raises(CaseError) as exc:
        default_generators(factors, runs)
    assert exc.value.field == field


def test_invalid_generator_is_refused():
    with pytest.raises(CaseError, match="generators"):
        FractionalFactorial(("A", "B", "C"), ("a", "b", "az"))


def test_coded_to_natural_uses_relative_half_range():
    centres = reference.factor_centres()
    coded = pd.DataFrame({"X3": [-1.0, 0.0, 1.0], "X21": [1.0, -1.0, 0.0]})
    nat = coded_to_natural(coded, {"X3": centres["X3"], "X21": centres["X21"]}, 0.2)
    np.testing.assert_allclose(nat["X3"], [1.6e8, 2.0e8, 2.4e8])
    np.testing.assert_allclose(nat["X21"], [3.9e-4, 2.6e-4, 3.25e-4])
    with pytest.raises(CaseError, match="half_range"):
        coded_to_natural(coded, {"X3": 2e8}, 1.5)
    with pytest.raises(CaseError, match="centres.X3"):
        coded_to_natural(coded, {"X3": float("nan")})


def test_full_factorial_when_factors_equal_base():
    d = FractionalFactorial.standard(5, 32)
    assert d.resolution == float("inf") and len(d.defining_relation[0]) == 0
    assert d.aliases(Effect(1), max_order=5) == []


@pytest.mark.parametrize("factors,runs", [(4, 8), (6, 16), (7, 16), (8, 16), (16, 32)])
def test_up_to_half_the_runs_the_default_design_clears_main_effects_of_two_factor_interactions(factors, runs):
    # Resolution IV exists for up to runs / 2 factors. Checked on the design matrix itself, apart
    # from the GF(2) algebra: every main-effect column is orthogonal to every two-factor product.
    d = FractionalFactorial.standard(factors, runs)
    assert d.resolution == 4
    m = d.matrix
    for i in range(factors):
        for j, k in itertools.combinations(range(factors), 2):
            assert abs(m[:, i] @ (m[:, j] * m[:, k])) == 0, (i, j, k)


def test_beyond_half_the_runs_main_effects_alias_two_factor_interactions():
    m = FractionalFactorial.standard(9, 16).matrix
    assert FractionalFactorial.standard(9, 16).resolution == 3
    assert any(abs(m[:, i] @ (m[:, j] * m[:, k])) == 16
               for i in range(9) for j, k in itertools.combinations(range(9), 2))
