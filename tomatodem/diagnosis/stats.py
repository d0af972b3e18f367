"""Small numerics of the diagnosis: noise, autocorrelation, information criteria, splits, and
the 1-D minimisers the effect fits use. Pure functions of arrays."""

from __future__ import annotations

import math

import numpy as np

# A candidate is worth its parameter only with "strong" evidence: Kass & Raftery's
# 2 ln(Bayes factor) > 6, which BIC differences approximate.
DELTA_BIC_STRONG = -6.0
# Held-out improvement must exceed this many standard deviations of the noise's own
# contribution to the held-out error (a chance improvement is smaller than that 97.7 % of the time).
NOISE_SIGMAS = 2.0


def lag1_autocorrelation(residual) -> float:
    r = np.asarray(residual, float)
    r = r - r.mean()
    denom = float(r @ r)
    if r.size < 3 or denom == 0.0:
        return 0.0
    return float(r[1:] @ r[:-1]) / denom


def effective_n(residual) -> float:
    """n (1 - rho) / (1 + rho): the number of independent samples an AR(1) residual with lag-1
    autocorrelation rho is worth. A negative rho is taken as 0 (no credit for anti-correlation)."""
    n = np.asarray(residual).size
    rho = min(max(lag1_autocorrelation(residual), 0.0), 1.0 - 1e-9)
    return max(n * (1.0 - rho) / (1.0 + rho), 1.0)


def bic(mean_square: float, n_eff: float, k: int) -> float:
    """BIC of a Gaussian fit with unknown variance, counted with n_eff samples."""
    return n_eff * math.log(mean_square) + k * math.log(n_eff)


def delta_bic_curve(ms_candidate: float, ms_baseline: float, n_eff: float, k: int) -> float:
    """BIC(candidate) - BIC(baseline) on the same samples, both counted with the candidate's
    n_eff (the candidate's residual is what is left if the candidate is right)."""
    return bic(ms_candidate, n_eff, k) - bic(ms_baseline, n_eff, 0)


def delta_bic_known(chi2_candidate: float, chi2_baseline: float, n: int, k: int) -> float:
    """BIC difference with known measurement uncertainties: chi^2 + k ln n."""
    return chi2_candidate - chi2_baseline + k * math.log(n)


def noise_sd(values) -> float:
    """The white-noise standard deviation of a sampled curve, from its second differences
    (variance 6 sigma^2 for white noise; a smooth signal contributes almost nothing), made
    robust to the curve's drops with the median absolute deviation."""
    d2 = np.diff(np.asarray(values, float), 2)
    if d2.size == 0:
        return 0.0
    mad = np.median(np.abs(d2 - np.median(d2)))
    return float(1.4826 * mad / math.sqrt(6.0))


def interleaved_blocks(n: int, blocks: int) -> np.ndarray:
    """True for samples in the even-numbered of ``blocks`` contiguous blocks (fit), False for the
    odd ones (held out). Contiguous blocks, not alternate samples: neighbouring samples of a
    curve are correlated, so a held-out sample next to a fitted one would not be new data."""
    edges = np.linspace(0, n, blocks + 1).round().astype(int)
    mask = np.zeros(n, bool)
    for b in range(0, blocks, 2):
        mask[edges[b]:edges[b + 1]] = True
    return mask


def quadratic_vertex(x, y) -> float:
    """Minimiser of the parabola through the lowest of ``y`` and its two neighbours (the two
    nearest at an end), kept inside their bracket; the lowest x when the parabola opens down."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    i = int(np.argmin(y))
    j = min(max(i, 1), x.size - 2)
    xs, ys = x[j - 1:j + 2], y[j - 1:j + 2]
    a, b, _ = np.polyfit(xs, ys, 2)
    if a <= 0:
        return float(x[i])
    return float(np.clip(-b / (2 * a), xs[0], xs[-1]))


def grid_then_refine(loss, lo: float, hi: float, log: bool, points: int = 161) -> float:
    """Minimise a cheap 1-D loss: a dense grid finds the basin (losses of shifted DEM curves
    have many shallow local minima), a bounded Brent search polishes it between the grid
    neighbours of the best point."""
    from scipy.optimize import minimize_scalar

    to, back = (np.log, np.exp) if log else (lambda v: v, lambda v: v)
    grid = np.linspace(to(lo), to(hi), points)
    values = np.array([loss(back(g)) for g in grid])
    i = int(np.argmin(values))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, points - 1)]
    res = minimize_scalar(lambda g: loss(back(g)), bounds=(a, b), method="bounded",
                          options={"xatol": 1e-6 * (grid[1] - grid[0])})
    best = res.x if res.fun <= values[i] else grid[i]
    return float(back(best))


def search_grid(lo: float, hi: float, points: int, log: bool) -> np.ndarray:
    return np.geomspace(lo, hi, points) if log else np.linspace(lo, hi, points)


def pooled(values, window: int) -> np.ndarray:
    """Centred moving average over ``window`` samples (shorter at the ends): a per-sample variance
    from a few packings has only N - 1 degrees of freedom, so one sample where every packing
    happens to drop at once reads as no spread at all; pooled over its neighbours it is stable."""
    v = np.asarray(values, float)
    if window <= 1 or v.size == 0:
        return v.copy()
    c = np.concatenate([[0.0], np.cumsum(v)])
    half = window // 2
    lo = np.clip(np.arange(v.size) - half, 0, v.size)
    hi = np.clip(np.arange(v.size) + half + 1, 0, v.size)
    return (c[hi] - c[lo]) / (hi - lo)


def t_inflation(n: int) -> float:
    """E[z^2] of a new draw standardised by an n-member sample's variance: the Student t second
    moment (n - 1) / (n - 3); 3 for fewer than 4 members (where it is unbounded), 1 for one
    member (no spread estimated: the noise alone)."""
    if n <= 1:
        return 1.0
    return (n - 1) / (n - 3) if n > 3 else 3.0
