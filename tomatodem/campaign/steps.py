"""The pure parts of the calibration workflow: designs in natural units, the bracket an
ascent path puts around the target, response-surface designs for any number of factors,
and the validation errors. No runs, no files."""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import numpy as np
import pandas as pd

from ..case.factors import factor
from ..case.schema import rule_at
from ..doe.bbd import box_behnken
from ..doe.levels import bounded_to_natural, natural_column_name, natural_to_bounded
from ..doe.screen import FractionalFactorial
from ..errors import CaseError


def code_name(code: str) -> str:
    """x3 -> X3, the design-column name of a factor."""
    return factor(code).code.upper()


def factor_scale(case, code: str, half_range: float) -> tuple[float, float]:
    """(mid, half-width) of a factor's coded unit on its design axis (``Factor.to_design``: log10
    for a log factor), design value = mid + X x half-width: the paper's factors +-``half_range``
    of the case's value, an extra factor (x22..) its own range."""
    f = factor(code)
    if f.low is not None:
        lo, hi = f.to_design(f.low), f.to_design(f.high)
        return (lo + hi) / 2, (hi - lo) / 2
    centre = float(case.get(f.field))
    return centre, half_range * abs(centre)


def natural_level(case, code: str, coded: float, half_range: float) -> float:
    """The natural value of a factor at a coded level of the screen's scale."""
    mid, unit = factor_scale(case, code, half_range)
    return factor(code).from_design(mid + unit * coded)


def coded_level(case, code: str, natural: float, half_range: float) -> float:
    """The inverse of ``natural_level``."""
    mid, unit = factor_scale(case, code, half_range)
    return (factor(code).to_design(natural) - mid) / unit


def between_bounds(codes: list[str], coded, bounds) -> np.ndarray:
    """Natural levels of coded points in a region given by natural (low, high) per factor: X = -1
    and +1 at the bounds, linear between them on each factor's design axis (log10 for a log factor)."""
    fs = [factor(c) for c in codes]
    axis = [(f.to_design(lo), f.to_design(hi)) for f, (lo, hi) in zip(fs, bounds)]
    design = np.atleast_2d(bounded_to_natural(np.atleast_2d(coded), axis))
    return np.column_stack([[f.from_design(v) for v in design[:, j]] for j, f in enumerate(fs)])


def within_bounds(codes: list[str], natural, bounds) -> np.ndarray:
    """The inverse of ``between_bounds`` (one point)."""
    fs = [factor(c) for c in codes]
    axis = [(f.to_design(lo), f.to_design(hi)) for f, (lo, hi) in zip(fs, bounds)]
    return natural_to_bounded(np.array([f.to_design(v) for f, v in zip(fs, natural)]), axis)


def extra_mids(codes: list[str]) -> dict[str, float]:
    """{case field: middle of its range} of the extra factors among ``codes`` (on its design
    axis: the geometric middle of a log factor's): the campaign's centre sits there."""
    return {factor(c).field: natural_level(None, c, 0.0, 0.0) for c in codes if factor(c).low is not None}


def scales_note(codes: list[str]) -> dict[str, str]:
    """{design column: how its coded level maps to the natural value}, for the report and JSON."""
    out = {}
    for c in codes:
        f = factor(c)
        if f.low is None:
            continue
        mid = natural_level(None, c, 0.0, 0.0)
        unit = factor_scale(None, c, 0.0)[1]
        value = f"log10 {f.field} - log10 {mid:.4g}" if f.scale == "log" else f"{f.field} - {mid:.4g}"
        out[code_name(c)] = f"{f.scale}: X = ({value}) / {unit:.4g}, {f.low:g}..{f.high:g} {f.unit}".rstrip()
    return out


