"""Box-Behnken designs (pydoe.bbdesign) with natural levels and a seeded random run order."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pydoe

from ..errors import CaseError
from .levels import bounded_to_natural, check_bounds, natural_column_name


def box_behnken(factors: list[str], low: list[float], high: list[float], centre_points: int = 3,
                seed: int = 1) -> pd.DataFrame:
    """Runs in random order (``run_order``), with ``std_order`` the pydoe standard order.

    Coded columns carry the factor names; natural columns ``natural_column_name(f)``, mapped
    between ``low`` (coded -1) and ``high`` (+1).
    """
    if len(factors) < 3:
        raise CaseError("factors", f"a Box-Behnken design needs at least 3 factors, got {len(factors)}")
    if len(set(factors)) != len(factors):
        raise CaseError("factors", "factor names must be unique")
    bounds = check_bounds(factors, low, high)
    if isinstance(centre_points, bool) or not isinstance(centre_points, int) or not 0 <= centre_points <= 50:
        raise CaseError("centre_points", f"must be an integer 0..50, got {centre_points!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise CaseError("seed", f"must be a non-negative integer, got {seed!r}")
    coded = pydoe.bbdesign(len(factors), center=centre_points)
    order = np.random.default_rng(seed).permutation(len(coded))
    df = pd.DataFrame({"run_order": np.arange(1, len(coded) + 1), "std_order": order + 1})
    coded = coded[order]
    for j, f in enumerate(factors):
        df[f] = coded[:, j].astype(int)
    natural = bounded_to_natural(coded, bounds)
    for j, f in enumerate(factors):
        df[natural_column_name(f)] = natural[:, j]
    return df
