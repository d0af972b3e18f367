"""Calibrating one tissue on measured roots, each at its own section, and judging it on held-out
ones: the pure parts (design, fit, objective, cost, baseline); the runs are `tomatodem roots`.

Two factors on log scales, both common to every bond type (the case's ratios between k_n and
k_s, sigma_max and tau_max kept): a stiffness factor on every k_n, k_s and a strength factor on
every sigma_max, tau_max. Why two are enough: once bonds carry the load, a bonded beam's slope is
linear in its springs and its failure load in its strengths (a stress criterion reached at a load
that does not depend on how stiff the bonds are), so in logs the two responses of a root are
planes, log y = a_root + b_k log s_k + b_s log s_s with exponents common to all roots; the
design measures the exponents (expected near (1, 0) for the slope and (0, 1) for the maximum
load) instead of assuming them.

The design is a star of three points around a centre, the centre and each factor times
``step`` alone, on the same packings (common random numbers: a factor's effect is a difference
within each packing, so the arms need fewer packings than the centre). The fit is ordinary least squares of every (root, point,
packing) response on a root offset and the two log factors.

The objective: J(u) = sum over roots and responses of z^2, z = (log model - log measured) / s,
with s the response's combined uncertainty (the measured feature's own reading, in log, and the
ensemble mean's standard error at the centre, in log: ``ensemble.combined_uncertainty``). The
model is linear in u = (log s_k, log s_s), so J is quadratic and its minimum is the solution of
2 x 2 normal equations; with two responses and two factors both responses' mean log residuals
over the training roots are met exactly, and J says how far single roots stay from their own
curves (a root-to-root scatter no common tissue removes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .bending_features import BENDING_FEATURE_UNITS
from .beam import hollow_ellipse_second_moment, modulus_from_slope, three_point_slope
from .campaign.ensemble import combined_uncertainty, standard_error, summary
from .errors import CaseError
from .held_out import is_held_out

RESPONSES = ("initial_slope_N_m", "max_load_N")
FEATURE_COLUMNS = tuple(BENDING_FEATURE_UNITS)
FACTORS = ("stiffness", "strength")
# The measured features' own uncertainty in log units: the Theil-Sen slope of a curve moves by a
# few per cent with the window (docs/bending.md), the maximum load is read to the machine's mN.
MEASUREMENT_LOG_U = {"initial_slope_N_m": 0.05, "max_load_N": 0.02}
# CPU seconds per particle and step of a bending run on LIGGGHTS: 54.8 s for 1,982 particles x
# 80,280 steps, 110 s for 2,021 x 161,367 (docs/journal.md, brace roots). Only for estimates.
CPU_S_PER_PARTICLE_STEP = 3.4e-7


def tissue_values(case, stiffness: float, strength: float) -> dict[str, float]:
    """{case field: value}: every bond type's k_n, k_s times ``stiffness`` and sigma_max, tau_max
    times ``strength``."""
    values = {}
    for pair in case.bond_type_names:
        bond = case.bonds[pair]
        values.update({f"bonds.{pair}.kn_N_m3": stiffness * bond.kn_N_m3, f"bonds.{pair}.ks_N_m3": stiffness * bond.ks_N_m3,
                       f"bonds.{pair}.sigma_max_Pa": strength * bond.sigma_max_Pa,
                       f"bonds.{pair}.tau_max_Pa": strength * bond.tau_max_Pa})
    return values


def star_design(centre: tuple[float, float], step: float, packings: int, arm_packings: int) -> list[tuple]:
    """(stiffness, strength, seeds): the centre on seeds 1..``packings``, then each factor times
    ``step`` alone on seeds 1..``arm_packings`` (the centre's first packings: an arm's effect is a
    difference within a packing, so it needs fewer packings than the centre's level)."""
    if not (step > 1.0 and all(c > 0 for c in centre)) or not 1 <= arm_packings <= packings:
        raise ValueError("factors must be > 0, the step > 1 and 1 <= arm packings <= packings")
    k, s = centre
    centre_seeds, arm_seeds = tuple(range(1, packings + 1)), tuple(range(1, arm_packings + 1))
    return [(k, s, centre_seeds), (k * step, s, arm_seeds), (k, s * step, arm_seeds)]


@dataclass(frozen=True)
class PlaneFit:
    """log y = offset[root] + exponents . (log s_k, log s_s) for one response (natural logs)."""

    response: str
    exponents: np.ndarray          # (b_k, b_s)
    exponent_se: np.ndarray        # their standard errors from the fit's residual
    offsets: dict                  # root name -> a_root
    residual_sd: float             # sd of the fit's residuals (log): packing scatter + lack of fit
    dof: int

    def predict_log(self, root: str, stiffness: float, strength: float) -> float:
        return float(self.offsets[root] + self.exponents @ np.log([stiffness, strength]))


def fit_plane(rows: list[dict], response: str) -> PlaneFit:
    """Least squares of log ``response`` of every finite row (keys root, stiffness, strength and
    the response) on one offset per root and the two log factors."""
    rows = [r for r in rows if np.isfinite(r.get(response, np.nan)) and r[response] > 0]
    names = sorted({r["root"] for r in rows})
    if not names:
        raise ValueError(f"no finite {response} to fit")
    x = np.zeros((len(rows), len(names) + 2))
    for i, r in enumerate(rows):
        x[i, names.index(r["root"])] = 1.0
        x[i, -2:] = np.log([r["stiffness"], r["strength"]])
    y = np.log([r[response] for r in rows])
    coef, *_ = np.linalg.lstsq(x, y, rcond=None)
    if np.linalg.matrix_rank(x) < x.shape[1]:
        raise ValueError("the design does not separate the two factors (every root needs the star's three points)")
    resid = y - x @ coef
    dof = len(rows) - x.shape[1]
    sd = float(np.sqrt(resid @ resid / dof)) if dof > 0 else float("nan")
    cov = (sd**2 if dof > 0 else np.nan) * np.linalg.inv(x.T @ x)
    return PlaneFit(response, coef[-2:], np.sqrt(np.diag(cov))[-2:], dict(zip(names, coef[:-2])), sd, dof)


def log_ensemble_se(values) -> float:
    """Standard error of an ensemble mean, in log units (its coefficient of variation over sqrt n)."""
    s = summary(values)
    return standard_error(s["sd"], s["n"]) / s["mean"] if s["n"] and s["mean"] > 0 else 0.0


def solve(fits: dict, measured: dict, sigma: dict) -> dict:
    """The (stiffness, strength) minimising J (module docstring). ``fits``: response -> PlaneFit;
    ``measured``: root -> {response: value}; ``sigma``: root -> {response: s in log}. Returns the
    factors, J, and every root's z."""
    a = np.zeros((2, 2))
    rhs = np.zeros(2)
    for response, fit in fits.items():
        b = fit.exponents
        for root, target in measured.items():
            w = 1.0 / sigma[root][response] ** 2
            gap = math.log(target[response]) - fit.offsets[root]
            a += w * np.outer(b, b)
            rhs += w * gap * b
    if abs(np.linalg.det(a)) < 1e-12 * max(1.0, np.abs(a).max() ** 2):
        raise ValueError("the two responses do not separate the two factors (singular normal equations)")
    u = np.linalg.solve(a, rhs)
    stiffness, strength = (float(v) for v in np.exp(u))
    z = {root: {resp: (fit.predict_log(root, stiffness, strength) - math.log(measured[root][resp])) / sigma[root][resp]
                for resp, fit in fits.items()} for root in measured}
    return {"stiffness": stiffness, "strength": strength, "J": float(sum(v**2 for d in z.values() for v in d.values())),
            "z": z, "n_terms": sum(len(d) for d in z.values())}


def sigma_at_centre(rows: list[dict], centre: tuple[float, float]) -> dict:
    """root -> {response: combined log uncertainty}: MEASUREMENT_LOG_U and the ensemble's log se
    at the design centre, in quadrature."""
    out = {}
    for root in sorted({r["root"] for r in rows}):
        at = [r for r in rows if r["root"] == root and (r["stiffness"], r["strength"]) == tuple(centre)]
        out[root] = {resp: combined_uncertainty(MEASUREMENT_LOG_U[resp], log_ensemble_se([r[resp] for r in at]))
                     for resp in RESPONSES}
    return out


def quasi_static_speedup(speedup: float, centre_stiffness: float, stiffness: float) -> float:
    """The speed-up for the calibrated tissue that is as quasi-static as ``speedup`` was at the
    design centre: a root's first bending mode, f1 ~ sqrt(EI / m) / L^2, rises as the square root
    of the bonds' stiffness, so the same number of its periods fits the stroke at a speed-up
    larger by sqrt(stiffness / centre). Rounded down to two figures, within the case rule's 1e5."""
    value = speedup * math.sqrt(stiffness / centre_stiffness)
    unit = 10.0 ** (math.floor(math.log10(value)) - 1)
    return float(min(math.floor(value / unit) * unit, 1e5))


# --- which roots ---------------------------------------------------------------------------

def run_cost(tube_area_m2: float, length_m: float, particle_m: float, reference: tuple[float, float, float]) -> float:
    """A run's relative cost: particles (tube volume / d^3) times steps (1/d: at one tissue the
    bond step is d sqrt(rho/E)), scaled from a ``reference`` (area m^2, length m, d m) of cost 1."""
    area0, length0, d0 = reference
    return (tube_area_m2 * length_m / particle_m**3) / (area0 * length0 / d0**3) * (d0 / particle_m)


def tube_area_m2(geometry_mm) -> float:
    ao, bo, ai, bi = geometry_mm
    return math.pi * (ao * bo - ai * bi) * 1e-6


def pick_per_plant(candidates: list, cost, count: int | None = None) -> list:
    """The cheapest root (by ``cost(root)``, then name) of each plant; with ``count``, ``count``
    of those plants: their roots sorted by second moment of area, cut into ``count`` groups of
    (nearly) equal size, the cheapest of each group. So the subset spans the data's sections
    (smallest to largest I) and within that takes the runs that cost least."""
    by_plant = {}
    for m in sorted(candidates, key=lambda m: (cost(m), m.root.name)):
        by_plant.setdefault(m.root.plant, m)
    chosen = sorted(by_plant.values(), key=lambda m: (second_moment_mm4(m), m.root.name))
    if count is None or count >= len(chosen):
        return chosen
    if count < 1:
        raise CaseError("--train", f"expected at least 1 root, got {count}")
    groups = np.array_split(np.arange(len(chosen)), count)
    return [min((chosen[i] for i in g), key=lambda m: (cost(m), m.root.name)) for g in groups]


def second_moment_mm4(measured_root) -> float:
    return hollow_ellipse_second_moment(*measured_root.root.geometry_mm)


def split(measured: list) -> tuple[list, list]:
    """(training, held out) by plant (tomatodem.held_out)."""
    train = [m for m in measured if not is_held_out(m.root.plant)]
    test = [m for m in measured if is_held_out(m.root.plant)]
    return train, test


# --- the baseline and the scores ----------------------------------------------------------

def beam_moduli_Pa(training: list, span_m: float) -> np.ndarray:
    """Each training root's Euler-Bernoulli modulus from its measured slope and own I."""
    return np.array([modulus_from_slope(m.features["initial_slope_N_m"], second_moment_mm4(m) * 1e-12, span_m)
                     for m in training])


def beam_slope_N_m(measured_root, modulus_Pa: float, span_m: float) -> float:
    return three_point_slope(modulus_Pa, second_moment_mm4(measured_root) * 1e-12, span_m)


__all__ = ["CPU_S_PER_PARTICLE_STEP", "FACTORS", "MEASUREMENT_LOG_U", "PlaneFit", "RESPONSES", "beam_moduli_Pa",
           "beam_slope_N_m", "FEATURE_COLUMNS", "fit_plane", "log_ensemble_se", "pick_per_plant", "quasi_static_speedup", "run_cost",
           "second_moment_mm4", "sigma_at_centre", "solve", "split", "star_design", "tissue_values", "tube_area_m2"]
