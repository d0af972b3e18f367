"""Coded <-> natural factor levels, and the names natural columns get.

Two mappings, because the paper uses both:

* relative to a centre (the screen, +-20 %): x = centre * (1 + half_range * X), the same as
  ``tomatodem.case.factors.to_natural``;
* between bounds (the Box-Behnken, from ascent trials 1 and 3): x = mid + X * (high - low) / 2.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pandas as pd

from ..case.factors import FACTORS
from ..errors import CaseError

_PAPER_CODE = re.compile(r"^[Xx](\d+)$")


def natural_column_name(code: str) -> str:
    """``X3`` -> ``x3_N_m3``, ``X21`` -> ``x21_m`` (paper factors carry their unit); else ``<code>_natural``."""
    m = _PAPER_CODE.match(code)
    if m and f"x{m.group(1)}" in FACTORS:
        unit = FACTORS[f"x{m.group(1)}"].unit.replace("/", "_")
        return f"x{m.group(1)}_{unit}"
    return f"{code}_natural"


def finite(value, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) or not math.isfinite(value):
        raise CaseError(field, f"must be a finite number, got {value!r}")
    return float(value)


def coded_to_natural(coded: pd.DataFrame, centres: dict[str, float], half_range: float = 0.2) -> pd.DataFrame:
    """Natural levels x = centre * (1 + half_range * X) for the coded columns named in ``centres``."""
    half_range = finite(half_range, "half_range")
    if not (0 < half_range < 1):
        raise CaseError("half_range", f"must be in (0, 1), got {half_range}")
    out = pd.DataFrame(index=coded.index)
    for name, centre in centres.items():
        if name not in coded.columns:
            raise CaseError("centres", f"no coded column {name!r} in the design")
        centre = finite(centre, f"centres.{name}")
        if centre == 0:
            raise CaseError(f"centres.{name}", "must be non-zero (the half-range is relative to it)")
        out[name] = centre * (1.0 + half_range * coded[name].to_numpy(dtype=float))
    return out


def check_bounds(factors: list[str], low: list[float], high: list[float]) -> list[tuple[float, float]]:
    if not (len(factors) == len(low) == len(high)):
        raise CaseError("low", f"need one low and one high per factor ({len(factors)}), got {len(low)} and {len(high)}")
    out = []
    for name, lo, hi in zip(factors, low, high):
        lo, hi = finite(lo, f"low.{name}"), finite(hi, f"high.{name}")
        if not lo < hi:
            raise CaseError(f"low.{name}", f"must be below high ({hi:g}), got {lo:g}")
        out.append((lo, hi))
    return out


def bounded_to_natural(coded: np.ndarray, bounds: list[tuple[float, float]]) -> np.ndarray:
    """x = mid + X * (high - low) / 2, column by column."""
    lo, hi = np.array(bounds).T
    return (lo + hi) / 2 + np.asarray(coded, dtype=float) * (hi - lo) / 2


def natural_to_bounded(natural: np.ndarray, bounds: list[tuple[float, float]]) -> np.ndarray:
    lo, hi = np.array(bounds).T
    return (np.asarray(natural, dtype=float) - (lo + hi) / 2) / ((hi - lo) / 2)
