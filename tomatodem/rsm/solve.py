"""Solve a fitted response surface for a target value inside the coded design cube [-1, 1]^k.

With k >= 2 factors the solutions of f(x) = target form a surface (a level set), not a
point; "the" solution the paper reports is one arbitrary point of it. We report:

* whether the target is reachable in the cube (it lies between the surface's minimum and
  maximum there), and if not the closest reachable value;
* the solution nearest the design centre (minimum ||x||, the least extrapolation);
* the level set's extent per factor (min and max of each coded factor over the solutions),
  and a deterministic sample of solution points;
* the distance of any given point (e.g. a published optimum) to the level set.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize

from ..errors import CaseError

TOL = 1e-9


def _check_target(target: float) -> float:
    if not isinstance(target, (int, float)) or not math.isfinite(target):
        raise CaseError("target", f"must be a finite number, got {target!r}")
    return float(target)


def _grid(k: int, per_axis: int) -> np.ndarray:
    axes = np.meshgrid(*[np.linspace(-1, 1, per_axis)] * k, indexing="ij")
    return np.column_stack([a.ravel() for a in axes])


def _grid_size(k: int) -> int:
    return max(3, int(round(20000 ** (1 / k))))  # about 2e4 points whatever k


def response_range(model) -> dict:
    """Minimum and maximum of the model over the cube (grid search, then bounded refinement)."""
    k = len(model.factors)
    pts = _grid(k, _grid_size(k))
    values = model.predict(pts)
    out = {}
    for name, sign, idx in (("min", 1.0, np.argmin(values)), ("max", -1.0, np.argmax(values))):
        res = optimize.minimize(
            lambda x: sign * model.predict(x)[0], pts[idx],
            jac=lambda x: sign * model.gradient(x)[0], bounds=[(-1, 1)] * k, method="L-BFGS-B",
        )
        x = res.x if sign * model.predict(res.x)[0] <= sign * values[idx] else pts[idx]
        out[name] = float(model.predict(x)[0])
        out[f"arg{name}"] = x
    return out


def _on_level_set(model, target, x) -> bool:
    return abs(model.predict(x)[0] - target) <= TOL * max(1.0, abs(target)) * 1e3 and np.all(np.abs(x) <= 1 + 1e-9)


def _optimise_on_level_set(model, target, objective, start):
    k = len(model.factors)
    res = optimize.minimize(
        objective, start, method="SLSQP", bounds=[(-1, 1)] * k,
        constraints=[{"type": "eq", "fun": lambda x: model.predict(x)[0] - target,
                      "jac": lambda x: model.gradient(x)[0]}],
        options={"ftol": 1e-14, "maxiter": 500},
    )
    return np.clip(res.x, -1, 1)


def level_set_samples(model, target: float, n: int = 2000, seed: int = 0) -> np.ndarray:
    """Points of f(x) = target in the cube: seeded random starts, Newton-projected, clipped."""
    k = len(model.factors)
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, size=(n, k))
    for _ in range(50):
        r = model.predict(x) - target
        g = model.gradient(x)
        gg = np.einsum("ij,ij->i", g, g)
        step = np.where(gg > 0, r / np.where(gg > 0, gg, 1), 0.0)
        x = np.clip(x - step[:, None] * g, -1, 1)
    ok = np.abs(model.predict(x) - target) <= 1e-8 * max(1.0, abs(target))
    return x[ok]


def solve_target(model, target: float, n_samples: int = 2000, seed: int = 0) -> dict:
    """Where the fitted surface equals ``target`` in the coded cube (see module docstring)."""
    target = _check_target(target)
    span = float(np.abs(model.x).max())
    if span > 1 + 1e-9:
        raise CaseError("factors", f"solving works in the coded cube [-1, 1]^k but the design's levels reach "
                                   f"{span:g}: fit the coded columns (X = -1..1), not natural ones")
    k = len(model.factors)
    rng_ = response_range(model)
    result = {"target": target, "factors": list(model.factors), "range_min": rng_["min"], "range_max": rng_["max"]}
    if not rng_["min"] - 1e-12 <= target <= rng_["max"] + 1e-12:
        closest = "min" if target < rng_["min"] else "max"
        result.update(
            reachable=False,
            message=(f"target {target:g} is not reachable in the design region: the model spans "
                     f"[{rng_['min']:.4g}, {rng_['max']:.4g}] over [-1, 1]^{k}"),
            closest_value=rng_[closest],
            closest_point=rng_[f"arg{closest}"],
        )
        return result
    samples = level_set_samples(model, target, n_samples, seed)
    if len(samples) == 0:
        # The target is reachable but every Newton start drifted off: start from the extremes.
        samples = np.array([rng_["argmin"], rng_["argmax"]])
    norms = np.einsum("ij,ij->i", samples, samples)
    best = None
    for start in samples[np.argsort(norms)[:5]]:
        x = _optimise_on_level_set(model, target, lambda x: float(x @ x), start)
        if _on_level_set(model, target, x) and (best is None or x @ x < best @ best):
            best = x
    if best is None:
        best = samples[np.argmin(norms)]
    extent = {}
    for j, name in enumerate(model.factors):
        lo = _optimise_on_level_set(model, target, lambda x, j=j: x[j], samples[np.argmin(samples[:, j])])
        hi = _optimise_on_level_set(model, target, lambda x, j=j: -x[j], samples[np.argmax(samples[:, j])])
        lo_v = lo[j] if _on_level_set(model, target, lo) else samples[:, j].min()
        hi_v = hi[j] if _on_level_set(model, target, hi) else samples[:, j].max()
        extent[name] = (float(min(lo_v, samples[:, j].min())), float(max(hi_v, samples[:, j].max())))
    result.update(
        reachable=True,
        message=f"target {target:g} is reached on a {k - 1}-dimensional surface inside the cube",
        nearest_centre=best,
        nearest_centre_distance=float(np.sqrt(best @ best)),
        prediction_at_nearest=float(model.predict(best)[0]),
        extent=extent,
        samples=samples,
    )
    return result


def distance_to_level_set(model, target: float, point) -> dict:
    """Nearest solution of f(x) = target to ``point`` (coded), and the model's value at ``point``."""
    target = _check_target(target)
    p = np.asarray(point, dtype=float)
    samples = level_set_samples(model, target)
    if len(samples) == 0:
        raise CaseError("target", f"{target:g} is not reached inside the design region")
    start = samples[np.argmin(((samples - p) ** 2).sum(axis=1))]
    x = _optimise_on_level_set(model, target, lambda x: float((x - p) @ (x - p)), start)
    return {
        "point": p,
        "prediction_at_point": float(model.predict(p)[0]),
        "nearest_solution": x,
        "distance": float(np.sqrt((x - p) @ (x - p))),
    }


