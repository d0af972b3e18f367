"""Statistics of ensemble responses: one design point run on N packings (seeds).

A DEM run is one realisation of a stem; the campaign's response at a design point is the mean
over N packings and the spread of those packings is the error every fit is judged against
(pure error). Packings are common random numbers: seed k is the same packing at every design
point, so a factor's effect is a difference within each packing, and the packing's own
offset (a stronger or weaker random network) cancels from it instead of adding to it.

The pure error of replicates is the textbook one, sum over points of the squared deviations
of each packing from its point's mean, with (N - 1) x points degrees of freedom. Under common
random numbers it is conservative for effects: it still holds the packing-to-packing offset
that the effects no longer carry.

The objective of a multi-target campaign is a least-squares sum of standardised residuals,
J = sum_t ((mean_t - measured_t) / s_t)^2 with s_t^2 = u_t^2 + se_t^2: u_t the target's
measurement uncertainty and se_t the standard error of the ensemble mean. Not a desirability:
a desirability folds every miss into one number in (0, 1) whose value says nothing about which
target is missed by how much, and a product of desirabilities hides a trade-off (one target
met, one missed badly) behind a middling score. A standardised residual z_t is each target's
miss in its own uncertainty, read off directly, and J is chi-square-like: J ~ (number of
targets) means the model meets the test within its uncertainties.

Pure functions; no runs, no files.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats


def summary(values) -> dict:
    """Mean, sample standard deviation (ddof 1) and n of the finite values (a failed packing is
    NaN and is left out); sd is NaN below two values."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    n = int(v.size)
    mean = float(v.mean()) if n else float("nan")
    sd = float(v.std(ddof=1)) if n > 1 else float("nan")
    return {"mean": mean, "sd": sd, "n": n}


def standard_error(sd: float, n: int) -> float:
    """Standard error of an ensemble mean; 0 for one packing (no spread measured: the campaign
    then trusts the target's own uncertainty alone)."""
    if n < 2 or not math.isfinite(sd):
        return 0.0
    return sd / math.sqrt(n)


def pure_error(groups) -> tuple[float, int]:
    """SS and df of replicates: each group is one design point's packings. SS = sum over
    groups of sum (y - group mean)^2, df = sum (n_g - 1); NaNs (failed packings) are dropped."""
    ss, df = 0.0, 0
    for g in groups:
        y = np.asarray(g, float)
        y = y[np.isfinite(y)]
        if y.size:
            ss += float(((y - y.mean()) ** 2).sum())
            df += int(y.size) - 1
    return ss, df


def lack_of_fit(residual_ss: float, residual_df: int, pure_ss: float, pure_df: int) -> dict:
    """Split a fit's residual (to every packing's response) into lack of fit and pure error:
    F = MS(lack of fit) / MS(pure error) on (df_lof, df_pe) degrees of freedom. NaN where a
    part has no degrees of freedom or the pure error is zero."""
    df_lof = residual_df - pure_df
    ss_lof = residual_ss - pure_ss
    ms_lof = ss_lof / df_lof if df_lof > 0 else float("nan")
    ms_pe = pure_ss / pure_df if pure_df > 0 else float("nan")
    if df_lof > 0 and pure_df > 0 and ms_pe > 0:
        f = ms_lof / ms_pe
        p = float(stats.f.sf(f, df_lof, pure_df))
    else:
        f = p = float("nan")
    return {"lof_ss": ss_lof, "lof_df": df_lof, "lof_ms": ms_lof, "pe_ss": pure_ss, "pe_df": pure_df,
            "pe_ms": ms_pe, "F": f, "p": p}


def effect_standard_error(pure_ms: float, runs: int, packings: int) -> float:
    """Standard error of a two-level main effect (mean at +1 minus mean at -1) of an orthogonal
    design of ``runs`` points on ``packings`` packings each: each mean averages runs x packings / 2
    responses, so var = 4 sigma^2 / (runs x packings)."""
    if not math.isfinite(pure_ms) or runs * packings == 0:
        return float("nan")
    return 2.0 * math.sqrt(pure_ms / (runs * packings))


def combined_uncertainty(u: float, se: float) -> float:
    """The s of a standardised residual: the target's uncertainty and the ensemble mean's
    standard error, independent, in quadrature."""
    return math.sqrt(u * u + se * se)


def standardised_residuals(means, measured, u, se) -> np.ndarray:
    """z_t = (mean_t - measured_t) / sqrt(u_t^2 + se_t^2); a NaN mean (no such peak) stays NaN."""
    m, y = np.asarray(means, float), np.asarray(measured, float)
    s = np.sqrt(np.asarray(u, float) ** 2 + np.asarray(se, float) ** 2)
    return (m - y) / s


def objective(means, measured, u, se) -> float:
    """J = sum z_t^2 (see the module docstring); inf when a target has no finite model value."""
    z = standardised_residuals(means, measured, u, se)
    return float(np.sum(z**2)) if np.all(np.isfinite(z)) else float("inf")


def objective_gradient(means, measured, sigma, slopes) -> np.ndarray:
    """dJ/dX of J = sum ((m_t - y_t) / s_t)^2 where each m_t is linear in the coded factors with
    the coefficients ``slopes[t]`` (dm_t/dX_j): 2 sum_t (m_t - y_t) / s_t^2 * slopes[t]."""
    m, y, s = (np.asarray(a, float) for a in (means, measured, sigma))
    b = np.atleast_2d(np.asarray(slopes, float))
    return 2.0 * ((m - y) / s**2) @ b


def path_minimum(means, measured, sigma, rates) -> float:
    """Where along a straight path the linearised objective is least: m_t(s) = m_t + s a_t with
    a_t = ``rates[t]`` (response change per unit of path), so J(s) is a parabola with its
    minimum at s* = -sum (m_t - y_t) a_t / s_t^2 / sum a_t^2 / s_t^2. NaN when no response moves."""
    m, y, s, a = (np.asarray(v, float) for v in (means, measured, sigma, rates))
    den = float(np.sum(a**2 / s**2))
    if den == 0:
        return float("nan")
    return float(-np.sum((m - y) * a / s**2) / den)


def band(curves, grid) -> dict:
    """Ensemble mean and sd of force curves on a common time grid: each (time, force) curve is
    interpolated linearly onto ``grid`` (no extrapolation: outside a curve's own span it does
    not count), then per grid time mean, sd (ddof 1) and n of the curves that cover it."""
    grid = np.asarray(grid, float)
    rows = []
    for t, f in curves:
        t, f = np.asarray(t, float), np.asarray(f, float)
        rows.append(np.where((grid >= t[0]) & (grid <= t[-1]), np.interp(grid, t, f), np.nan))
    values = np.vstack(rows)
    n = np.isfinite(values).sum(axis=0)
    mean = np.array([float(col[np.isfinite(col)].mean()) if k else np.nan for col, k in zip(values.T, n)])
    sd = np.array([float(col[np.isfinite(col)].std(ddof=1)) if k > 1 else np.nan for col, k in zip(values.T, n)])
    return {"time_s": grid, "mean": mean, "sd": sd, "n": n}
