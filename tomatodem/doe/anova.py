"""Effects and ANOVA of a two-level screen; Lenth's pseudo standard error when no df are left.

With -1/+1 coding an effect is the mean response at high minus the mean at low, i.e. twice
the regression coefficient; for an orthogonal design its SS is N * coefficient^2.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from ..errors import CaseError
from .linear import fit_linear

CODED_NAME = re.compile(r"^X\d+$")


# A header that is nearly a coded factor's name (x8, X08, ' X8'): taken for a factor it would be
# a guess, skipped it would silently drop that factor from the fit.
_NEAR_CODED = re.compile(r"^\s*[xX]\s*\d+\s*$")


def coded_factor_columns(df: pd.DataFrame, factors: list[str] | None = None) -> list[str]:
    """The coded factor columns: those given, or every column named X<number>.

    Found by name, the set must be unambiguous: a column that is almost a coded name, or a
    factor's natural-level column (``x8_N_m3``) without its coded column, is refused rather
    than the factor being left out of the model.
    """
    from .levels import natural_column_name

    if factors is None:
        names = [str(c) for c in df.columns]
        factors = [c for c in names if CODED_NAME.match(c)]
        near = [c for c in names if _NEAR_CODED.match(c) and not CODED_NAME.match(c)]
        if near:
            raise CaseError("factors", f"column {near[0]!r} looks like a coded factor but is not named X<number>; "
                                       "rename it or list the factors with --factors")
        for c in names:
            m = re.match(r"^x(\d+)_", c)
            if m and f"X{m.group(1)}" not in factors and natural_column_name(f"X{m.group(1)}") == c:
                raise CaseError("factors", f"the table has natural levels {c!r} but no coded column X{m.group(1)}; "
                                           "add it or list the factors to fit with --factors")
        if not factors:
            raise CaseError("factors", "no columns named X1, X2, ...; name them with --factors")
    missing = [f for f in factors if f not in df.columns]
    if missing:
        raise CaseError("factors", f"not in the table: {', '.join(missing)}; columns: {', '.join(map(str, df.columns))}")
    return list(factors)


def response_column(df: pd.DataFrame, response: str) -> np.ndarray:
    if response not in df.columns:
        raise CaseError("response", f"no column {response!r}; columns: {', '.join(map(str, df.columns))}")
    y = pd.to_numeric(df[response], errors="coerce").to_numpy(dtype=float)
    if not np.isfinite(y).all():
        raise CaseError("response", f"column {response!r} must hold finite numbers in every row")
    return y


def lenth(effects: np.ndarray) -> dict:
    """Lenth (1989): PSE, margin of error ME and simultaneous margin SME at alpha = 0.05.

    t = effect / PSE is referred to a t distribution with m/3 degrees of freedom.
    """
    effects = np.asarray(effects, dtype=float)
    m = len(effects)
    if m < 3:
        raise CaseError("factors", f"Lenth's method needs at least 3 effects, got {m}")
    a = np.abs(effects)
    s0 = 1.5 * np.median(a)
    pse = 1.5 * np.median(a[a < 2.5 * s0]) if np.any(a < 2.5 * s0) else s0
    d = m / 3.0
    gamma = (1 + 0.95 ** (1 / m)) / 2
    t = effects / pse if pse > 0 else np.full(m, np.nan)
    return {
        "pse": float(pse),
        "df": d,
        "me": float(stats.t.ppf(0.975, d) * pse),
        "sme": float(stats.t.ppf(gamma, d) * pse),
        "t": t,
        "p": 2 * stats.t.sf(np.abs(t), d),
    }


@dataclass(frozen=True)
class ScreenAnalysis:
    method: str               # "anova" (residual df > 0) or "lenth" (saturated)
    threshold: float
    table: pd.DataFrame       # per factor: effect, coefficient, sum_sq, df, mean_sq, F, t, p, significant
    model: dict               # the Model row (anova); total SS and df (lenth)
    residual: dict
    lenth: dict | None        # pse, df, me, sme (margins of error of an effect) when saturated

    @property
    def significant(self) -> list[str]:
        return self.table.loc[self.table["significant"], "term"].tolist()

    def to_dict(self) -> dict:
        return {
            "method": self.method,
            "threshold": self.threshold,
            "significant": self.significant,
            "model": self.model,
            "residual": self.residual,
            "lenth": self.lenth,
            "terms": self.table.to_dict(orient="records"),
        }


def analyse_screen(df: pd.DataFrame, response: str, factors: list[str] | None = None,
                   threshold: float = 0.01, error: tuple[float, int] | None = None) -> ScreenAnalysis:
    """Main-effects ANOVA of a two-level screen (partial SS; equal to sequential when orthogonal).

    ``error``: (SS, df) of a pure error measured by replicates (an ensemble's packings, each a
    row of ``df``); F and p then test each effect against it instead of against the residual,
    which also holds the lack of fit of the main-effects model, and a design saturated in its
    points still gets an ANOVA."""
    if not (0 < threshold < 1):
        raise CaseError("threshold", f"must be in (0, 1), got {threshold}")
    factors = coded_factor_columns(df, factors)
    x = df[factors].apply(pd.to_numeric, errors="coerce").to_numpy(dtype=float)
    bad = [f for j, f in enumerate(factors) if not np.isin(x[:, j], (-1.0, 1.0)).all()]
    if bad:
        raise CaseError("factors", f"two-level columns must hold only -1 and +1: {', '.join(bad)}")
    y = response_column(df, response)
    fit = fit_linear(factors, x, y)
    coef = fit.coefficients[1:]
    table = pd.DataFrame({"term": factors, "effect": 2 * coef, "coefficient": coef})
    if fit.df_residual > 0:
        anova = fit.anova("partial")
        terms = anova.set_index("term").loc[factors]
        for col in ("sum_sq", "df", "mean_sq", "F", "p"):
            table[col] = terms[col].to_numpy()
        model = anova.iloc[0].drop("term").to_dict()
        residual = anova.iloc[-1].drop("term").to_dict()
        method, margins = "anova", None
        if error is not None and error[1] > 0 and error[0] > 0:
            ms_pe = error[0] / error[1]
            table["F"] = table["mean_sq"] / ms_pe
            table["p"] = stats.f.sf(table["F"].to_numpy(float), 1, error[1])
            residual.update(pure_error_ss=float(error[0]), pure_error_df=int(error[1]))
            method = "anova against pure error"
    else:
        result = lenth(table["effect"].to_numpy())
        table["sum_sq"] = len(y) * coef**2
        table["t"] = result["t"]
        table["p"] = result["p"]
        model = {"sum_sq": fit.sst, "df": fit.df_model}
        residual = {"sum_sq": 0.0, "df": 0}
        method, margins = "lenth", {k: result[k] for k in ("pse", "df", "me", "sme")}
    table["significant"] = table["p"] < threshold
    return ScreenAnalysis(method, threshold, table, model, residual, margins)
