"""Path of steepest ascent (or descent) from a first-order model in coded units.

Proportional path (textbook): the key factor moves ``key_step`` coded units per point (or a
natural step, converted with its centre and half-range), every other factor
``b_j / |b_key| * key_step``, so the path follows the gradient of the fitted plane.

Explicit path: a natural step per factor. The paper's Table 4 is of this kind: x3 +0.4e8,
x8 +0.26e8, x21 +0.05e-4 per trial, i.e. 1, 1 and 0.077 coded units — not proportional to
the screen's coefficients (|b| about 2.45, 0.48, 0.55 from Table 3), so it cannot be produced
by the proportional rule and needs the explicit form.

Point 1 is the centre (the paper's trial 1 is the screen centre); point i is centre + (i-1) steps.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..errors import CaseError
from .levels import finite, natural_column_name


def ascent_path(coefficients: dict[str, float], centres: dict[str, float], points: int = 6,
                half_range: float = 0.2, key: str | None = None, key_step: float = 1.0,
                key_step_natural: float | None = None, natural_steps: dict[str, float] | None = None,
                descent: bool = False) -> pd.DataFrame:
    factors = list(coefficients)
    if not factors:
        raise CaseError("coef", "need at least one factor coefficient")
    b = np.array([finite(coefficients[f], f"coef.{f}") for f in factors])
    missing = [f for f in factors if f not in centres]
    if missing:
        raise CaseError("centres", f"no centre for {', '.join(missing)}")
    centre = np.array([finite(centres[f], f"centres.{f}") for f in factors])
    half_range = finite(half_range, "half_range")
    if not 0 < half_range < 1:
        raise CaseError("half_range", f"must be in (0, 1), got {half_range}")
    if isinstance(points, bool) or not isinstance(points, int) or not 2 <= points <= 100:
        raise CaseError("points", f"must be an integer 2..100, got {points!r}")
    unit = np.abs(centre) * half_range  # natural size of one coded unit
    if np.any(unit == 0):
        raise CaseError("centres", "centres must be non-zero (the half-range is relative to them)")
    if natural_steps is not None:
        if set(natural_steps) != set(factors):
            raise CaseError("step", f"give a natural step for each of {', '.join(factors)}")
        coded_step = np.array([finite(natural_steps[f], f"step.{f}") for f in factors]) / unit
        mode = "explicit"
    else:
        key = key or factors[int(np.argmax(np.abs(b)))]
        if key not in factors:
            raise CaseError("key", f"must be one of {', '.join(factors)}, got {key!r}")
        k = factors.index(key)
        if b[k] == 0:
            raise CaseError("key", f"{key} has a zero coefficient; choose another key factor")
        step = finite(key_step_natural, "step") / unit[k] if key_step_natural is not None else finite(key_step, "step")
        if step <= 0:
            raise CaseError("step", f"must be > 0, got {step}")
        coded_step = (-1 if descent else 1) * b / abs(b[k]) * step
        mode = f"proportional (key {key})"
    i = np.arange(points)[:, None]
    coded = i * coded_step
    natural = centre + coded * unit
    df = pd.DataFrame({"point": np.arange(1, points + 1)})
    for j, f in enumerate(factors):
        df[f] = coded[:, j]
    for j, f in enumerate(factors):
        df[natural_column_name(f)] = natural[:, j]
    df.attrs["mode"] = mode
    df.attrs["coded_step"] = dict(zip(factors, coded_step.tolist()))
    return df
