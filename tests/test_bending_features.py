"""Bending-curve features against hand computations on real measured curves
(reference/measured/maize-brace-root/, Hostetler, Erndwein et al. 2022) and on exact lines."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tomatodem import REPO_ROOT
from tomatodem.beam import hollow_ellipse_second_moment, modulus_from_slope, three_point_slope
from tomatodem.bending_features import bending_features, break_index, slope_window
from tomatodem.brace_roots import join, parse_label, read_curve, read_index, read_table
from tomatodem.errors import CaseError

DATA = REPO_ROOT / "reference" / "measured" / "maize-brace-root"
CURVES = read_index(DATA)
ROOTS = read_table(DATA / "specimens.csv")


@pytest.mark.parametrize("row", CURVES, ids=lambda r: Path(r["file"]).stem[-9:])
def test_max_load_and_break_agree_with_the_testing_machine(row):
    _, x, f = read_curve(row["path"])
    feats = bending_features(x, f)
    assert feats["max_load_N"] == pytest.approx(float(row["max_load_N"]), abs=1e-5)
    # The machine reads its break a few samples into the final fall; the onset is within 5 %.
    assert feats["load_at_break_N"] == pytest.approx(float(row["load_at_break_N"]), rel=0.05)


def test_slope_contact_and_work_by_hand_on_a_real_curve():
    row = next(r for r in CURVES if r["file"].endswith("1267__001.csv"))
    _, x, f = read_curve(row["path"])
    top = f.max()
    lo, hi = max(0.10 * top, f[0] + 0.05 * top), 0.50 * top
    # The window by a plain loop: the first sample at or above hi, back to the last below lo.
    i1 = next(i for i, v in enumerate(f) if v >= hi)
    i0 = max(i for i in range(i1) if f[i] < lo) + 1
    assert slope_window(f) == (i0, i1)
    xs, fs = x[i0:i1], f[i0:i1]
    a, b = np.triu_indices(xs.size, 1)
    keep = xs[b] != xs[a]
    slope = float(np.median((fs[b] - fs[a])[keep] / (xs[b] - xs[a])[keep]))
    intercept = float(np.median(fs) - slope * np.median(xs))   # Theil's intercept (scipy's 'separate')
    contact = -intercept / slope
    feats = bending_features(x, f)
    assert feats["initial_slope_N_m"] == pytest.approx(slope, rel=1e-9)
    assert feats["contact_deflection_m"] == pytest.approx(contact, rel=1e-9)
    k = int(np.argmax(f))
    assert feats["deflection_at_max_m"] == pytest.approx(x[k] - contact, rel=1e-12)
    # The toe-compensated curve: (contact, 0), the fitted line at the window's first sample, a
    # step of no width to the measured load there, then the measured samples to the maximum.
    cx = np.concatenate([[contact, x[i0]], x[i0:k + 1]])
    cf = np.concatenate([[0.0, slope * x[i0] + intercept], f[i0:k + 1]])
    work = sum(0.5 * (cf[j] + cf[j + 1]) * (cx[j + 1] - cx[j]) for j in range(cx.size - 1))
    assert feats["work_to_max_J"] == pytest.approx(work, rel=1e-9)
    # Sanity of the hand numbers: 5.08 N/mm, seated 0.12 mm before the first sample.
    assert slope == pytest.approx(5.079e3, rel=1e-3)
    assert contact == pytest.approx(-0.1223e-3, rel=1e-2)


def test_exact_line_with_preload_and_a_final_fall():
    # A preloaded linear-elastic root: load = 0.5 N at the first sample, 4e3 N/m, then a sudden
    # fall to 40 % of the maximum at the end.
    x = np.linspace(0.0, 2.0e-3, 401)
    f = 0.5 + 4.0e3 * x
    f = np.concatenate([f, [0.4 * f[-1]]])
    x = np.concatenate([x, [x[-1] + 5e-6]])
    feats = bending_features(x, f)
    assert feats["initial_slope_N_m"] == pytest.approx(4.0e3, rel=1e-9)
    contact = -0.5 / 4.0e3
    assert feats["contact_deflection_m"] == pytest.approx(contact, rel=1e-9)
    assert feats["max_load_N"] == pytest.approx(8.5)
    assert feats["deflection_at_max_m"] == pytest.approx(2.0e-3 - contact)
    assert feats["load_at_break_N"] == pytest.approx(8.5)
    assert feats["work_to_max_J"] == pytest.approx(0.5 * 8.5 * (2.0e-3 - contact), rel=1e-9)
    # Without the fall the test ended first: the break is the last sample.
    assert break_index(x[:-1], f[:-1]) == 400
    # A sudden partial failure the root survived is not the break.
    g = f[:-1].copy()
    g[200:] -= 2.0
    assert break_index(x[:-1], g) == 400


def test_too_large_a_preload_or_no_load_is_refused():
    x = np.linspace(0.0, 1e-3, 50)
    with pytest.raises(ValueError, match="preload"):
        slope_window(np.full(50, 5.0) + x)
    with pytest.raises(ValueError, match="never met"):
        slope_window(np.zeros(50))


def test_join_by_key_and_maximum_load():
    assert parse_label("1267 P2 W1 1 (4 samples)") == (1267, 2, 1, 1)
    assert parse_label("") is None
    # One key, two whorls: the curve's own maximum picks the row.
    assert join("1267 P2 W1 1 (4 samples)", 6.95912, ROOTS).whorl == "MWR"
    assert join("1267 P2 W1 1 (3 samples)", 23.55839, ROOTS).whorl == "BWR"
    # A label whose row has another maximum (a mislabelled or repeated test) joins nothing.
    assert join("1267 P2 W1 1", 10.0, ROOTS) is None


def test_table_problems_name_column_and_line(tmp_path):
    text = (DATA / "specimens.csv").read_text().splitlines()
    header = text[0].split(",")
    cells = text[1].split(",")
    cells[header.index("ao")] = "*"
    bad = tmp_path / "roots.csv"
    bad.write_text("\n".join([text[0], ",".join(cells)]) + "\n")
    root = read_table(bad)[0]
    with pytest.raises(CaseError, match="roots.csv line 2") as err:
        root.section_mm()
    assert err.value.field == "ao"
    cells[header.index("Row")] = "x"
    bad.write_text("\n".join([text[0], ",".join(cells)]) + "\n")
    with pytest.raises(CaseError) as err:
        read_table(bad)
    assert err.value.field == "Row"


def test_beam_second_moment_against_the_source_and_a_circle():
    # The source's MOI_solid is pi/4 ao^3 bo: the same bending axis as ours with no hole.
    import csv
    with open(DATA / "specimens.csv", newline="") as fh:
        for row in csv.DictReader(fh):
            ao, bo = float(row["ao"]), float(row["bo"])
            assert hollow_ellipse_second_moment(ao, bo, 0.0, 0.0) == pytest.approx(float(row["MOI_solid"]), rel=1e-6)
    assert hollow_ellipse_second_moment(2.0, 2.0, 1.0, 1.0) == pytest.approx(math.pi / 4 * (16 - 1))
    # The source's E = K L^3 / (48 I) and our slope formula are inverses.
    i = hollow_ellipse_second_moment(1.3, 2.1, 0.4, 0.6)
    assert three_point_slope(modulus_from_slope(150.0, i, 17.0), i, 17.0) == pytest.approx(150.0)
    with pytest.raises(ValueError):
        hollow_ellipse_second_moment(1.0, 2.0, 1.0, 0.5)


def test_prediction_errors_and_split_by_plant():
    from tomatodem.held_out import is_held_out, prediction_errors
    e = prediction_errors([2.0, 2.0, 6.0], [1.0, 4.0, 4.0])
    # errors +1, -2, +2; measured mean 3, SS_tot 6, SS_res 9
    assert e["median_abs_error"] == 2.0
    assert e["median_abs_rel_error"] == pytest.approx(0.5)
    assert e["bias"] == pytest.approx(1 / 3)
    assert e["r2"] == pytest.approx(1 - 9 / 6)
    # The split is a pure function of the plant, about a third held out.
    import hashlib
    for plant in [(1267, 1), (1282, 3), (1321, 9)]:
        first = hashlib.sha256(f"{plant[0]}-{plant[1]}".encode()).digest()[0]
        assert is_held_out(plant) == (first < 256 / 3)
    held = [is_held_out((row, p)) for row in (1267, 1282, 1321, 1392, 1395, 1399, 1402) for p in range(1, 10)]
    assert 0.15 < np.mean(held) < 0.5
