"""The calibration factors and their coded levels.

x1..x21 are the paper's: x1..x20 Table 1 (kn, ks, sigma_max, tau_max for the five layer
pairs), x21 the bond radius. Coded level X = (x - centre) / (half_range * centre): the paper's
+-20 % screen is half_range = 0.2, so X = +-1 are the high and low levels.

x22.. are ours (issue 19): quantities that set the stem's compliance and its travel to failure,
which none of the paper's 21 does once the separation rule breaks the bonds (docs/bond-model.md).
Each has its own screening range (``low``, ``high``: X = -1 and +1, natural = mid + X x half-width)
instead of +-20 % of the case's value, because a void pith starts at 0 and a contact radius
factor lives in [1, 2]; and a ``valid`` range from the case schema that no step may leave.

An extra factor declares its ``scale``: ``linear`` (natural = mid + X x half-width) or ``log``
(the same on log10 of the natural value: natural = 10 ** (m + X h), m and h the middle and
half-width of [log10 low, log10 high]), for a quantity screened over a decade, where equal steps
should be equal ratios (the contact modulus x0.1..x1: the first-peak time moved +0.38 s at x0.3
and +0.93 s at x0.1, issue 19). Every coded <-> natural map of the campaign goes through
``Factor.to_design`` / ``Factor.from_design``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import CaseError

_PAIRS = ("pith_pith", "pith_xylem", "xylem_xylem", "xylem_epidermis", "epidermis_epidermis")
_QUANTITIES = (("kn_N_m3", "K_n", "N/m3"), ("ks_N_m3", "K_s", "N/m3"),
               ("sigma_max_Pa", "sigma", "Pa"), ("tau_max_Pa", "tau", "Pa"))
DEFAULT_HALF_RANGE = 0.2
SCALES = ("linear", "log")


@dataclass(frozen=True)
class Factor:
    code: str      # "x3"
    field: str     # dotted case field
    label: str     # what the paper calls it
    unit: str
    low: float | None = None     # screening range of an extra factor (x22..); None: +-half_range of the centre
    high: float | None = None
    valid: tuple[float, float] | None = None   # the case schema's range (an extra factor's steps stay in it)
    scale: str = "linear"        # "log": the coded level is linear in log10 of the natural value

    def __post_init__(self):
        if self.scale not in SCALES:
            raise ValueError(f"factor {self.code}: scale must be one of {', '.join(SCALES)}, got {self.scale!r}")
        if self.scale == "log" and not (self.low is not None and self.low > 0 and (self.valid or (1, 1))[0] > 0):
            raise ValueError(f"factor {self.code}: a log scale needs a positive screening range and valid range")

    def to_design(self, natural: float) -> float:
        """The natural value on the axis the coded level is linear in (log10 for a log factor)."""
        if self.scale == "log":
            if not natural > 0:
                raise CaseError(self.field, f"must be > 0 on factor {self.code}'s log scale, got {natural!r}")
            return math.log10(natural)
        return float(natural)

    def from_design(self, value: float) -> float:
        return 10.0 ** value if self.scale == "log" else float(value)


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

# Ranges (measured on packing 1 of the 12 mm quick segment, issue 19): the particles' shear
# modulus at x0.3 with bonds x0.2 moved the peak from 1.57 s to 2.48 s; contact radius factor 1.5
# and 1.75 to 1.87 s and 2.26 s; a 1 mm void pith to 3.12 s. The pith's outer radius is 2 mm in
# the paper cases, so 1.5 mm keeps a pith annulus. There is no per-layer particle modulus in the
# case schema (one [material] for all tissue): the pith's own stiffness is x1 and x6, its bonds'.
# Valid ranges: the schema's, narrowed where the geometry refuses more: a contact radius factor of
# 2.0 would let the paper cases' pith bond to the epidermis across the 0.75 mm xylem.
EXTRA_FACTORS: dict[str, Factor] = {
    # x0.1..x1 of Table 2's 34 MPa on a log scale (centre 10.75 MPa): G x0.1 put the first peak at
    # 2.69 +- 0.12 s at an unchanged force, the only single factor that reached 2.63 s (issue 19).
    "x22": Factor("x22", "material.shear_modulus_Pa", "particle shear (contact) modulus G", "Pa",
                  low=3.4e6, high=3.4e7, valid=(1e3, 1e12), scale="log"),
    "x23": Factor("x23", "bonds.contact_radius_factor", "contact radius factor (bonding and separation break)", "",
                  low=1.25, high=1.75, valid=(1.0, 1.95)),
    "x24": Factor("x24", "effects.void_pith.void_radius_m", "void pith radius", "m",
                  low=0.0, high=1.0e-3, valid=(0.0, 1.5e-3)),
    # The outer ring's break stretch (studies/second_peak.py, docs/journal.md): epidermis bonds that
    # break at 2.0 (r_a + r_b) instead of 1.25 keep the wall on the anvil side intact until the blade
    # reaches it; the extra rides on x23, so the two screen together without a refused point.
    "x25": Factor("x25", "bonds.epidermis_epidermis.extra_separation_factor",
                  "epidermis break stretch (separation factor above x23)", "", low=0.0, high=0.75, valid=(0.0, 1.5)),
}
ALL_FACTORS: dict[str, Factor] = {**FACTORS, **EXTRA_FACTORS}


def factor(code: str) -> Factor:
    key = code.lower()
    if key not in ALL_FACTORS:
        raise CaseError("factor", f"expected one of x1..x{len(ALL_FACTORS)}, got {code!r}")
    return ALL_FACTORS[key]


def with_factor_values(case, values: dict[str, float]):
    """``case.with_values`` for factor fields, adding an effect's table when a factor lives in
    one the case does not have yet (x24: ``effects.void_pith``)."""
    from . import Case, _strip_derived

    missing = {f for f in values if f.startswith("effects.") and f.split(".")[1] not in case.get("effects")}
    if not missing:
        return case.with_values(values)
    doc = case.to_dict()
    for f in missing:
        _, name, param = f.split(".")
        doc.setdefault("effects", {}).setdefault(name, {})[param] = values[f]
    return Case(_strip_derived(doc)).with_values({f: v for f, v in values.items() if f not in missing})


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
