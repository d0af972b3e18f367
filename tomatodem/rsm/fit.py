"""Second-order response-surface model in coded factors, with its ANOVA and fit statistics.

y = b0 + sum b_i X_i + sum_{i<j} b_ij X_i X_j + sum b_ii X_i^2. Term names: ``X3``,
``X3:X8``, ``X3^2`` (the same as reference/eq11_coefficients.csv).

Per-term SS are *partial* (each term removed alone from the full model; Type III, as
Design-Expert reports them) unless sequential is asked for. In a Box-Behnken design the
linear and interaction columns are orthogonal, the squared columns are not (they correlate
with the intercept and with each other), so only for squares do the two kinds differ, and
partial SS need not add up to the model SS.

Lack of fit is split from pure error when settings are replicated (e.g. centre points).
Replicates that are bit-identical, as deterministic DEM runs with one seed are (and the
paper's three centre points, 29.8 N each), give pure error 0: the lack-of-fit F is then
undefined and reported as such, not as infinity.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from ..doe.anova import coded_factor_columns, response_column
from ..doe.linear import LinearFit, fit_linear
from ..errors import CaseError

# A response whose range is below this fraction of its size is constant up to round-off.
_NO_VARIATION = 1e-12


def quadratic_terms(factors: list[str]) -> list[str]:
    return (
        list(factors)
        + [f"{a}:{b}" for a, b in itertools.combinations(factors, 2)]
        + [f"{f}^2" for f in factors]
    )


def quadratic_columns(x: np.ndarray) -> np.ndarray:
    """Model columns (without intercept) for coded levels ``x`` (runs x k), in quadratic_terms order."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    k = x.shape[1]
    inter = [x[:, i] * x[:, j] for i, j in itertools.combinations(range(k), 2)]
    return np.column_stack([x] + inter + [x**2]) if inter else np.column_stack([x, x**2])


def pure_error(x: np.ndarray, y: np.ndarray) -> tuple[float, int]:
    """SS and df of replicates: deviations from the mean of each distinct setting."""
    keys = [tuple(np.round(row, 12)) for row in x]
    ss, df = 0.0, 0
    for key in dict.fromkeys(keys):
        group = y[[k == key for k in keys]]
        ss += float(((group - group.mean()) ** 2).sum())
        df += len(group) - 1
    return ss, df


@dataclass(frozen=True)
class SecondOrderModel:
    factors: tuple[str, ...]
    response: str
    fit: LinearFit
    x: np.ndarray   # coded levels of the runs

    @property
    def terms(self) -> tuple[str, ...]:
        return self.fit.terms

    @property
    def coefficients(self) -> dict[str, float]:
        return dict(zip(("Intercept",) + self.terms, map(float, self.fit.coefficients)))

    def predict(self, x) -> np.ndarray:
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if x.shape[1] != len(self.factors):
            raise CaseError("factors", f"expected {len(self.factors)} coded levels per point, got {x.shape[1]}")
        return self.fit.coefficients[0] + quadratic_columns(x) @ self.fit.coefficients[1:]

    def linear_part(self) -> tuple[float, np.ndarray, np.ndarray]:
        """(b0, b, B) with y = b0 + b.x + x.B.x; B symmetric (off-diagonals b_ij / 2)."""
        k = len(self.factors)
        c = self.fit.coefficients
        b = c[1: k + 1]
        B = np.diag(c[-k:])
        for n, (i, j) in enumerate(itertools.combinations(range(k), 2)):
            B[i, j] = B[j, i] = c[k + 1 + n] / 2
        return float(c[0]), b, B

    def gradient(self, x) -> np.ndarray:
        _, b, B = self.linear_part()
        return b + 2 * np.atleast_2d(x) @ B

    def equation(self, digits: int = 4) -> str:
        return format_equation(self.response, self.coefficients, digits)

    def statistics(self) -> dict:
        f = self.fit
        r2 = 1 - f.sse / f.sst
        adj = 1 - (f.sse / f.df_residual) / (f.sst / (f.n - 1)) if f.df_residual > 0 else float("nan")
        h = np.einsum("ij,ji->i", f.X, np.linalg.pinv(f.X))
        if np.any(h > 1 - 1e-10):
            press = float("nan")  # a run fits itself exactly; leave-one-out is undefined
        else:
            press = float(((f.residuals / (1 - h)) ** 2).sum())
        ss_pe, df_pe = pure_error(self.x, f.y)
        return {
            "runs": f.n,
            "r2": r2,
            "adj_r2": adj,
            "pred_r2": 1 - press / f.sst if np.isfinite(press) else float("nan"),
            "press": press,
            "residual_ss": f.sse,
            "pure_error_ss": ss_pe,
            "pure_error_df": df_pe,
        }

    def anova(self, ss_type: str = "partial", error: str = "residual") -> pd.DataFrame:
        """Model, terms, Residual, then Lack of Fit and Pure Error when replicates exist.

        ``error="pure_error"``: the model's and each term's F against MS(pure error) instead of
        the residual's (which pools the lack of fit in): the ensemble campaign's choice, where
        every point is replicated on the same packings."""
        if error not in ("residual", "pure_error"):
            raise CaseError("error", f"must be residual or pure_error, got {error!r}")
        table = self.fit.anova(ss_type)
        ss_pe, df_pe = pure_error(self.x, self.fit.y)
        if error == "pure_error" and df_pe > 0 and ss_pe > 0:
            terms = ~table["term"].isin(["Residual"])
            table.loc[terms, "F"] = table.loc[terms, "mean_sq"] / (ss_pe / df_pe)
            table.loc[terms, "p"] = stats.f.sf(table.loc[terms, "F"].to_numpy(float),
                                               table.loc[terms, "df"].to_numpy(float), df_pe)
        if df_pe > 0:
            df_lof = self.fit.df_residual - df_pe
            ss_lof = self.fit.sse - ss_pe
            ms_pe = ss_pe / df_pe
            ms_lof = ss_lof / df_lof if df_lof > 0 else float("nan")
            if ms_pe > 0 and df_lof > 0:
                f_lof = ms_lof / ms_pe
                p_lof = float(stats.f.sf(f_lof, df_lof, df_pe))
            else:
                f_lof = p_lof = float("nan")
            extra = pd.DataFrame([
                {"term": "Lack of Fit", "sum_sq": ss_lof, "df": df_lof, "mean_sq": ms_lof, "F": f_lof, "p": p_lof},
                {"term": "Pure Error", "sum_sq": ss_pe, "df": df_pe, "mean_sq": ms_pe, "F": np.nan, "p": np.nan},
            ])
            table = pd.concat([table, extra], ignore_index=True)
        return table

    def lack_of_fit_note(self) -> str:
        ss_pe, df_pe = pure_error(self.x, self.fit.y)
        if df_pe == 0:
            return "no replicated settings: lack of fit cannot be separated from pure error"
        if ss_pe == 0:
            return ("pure error is 0 (replicates identical): the lack-of-fit F is undefined; "
                    "replicate with different packing seeds for a real test")
        return "lack-of-fit F = MS(lack of fit) / MS(pure error)"


