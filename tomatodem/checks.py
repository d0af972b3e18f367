"""Checks that justify a fidelity preset: quasi-static speed-up and segment length.

Both compare two real runs of the same case. Curves are compared on blade travel, after the
same smoothing the feature extraction uses (``features.SMOOTH_M``), because single-sample
rattle is not what a speed-up or a shorter segment is suspected of changing.
"""

from __future__ import annotations

import numpy as np

from .features import SMOOTH_M, moving_average


def smoothed_on(x_grid, displacement_m, force_N, smooth_m: float = SMOOTH_M) -> np.ndarray:
    x = np.asarray(displacement_m, float)
    f = np.asarray(force_N, float)
    step = np.median(np.diff(x))
    window = max(1, int(round(smooth_m / step)))
    return np.interp(x_grid, x, moving_average(f, window))


def curve_change(reference_table, other_table, smooth_m: float = SMOOTH_M, end_m: float | None = None) -> dict:
    """RMS and peak difference of two force-displacement curves, relative to the reference's
    largest (smoothed) force, over the travel both cover (or up to ``end_m``)."""
    end = min(reference_table["displacement_m"].max(), other_table["displacement_m"].max())
    if end_m is not None:
        end = min(end, end_m)
    grid = np.linspace(0.0, end, 2000)
    a = smoothed_on(grid, reference_table["displacement_m"], reference_table["force_N"], smooth_m)
    b = smoothed_on(grid, other_table["displacement_m"], other_table["force_N"], smooth_m)
    scale = float(a.max())
    return {
        "rms_change_pct": 100 * float(np.sqrt(np.mean((a - b) ** 2))) / scale,
        "peak_change_pct": 100 * (float(b.max()) - scale) / scale,
        "reference_peak_N": scale,
        "other_peak_N": float(b.max()),
    }
