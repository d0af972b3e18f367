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


def stiffness_scaled(case, scale: float) -> dict[str, float]:
    """{case field: value} multiplying every bond type's k_n and k_s by ``scale``: the
    stiffnesses keep the case's (Table 1's) ratios between layers and between normal and shear."""
    out = {}
    for name in case.bond_type_names:
        bond = case.bonds[name]
        out[f"bonds.{name}.kn_N_m3"] = bond.kn_N_m3 * scale
        out[f"bonds.{name}.ks_N_m3"] = bond.ks_N_m3 * scale
    return out


# One re-centring step multiplies the stiffness by at most this (and divides by at most this).
MAX_SCALE_STEP = 100.0
# The re-centring secant trusts two points only when both carry this fraction of the target
# and their slope is a power in this range.
BONDED_FRACTION = 0.25
EXPONENT_RANGE = (0.5, 2.0)


def next_stiffness_scale(scales: list[float], responses: list[float], target: float) -> float:
    """The next common stiffness multiplier of the re-centring search.

    Once bonds carry the load, the peak force follows a power law of the bond stiffness
    (measured on the quick segment: exponent 1.07 between 30x and 100x Table 1), so the search
    is a secant on log F against log s through the two points nearest the target, when both
    give at least ``BONDED_FRACTION`` of the target and the slope is a plausible power
    (``EXPONENT_RANGE``). Otherwise, e.g. from Table 1's values where the contacts carry the
    force and it barely feels the bonds, it assumes F proportional to s. A step is capped at
    ``MAX_SCALE_STEP`` either way.
    """
    s = np.asarray(scales, float)
    f = np.asarray(responses, float)
    if s.size == 0 or s.size != f.size or not np.all(np.isfinite(f)) or np.any(f <= 0) or np.any(s <= 0):
        raise CaseError("recentre", "need matching positive scales and responses")
    near = np.argsort(np.abs(np.log(f / target)))[:2]
    exponent = 1.0
    if near.size == 2 and s[near[0]] != s[near[1]] and np.all(f[near] >= BONDED_FRACTION * target):
        slope = float(np.log(f[near[0]] / f[near[1]]) / np.log(s[near[0]] / s[near[1]]))
        if EXPONENT_RANGE[0] <= slope <= EXPONENT_RANGE[1]:
            exponent = slope
    step = (target / f[near[0]]) ** (1.0 / exponent)
    return float(s[near[0]] * np.clip(step, 1.0 / MAX_SCALE_STEP, MAX_SCALE_STEP))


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
