"""A root as a specimen: the hollow elliptical tube carved from the stem's packing, a root's
case from the measured table, and the `tomatodem bend` options that choose the root."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tomatodem import REPO_ROOT
from tomatodem.brace_roots import find_root, read_table, root_case
from tomatodem.case import load_case
from tomatodem.errors import CaseError
from tomatodem.specimen import build_specimen, packing_key
from tomatodem.specimen.packing import in_elliptic_annulus

TABLE = REPO_ROOT / "reference" / "measured" / "maize-brace-root" / "specimens.csv"
TOMATODEM = Path(sys.executable).with_name("tomatodem")
# The built-in root, shortened so the test packs in seconds.
CASE = load_case("maize-brace-root").with_values({"stem.length_m": 6e-3, "fidelity.segment_length_m": 6e-3})


def test_elliptic_annulus_by_hand():
    yz = np.array([[0.0, 0.0], [0.0, 0.9], [0.0, 1.1], [1.8, 0.0], [0.0, 0.45], [1.9, 0.0]])
    r = np.full(len(yz), 0.1)
    # outer a = 1.2 (z), b = 2.0 (y); inner a = 0.3, b = 0.5: the centre must sit in
    # z^2/1.1^2 + y^2/1.9^2 < 1 and outside z^2/0.4^2 + y^2/0.6^2 < 1.
    assert in_elliptic_annulus(yz, r, (1.2, 2.0), (0.3, 0.5)).tolist() == [False, True, False, True, True, False]
    assert in_elliptic_annulus(yz, r, (1.2, 2.0), (0.0, 0.0))[0]


def test_the_tube_is_hollow_elliptical_and_rests_on_z0():
    s = build_specimen(CASE)
    t = CASE.tube
    y, z = s.positions[:, 1], s.positions[:, 2] - t.outer_a_m
    r = s.radii
    assert np.all((z / (t.outer_a_m - r)) ** 2 + (y / (t.outer_b_m - r)) ** 2 < 1)
    assert np.all((z / (t.inner_a_m + r)) ** 2 + (y / (t.inner_b_m + r)) ** 2 >= 1)
    low = float((s.positions[:, 2] - r).min())
    assert 0.0 <= low < 0.5 * r.max()
    # The wall is filled all round: particles in every quadrant of the section.
    for sy, sz in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
        assert np.sum((np.sign(y) == sy) & (np.sign(z) == sz)) > 10


def test_packing_key_follows_the_tube_only_when_there_is_one():
    other = CASE.with_values({"tube.inner_b_m": 0.7e-3})
    assert packing_key(other) != packing_key(CASE)
    shear = load_case("paper-traditional")
    doc_key = packing_key(shear)
    assert packing_key(shear.with_values({"meta.description": "x"})) == doc_key


def test_a_root_of_the_table_at_its_own_section():
    roots = read_table(TABLE)
    root = find_root(roots, "1267-p2-w1-1-bwr", TABLE.name)
    case = root_case(CASE, root)
    ao, bo, ai, bi = root.section_mm()
    assert (case.tube.outer_a_m, case.tube.outer_b_m, case.tube.inner_a_m, case.tube.inner_b_m) == \
        pytest.approx((ao * 1e-3, bo * 1e-3, ai * 1e-3, bi * 1e-3))
    assert case.stem.diameter_m == pytest.approx(2e-3 * max(ao, bo))
    assert case.bending.span_m == CASE.bending.span_m
    with pytest.raises(CaseError) as err:
        find_root(roots, "1267-P2-W1-9-MWR", TABLE.name)
    assert err.value.field == "--specimen"


def test_tube_case_rules():
    with pytest.raises(CaseError) as err:
        CASE.with_values({"tube.inner_a_m": 1.0e-3})       # wall thinner than two particles
    assert err.value.field == "tube.inner_a_m"
    with pytest.raises(CaseError) as err:
        CASE.with_values({"tube.outer_b_m": 2.5e-3})       # outside the stem it is carved from
    assert err.value.field == "tube.outer_b_m"
    with pytest.raises(CaseError) as err:
        CASE.with_values({"tube.inner_a_m": 0.0})          # one inner axis 0, the other not
    assert err.value.field == "tube.inner_a_m"


@pytest.mark.parametrize("args, field", [
    (["--specimen-table", str(TABLE), "--specimen", "nope"], "--specimen"),
    (["--specimen", "1267-P2-W1-1-MWR"], "--specimen-table"),
])
def test_bend_refuses_a_bad_root_with_exit_2_and_writes_nothing(tmp_path, args, field):
    out = tmp_path / "out"
    proc = subprocess.run([str(TOMATODEM), "bend", "--solver", "liggghts", "--out", str(out),
                           "--store", str(tmp_path / "store"), *args], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"error: {field}:") and "Traceback" not in proc.stderr
    assert not out.exists() and not (tmp_path / "store").exists()
