"""Measured data the diagnosis accepts (docs/diagnosis.md):

- a *curve*: CSV with a force column, ``force_N`` or ``load_N`` (a testing machine's export, as
  the brace-root files), and an axis, ``time_s`` or else the crosshead travel ``displacement_m``
  or ``extension_mm`` (turned into time with the case's tool speed);
- *peaks*: CSV with ``peak`` (``first``, ``second``), ``force_N`` and ``time_s`` -- what the paper
  publishes (Fig. 9). The second peak is the curve's largest (the paper's 28.9 N).

A file is checked in full before any solver runs: every cell of a used column a finite number
within its range, a time axis from t >= 0 that increases, no repeated column name, each peak
once, and data inside the case's stroke. Each refusal names the column and the row (the file's
line number, the header being line 1) and what is allowed. The file is parsed here, not by
pandas: pandas renames a repeated column (``force_N.1``) and reads a text cell as a string
column, which then fails deep inside the fit.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import CaseError
from ..experiments import experiment, tool

# Peak rows of a peaks file and the curve features they are compared with.
PEAK_FEATURES = {
    "first": ("first_peak_force_N", "first_peak_time_s"),
    "second": ("max_force_N", "max_force_time_s"),
}

# Allowed values. A cutting or bending test's load cell reads far below a meganewton; anything
# beyond is a unit or export error (a cell of 1e308 would overflow every squared residual).
FORCE_LIMIT_N = 1e6
TIME_LIMIT_S = 1e6           # 11 days: no quasi-static test of a stem lasts longer
DISPLACEMENT_LIMIT_M = 10.0
MIN_SAMPLES = 10
# The diagnosis compares a curve on 10 interleaved blocks, two of them at least one sample.
MIN_IN_STROKE = 20
MAX_BYTES = 200_000_000      # a 1 kHz recorder for a day is ~100 MB; beyond is not a test file
SHOWN = 40                   # characters of a bad cell quoted in a message


@dataclass(frozen=True)
class Measured:
    kind: str                            # "curve" or "peaks"
    time_s: np.ndarray | None = None     # curve samples
    force_N: np.ndarray | None = None
    peaks: dict | None = None            # {feature name: value}
    source: str = ""


def _shown(text: str) -> str:
    return repr(text if len(text) <= SHOWN else text[:SHOWN] + "...")


def _field(source: str, column: str | None = None) -> str:
    return " ".join(p for p in ("measured", source, column and f"column {column}") if p)


def _number(source, column, line, text, lo, hi, unit) -> float:
    allowed = f"a finite number in [{lo:g}, {hi:g}] {unit}".rstrip()
    try:
        value = float(text)
    except ValueError:
        raise CaseError(_field(source, column), f"row {line}: expected {allowed}, got {_shown(text)}") from None
    if not (math.isfinite(value) and lo <= value <= hi):
        raise CaseError(_field(source, column), f"row {line}: expected {allowed}, got {_shown(text)}")
    return value


@dataclass(frozen=True)
class Table:
    """A CSV's header and its data rows as text, each row with its line number in the file."""
    header: list
    rows: list        # [(line, [cell, ...])]
    source: str = ""

    def column(self, name: str) -> list[tuple[int, str]]:
        k = self.header.index(name)
        return [(line, cells[k]) for line, cells in self.rows]

    def numbers(self, name: str, lo: float, hi: float, unit: str) -> np.ndarray:
        return np.array([_number(self.source, name, line, text.strip(), lo, hi, unit)
                         for line, text in self.column(name)], float)


def parse_csv(text: str, source: str = "") -> Table:
    """Header and rows of a CSV text; refuses NUL bytes, repeated or empty column names and rows
    whose cell count differs from the header's."""
    field = _field(source)
    if "\x00" in text:
        line = text[:text.index("\x00")].count("\n") + 1
        raise CaseError(field, f"row {line}: a NUL byte; expected a text CSV file")
    lines = list(csv.reader(io.StringIO(text, newline="")))
    numbered = [(k, cells) for k, cells in enumerate(lines, 1) if any(c.strip() for c in cells)]
    if not numbered:
        raise CaseError(field, "the file is empty; expected a header row and data rows")
    (_, header), rows = numbered[0], numbered[1:]
    header = [h.strip() for h in header]
    seen = set()
    for k, name in enumerate(header, 1):
        if not name:
            raise CaseError(field, f"column {k} of the header has no name")
        if name in seen:
            raise CaseError(_field(source, name), "appears twice in the header; expected each column once")
        seen.add(name)
    for line, cells in rows:
        if len(cells) != len(header):
            raise CaseError(field, f"row {line}: {len(cells)} cells; the header has {len(header)} columns")
    return Table(header, rows, source)


