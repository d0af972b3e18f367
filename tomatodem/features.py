"""Features of a force history: the numbers a shear test is judged by.

Peaks are found on the force smoothed by a centred moving average over a fixed blade travel
(``smooth_m``, default 0.1 mm), so noise of a measured curve or a DEM's bond-by-bond
rattle does not make peaks; a peak counts when its prominence is at least ``prominence``
(default 10 %) of the largest smoothed force. The reported peak force is the smoothed value
(the raw maximum of a noisy curve is biased upwards by about two noise standard deviations).
The *first peak* is the first such peak; the *maximum* is the largest. With one peak they
coincide.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import find_peaks

SMOOTH_M = 0.1e-3
PROMINENCE = 0.10
SLOPE_BAND = (0.1, 0.6)   # fraction of the first peak force between which the initial slope is fitted

FEATURE_UNITS = {
    "first_peak_force_N": "N", "first_peak_time_s": "s", "first_peak_displacement_m": "m",
    "max_force_N": "N", "max_force_time_s": "s", "max_force_displacement_m": "m",
    "initial_slope_N_m": "N/m", "work_J": "J", "bonds_broken": "",
    "n_peaks": "",
}


def moving_average(values: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average; the window shrinks at the ends instead of padding."""
    values = np.asarray(values, float)
    if window <= 1:
        return values.copy()
    half = window // 2
    csum = np.concatenate([[0.0], np.cumsum(values)])
    idx = np.arange(values.size)
    lo = np.clip(idx - half, 0, values.size)
    hi = np.clip(idx + half + 1, 0, values.size)
    return (csum[hi] - csum[lo]) / (hi - lo)


def smoothing_window(displacement_m, smooth_m: float = SMOOTH_M) -> int:
    """Samples in the moving average: ``smooth_m`` of travel at the curve's median spacing."""
    x = np.asarray(displacement_m, float)
    step = np.median(np.diff(x)) if x.size > 1 else 0.0
    return max(1, int(round(smooth_m / step))) if step > 0 else 1


def find_force_peaks(displacement_m, force_N, smooth_m: float = SMOOTH_M, prominence: float = PROMINENCE,
                     window: int | None = None):
    """Indices of the prominent peaks and the smoothed force they were found on. ``window``
    (samples) overrides the one ``smooth_m`` gives at the curve's own spacing."""
    f = np.asarray(force_N, float)
    smooth = moving_average(f, window or smoothing_window(displacement_m, smooth_m))
    top = smooth.max() if smooth.size else 0.0
    if top <= 0:
        return np.array([], int), smooth
    # A peak on the last sample (force still rising when the stroke ends) is a peak too.
    padded = np.concatenate([smooth, [-np.inf]])
    idx, _ = find_peaks(padded, prominence=prominence * top)
    return idx[idx < smooth.size], smooth


def initial_slope(displacement_m, force_N, peak_index: int, band=SLOPE_BAND) -> float:
    """Least-squares slope (N/m) of the rise to the first peak, between band[0] and band[1]
    of the peak force (the toe of first contact and the yield near the peak excluded)."""
    x = np.asarray(displacement_m, float)[: peak_index + 1]
    f = np.asarray(force_N, float)[: peak_index + 1]
    peak = f[-1]
    sel = (f >= band[0] * peak) & (f <= band[1] * peak)
    if sel.sum() < 2:
        return float("nan")
    return float(np.polyfit(x[sel], f[sel], 1)[0])


def features(table, **peak_options) -> dict:
    """Features of a history table (columns time_s, displacement_m, force_N, bonds_intact)."""
    x = table["displacement_m"].to_numpy(float)
    t = table["time_s"].to_numpy(float)
    f = table["force_N"].to_numpy(float)
    peaks, smooth = find_force_peaks(x, f, **peak_options)
    out = {k: float("nan") for k in FEATURE_UNITS}
    out["n_peaks"] = int(peaks.size)
    if peaks.size:
        first = int(peaks[0])
        top = int(peaks[np.argmax(smooth[peaks])])
        out.update(
            first_peak_force_N=float(smooth[first]), first_peak_time_s=float(t[first]),
            first_peak_displacement_m=float(x[first]),
            max_force_N=float(smooth[top]), max_force_time_s=float(t[top]),
            max_force_displacement_m=float(x[top]),
            initial_slope_N_m=initial_slope(x, smooth, first),
        )
    out["work_J"] = float(np.trapezoid(np.clip(f, 0.0, None), x)) if x.size > 1 else 0.0
    if "bonds_intact" in table:
        intact = table["bonds_intact"].to_numpy()
        out["bonds_broken"] = int(intact[0] - intact[-1]) if intact.size else 0
    return out
