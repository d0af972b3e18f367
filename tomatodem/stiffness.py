"""One common factor on every bond's normal and shear stiffness (k_n, k_s of every bond type,
so the case's ratios between layers and between normal and shear are kept), and the search for
the factor at which a run's force meets a target.

Two users: the campaign's re-centring (step 0: from Table 1's values, where the model gives a
few per cent of the measured force, to the target's neighbourhood) and the diagnosis's
recalibration (after a physical effect is added, back to the calibrated force).

The search works in logs, g = ln(response / target) against ln(factor): once bonds carry the
load the force follows a power of the stiffness (measured on the quick segment: exponent 1.07
between 30x and 100x Table 1), so a secant in logs is nearly exact. With points on both sides
of the target the step is false position between the closest of each side, which stays inside
the bracket whatever the DEM's scatter.
"""

from __future__ import annotations

import math

import numpy as np

# Slope assumed before one is measured: force proportional to stiffness (a linear spring).
FIRST_SLOPE = 1.0


def scaled_values(case, scale: float) -> dict[str, float]:
    """{case field: value} with every bond type's k_n and k_s multiplied by ``scale``."""
    return {f"bonds.{pair}.{key}": scale * getattr(case.bonds[pair], key)
            for pair in case.bond_type_names for key in ("kn_N_m3", "ks_N_m3")}


def scaled(case, scale: float):
    """The case with every bond type's k_n and k_s multiplied by ``scale``."""
    return case.with_values(scaled_values(case, scale))


def next_scale(history: list[tuple[float, float]], target: float, rel_tol: float, bounds: tuple[float, float],
               trusted_fraction: float = 0.0) -> tuple[float | None, str]:
    """The next factor to run, or (None, why the search stops).

    ``history`` holds (factor, response) pairs with positive responses. A slope is measured only
    between points whose response is at least ``trusted_fraction`` of the target: below it the
    force may be the contacts', barely feeling the bonds (at Table 1's values), and a secant
    through it would overshoot by orders of magnitude; without two such points the step assumes
    ``FIRST_SLOPE`` from the trusted point, or with none from the factor furthest towards the
    target. Factors stay within ``bounds``.
    """
    x = np.log([s for s, _ in history])
    g = np.log([v for _, v in history]) - math.log(target)
    best = int(np.argmin(np.abs(g)))
    if abs(g[best]) <= math.log1p(rel_tol):
        return None, f"within {rel_tol:.0%} of the target"
    trusted = np.flatnonzero(g >= math.log(trusted_fraction)) if trusted_fraction > 0 else np.arange(g.size)
    above, below = trusted[g[trusted] > 0], trusted[g[trusted] < 0]
    if above.size and below.size:
        i, j = above[np.argmin(g[above])], below[np.argmax(g[below])]
    elif trusted.size >= 2:
        i, j = trusted[np.argsort(np.abs(g[trusted]))[:2]]
    elif trusted.size == 1:
        i, j = trusted[0], None
    else:
        # Nothing trusted: the force is the contacts', and it need not even rise with the
        # factor (measured at 12 mm: 6.6 N at x1, 3.4 N at x4.35). Step on from the factor
        # furthest in the target's direction, so the search cannot fall back to a factor
        # already run.
        i, j = (int(np.argmax(x)) if np.all(g < 0) else int(np.argmin(x)) if np.all(g > 0) else best), None
    if j is None:
        slope = FIRST_SLOPE
    else:
        slope = (g[i] - g[j]) / (x[i] - x[j])
        if not slope > 0:
            return None, (f"the response does not rise with the bond stiffness (runs at factors "
                          f"{math.exp(x[j]):.4g} and {math.exp(x[i]):.4g}): the DEM's scatter exceeds the trend")
    lo, hi = np.log(bounds)
    step = float(np.clip(x[i] - g[i] / slope, lo, hi))
    if np.any(np.isclose(x, step, rtol=0, atol=1e-6)):
        return None, (f"the target lies beyond the allowed factors {bounds[0]:g}-{bounds[1]:g}"
                      if step in (lo, hi) else "the next factor was already run")
    return math.exp(step), ""
