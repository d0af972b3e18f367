"""Least squares with an intercept and per-term ANOVA, shared by the screen and the RSM fit.

Two kinds of per-term sum of squares:

* ``partial`` (Type III in the drop-one-term sense, Design-Expert's default): the increase of
  the residual SS when that term alone is removed from the full model. It does not depend on
  term order.
* ``sequential`` (Type I): the decrease of the residual SS as terms enter in the given order.

They coincide when the term columns are orthogonal to each other and to the intercept (a
two-level screen). In a Box-Behnken design the squared terms are correlated with the
intercept and with each other, so partial SS of the squares differ from sequential SS and
the partial SS do not add up to the model SS.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import scipy.linalg
from scipy import stats

from ..errors import CaseError

SS_TYPES = ("partial", "sequential")


def _solve(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Least squares on unit-norm columns, rescaled: natural units (1e8 N/m3 squared beside
    1e-4 m) would otherwise make the problem needlessly ill-conditioned."""
    norms = np.linalg.norm(x, axis=0)
    norms = np.where(norms > 0, norms, 1.0)
    return scipy.linalg.lstsq(x / norms, y, lapack_driver="gelsy")[0] / norms


def _sse(x: np.ndarray, y: np.ndarray) -> float:
    r = y - x @ _solve(x, y)
    return float(r @ r)


@dataclass(frozen=True)
class LinearFit:
    terms: tuple[str, ...]          # without the intercept
    coefficients: np.ndarray        # intercept first
    fitted: np.ndarray
    residuals: np.ndarray
    y: np.ndarray
    X: np.ndarray                   # with the intercept column
    rank: int

    @property
    def n(self) -> int:
        return len(self.y)

    @property
    def df_model(self) -> int:
        return self.rank - 1

    @property
    def df_residual(self) -> int:
        return self.n - self.rank

    @property
    def sse(self) -> float:
        return float(self.residuals @ self.residuals)

    @property
    def sst(self) -> float:
        d = self.y - self.y.mean()
        return float(d @ d)

    @property
    def mse(self) -> float:
        return self.sse / self.df_residual if self.df_residual > 0 else float("nan")

    def coefficient_table(self) -> pd.DataFrame:
        return pd.DataFrame({"term": ("Intercept",) + self.terms, "coefficient": self.coefficients})

    def anova(self, ss_type: str = "partial") -> pd.DataFrame:
        """Rows: Model, each term, Residual; columns sum_sq, df, mean_sq, F, p.

        F and p are NaN when the residual has no degrees of freedom or zero error.
        """
        if ss_type not in SS_TYPES:
            raise CaseError("ss_type", f"must be one of {', '.join(SS_TYPES)}, got {ss_type!r}")
        k = len(self.terms)
        ss = np.empty(k)
        if ss_type == "partial":
            for j in range(k):
                reduced = np.delete(self.X, j + 1, axis=1)
                ss[j] = _sse(reduced, self.y) - self.sse
        else:
            previous = self.sst
            for j in range(k):
                current = _sse(self.X[:, : j + 2], self.y)
                ss[j] = previous - current
                previous = current
        rows = [("Model", self.sst - self.sse, self.df_model)] + [
            (t, max(s, 0.0), 1) for t, s in zip(self.terms, ss)
        ]
        df = pd.DataFrame(rows, columns=["term", "sum_sq", "df"])
        df["mean_sq"] = df["sum_sq"] / df["df"]
        mse = self.mse
        with np.errstate(divide="ignore", invalid="ignore"):
            df["F"] = df["mean_sq"] / mse if mse > 0 else np.nan
        df["p"] = [stats.f.sf(f, d, self.df_residual) if np.isfinite(f) else np.nan for f, d in zip(df["F"], df["df"])]
        residual = pd.DataFrame(
            [{"term": "Residual", "sum_sq": self.sse, "df": self.df_residual, "mean_sq": mse, "F": np.nan, "p": np.nan}]
        )
        return pd.concat([df, residual], ignore_index=True)


def fit_linear(terms: list[str], columns: np.ndarray, y: np.ndarray) -> LinearFit:
    """OLS of ``y`` on an intercept plus ``columns`` (one per term).

    Refuses designs that cannot estimate every term (rank-deficient) rather than returning an
    arbitrary minimum-norm solution.
    """
    columns = np.asarray(columns, dtype=float)
    y = np.asarray(y, dtype=float)
    if columns.ndim != 2 or columns.shape[1] != len(terms):
        raise CaseError("terms", f"{len(terms)} terms but a {columns.shape} column matrix")
    if len(y) != columns.shape[0]:
        raise CaseError("response", f"{len(y)} responses for {columns.shape[0]} runs")
    if not (np.isfinite(columns).all() and np.isfinite(y).all()):
        raise CaseError("response", "all factor levels and responses must be finite numbers")
    x = np.column_stack([np.ones(len(y)), columns])
    norms = np.linalg.norm(x, axis=0)
    rank = int(np.linalg.matrix_rank(x / np.where(norms > 0, norms, 1.0)))  # scaled, as in _solve
    if rank < x.shape[1]:
        raise CaseError("factors", f"the design cannot estimate all {len(terms)} terms plus intercept (rank {rank})")
    with np.errstate(over="ignore", invalid="ignore"):
        beta = _solve(x, y)
        fitted = x @ beta
        result = LinearFit(tuple(terms), beta, fitted, y - fitted, y, x, rank)
        finite = np.isfinite(beta).all() and np.isfinite([result.sst, result.sse]).all()
    if not finite:
        row = int(np.argmax(np.abs(y)))
        raise CaseError("response", f"the sums of squares overflow (largest |value| {y[row]:g} in row {row + 1}): "
                                    "rescale the column (e.g. another unit)")
    return result