def format_equation(response: str, coefficients: dict[str, float], digits: int = 4) -> str:
    parts = [f"{coefficients['Intercept']:.{digits}g}"]
    # Round-off leaves e.g. 1e-17 where a coefficient is exactly zero in exact arithmetic.
    noise = 1e-12 * max(abs(c) for c in coefficients.values())
    for term, c in coefficients.items():
        if term == "Intercept":
            continue
        c = 0.0 if abs(c) < noise else c
        sign = "-" if c < 0 else "+"
        parts.append(f"{sign} {abs(c):.{digits}g}*{term.replace(':', '*')}")
    return f"{response} = " + " ".join(parts)


def fit_second_order(df: pd.DataFrame, response: str, factors: list[str] | None = None) -> SecondOrderModel:
    """Fit the full quadratic in the coded ``factors`` (default: every X<n> column)."""
    factors = coded_factor_columns(df, factors)
    if len(factors) < 1:
        raise CaseError("factors", "need at least one factor")
    x = df[factors].apply(pd.to_numeric, errors="coerce").to_numpy(dtype=float)
    if not np.isfinite(x).all():
        raise CaseError("factors", "coded levels must be finite numbers in every row")
    y = response_column(df, response)
    with np.errstate(over="ignore"):
        constant = len(y) > 0 and np.ptp(y) <= _NO_VARIATION * np.abs(y).max()
    if constant:
        # Its SS would be 0 (R2 0/0) or round-off, which the ANOVA would call significant. (A
        # screen's constant response is the screen's business: all effects 0, none significant.)
        raise CaseError("response", f"has the same value {y[0]:g} in every row (to {_NO_VARIATION:g} relative): "
                                    "there is no variation to fit")
    fit = fit_linear(quadratic_terms(factors), quadratic_columns(x), y)
    return SecondOrderModel(tuple(factors), response, fit, x)


def residual_ss(coefficients: dict[str, float], model: SecondOrderModel) -> float:
    """Residual SS of a given (e.g. published) coefficient set on the model's own runs."""
    names = ("Intercept",) + model.terms
    missing = [t for t in names if t not in coefficients]
    if missing:
        raise CaseError("coefficients", f"missing terms: {', '.join(missing)}")
    c = np.array([coefficients[t] for t in names])
    r = model.fit.y - model.fit.X @ c
    return float(r @ r)


def compare_coefficients(model: SecondOrderModel, published: dict[str, float], tolerance: float) -> dict:
    """Our fit beside a published coefficient set on the same data.

    Also looks for one run whose response, changed alone, would make the least-squares fit
    equal the published set: with beta = P y (P the pseudo-inverse), changing y_i by t moves
    beta by t * P[:, i], so a run explains the difference if that direction matches it.
    """
    ours = model.coefficients
    names = list(ours)
    rows = [
        {"term": t, "fitted": ours[t], "published": published[t], "difference": ours[t] - published[t],
         "disagrees": abs(ours[t] - published[t]) > tolerance}
        for t in names
    ]
    diff = np.array([published[t] - ours[t] for t in names])
    pinv = np.linalg.pinv(model.fit.X)
    explanation = None
    scale = max(np.abs(diff).max(), 1e-300)
    for i in range(model.fit.n):
        v = pinv[:, i]
        t = float(v @ diff / (v @ v))
        if np.abs(diff - t * v).max() <= tolerance * 1e-3 + 1e-9 * scale:
            explanation = {"run_index": i, "printed": float(model.fit.y[i]), "would_be": float(model.fit.y[i] + t),
                           "change": t}
            break
    return {
        "terms": rows,
        "disagreeing_terms": [r["term"] for r in rows if r["disagrees"]],
        "residual_ss_fitted": model.fit.sse,
        "residual_ss_published": residual_ss(published, model),
        "single_run_explanation": explanation,
    }
