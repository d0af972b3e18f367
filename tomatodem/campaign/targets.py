"""What a campaign calibrates to: the measured test as named targets, each with an uncertainty.

- ``fig9`` (the default): the paper's measured peaks, ``reference/measured/fig9_physical_peaks.csv``;
- ``max-force``: the paper's single number, the measured shear force (28.9 N), as feature
  ``max_force_N``: the paper's workflow, the baseline of the report;
- a peaks CSV (``reference/measured/fig9_physical_peaks.csv``, docs/diagnosis.md): the first and
  the second (largest) peak, force and time, as ``first_peak_force_N``, ``first_peak_time_s``,
  ``max_force_N``, ``max_force_time_s``. Optional columns ``force_u_N`` and ``time_u_s`` give
  each row's uncertainty;
- a curve CSV (``force_N`` and ``time_s`` or ``displacement_m``): the same four numbers, found on
  the measured curve by the features the model's curves go through.

Without an uncertainty in the file a target gets the default: ``DEFAULT_FORCE_U_N`` for a force,
``DEFAULT_TIME_U_S`` for a time (the same as `tomatodem diagnose`'s --peak-force-sd and
--peak-time-sd): a force read off a published figure to about 1 N, a time to about 0.1 s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from .. import REFERENCE_DIR, reference
from ..diagnosis.measured import PEAK_FEATURES, load_measured
from ..diagnosis.targets import curve_features
from ..errors import CaseError

DEFAULT_FORCE_U_N = 1.0
DEFAULT_TIME_U_S = 0.1
MAX_FORCE = "max-force"
FIG9 = "fig9"
FIG9_PEAKS = REFERENCE_DIR / "measured" / "fig9_physical_peaks.csv"
# The features a campaign measures at every run (the Fig. 9 numbers), in report order.
FEATURES = ("first_peak_force_N", "first_peak_time_s", "max_force_N", "max_force_time_s")


@dataclass(frozen=True)
class Target:
    feature: str        # a FEATURES name
    measured: float
    u: float            # standard uncertainty of the measured value, same unit

    @property
    def unit(self) -> str:
        return "s" if self.feature.endswith("_s") else "N"


def _uncertainty(df: pd.DataFrame, column: str, row: int, default: float, source: str) -> float:
    if column not in df.columns:
        return default
    value = pd.to_numeric(df[column], errors="coerce").iloc[row]
    if not (math.isfinite(value) and value > 0):
        raise CaseError(f"targets {source}", f"column {column}, row {row + 1}: expected a number > 0, got "
                                             f"{df[column].iloc[row]!r}")
    return float(value)


def load_targets(spec: str | Path, speed_m_s: float) -> list[Target]:
    """The targets of ``spec``: ``fig9``, ``max-force`` or a path to a peaks or curve CSV (module docstring)."""
    if str(spec) == MAX_FORCE:
        return [Target("max_force_N", float(reference.value("test.measured_shear_force")), DEFAULT_FORCE_U_N)]
    path = FIG9_PEAKS if str(spec) == FIG9 else Path(spec)
    try:
        measured = load_measured(path, speed_m_s)
    except CaseError as exc:
        raise CaseError("targets", f"{exc.message} (expected {FIG9}, {MAX_FORCE} or a "
                                   "peaks or curve CSV)") from None
    if measured.kind == "peaks":
        df = pd.read_csv(path)
        out = []
        for row, peak in enumerate(df["peak"]):
            force, time = PEAK_FEATURES[peak]
            out.append(Target(force, measured.peaks[force],
                              _uncertainty(df, "force_u_N", row, DEFAULT_FORCE_U_N, path.name)))
            out.append(Target(time, measured.peaks[time],
                              _uncertainty(df, "time_u_s", row, DEFAULT_TIME_U_S, path.name)))
        return sorted(out, key=lambda t: FEATURES.index(t.feature))
    feats = curve_features(measured.time_s, measured.force_N, speed_m_s)
    missing = [f for f in FEATURES if not math.isfinite(feats[f])]
    if missing:
        raise CaseError("targets", f"{path.name}: no {', '.join(missing)} on the measured curve")
    return [Target(f, float(feats[f]), DEFAULT_TIME_U_S if f.endswith("_s") else DEFAULT_FORCE_U_N)
            for f in FEATURES]
