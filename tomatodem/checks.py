"""Checks that justify a fidelity preset: quasi-static speed-up and segment length.

Both compare real runs of the same case in two settings on the same packing seeds (common random
numbers), so a setting's effect is a difference within a packing: each setting's features are an
ensemble mean +- sd (n), the effect is the paired difference's mean +- se, and the verdict
(``RULE``) is judged against that uncertainty and, for the speed-up, the chaos floor of a
round-off change. Curves are compared on blade travel, after the same smoothing the feature
extraction uses (``features.SMOOTH_M``), because single-sample rattle is not what a speed-up or a
shorter segment is suspected of changing.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import t as student_t

from .campaign.targets import FEATURES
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


# The features a check judges: what a calibration matches (the shear test's Fig. 9 numbers; a
# bending curve's stiffness and strength). Every other feature is reported, not judged.
JUDGED = {"blade_shear": FEATURES, "three_point_bending": ("initial_slope_N_m", "max_load_N")}
CONFIDENCE = 0.95
RULE = ("a judged feature is within the tolerance when |mean| + t*u <= tolerance, outside when |mean| - t*u > "
        "tolerance, unresolved otherwise; mean is the paired difference's mean over the packings (in % of the "
        "reference setting's mean), u = max(sd of the paired differences, the round-off floor's RMS where the check has one) / "
        "sqrt(n), "
        "t Student's two-sided 95 % quantile at n - 1 degrees of freedom; the check is within when every judged "
        "feature is, outside when any is")


def _finite(values) -> np.ndarray:
    v = np.asarray([np.nan if x is None else x for x in values], float)
    return v[np.isfinite(v)]


def ensemble_stats(values) -> dict:
    """One feature of one setting over its packings: mean +- sd (n); a run without the feature
    (NaN, None) is left out of n."""
    v = _finite(values)
    return {"mean": float(v.mean()) if v.size else float("nan"),
            "sd": float(v.std(ddof=1)) if v.size > 1 else float("nan"), "n": int(v.size)}


def paired_difference(reference, other) -> dict:
    """``other - reference`` packing by packing (the same seed in both), in the feature's unit and
    in % of the reference's mean over the same packings: mean, sd, se = sd / sqrt(n), and the RMS
    (the size of a difference whose mean is zero, such as the round-off floor's). A packing where
    either run lacks the feature is left out."""
    a = np.asarray([np.nan if x is None else x for x in reference], float)
    b = np.asarray([np.nan if x is None else x for x in other], float)
    if a.shape != b.shape:
        raise ValueError(f"paired values need one per packing in both settings, got {a.size} and {b.size}")
    keep = np.isfinite(a) & np.isfinite(b)
    d, n = (b - a)[keep], int(keep.sum())
    scale = abs(float(a[keep].mean())) if n else 0.0
    pct = 100 / scale if scale > 0 else float("nan")
    sd = float(d.std(ddof=1)) if n > 1 else float("nan")
    mean = float(d.mean()) if n else float("nan")
    rms = float(np.sqrt(np.mean(d**2))) if n else float("nan")
    return {"n": n, "mean": mean, "sd": sd, "se": sd / np.sqrt(n) if n > 1 else float("nan"), "rms": rms,
            "mean_pct": mean * pct, "sd_pct": sd * pct, "se_pct": (sd / np.sqrt(n) if n > 1 else float("nan")) * pct,
            "rms_pct": rms * pct, "values_pct": (d * pct).tolist()}


def _t(n: int, confidence: float) -> float:
    return float(student_t.ppf(0.5 + confidence / 2, n - 1))


def judge(mean_pct: float, sd_pct: float, n: int, tolerance_pct: float, floor_pct: float = 0.0,
          confidence: float = CONFIDENCE) -> dict:
    """The verdict on one paired mean difference (``RULE``): within, outside or unresolved, with
    the interval's half width t*u and, when unresolved, the packings that would decide it at
    this mean and scatter (None beyond 1000 or when the mean sits on the tolerance)."""
    s = max(sd_pct, floor_pct) if np.isfinite(sd_pct) else float("nan")
    if n < 2 or not (np.isfinite(mean_pct) and np.isfinite(s)):
        return {"verdict": "unresolved", "uncertainty_pct": float("nan"), "half_width_pct": float("nan"),
                "packings_needed": None}
    u = s / np.sqrt(n)
    half = _t(n, confidence) * u
    m = abs(mean_pct)
    verdict = "within" if m + half <= tolerance_pct else "outside" if m - half > tolerance_pct else "unresolved"
    needed = None
    if verdict == "unresolved":
        margin = abs(tolerance_pct - m)
        needed = next((k for k in range(n + 1, 1001) if _t(k, confidence) * s / np.sqrt(k) < margin), None)
    return {"verdict": verdict, "uncertainty_pct": float(u), "half_width_pct": float(half), "packings_needed": needed}


def overall(verdicts) -> str:
    verdicts = list(verdicts)
    return "outside" if "outside" in verdicts else "within" if verdicts and all(v == "within" for v in verdicts) \
        else "unresolved"


def _columns(runs: list[dict]) -> dict[str, list]:
    names = [k for k in runs[0]] if runs else []
    names += [k for r in runs for k in r if k not in names]
    return {k: [r.get(k) for r in runs] for k in names}


def compare_settings(reference: tuple[str, list[dict]], other: tuple[str, list[dict]], judged, tolerance_pct: float,
                     floor: tuple[str, list[dict]] | None = None) -> dict:
    """Two settings of one case run on the same packings (one features dict per packing, in seed
    order): per numeric feature each setting's mean +- sd (n), the paired difference other -
    reference, and for the ``judged`` features the verdict (``judge``). ``floor`` is a third
    setting, the other's with a round-off change: its paired difference from ``other`` is the
    chaos floor, whose RMS bounds the uncertainty from below."""
    (ref_name, ref_runs), (other_name, other_runs) = reference, other
    settings = [_columns(ref_runs), _columns(other_runs)] + ([_columns(floor[1])] if floor else [])
    missing = [None] * len(ref_runs)
    out = {}
    for name in settings[0]:
        ref, oth, *twin = (s.get(name, missing) for s in settings)
        if not all(v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)) for v in ref + oth):
            continue
        entry = {ref_name: ensemble_stats(ref), other_name: ensemble_stats(oth), "difference": paired_difference(ref, oth)}
        floor_pct = 0.0
        if floor:
            entry[floor[0]] = ensemble_stats(twin[0])
            entry["roundoff_floor"] = paired_difference(oth, twin[0])
            floor_pct = entry["roundoff_floor"]["rms_pct"]
        if name in judged:
            d = entry["difference"]
            entry["judgement"] = judge(d["mean_pct"], d["sd_pct"], d["n"], tolerance_pct,
                                       floor_pct if np.isfinite(floor_pct) else 0.0)
        out[name] = entry
    return out


def loading_changes(slow_tables, fast_tables, twin_tables, tolerance_pct: float) -> dict:
    """The curves of the speed-up check, packing by packing: the loading up to failure (the slow
    run's largest force) and the whole curve, each against the round-off twin's change from the
    fast run (the floor). The loading is the stem's deterministic response and is judged by its
    mean RMS change over the packings (``judge``, the RMS being a size, its mean is >= 0). After
    failure fragments scatter chaotically: two runs that differ only at round-off part there by
    3-17 % RMS (measured), so the whole curve is reported beside its floor, not judged."""
    per = []
    for slow, fast, twin in zip(slow_tables, fast_tables, twin_tables, strict=True):
        end = failure_end_m(slow)
        per.append({"end_m": end, "loading_rms_pct": curve_change(slow, fast, end_m=end)["rms_change_pct"],
                    "loading_floor_rms_pct": curve_change(fast, twin, end_m=end)["rms_change_pct"],
                    "whole_rms_pct": curve_change(slow, fast)["rms_change_pct"],
                    "whole_floor_rms_pct": curve_change(fast, twin)["rms_change_pct"]})
    cols = _columns(per)
    summary = {k: ensemble_stats(v) for k, v in cols.items()}
    load = summary["loading_rms_pct"]
    return {"per_packing": per, **summary,
            "judgement": judge(load["mean"], load["sd"], load["n"], tolerance_pct)}