def screen_design(case, codes: list[str], n_runs: int, half_range: float) -> tuple[FractionalFactorial, pd.DataFrame]:
    """The two-level screen around the case's own values (an extra factor over its own range),
    coded and natural columns."""
    design = FractionalFactorial.standard(len(codes), n_runs, names=[code_name(c) for c in codes])
    df = design.frame()
    for c in codes:
        df[natural_column_name(code_name(c))] = [natural_level(case, c, x, half_range)
                                                 for x in df[code_name(c)].to_numpy(float)]
    return design, df


def natural_values(row: pd.Series, codes: list[str]) -> dict[str, float]:
    """{case field: natural value} for the factors of a design row."""
    return {factor(c).field: float(row[natural_column_name(code_name(c))]) for c in codes}


# A path may not take a paper factor below this fraction of its centre (stiffness, strength and
# bond radius must stay positive).
MIN_FRACTION_OF_CENTRE = 0.1


def path_step(s_star: float, direction, paper: list[bool], points: int, half_range: float) -> float:
    """Coded step per point of the key factor (|direction| = 1 on it) along a steepest path.

    ``s_star``: where the screen's plane puts the objective's minimum along the path, in key
    units (``ensemble.path_minimum``). The paper steps one coded unit (20 %) per point; when the
    minimum lies further, the step grows so the path reaches it halfway, never below one unit.
    Capped so no falling paper factor goes below ``MIN_FRACTION_OF_CENTRE`` of its centre at the
    last point (an extra factor is clamped to its valid range instead: ``clamp_to_valid``).
    """
    d = np.asarray(direction, float)
    halfway = (points - 1) / 2
    step = max(1.0, s_star / halfway) if np.isfinite(s_star) else 1.0
    falling = np.abs(d[(d < 0) & np.asarray(paper, bool)])
    if falling.size:
        step = min(step, (1 - MIN_FRACTION_OF_CENTRE) / half_range / ((points - 1) * falling.max()))
    return float(step)


def valid_range(code: str) -> tuple[float, float]:
    """The closed interval a factor's case field allows: the factor's own ``valid`` range, or
    the case schema's (an open end such as a stiffness's ``(0, ...`` moved inward by one float
    step)."""
    f = factor(code)
    return f.valid if f.valid is not None else rule_at(f.field).valid_interval()


def clamp_to_valid(values: dict[str, float], codes: list[str]) -> dict[str, float]:
    """Natural values of the factors clipped into their valid range. Every step that moves
    factors (the ascent path, the confirmation points) goes through this: a step past a factor's
    range stops at its bound and the other factors go on, rather than the campaign stopping on a
    case the schema refuses."""
    out = dict(values)
    for c in codes:
        f = factor(c)
        if f.field in out:
            out[f.field] = float(np.clip(out[f.field], *valid_range(c)))
    return out


def held_at_bound(wanted: dict[str, float], clamped: dict[str, float], codes: list[str], **where) -> list[dict]:
    """One record per factor that ``clamp_to_valid`` held at a bound (``where``: e.g. point=3)."""
    return [{**where, "factor": code_name(c), "wanted": wanted[factor(c).field], "held_at": clamped[factor(c).field]}
            for c in codes if clamped.get(factor(c).field) != wanted.get(factor(c).field)]


def held_note(held: list[dict]) -> str:
    """The sentence the summary and report add for factors held at a bound ('' for none)."""
    first: dict[str, dict] = {}
    for h in held:
        first.setdefault(h["factor"], h)
    parts = [f"{n} at {h['held_at']:.4g} (its valid bound) from point {h['point']}" for n, h in first.items()]
    return "; held at a bound of its valid range: " + ", ".join(parts) if parts else ""


