"""The paper's calibration factors x1..x21 and their coded levels.

x1..x20 are Table 1 (kn, ks, sigma_max, tau_max for the five layer pairs), x21 the bond
radius. Coded level X = (x - centre) / (half_range * centre): the paper's +-20 % screen is
half_range = 0.2, so X = +-1 are the high and low levels.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import CaseError

_PAIRS = ("pith_pith", "pith_xylem", "xylem_xylem", "xylem_epidermis", "epidermis_epidermis")
_QUANTITIES = (("kn_N_m3", "K_n", "N/m3"), ("ks_N_m3", "K_s", "N/m3"),
               ("sigma_max_Pa", "sigma", "Pa"), ("tau_max_Pa", "tau", "Pa"))
DEFAULT_HALF_RANGE = 0.2


@dataclass(frozen=True)
class Factor:
    code: str      # "x3"
    field: str     # dotted case field
    label: str     # what the paper calls it
    unit: str


def _build() -> dict[str, Factor]:
    out = {}
    n = 1
    for key, symbol, unit in _QUANTITIES:
        for pair in _PAIRS:
            out[f"x{n}"] = Factor(f"x{n}", f"bonds.{pair}.{key}", f"{symbol} {pair.replace('_', '-')}", unit)
            n += 1
    out["x21"] = Factor("x21", "bonds.radius_m", "bond radius R_b", "m")
    return out


FACTORS: dict[str, Factor] = _build()


def factor(code: str) -> Factor:
    key = code.lower()
    if key not in FACTORS:
        raise CaseError("factor", f"expected one of x1..x21, got {code!r}")
    return FACTORS[key]


def to_natural(centre: float, coded: float, half_range: float = DEFAULT_HALF_RANGE) -> float:
    return centre * (1.0 + half_range * coded)


def to_coded(centre: float, natural: float, half_range: float = DEFAULT_HALF_RANGE) -> float:
    return (natural / centre - 1.0) / half_range


def centres(case, codes=None) -> dict[str, float]:
    """The case's values of the factors (all 21 by default) — the design centre."""
    codes = codes or list(FACTORS)
    return {c: case.get(factor(c).field) for c in codes}


def case_at(case, coded: dict[str, float], half_range: float = DEFAULT_HALF_RANGE):
    """The case with the given factors set to coded levels around the case's own values."""
    values = {factor(c).field: to_natural(case.get(factor(c).field), x, half_range) for c, x in coded.items()}
    return case.with_values(values)