def _require(table: Table, names, what: str) -> None:
    missing = [n for n in names if n not in table.header]
    if missing:
        shown = ", ".join(_shown(h)[1:-1] for h in table.header[:20])
        raise CaseError(_field(table.source), f"{what} needs columns {', '.join(names)}; missing {', '.join(missing)} "
                                              f"(columns are {shown})")


# A curve's columns: its force, and its axis (the first present of these); travel in metres per unit.
FORCE_COLUMNS = ("force_N", "load_N")
AXES = {"time_s": None, "displacement_m": 1.0, "extension_mm": 1e-3}


def curve_from_csv(table: Table, speed_m_s: float) -> Measured:
    forces = [c for c in FORCE_COLUMNS if c in table.header]
    if not forces:
        _require(table, ["force_N"], "a curve")
    if len(forces) > 1:
        raise CaseError(_field(table.source), f"has both {' and '.join(forces)}; expected one force column")
    axis = next((a for a in AXES if a in table.header), None)
    if axis is None:
        raise CaseError(_field(table.source), "a curve needs a time_s, displacement_m or extension_mm column")
    if AXES[axis] is None:
        t = table.numbers(axis, 0.0, TIME_LIMIT_S, "s")
    else:
        metres = AXES[axis]
        t = table.numbers(axis, 0.0, DISPLACEMENT_LIMIT_M / metres, axis.rsplit("_", 1)[1]) * metres / speed_m_s
    f = table.numbers(forces[0], -FORCE_LIMIT_N, FORCE_LIMIT_N, "N")
    if t.size < MIN_SAMPLES:
        raise CaseError(_field(table.source), f"{t.size} samples; expected at least {MIN_SAMPLES}")
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        line, text = table.column(axis)[back[0] + 1]
        raise CaseError(_field(table.source, axis), f"row {line}: expected a value above the row before's "
                                                    f"{table.column(axis)[back[0]][1].strip()} (strictly increasing), "
                                                    f"got {_shown(text.strip())}")
    return Measured("curve", time_s=t, force_N=f, source=table.source)


def peaks_from_csv(table: Table) -> Measured:
    _require(table, ["peak", "force_N", "time_s"], "a peaks file")
    names = table.column("peak")
    forces = table.numbers("force_N", 0.0, FORCE_LIMIT_N, "N")
    times = table.numbers("time_s", 0.0, TIME_LIMIT_S, "s")
    rows: dict = {}
    for (line, name), force, time in zip(names, forces, times):
        name = name.strip()
        if name not in PEAK_FEATURES:
            raise CaseError(_field(table.source, "peak"), f"row {line}: expected one of {', '.join(PEAK_FEATURES)}, "
                                                          f"got {_shown(name)}")
        if name in rows:
            raise CaseError(_field(table.source, "peak"), f"row {line}: a second {name!r} peak (row {rows[name][0]} "
                                                          "is one); expected each peak once")
        rows[name] = (line, force, time)
    missing = [n for n in PEAK_FEATURES if n not in rows]
    if missing:
        raise CaseError(_field(table.source, "peak"), f"no {' and no '.join(map(repr, missing))} row; expected one "
                                                      f"row each of {', '.join(PEAK_FEATURES)}")
    (l1, f1, t1), (l2, f2, t2) = rows["first"], rows["second"]
    if f1 > f2:
        raise CaseError(_field(table.source, "force_N"), f"row {l1}: the first peak's {f1:g} N exceeds the second's "
                                                         f"{f2:g} N (row {l2}); the second peak is the curve's largest force")
    if t1 > t2:
        raise CaseError(_field(table.source, "time_s"), f"row {l1}: the first peak's {t1:g} s comes after the "
                                                        f"second's {t2:g} s (row {l2})")
    peaks = {}
    for name, (force, time) in PEAK_FEATURES.items():
        peaks[force], peaks[time] = rows[name][1], rows[name][2]
    return Measured("peaks", peaks=peaks, source=table.source)


