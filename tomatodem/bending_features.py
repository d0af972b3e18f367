"""Features of a three-point bending curve (load on the nose against its deflection), the same
for a measured curve and a model's history.

Measured curves do not start at zero: the nose already presses on the root with a preload
(0.2-0.9 N on the maize brace roots, reference/measured/maize-brace-root/), and the first
samples show the supports seating. So nothing is read relative to the first sample:

- **Initial slope**: a Theil-Sen line (the median of all pairwise slopes: robust to the
  single-sample load steps of the testing machine and to the rattle of a DEM curve) through the
  samples of the first rise from ``SLOPE_BAND[0]`` to ``SLOPE_BAND[1]`` of the maximum load,
  the lower end raised to ``PRELOAD_MARGIN`` of the maximum above the first sample's load so the
  preload and the seating after it never enter. One contiguous run of samples (from the first
  reaching the lower level to the first reaching the upper one), so a later dip after a partial
  failure does not join the fit.
- **Contact point**: where that line reaches zero load (the toe compensation of ASTM D790);
  every deflection below is measured from it.
- **Maximum load** and the deflection at it (raw loads: the preload is a real force on the root).
- **Load at break**: the load where the sudden fall that ends the curve begins: a fall of at
  least ``BREAK_DROP`` of the maximum load within ``BREAK_TRAVEL_M`` of deflection (1.2 s at
  the test's 1 mm/min; the slow softening after the maximum falls far slower). A curve that
  does not end in such a fall (the testing machine stopped it at its own break criterion)
  breaks at its last sample. Sudden falls before the end (a partial failure the root survived)
  are not the break.
- **Work to maximum**: the area under the toe-compensated curve from the contact point to the
  maximum: the fitted line's triangle from the contact point to the start of the fit window, then
  the measured curve (trapezoids) to the maximum.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import theilslopes

SLOPE_BAND = (0.10, 0.50)
PRELOAD_MARGIN = 0.05
BREAK_DROP = 0.10
BREAK_TRAVEL_M = 20e-6
BROKEN_FRACTION = 0.10
BROKEN_TRAVEL_M = 100e-6
BROKEN_LEAST = 0.20

BENDING_FEATURE_UNITS = {
    "initial_slope_N_m": "N/m", "contact_deflection_m": "m", "max_load_N": "N",
    "deflection_at_max_m": "m", "load_at_break_N": "N", "work_to_max_J": "J",
}


def slope_window(load, band=SLOPE_BAND, preload_margin: float = PRELOAD_MARGIN) -> tuple[int, int]:
    """The samples [i0, i1) of the first rise through the slope band (see the module text)."""
    f = np.asarray(load, float)
    top = f.max()
    if not top > 0:
        raise ValueError("the load never rises above 0: the nose never met a specimen")
    lo = max(band[0] * top, f[0] + preload_margin * top)
    hi = band[1] * top
    if lo >= hi:
        raise ValueError(f"the preload ({f[0]:.3g}) leaves no slope band below {hi:.3g}")
    i1 = int(np.argmax(f >= hi))
    below = np.flatnonzero(f[:i1] < lo)
    i0 = int(below[-1]) + 1 if below.size else 0
    if i1 - i0 < 3:
        raise ValueError(f"only {i1 - i0} samples between {lo:.3g} and {hi:.3g}: too few for a slope")
    return i0, i1


def initial_slope(deflection, load, **window) -> tuple[float, float]:
    """(slope, intercept) of the Theil-Sen line over the slope window: load = slope x + intercept."""
    x, f = np.asarray(deflection, float), np.asarray(load, float)
    i0, i1 = slope_window(f, **window)
    slope, intercept, _, _ = theilslopes(f[i0:i1], x[i0:i1])
    return float(slope), float(intercept)


def break_index(deflection, load, drop: float = BREAK_DROP, travel: float = BREAK_TRAVEL_M) -> int:
    """The sample where the fall that ends the curve begins (the highest sample of the last run of
    samples from which the load falls by ``drop`` of the maximum within ``travel`` of further
    deflection, that run reaching the end), or the last sample when the curve does not end so."""
    x, f = np.asarray(deflection, float), np.asarray(load, float)
    ends = np.searchsorted(x, x + travel, side="right")
    sudden = np.array([f[i] - f[i:max(e, i + 1)].min() >= drop * f.max() for i, e in enumerate(ends)])
    if not sudden.any() or x[-1] - x[int(np.flatnonzero(sudden)[-1])] > travel:
        return f.size - 1
    last = int(np.flatnonzero(sudden)[-1])
    calm = np.flatnonzero(~sudden[:last])
    first = int(calm[-1]) + 1 if calm.size else 0
    return first + int(np.argmax(f[first:last + 1]))


def work_to_max(deflection, load, slope: float, intercept: float, i0: int) -> float:
    """Area under the toe-compensated curve from the contact point to the maximum load."""
    x, f = np.asarray(deflection, float), np.asarray(load, float)
    top = int(np.argmax(f))
    contact = -intercept / slope
    toe = 0.5 * (slope * x[i0] + intercept) * (x[i0] - contact)
    return float(toe + np.trapezoid(f[i0:top + 1], x[i0:top + 1]))


def broken_through(deflection, load, fraction: float = BROKEN_FRACTION, travel: float = BROKEN_TRAVEL_M) -> int:
    """How many samples the specimen carried: up to and including the first sample from which the
    load stays below ``fraction`` of the maximum so far over ``travel`` of further deflection (the
    section is broken through), that maximum at least ``BROKEN_LEAST`` of the curve's, or all. What follows on a model's curve is the nose
    pressing the broken halves against the supports, a rig's force, not the tissue's; a measured
    curve ends at the testing machine's own break criterion before that."""
    x, f = np.asarray(deflection, float), np.asarray(load, float)
    so_far = np.maximum.accumulate(f)
    # Only once the load has been a fair part of the curve's maximum: a bounce of the nose at first
    # contact (a fast model's) falls to zero from a few per cent of it and is not a break.
    low = (f < fraction * so_far) & (so_far >= BROKEN_LEAST * f.max()) & (so_far > 0)
    ends = np.searchsorted(x, x + travel, side="right")
    for i in np.flatnonzero(low):
        if ends[i] < f.size and low[i:ends[i]].all():
            return int(i) + 1
    return int(f.size)


def bending_features(deflection_m, load_N) -> dict:
    """The features of one curve (deflection in m, load in N), in BENDING_FEATURE_UNITS, read on
    the part of it the specimen carried (``broken_through``)."""
    x, f = np.asarray(deflection_m, float), np.asarray(load_N, float)
    end = broken_through(x, f)
    x, f = x[:end], f[:end]
    slope, intercept = initial_slope(x, f)
    i0, _ = slope_window(f)
    contact = -intercept / slope
    top = int(np.argmax(f))
    return {
        "initial_slope_N_m": slope,
        "contact_deflection_m": contact,
        "max_load_N": float(f[top]),
        "deflection_at_max_m": float(x[top] - contact),
        "load_at_break_N": float(f[break_index(x, f)]),
        "work_to_max_J": work_to_max(x, f, slope, intercept, i0),
    }


__all__ = ["BENDING_FEATURE_UNITS", "BREAK_DROP", "BREAK_TRAVEL_M", "BROKEN_FRACTION", "BROKEN_LEAST", "BROKEN_TRAVEL_M", "PRELOAD_MARGIN",
           "SLOPE_BAND", "bending_features", "break_index", "broken_through", "initial_slope", "slope_window", "work_to_max"]
