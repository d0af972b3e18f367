"""A bond type's own break distance (``bonds.<type>.extra_separation_factor``, issue 19): validated
with its range, absent from the canonical case when unset, and written into both solvers' decks
(LIGGGHTS's ``separation/type``, YADE's per-bond parting distance) only where it changes the
break distance. The solvers' handling of it is checked on two particles in
tests/test_bond_closed_forms.py."""

import io
import tomllib

import numpy as np
import pytest

from tomatodem.case import Case, load_case
from tomatodem.case.factors import EXTRA_FACTORS, with_factor_values
from tomatodem.errors import CaseError
from tomatodem.simulate import deck_request
from tomatodem.specimen import build_specimen
from tomatodem.specimen.bonds import separation_factors

FIELD = "bonds.epidermis_epidermis.extra_separation_factor"


@pytest.fixture(scope="module")
def small():
    case = load_case("paper-enhanced").with_values({"fidelity.segment_length_m": 2e-3})
    return case, build_specimen(case)


def test_unset_the_case_is_unchanged_and_set_it_round_trips():
    case = load_case("paper-enhanced")
    assert "separation_factor" not in case.to_toml()
    assert list(separation_factors(case)) == [1.25] * 5
    tough = case.with_values({FIELD: 0.75})
    assert tough.bonds.epidermis_epidermis.extra_separation_factor == 0.75
    assert list(separation_factors(tough)) == [1.25, 1.25, 1.25, 1.25, 2.0]
    wide = tough.with_values({"bonds.contact_radius_factor": 1.5})   # the extra rides on the bonding range
    assert list(separation_factors(wide)) == [1.5, 1.5, 1.5, 1.5, 2.25]
    again = Case(tomllib.loads(tough.to_toml()))
    assert again.digest == tough.digest != case.digest
    assert list(separation_factors(case.with_values({"bonds.break_on_separation": False}))) == [0.0] * 5


@pytest.mark.parametrize("values,words", [
    ({FIELD: 1.6}, "expected a number in [0, 1.5], got 1.6"),
    ({FIELD: -0.1}, "expected a number in [0, 1.5], got -0.1"),
    ({FIELD: True}, "expected a number in [0, 1.5]"),
    ({FIELD: float("nan")}, "not finite"),
    ({"bonds.break_on_separation": False, FIELD: 0.5}, "needs bonds.break_on_separation = true"),
])
def test_bad_values_are_refused_naming_the_field(values, words):
    with pytest.raises(CaseError) as err:
        load_case("paper-enhanced").with_values(values)
    assert err.value.field == FIELD and words in str(err.value)


def test_only_bond_types_of_the_model_take_it():
    with pytest.raises(CaseError, match="bonds.pith_epidermis.extra_separation_factor"):
        load_case("paper-enhanced").with_values({"bonds.pith_epidermis.extra_separation_factor": 0.5})
    assert load_case("paper-traditional").with_values(
        {"bonds.uniform_uniform.extra_separation_factor": 0.5}).bonds.uniform_uniform.extra_separation_factor == 0.5


def test_decks_are_byte_identical_unless_a_factor_changes_a_break_distance(small):
    case, spec = small
    same = case.with_values({f"bonds.{t}.extra_separation_factor": 0.0 for t in case.bond_type_names})
    tough = case.with_values({FIELD: 0.75, "bonds.xylem_epidermis.extra_separation_factor": 0.25})
    for solver in ("liggghts", "yade"):
        plain = deck_request(case, solver, spec)
        assert deck_request(same, solver, spec).files == plain.files
        changed = deck_request(tough, solver, spec)
        assert changed.run_id != plain.run_id
        assert [n for n in plain.files if plain.files[n] != changed.files[n]] == \
            (["deck.lmp"] if solver == "liggghts" else ["bonds.npy"])
    fix = lambda r: [line for line in r.files["deck.lmp"].decode().splitlines() if "tomatodem/bond" in line][0]
    plain_fix, tough_fix = fix(deck_request(case, "liggghts", spec)), fix(deck_request(tough, "liggghts", spec))
    assert tough_fix == plain_fix.replace("separation 1.25 ", "separation 1.25 separation/type 4 1.5 separation/type 5 2 ")
    table = np.load(io.BytesIO(deck_request(tough, "yade", spec).files["bonds.npy"]), allow_pickle=False)
    expected = np.array([1.25, 1.25, 1.25, 1.5, 2.0])[table["bond_type"]] * table["radii_sum_m"]
    assert np.array_equal(table["parting_distance_m"], expected)
    assert set(table["bond_type"]) >= {3, 4}


def test_factor_x25_sets_the_outer_wall_and_stays_in_its_range():
    f = EXTRA_FACTORS["x25"]
    assert f.field == "bonds.epidermis_epidermis.extra_separation_factor"
    assert f.valid == (0.0, 1.5) and f.valid[0] <= f.low < f.high <= f.valid[1]
    case = with_factor_values(load_case("paper-enhanced"), {f.field: f.high})
    assert case.get(f.field) == f.high
