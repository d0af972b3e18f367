"""Checks that justify a fidelity preset: quasi-static speed-up and segment length.

Both compare real runs of the same case. Curves are compared on blade travel, after the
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


# A change of the time step this small is round-off for the physics, yet after the stem fails
# the fragments' trajectories diverge from it as much as from any real change (measured on the
# calibrated quick case: 17 % whole-curve RMS, against 0.4 % up to the failure).
ROUNDOFF_TIMESTEP = 1e-6


def failure_end_m(table, smooth_m: float = SMOOTH_M) -> float:
    """Blade travel at the curve's largest (smoothed) force: the end of the loading up to failure."""
    x = np.asarray(table["displacement_m"], float)
    grid = np.linspace(0.0, x.max(), 2000)
    smooth = smoothed_on(grid, x, table["force_N"], smooth_m)
    return float(grid[int(np.argmax(smooth))])


def speedup_verdict(slow, fast, twin, tolerance_pct: float) -> dict:
    """Is the speed-up quasi-static? ``slow`` is the run at half the speed-up, ``fast`` the preset's,
    ``twin`` the preset's with the time step changed at round-off (``ROUNDOFF_TIMESTEP``).

    The verdict is on the loading up to failure (the slow run's largest force) and on the peak,
    each run's own largest force, the value a calibration matches; both must move by at most
    ``tolerance_pct``. The loading is the stem's deterministic response. The peak is not cut at
    the slow run's failure: a failure 0.1 mm later would then count as a lower peak (measured on the
    calibrated case at seed 2: 56.45 N and 56.11 N, but 52.20 N before the slower run's failure). After
    failure, fragments scatter chaotically: two runs that differ only at round-off part there by
    3-17 % RMS (measured), so no speed-up can be judged on it point by point. The whole curve's
    change is reported beside that round-off floor.
    """
    end = failure_end_m(slow)
    loading = curve_change(slow, fast, end_m=end)
    whole = curve_change(slow, fast)
    ok = abs(loading["rms_change_pct"]) <= tolerance_pct and abs(whole["peak_change_pct"]) <= tolerance_pct
    return {"to_failure": {"end_m": end, **loading}, "whole": whole,
            "roundoff_floor": curve_change(fast, twin), "within_tolerance": bool(ok)}


def segment_verdict(segment_peaks_N, full_peaks_N, tolerance_pct: float) -> dict:
    """The quick segment's mean peak force against the full stem's, over packing seeds.

    One run of each cannot resolve a few per cent: the peak scatters by about 12 % between
    packings of the same case (measured), and the two lengths are different packings. The
    verdict is on the difference of the means; its standard error (from both samples' scatter)
    says how far that difference can be trusted, and is reported, not judged.
    """
    a = np.asarray(segment_peaks_N, float)
    b = np.asarray(full_peaks_N, float)
    diff = 100 * (a.mean() - b.mean()) / b.mean()
    se = float("nan")
    if a.size > 1 and b.size > 1:
        se = 100 * float(np.sqrt(a.var(ddof=1) / a.size + b.var(ddof=1) / b.size)) / b.mean()
    return {"segment_peaks_N": a.tolist(), "full_peaks_N": b.tolist(), "segment_mean_N": float(a.mean()),
            "full_mean_N": float(b.mean()), "peak_change_pct": float(diff), "standard_error_pct": se,
            "within_tolerance": bool(abs(diff) <= tolerance_pct)}
