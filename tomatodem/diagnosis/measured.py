"""Measured data the diagnosis accepts (docs/diagnosis.md):

- a *curve*: CSV with ``force_N`` and either ``time_s`` or ``displacement_m`` (crosshead travel,
  turned into time with the case's test speed);
- *peaks*: CSV with ``peak`` (``first``, ``second``), ``force_N`` and ``time_s`` -- what the paper
  publishes (Fig. 9). The second peak is the curve's largest (the paper's 28.9 N).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import CaseError

# Peak rows of a peaks file and the curve features they are compared with.
PEAK_FEATURES = {
    "first": ("first_peak_force_N", "first_peak_time_s"),
    "second": ("max_force_N", "max_force_time_s"),
}


@dataclass(frozen=True)
class Measured:
    kind: str                            # "curve" or "peaks"
    time_s: np.ndarray | None = None     # curve samples
    force_N: np.ndarray | None = None
    peaks: dict | None = None            # {feature name: value}
    source: str = ""


def curve_from_table(df: pd.DataFrame, speed_m_s: float, source: str = "") -> Measured:
    field = f"measured {source}".strip()
    if "force_N" not in df:
        raise CaseError(field, f"a curve needs a force_N column; columns are {', '.join(df.columns)}")
    if "time_s" in df:
        t = df["time_s"].to_numpy(float)
    elif "displacement_m" in df:
        t = df["displacement_m"].to_numpy(float) / speed_m_s
    else:
        raise CaseError(field, "a curve needs a time_s or displacement_m column")
    f = df["force_N"].to_numpy(float)
    if t.size < 10 or not (np.all(np.isfinite(t)) and np.all(np.isfinite(f))):
        raise CaseError(field, "expected at least 10 finite samples")
    if np.any(np.diff(t) <= 0):
        raise CaseError(field, "expected strictly increasing time_s (or displacement_m)")
    return Measured("curve", time_s=t, force_N=f, source=source)


def peaks_from_table(df: pd.DataFrame, source: str = "") -> Measured:
    field = f"measured {source}".strip()
    missing = {"peak", "force_N", "time_s"} - set(df.columns)
    if missing:
        raise CaseError(field, f"a peaks file needs columns peak, force_N, time_s; missing {', '.join(sorted(missing))}")
    peaks = {}
    for row in df.itertuples(index=False):
        if row.peak not in PEAK_FEATURES:
            raise CaseError(field, f"peak must be one of {', '.join(PEAK_FEATURES)}, got {row.peak!r}")
        force, time = PEAK_FEATURES[row.peak]
        peaks[force], peaks[time] = float(row.force_N), float(row.time_s)
    if set(peaks) != {name for pair in PEAK_FEATURES.values() for name in pair}:
        raise CaseError(field, "expected one first and one second peak")
    return Measured("peaks", peaks=peaks, source=source)


def load_measured(path: Path, speed_m_s: float) -> Measured:
    path = Path(path)
    if not path.is_file():
        raise CaseError("measured", f"no file {str(path)!r}")
    try:
        df = pd.read_csv(path)
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as exc:
        raise CaseError("measured", f"{path.name} is not a CSV file: {exc}") from None
    if "peak" in df.columns:
        return peaks_from_table(df, path.name)
    return curve_from_table(df, speed_m_s, path.name)