def least_squares_optimum(models, measured, sigma, tolerance: float = 1e-6) -> dict:
    """The point of the coded cube where J(x) = sum_t ((model_t(x) - measured_t) / sigma_t)^2 is
    least, for fitted surfaces ``models`` (one per target), and among the points within
    ``tolerance`` x max(1, J_min) of that least value the one nearest the design centre: with one
    target (or more factors than targets) the minimum is a whole level set, and the nearest point
    is the least extrapolation, as ``solve_target`` picks."""
    measured, sigma = np.asarray(measured, float), np.asarray(sigma, float)
    k = len(models[0].factors)

    def J(x):
        z = (np.array([m.predict(x)[0] for m in models]) - measured) / sigma
        return float(z @ z)

    def dJ(x):
        r = (np.array([m.predict(x)[0] for m in models]) - measured) / sigma**2
        return 2.0 * sum(ri * m.gradient(x)[0] for ri, m in zip(r, models))

    pts = _grid(k, _grid_size(k))
    values = np.sum([((m.predict(pts) - y) / s) ** 2 for m, y, s in zip(models, measured, sigma)], axis=0)
    best_x, best_j = None, np.inf
    for start in pts[np.argsort(values)[:5]]:
        res = optimize.minimize(J, start, jac=dJ, bounds=[(-1, 1)] * k, method="L-BFGS-B")
        if res.fun < best_j:
            best_x, best_j = np.clip(res.x, -1, 1), float(res.fun)
    limit = best_j + tolerance * max(1.0, best_j)
    near = optimize.minimize(lambda x: float(x @ x), best_x, jac=lambda x: 2 * x, method="SLSQP",
                             bounds=[(-1, 1)] * k, constraints=[{"type": "ineq", "fun": lambda x: limit - J(x),
                                                                 "jac": lambda x: -dJ(x)}],
                             options={"ftol": 1e-14, "maxiter": 500})
    x = np.clip(near.x, -1, 1)
    if not J(x) <= limit * (1 + 1e-9):
        x = best_x
    inside = bool(np.all(np.abs(x) < 1 - 1e-6))
    return {"point": x, "objective": J(x), "inside": inside,
            "predicted": [float(m.predict(x)[0]) for m in models],
            "message": (f"least objective J = {J(x):.4g} over [-1, 1]^{k} "
                        + ("inside the region" if inside else "on the region's boundary: the optimum may lie beyond it"))}
