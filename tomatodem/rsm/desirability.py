"""Derringer-Suich desirability: several responses (e.g. first and second peak force and time)
at once, each mapped to d in [0, 1], combined by a weighted geometric mean D.

Goals: ``max`` (d rises from 0 at ``low`` to 1 at ``high``), ``min`` (falls from 1 at ``low``
to 0 at ``high``), ``target`` (1 at ``target``, 0 at and beyond ``low``/``high``). Exponents
``s`` (below target / the rising side) and ``t`` (above target) shape each ramp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from ..errors import CaseError

GOALS = ("min", "max", "target")


@dataclass(frozen=True)
class Goal:
    response: str
    kind: str
    low: float
    high: float
    target: float | None = None
    s: float = 1.0
    t: float = 1.0
    weight: float = 1.0

    def __post_init__(self):
        field = f"goals.{self.response}"
        if self.kind not in GOALS:
            raise CaseError(f"{field}.kind", f"must be one of {', '.join(GOALS)}, got {self.kind!r}")
        for name in ("low", "high", "s", "t", "weight"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise CaseError(f"{field}.{name}", f"must be a finite number, got {v!r}")
        if not self.low < self.high:
            raise CaseError(f"{field}.low", f"must be below high ({self.high}), got {self.low}")
        if min(self.s, self.t, self.weight) <= 0:
            raise CaseError(f"{field}.s", "exponents and weight must be > 0")
        if self.kind == "target":
            if self.target is None or not math.isfinite(self.target) or not self.low < self.target < self.high:
                raise CaseError(f"{field}.target", f"must lie strictly between low and high, got {self.target!r}")

    def d(self, y) -> np.ndarray:
        y = np.asarray(y, dtype=float)
        lo, hi = self.low, self.high
        if self.kind == "max":
            return np.clip((y - lo) / (hi - lo), 0, 1) ** self.s
        if self.kind == "min":
            return np.clip((hi - y) / (hi - lo), 0, 1) ** self.s
        below = np.clip((y - lo) / (self.target - lo), 0, 1) ** self.s
        above = np.clip((hi - y) / (hi - self.target), 0, 1) ** self.t
        return np.where(y <= self.target, below, above)


def overall(goals: list[Goal], responses: dict[str, np.ndarray]) -> np.ndarray:
    """D = (prod d_i^w_i)^(1 / sum w_i); 0 as soon as one response is unacceptable."""
    if not goals:
        raise CaseError("goals", "need at least one goal")
    log_sum = 0.0
    zero = False
    for g in goals:
        if g.response not in responses:
            raise CaseError(f"goals.{g.response}", f"no such response; have {', '.join(responses)}")
        d = g.d(responses[g.response])
        zero = zero | (d <= 0)
        log_sum = log_sum + g.weight * np.log(np.where(d > 0, d, 1.0))
    total = sum(g.weight for g in goals)
    return np.where(zero, 0.0, np.exp(log_sum / total))


def optimise(models: dict, goals: list[Goal], per_axis: int = 21) -> dict:
    """Maximise D over the coded cube. ``models`` maps response name -> fitted model (same factors).

    A grid finds the basin (D is flat zero over much of the cube, so local search alone
    stalls); Powell, which needs no gradient (d has kinks at targets and bounds), refines it.
    """
    factors = {tuple(m.factors) for m in models.values()}
    if len(factors) != 1:
        raise CaseError("models", "all response models must use the same factors")
    (names,) = factors
    k = len(names)

    def evaluate(x):
        x = np.atleast_2d(x)
        return overall(goals, {r: m.predict(x) for r, m in models.items()})

    axes = np.meshgrid(*[np.linspace(-1, 1, per_axis)] * k, indexing="ij")
    grid = np.column_stack([a.ravel() for a in axes])
    values = evaluate(grid)
    start = grid[int(np.argmax(values))]
    res = optimize.minimize(lambda x: -evaluate(x)[0], start, method="Powell", bounds=[(-1, 1)] * k,
                            options={"xtol": 1e-10, "ftol": 1e-12})
    x = np.clip(res.x, -1, 1) if -res.fun >= values.max() else start
    preds = {r: float(m.predict(x)[0]) for r, m in models.items()}
    return {
        "factors": list(names),
        "x": x,
        "desirability": float(evaluate(x)[0]),
        "predictions": preds,
        "individual": {g.response: float(g.d(preds[g.response])) for g in goals},
    }
