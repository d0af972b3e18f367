"""Physical effects reach both solvers' decks through deck_request (no solver run needed)."""

import io
import json

import numpy as np
import pytest

from tomatodem.case import load_case
from tomatodem.effects import anisotropic, hollow, with_effects
from tomatodem.errors import CaseError
from tomatodem.simulate import deck_request
from tomatodem.specimen import build_specimen


@pytest.fixture(scope="module")
def small():
    case = load_case("paper-enhanced").with_values({"fidelity.segment_length_m": 2e-3})
    return case, build_specimen(case)


def _meta(request):
    return json.loads(request.files["run.json"])


def test_void_pith_and_anisotropy_reach_liggghts_and_yade(small):
    case, spec = small
    declared = with_effects(case, {"void_pith": {"void_radius_m": 1.2e-3}, "anisotropy": {"axial_ratio": 3.0}})
    expected = anisotropic(hollow(spec, 1.2e-3), 3.0)   # the order apply_physical uses
    lig = deck_request(declared, "liggghts", spec)
    yade = deck_request(declared, "yade", spec)
    for request in (lig, yade):
        assert _meta(request)["particles"] == len(expected.radii) < len(spec.radii)
        assert _meta(request)["bonds"] == len(expected.bonds) < len(spec.bonds)
    # LIGGGHTS bond file: two comment lines, the bond count, then id1 id2 type kn ks sigma tau rb
    rows = np.loadtxt(io.StringIO(lig.files["bonds.txt"].decode()), skiprows=3, ndmin=2)
    rows = rows[np.lexsort((rows[:, 1], rows[:, 0]))]  # the file lists bonds in its atoms' memory order
    assert np.array_equal(rows[:, :2], expected.bonds + 1)
    assert rows[:, 3] == pytest.approx(expected.bond_kn)
    assert rows[:, 5] == pytest.approx(expected.bond_sigma)
    # YADE bond table: per-bond springs from the same per-unit-area values
    table = np.load(io.BytesIO(yade.files["bonds.npy"]), allow_pickle=False)
    assert table["kn_N_m"] == pytest.approx(expected.bond_kn * np.pi * expected.bond_radius**2)
    assert table["tau_max_Pa"] == pytest.approx(expected.bond_tau)


def test_case_field_effects_change_the_deck_and_the_run_id(small):
    case, spec = small
    plain = deck_request(case, "liggghts", spec)
    rough = deck_request(with_effects(case, {"blade_friction": {"static_friction": 0.95}}), "liggghts", spec)
    assert "0.94999999999999996" in rough.files["deck.lmp"].decode()
    assert rough.run_id != plain.run_id
    # a measurement effect never reaches a deck: the solver run is the same one, found by the same id
    timed = deck_request(with_effects(case, {"trigger_offset": {"offset_s": 0.3}}), "liggghts", spec)
    assert timed.files == plain.files and timed.run_id == plain.run_id


def test_yade_refuses_bond_damping_by_name(small):
    case, spec = small
    with pytest.raises(CaseError) as err:
        deck_request(with_effects(case, {"bond_damping": {"damping_ratio": 0.3}}), "yade", spec)
    assert err.value.field == "bonds.damping_ratio"
