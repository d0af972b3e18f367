"""Bad case files and bad tables refused (issue 22): exit 2, the field named, long values cut,
nothing written, never a traceback. Through the real entry point."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from tomatodem import reference
from tomatodem.errors import SHOWN_CHARS

from cli_inprocess import tomatodem

ROOT = Path(__file__).resolve().parent.parent
TINY_TEXT = (ROOT / "reference" / "measured" / "tiny-case.toml").read_text()
TABLE5 = reference.path("box_behnken")


def case_file(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "case.toml"
    path.write_text(text)
    return path


def refused(tmp_path, case_text: str) -> str:
    """stderr of `doe screen --case FILE --out OUT`, asserting exit 2 and that OUT was not written."""
    out = tmp_path / "design.csv"
    code, stdout, stderr = tomatodem("doe", "screen", "--factors", "21", "--case", case_file(tmp_path, case_text),
                                     "--out", out)
    assert code == 2, stdout + stderr
    assert not out.exists() and stderr.startswith("error: ")
    return stderr


def test_a_400_digit_integer_names_its_field_and_is_cut(tmp_path):
    err = refused(tmp_path, TINY_TEXT.replace("seed = 1", "seed = " + "7" * 400))
    assert err == "error: meta.seed: expected an integer in [0, 2147483647], got an integer of 400 digits\n"
    err = refused(tmp_path, TINY_TEXT.replace("radius_m = 0.000325", "radius_m = " + "9" * 400))
    assert err.startswith("error: bonds.radius_m: expected a number in (0, 0.01] m, got an integer of 400 digits")
    err = refused(tmp_path, TINY_TEXT.replace("seed = 1", "seed = " + "7" * 5000))   # past Python's own limit
    assert "case: case.toml is not valid TOML" in err and "4300 digits" in err


@pytest.mark.parametrize("deep", ["x = " + "[" * 3000 + "]" * 3000, "x = " + "{a = " * 3000 + "1" + "}" * 3000])
def test_deeply_nested_arrays_and_tables_are_refused(tmp_path, deep):
    err = refused(tmp_path, TINY_TEXT.replace("[meta]", deep + "\n[meta]"))
    assert "case: case.toml nests arrays or inline tables too deeply" in err


def test_a_nested_value_where_a_number_belongs_is_shown_short(tmp_path):
    err = refused(tmp_path, TINY_TEXT.replace("seed = 1", "seed = " + "[" * 50 + "]" * 50))
    assert err.startswith("error: meta.seed: expected an integer") and len(err) < 300


def test_a_10_mb_description_is_refused_by_name_and_quoted_short(tmp_path):
    err = refused(tmp_path, TINY_TEXT.replace('description = "', 'description = "' + "x" * 10_000_000))
    assert err.startswith("error: meta.description: expected printable single-line text of at most 200 characters, "
                          "got 'xxx")
    assert "... (10000" in err and len(err) < SHOWN_CHARS + 200


def test_a_key_of_a_megabyte_is_named_short(tmp_path):
    err = refused(tmp_path, TINY_TEXT.replace("seed = 1", "seed = 1\n" + "k" * 1_000_000 + " = 1"))
    assert err.startswith("error: meta.kkkk") and "unknown field" in err and len(err) < 2500


# ---- rsm fit ------------------------------------------------------------------------------

def table5_with(tmp_path: Path, edit) -> Path:
    rows = list(csv.reader(TABLE5.open()))
    rows = edit(rows)
    path = tmp_path / "table.csv"
    with path.open("w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    return path


def fit_refused(tmp_path, table: Path, *extra) -> str:
    plots = tmp_path / "plots"
    code, stdout, stderr = tomatodem("rsm", "fit", table, "--response", "force_N", "--plot-dir", plots, *extra)
    assert code == 2, stdout + stderr
    assert not plots.exists() and stderr.startswith("error: ")
    return stderr


def test_rsm_fit_refuses_a_response_without_variation(tmp_path):
    table = table5_with(tmp_path, lambda r: [r[0]] + [row[:4] + ["30"] + row[5:] for row in r[1:]])
    err = fit_refused(tmp_path, table)
    assert err == "error: response: has the same value 30 in every row (to 1e-12 relative): there is no variation to fit\n"


def test_rsm_fit_refuses_sums_of_squares_that_overflow(tmp_path):
    table = table5_with(tmp_path, lambda r: [r[0], r[1][:4] + ["1e308"] + r[1][5:]] + r[2:])
    err = fit_refused(tmp_path, table)
    assert "response: the sums of squares overflow (largest |value| 1e+308 in row 1)" in err


def test_rsm_fit_refuses_a_table_missing_one_of_its_factors(tmp_path):
    table = table5_with(tmp_path, lambda r: [[c for j, c in enumerate(row) if j != 2] for row in r])  # no X8
    err = fit_refused(tmp_path, table)
    assert "factors: the table has X21, X3 but not X8 of the paper's Eq. 11" in err
    # Said explicitly, fitting the two is what the user asked for.
    code, out, _ = tomatodem("rsm", "fit", table, "--response", "force_N", "--factors", "X3,X21")
    assert code == 0 and "fitted: force_N" in out
    near = table5_with(tmp_path, lambda r: [[("x8" if c == "X8" else c) for c in r[0]]] + r[1:])
    assert "column 'x8' looks like a coded factor" in fit_refused(tmp_path, near)


def test_rsm_fit_refuses_duplicate_headers(tmp_path):
    table = table5_with(tmp_path, lambda r: [[("X3" if c == "X8" else c) for c in r[0]]] + r[1:])
    assert fit_refused(tmp_path, table) == "error: CSV: " + f"{table}: column 'X3' appears twice (columns 2 and 3)\n"


def test_rsm_fit_refuses_a_compare_table_without_coefficients(tmp_path):
    cmp_csv = tmp_path / "coefficients.csv"
    cmp_csv.write_text("term,source\nIntercept,paper\nX3,paper\n")
    err = fit_refused(tmp_path, TABLE5, "--compare", cmp_csv)
    assert "compare: " in err and "has no coefficient column beside 'term'" in err


@pytest.mark.parametrize("value", ["nan", "inf", "-1"])
def test_rsm_fit_refuses_a_tolerance_that_is_not_a_finite_non_negative_number(tmp_path, value):
    err = fit_refused(tmp_path, TABLE5, "--tolerance", value)
    assert err.startswith("error: tolerance: expected a finite number >= 0")
