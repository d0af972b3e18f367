"""Property-based fuzzing (Hypothesis) of what users hand the tool: case TOML files, and the
design/response CSVs of the ``doe`` and ``rsm`` commands. Every generated input either works or
exits 2 with a one-paragraph ``error:`` message; never a traceback (the in-process entry point
lets any exception through to fail the test), never a file written on a refusal.

Each test prints how many inputs it tried (``pytest -s`` shows it; the assertion on the count
keeps the number honest). Both together run in well under a minute."""

from __future__ import annotations

import csv
import io
import json
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cli_inprocess import tomatodem

ROOT = Path(__file__).resolve().parent.parent
TINY_LINES = (ROOT / "reference" / "measured" / "tiny-case.toml").read_text().splitlines()
ASSIGNMENTS = [i for i, line in enumerate(TINY_LINES) if " = " in line and not line.startswith("#")]
CASE_EXAMPLES = 120
CSV_EXAMPLES = 150


def fuzz(examples: int):
    return settings(max_examples=examples, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
MESSAGE_LIMIT = 2500   # errors.MESSAGE_CHARS plus the field and the prefix


def _float_text(x: float) -> str:
    return {"nan": "nan", "inf": "inf", "-inf": "-inf"}.get(repr(x), repr(x))


# Values as TOML source text: numbers of every size, strings of any text, arrays and tables of
# any depth, TOML's own spellings, and plain garbage.
toml_values = st.one_of(
    st.integers(min_value=-10**450, max_value=10**450).map(str),
    st.integers(min_value=-10, max_value=2**40).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(_float_text),
    st.sampled_from(["nan", "-inf", "1e400", "-0.0", "0x10", "1_000", "true", "false", '""', "[]", "{}",
                     "1979-05-27T07:32:00Z", "'''x'''", "0.0", "1e-320"]),
    st.text(max_size=300).map(json.dumps),
    st.lists(st.floats(allow_nan=True), max_size=4).map(lambda v: "[" + ", ".join(map(_float_text, v)) + "]"),
    st.integers(min_value=1, max_value=3000).map(lambda n: "[" * n + "]" * n),
    st.integers(min_value=1, max_value=3000).map(lambda n: "{a = " * n + "1" + "}" * n),
    st.text(max_size=40),
)
keys = st.one_of(st.sampled_from(["seed", "radius_m", "name", "kn_N_m3", "model", "x"]),
                 st.text(alphabet="abcdefghijklmnopqrstuvwxyz_.-", min_size=1, max_size=20))


@st.composite
def case_texts(draw) -> str:
    lines = list(TINY_LINES)
    for i, value in draw(st.lists(st.tuples(st.sampled_from(ASSIGNMENTS), toml_values), min_size=1, max_size=3)):
        lines[i] = lines[i].split(" = ", 1)[0] + " = " + value
    if draw(st.booleans()):
        del lines[draw(st.sampled_from(ASSIGNMENTS))]
    if draw(st.booleans()):
        lines.insert(draw(st.integers(0, len(lines))), f"{draw(keys)} = {draw(toml_values)}")
    return "\n".join(lines) + "\n"


def check(code: int, stdout: str, stderr: str, folder: Path, inputs: set[str], outputs: list[Path]) -> None:
    assert code in (0, 2), (code, stdout[-500:], stderr[-500:])
    if code == 2:
        assert stderr.startswith("error: ") and len(stderr) < MESSAGE_LIMIT, stderr[:500]
        written = sorted(p.name for p in folder.iterdir() if p.name not in inputs)
        assert written == [], f"refused but wrote {written}"
    else:
        assert all(p.exists() for p in outputs)


def test_fuzzed_case_files_work_or_exit_2_and_write_nothing():
    tried = []

    @fuzz(CASE_EXAMPLES)
    @given(case_texts())
    def one(text):
        tried.append(text)
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp)
            case = folder / "case.toml"
            case.write_text(text, encoding="utf-8")
            out = folder / "design.csv"
            check(*tomatodem("doe", "screen", "--case", case, "--out", out), folder, {"case.toml"}, [out])

    one()
    print(f"\nfuzz: {len(tried)} case files tried")
    assert len(tried) >= CASE_EXAMPLES // 2


