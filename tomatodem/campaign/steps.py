"""The pure parts of the calibration workflow: designs in natural units, the bracket an
ascent path puts around the target, response-surface designs for any number of factors,
and the validation errors. No runs, no files."""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd

from ..case.factors import factor, to_natural
from ..doe.bbd import box_behnken
from ..doe.levels import bounded_to_natural, natural_column_name
from ..doe.screen import FractionalFactorial
from ..errors import CaseError

RESPONSE = "F_N"  # the paper's "shear force": the largest force of the curve


def code_name(code: str) -> str:
    """x3 -> X3, the design-column name of a factor."""
    return factor(code).code.upper()


def screen_design(case, codes: list[str], n_runs: int, half_range: float) -> tuple[FractionalFactorial, pd.DataFrame]:
    """The two-level screen around the case's own values, coded and natural columns."""
    design = FractionalFactorial.standard(len(codes), n_runs, names=[code_name(c) for c in codes])
    df = design.frame()
    for c in codes:
        centre = case.get(factor(c).field)
        df[natural_column_name(code_name(c))] = [to_natural(centre, x, half_range) for x in df[code_name(c)]]
    return design, df


def natural_values(row: pd.Series, codes: list[str]) -> dict[str, float]:
    """{case field: natural value} for the factors of a design row."""
    return {factor(c).field: float(row[natural_column_name(code_name(c))]) for c in codes}


# A path may not take a factor below this fraction of its centre (stiffness, strength and
# bond radius must stay positive).
MIN_FRACTION_OF_CENTRE = 0.1


def ascent_step(coefficients: dict[str, float], response_at_centre: float, target: float, points: int,
                half_range: float) -> float:
    """Step of the key (largest) factor, in coded units, for a steepest-ascent path.

    The paper steps one coded unit (20 %) per point. When the screen's plane says the target
    lies further away than the path would reach, the step grows so that the plane reaches the
    target halfway along the path; a steep plane never shrinks it below one unit. A descent
    is capped so no factor falls below ``MIN_FRACTION_OF_CENTRE`` of its centre.
    """
    b = np.array(list(coefficients.values()), float)
    key = np.abs(b).max()
    if key == 0:
        raise CaseError("ascent", "all carried coefficients are zero: no direction to move in")
    per_unit = float(b @ b) / key            # response change per coded unit of the key factor
    halfway = (points - 1) / 2
    step = max(1.0, abs(target - response_at_centre) / (per_unit * halfway))
    # Factor j moves by sign * (b_j / key) * step per point; those moving down must stay
    # above MIN_FRACTION_OF_CENTRE of their centre at the last point.
    sign = 1.0 if target >= response_at_centre else -1.0
    falling = np.abs(b[sign * b < 0])
    if falling.size:
        step = min(step, (1 - MIN_FRACTION_OF_CENTRE) / half_range / ((points - 1) * falling.max() / key))
    return float(step)


def bracket(responses: list[float], target: float) -> dict:
    """The ascent points that bound the response-surface region.

    As in the paper: the point closest to the target, and its neighbours on either side
    (the paper's trials 1 and 3 around trial 2). At an end of the path the region is the
    closest point and its one neighbour; ``reached`` says whether the path crossed the target.
    """
    r = np.asarray(responses, float)
    if r.size < 2 or not np.all(np.isfinite(r)):
        raise CaseError("ascent", "need at least two finite responses on the path")
    closest = int(np.argmin(np.abs(r - target)))
    low, high = max(closest - 1, 0), min(closest + 1, r.size - 1)
    reached = bool(np.any(r <= target) and np.any(r >= target))
    return {"closest": closest, "low": low, "high": high, "reached": reached}


def response_surface_design(factors: list[str], low: list[float], high: list[float], centre_points: int,
                            seed: int) -> pd.DataFrame:
    """Box-Behnken for three or more factors; for one or two (where no Box-Behnken exists) the
    3^k full factorial, which is the face-centred design with the same three levels."""
    if len(factors) >= 3:
        return box_behnken(factors, low, high, centre_points=centre_points, seed=seed)
    grid = np.array(list(itertools.product((-1, 0, 1), repeat=len(factors))), float)
    extra = np.zeros((max(centre_points - 1, 0), len(factors)))
    coded = np.vstack([grid, extra])
    order = np.random.default_rng(seed).permutation(len(coded))
    df = pd.DataFrame({"run_order": np.arange(1, len(coded) + 1), "std_order": order + 1})
    coded = coded[order]
    bounds = list(zip(low, high))
    natural = bounded_to_natural(coded, bounds)
    for j, f in enumerate(factors):
        df[f] = coded[:, j].astype(int)
    for j, f in enumerate(factors):
        df[natural_column_name(f)] = natural[:, j]
    return df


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


def validation_table(features_by_model: dict[str, dict], measured: dict[str, float]) -> pd.DataFrame:
    """Per model: first and maximum (second) peak force and time against the measurement,
    with each relative error (%)."""
    rows = []
    pairs = (("first_peak_force_N", "first_force_N"), ("first_peak_time_s", "first_time_s"),
             ("max_force_N", "second_force_N"), ("max_force_time_s", "second_time_s"))
    for model, feats in features_by_model.items():
        row = {"model": model}
        for feat, key in pairs:
            row[key] = feats.get(feat, float("nan"))
            row[f"{key}_error_pct"] = 100 * relative_error(row[key], measured[key])
        rows.append(row)
    return pd.DataFrame(rows)