def _from_frame(df) -> Table:
    return Table([str(c) for c in df.columns], [(k, [str(v) for v in row]) for k, row in
                                                enumerate(df.itertuples(index=False), 2)])


def curve_from_table(df, speed_m_s: float, source: str = "") -> Measured:
    """A curve from a pandas table (as if read from a CSV file)."""
    t = _from_frame(df)
    return curve_from_csv(Table(t.header, t.rows, source), speed_m_s)


def peaks_from_table(df, source: str = "") -> Measured:
    t = _from_frame(df)
    return peaks_from_csv(Table(t.header, t.rows, source))


def stroke_end_s(case, test: str = "blade_shear") -> float:
    """The model's last recorded time: the tool's stroke at the test speed, from where the
    test's recorder reads zero (the blade's start; a bending nose's contact)."""
    section = tool(case, test)
    return (section.stroke_m - experiment(test).recorder_zero_m(case)) / section.speed_m_s


def check_window(measured: Measured, case, test: str = "blade_shear") -> None:
    """The data lie where the case's stroke can be compared with them: enough curve samples
    within it, both peaks inside it. Checked before any solver runs (the diagnosis compares
    the model's recorded curve up to its end, which measurement effects may move a little)."""
    end = stroke_end_s(case, test)
    s = experiment(test).tool_section
    stroke = f"{s}.stroke_m" if experiment(test).recorder_zero_m(case) == 0 else f"({s}.stroke_m - {s}.initial_gap_m)"
    allowed = f"t in [0, {end:.4g}] s ({stroke} / {s}.speed_m_s of the case)"
    kind = experiment(test)
    if measured.kind == "curve":
        inside = measured.time_s <= end
        if int(inside.sum()) < MIN_IN_STROKE:
            raise CaseError(_field(measured.source, "time_s"),
                            f"only {int(inside.sum())} samples within the case's stroke; expected at least {MIN_IN_STROKE} "
                            f"with {allowed}")
        t = measured.time_s[inside]
        table = pd.DataFrame({"time_s": t, "displacement_m": t * tool(case, test).speed_m_s,
                              "force_N": measured.force_N[inside]})
        try:
            kind.curve_features(table)
        except ValueError as exc:   # a bending curve without a slope band to read
            raise CaseError(_field(measured.source), f"no {kind.description} features within the case's stroke "
                                                     f"({allowed}): {exc}") from None
        return
    if not set(PEAK_FEATURES["first"] + PEAK_FEATURES["second"]) <= set(kind.compared):
        raise CaseError(_field(measured.source, "peak"), f"peaks (first, second) are the blade shear's features; a "
                                                         f"{kind.description} is diagnosed on its curve (time_s or "
                                                         "extension_mm, and load_N)")
    for name, (_, time) in PEAK_FEATURES.items():
        if measured.peaks[time] > end:
            raise CaseError(_field(measured.source, "time_s"), f"the {name} peak at {measured.peaks[time]:g} s lies "
                                                               f"beyond the case's stroke; expected {allowed}")


def load_measured(path: Path, speed_m_s: float) -> Measured:
    path = Path(path)
    if not path.is_file():
        raise CaseError("measured", f"no file {_shown(str(path))}")
    size = path.stat().st_size
    if size > MAX_BYTES:
        raise CaseError("measured", f"{path.name} is {size / 1e6:.0f} MB; expected at most {MAX_BYTES / 1e6:.0f} MB")
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise CaseError(_field(path.name), f"row {line}: not UTF-8 text (byte {exc.start}); expected a CSV file") from None
    try:
        table = parse_csv(text, path.name)
    except csv.Error as exc:
        raise CaseError(_field(path.name), f"not a CSV file: {exc}") from None
    if "peak" in table.header:
        return peaks_from_csv(table)
    return curve_from_csv(table, speed_m_s)