COLUMNS = ["X1", "X2", "X3", "X8", "X21", "x8", " X3", "X08", "x8_N_m3", "force_N", "run", "source", "term"]
cells = st.one_of(
    st.sampled_from(["-1", "0", "1", "", "nan", "inf", "1e308", "-1e308", "1e-320", "abc", "30", "29.8", "0x1"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(min_value=-10**30, max_value=10**30).map(str),
    st.text(max_size=12),
)


TABLE5 = list(csv.reader((ROOT / "reference" / "table5_box_behnken.csv").open()))


def _edit_table5(draw) -> list[list[str]]:
    """The paper's Table 5 with a few of the edits users make: a column dropped, renamed or
    repeated, a column set to one value, cells overwritten, rows dropped."""
    rows = [list(r) for r in TABLE5]
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["drop", "rename", "constant", "cell", "rows"]))
        j = draw(st.integers(0, len(rows[0]) - 1))
        if kind == "drop" and len(rows[0]) > 1:
            rows = [r[:j] + r[j + 1:] for r in rows]
        elif kind == "rename":
            rows[0][j] = draw(st.sampled_from(COLUMNS))
        elif kind == "constant":
            j = draw(st.sampled_from([4, 4, 4, j]))   # mostly the response, force_N
            value = draw(st.one_of(st.sampled_from(["30", "29.8", "0", "1e308"]), cells))
            rows = [rows[0]] + [r[:j] + [value] + r[j + 1:] for r in rows[1:]]
        elif kind == "cell" and len(rows) > 1:
            rows[draw(st.integers(1, len(rows) - 1))][j] = draw(cells)
        elif kind == "rows":
            rows = rows[: draw(st.integers(1, len(rows)))]
    return rows


@st.composite
def tables(draw) -> bytes:
    kind = draw(st.integers(0, 9))
    if kind == 0:
        return draw(st.binary(max_size=200))   # not a CSV at all
    if kind <= 4:
        header, *rows = _edit_table5(draw)
    else:
        header = draw(st.lists(st.sampled_from(COLUMNS), min_size=1, max_size=6))
        n_rows = draw(st.integers(0, 16))
        rows = [[draw(cells) for _ in header] for _ in range(n_rows)]
    buf = io.StringIO()
    csv.writer(buf).writerows([header] + rows)
    return buf.getvalue().encode("utf-8")


COMMANDS = {
    "doe anova": lambda csv_path, d: (["doe", "anova", csv_path, "--response", "force_N", "--plot", d / "half.png"],
                                      [d / "half.png"]),
    "doe ascent": lambda csv_path, d: (["doe", "ascent", "--screen", csv_path, "--response", "force_N",
                                        "--out", d / "path.csv"], [d / "path.csv"]),
    # (--plot-dir is left out: its PNGs cost seconds a fit; test_hardening_inputs checks a refused
    # fit writes none, and here the folder is checked for anything written.)
    "rsm fit": lambda csv_path, d: (["rsm", "fit", csv_path, "--response", "force_N"], []),
    "rsm fit compare": lambda csv_path, d: (["rsm", "fit", str(ROOT / "reference" / "table5_box_behnken.csv"),
                                             "--response", "force_N", "--compare", csv_path], []),
    "rsm solve": lambda csv_path, d: (["rsm", "solve", csv_path, "--response", "force_N", "--target", "29",
                                       "--samples", "10"], []),
}


def test_fuzzed_design_and_response_tables_work_or_exit_2_and_write_nothing():
    tried = {name: 0 for name in COMMANDS}

    @fuzz(CSV_EXAMPLES)
    @given(tables(), st.sampled_from(sorted(COMMANDS)))
    def one(table, command):
        tried[command] += 1
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp)
            path = folder / "table.csv"
            path.write_bytes(table)
            args, outputs = COMMANDS[command](path, folder)
            check(*tomatodem(*args), folder, {"table.csv"}, outputs)

    one()
    print(f"\nfuzz: {sum(tried.values())} tables tried: " + ", ".join(f"{n} {c}" for c, n in tried.items()))
    assert sum(tried.values()) >= CSV_EXAMPLES // 2 and all(tried.values())
