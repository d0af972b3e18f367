"""Property-based fuzz of measured CSVs (curve and peaks formats) through `tomatodem diagnose
--check`: every generated file either passes or exits 2 with an ``error: measured`` message; no
traceback, nothing written. A file that --check passes is one the diagnosis accepts: the check
is the same code the diagnosis runs before its first solver run."""

import os
from pathlib import Path

from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tomatodem.cli import cli
from tomatodem.errors import CaseError

TINY_CASE = Path(__file__).resolve().parent.parent / "reference" / "measured" / "tiny-case.toml"

NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats(0, 3).map(lambda v: f"{v:.4g}"),
    st.integers(-10**400, 10**400).map(str),
    st.sampled_from(["", " ", "nan", "-inf", "1e308", "1e-320", "0x10", "1_0", "abc", "\x00", "1,5", '"2"', "é"]),
    st.text(max_size=8),
)
COLUMNS = st.sampled_from(["time_s", "force_N", "displacement_m", "peak", "load", "", "force_N "])
PEAK_NAMES = st.sampled_from(["first", "second", "third", "", "First", "second "])


@st.composite
def curves(draw):
    header = draw(st.one_of(st.just(["time_s", "force_N"]), st.just(["displacement_m", "force_N"]),
                            st.just(["time_s", "extension_mm", "force_N"]), st.lists(COLUMNS, min_size=1, max_size=4)))
    if draw(st.booleans()):   # plausible rows, a few cells replaced
        n = draw(st.integers(15, 40))
        rows = [[f"{0.1 * k:.3g}" if h != "displacement_m" else f"{2e-4 * k:.3g}" for h in header] for k in range(n)]
        for _ in range(draw(st.integers(0, 3)) // 2):
            if rows:
                r, c = draw(st.integers(0, n - 1)), draw(st.integers(0, len(header) - 1))
                rows[r][c] = draw(NUMBERS)
    else:
        rows = [[draw(NUMBERS) for _ in header] for _ in range(draw(st.integers(0, 25)))]
    return header, rows


@st.composite
def peaks(draw):
    header = draw(st.one_of(st.just(["peak", "force_N", "time_s"]), st.permutations(["peak", "force_N", "time_s"]),
                            st.lists(COLUMNS, min_size=1, max_size=4).map(lambda h: ["peak"] + h)))
    rows = []
    for _ in range(draw(st.integers(0, 4))):
        rows.append([draw(PEAK_NAMES) if h == "peak" else draw(NUMBERS) for h in header])
    return header, rows


def _text(header, rows, sep):
    return "\n".join(sep.join(r) for r in [header] + rows) + "\n"


TRIED = {"inputs": 0, "passed": 0, "refused": 0}


@settings(max_examples=int(os.environ.get("TOMATODEM_FUZZ_EXAMPLES", 300)), deadline=None, database=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(table=st.one_of(curves(), peaks()), sep=st.sampled_from([",", ",", ", ", ";"]), raw=st.integers(0, 3).map(lambda k: k == 0),
       junk=st.binary(max_size=16))
def test_every_measured_file_passes_or_is_refused_with_a_message(tmp_path, table, sep, raw, junk):
    path = tmp_path / "m.csv"
    data = _text(*table, sep).encode("utf-8", "surrogatepass")
    path.write_bytes(data + junk if raw else data)
    before = sorted(p.name for p in tmp_path.iterdir())
    res = CliRunner().invoke(cli, ["diagnose", "--case", str(TINY_CASE), "--measured", str(path), "--check",
                                   "--store", str(tmp_path / "store"), "--out", str(tmp_path / "out")])
    TRIED["inputs"] += 1
    if isinstance(res.exception, CaseError):
        # what main() prints as "error: ..." with exit 2
        TRIED["refused"] += 1
        message = str(res.exception)
        assert message.startswith("measured") and len(message) < 1000, message[:300]
    else:
        # anything else escaping would be a traceback
        assert res.exception is None and res.exit_code == 0, (repr(res.exception), res.output)
        TRIED["passed"] += 1
    assert sorted(p.name for p in tmp_path.iterdir()) == before   # nothing written


def test_the_fuzz_reports_how_many_inputs_it_tried():
    # runs after the fuzz test in file order; prints the count for the suite's log
    print(f"\nmeasured-file fuzz: {TRIED['inputs']} inputs, {TRIED['passed']} accepted, {TRIED['refused']} refused")
    assert TRIED["inputs"] >= 100 and TRIED["passed"] > 0 and TRIED["refused"] > 0