def region_bounds(path: pd.DataFrame, bracket: dict, names: list[str], units: dict[str, float]) -> dict:
    """The response-surface region of each factor: from its level at the bracket's low point to
    the one at its high point. A factor held at a bound at both (or one the path does not move)
    would have an empty region; it reaches to the path's nearest distinct level on the inner
    side, or failing that one coded unit (``units``, on the factor's design axis) each way inside
    its valid range, so the surface still spans it."""
    out = {}
    for n in names:
        f = factor(n.lower())
        col = path[natural_column_name(n)].to_numpy(float)
        a, c = col[bracket["low"]], col[bracket["high"]]
        lo, hi = min(a, c), max(a, c)
        if lo == hi:
            lo_ok, hi_ok = valid_range(n.lower())
            below, above = col[col < lo], col[col > hi]
            if hi >= hi_ok and below.size:
                lo = float(below.max())
            elif lo <= lo_ok and above.size:
                hi = float(above.min())
            else:
                lo = max(f.from_design(f.to_design(lo) - units[n]), lo_ok)
                hi = min(f.from_design(f.to_design(hi) + units[n]), hi_ok)
        out[n] = (float(lo), float(hi))
    return out


def bracket(objectives: list[float]) -> dict:
    """The path points that bound the response-surface region.

    As in the paper: the point of least objective, and its neighbours on either side (the
    paper's trials 1 and 3 around trial 2). At an end of the path the region is that point and
    its one neighbour; ``reached`` says whether the path passed the minimum (it lies inside).
    """
    r = np.asarray(objectives, float)
    if r.size < 2 or not np.any(np.isfinite(r)):
        raise CaseError("ascent", "need at least two points with a finite objective on the path")
    closest = int(np.nanargmin(np.where(np.isfinite(r), r, np.nan)))
    low, high = max(closest - 1, 0), min(closest + 1, r.size - 1)
    return {"closest": closest, "low": low, "high": high, "reached": bool(0 < closest < r.size - 1)}


def response_surface_design(factors: list[str], low: list[float], high: list[float], centre_points: int,
                            seed: int) -> pd.DataFrame:
    """Box-Behnken for three or more factors; for one or two (where no Box-Behnken exists) the
    3^k full factorial, which is the face-centred design with the same three levels."""
    if len(factors) >= 3:
        return with_natural_columns(box_behnken(factors, low, high, centre_points=centre_points, seed=seed),
                                    factors, low, high)
    grid = np.array(list(itertools.product((-1, 0, 1), repeat=len(factors))), float)
    extra = np.zeros((max(centre_points - 1, 0), len(factors)))
    coded = np.vstack([grid, extra])
    order = np.random.default_rng(seed).permutation(len(coded))
    df = pd.DataFrame({"run_order": np.arange(1, len(coded) + 1), "std_order": order + 1})
    coded = coded[order]
    for j, f in enumerate(factors):
        df[f] = coded[:, j].astype(int)
    return with_natural_columns(df, factors, low, high)


def with_natural_columns(df: pd.DataFrame, factors: list[str], low, high) -> pd.DataFrame:
    """The design's natural columns from its coded ones, between the bounds on each factor's own
    axis (``between_bounds``: a log factor's levels are equal ratios)."""
    natural = between_bounds([f.lower() for f in factors], df[factors].to_numpy(float), list(zip(low, high)))
    out = df.copy()
    for j, f in enumerate(factors):
        out[natural_column_name(f)] = natural[:, j]
    return out


def centre_replicate_index(df: pd.DataFrame, factors: list[str]) -> np.ndarray:
    """0, 1, 2, ... for the successive centre points of a design, -1 elsewhere: replicate k
    is packed with seed + k, so pure error measures the packing's randomness."""
    centre = (df[factors].to_numpy(float) == 0).all(axis=1)
    out = np.full(len(df), -1)
    out[centre] = np.arange(centre.sum())
    return out


# A confirmation step may not leave the response-surface region by more than this (coded units):
# beyond it the fitted quadratic is an extrapolation.
CONFIRMATION_REACH = 1.5


def confirmation_step(point, grad, response: float, target: float, lowest=None) -> np.ndarray:
    """The next coded point after a confirmation run missed the target: a Newton step on the real
    model, along the fitted surface's gradient (its slope is trusted, its level is not: the
    level is what the run just measured). Clipped to +-``CONFIRMATION_REACH`` and, per factor, to
    no lower than ``lowest`` (coded; see ``coded_floor``)."""
    grad = np.asarray(grad, float)
    norm = float(grad @ grad)
    if not norm > 0:
        raise CaseError("confirmation", "the fitted surface is flat at the optimum: no direction to correct along")
    step = np.asarray(point, float) + (target - response) * grad / norm
    low = -CONFIRMATION_REACH if lowest is None else np.maximum(-CONFIRMATION_REACH, np.asarray(lowest, float))
    return np.clip(step, low, CONFIRMATION_REACH)


def bracketing_step(points, responses, target: float) -> np.ndarray | None:
    """Once the confirmation runs lie on both sides of the target, the next point is on the line
    between the closest run below it and the closest above, where the line through their two
    responses meets the target (regula falsi on the real model). The surface's gradient is a fit
    to scattered runs; two real runs that bracket the target are better evidence of where it is
    (measured on the epsd2 quick campaign: from a run 7.1 % high and one 12.3 % low, a Newton step
    along the surface's gradient gave 7.3 % high, the point on the line between them 0.09 %).
    None while every run is on one side."""
    f = np.asarray(responses, float)
    below, above = np.flatnonzero(f < target), np.flatnonzero(f > target)
    if not below.size or not above.size:
        return None
    i, j = below[np.argmax(f[below])], above[np.argmin(f[above])]
    a, b = np.asarray(points[i], float), np.asarray(points[j], float)
    return a + (target - f[i]) / (f[j] - f[i]) * (b - a)


def coded_floor(centres, bounds) -> np.ndarray:
    """The coded level of ``MIN_FRACTION_OF_CENTRE`` x each factor's centre in the surface's
    bounds: on a region that reaches down near zero, 1.5 coded units below it can be a negative
    stiffness or bond radius (measured: a bond radius of -4e-5 m on a 2 mm test campaign)."""
    lo, hi = np.array(bounds, float).T
    floor = MIN_FRACTION_OF_CENTRE * np.asarray(centres, float)
    return (floor - (lo + hi) / 2) / ((hi - lo) / 2)


def relative_error(simulated: float, measured: float) -> float:
    return abs(simulated - measured) / abs(measured)


def validation_features(values_by_feature: dict[str, list[float]], measured: dict[str, float]) -> dict:
    """Per Fig. 9 number: measured, ensemble mean, sd, n and the mean's error (%)."""
    from .ensemble import summary

    out = {}
    for name, values in values_by_feature.items():
        s = summary(values)
        out[name] = {"measured": measured[name], **s, "error_pct": 100 * relative_error(s["mean"], measured[name])}
    return out


def optimised_meta(case_name: str, targets_spec: str, targets, packings: int, solver: str, fidelity: str,
                   chosen: str) -> dict[str, str]:
    """meta.name and meta.description of a campaign's optimised.toml: what it was calibrated to
    (every target's measured value) and how (the entry, the ensemble, the point chosen), instead
    of the centre case's own words. Within the schema's limits (name pattern, 200 characters)."""
    tag = Path(str(targets_spec)).stem if str(targets_spec).endswith(".csv") else str(targets_spec)
    name = re.sub(r"[^a-z0-9._-]+", "-", f"{case_name}-{tag}".lower()).strip("-._")[:64] or "optimised"
    to = ", ".join(f"{t.feature} {t.measured:g} {t.unit}" for t in targets)
    text = f"Calibrated by tomatodem calibrate to {to}; {chosen}, {packings} packings a point, {solver} {fidelity}"
    text = "".join(ch if " " <= ch <= "~" else "?" for ch in text)
    return {"meta.name": name, "meta.description": text if len(text) <= 200 else text[:197] + "..."}
