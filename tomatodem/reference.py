"""The paper's published data (reference/), loaded as pandas DataFrames and dicts.

Each file carries the source (table, figure, equation) of every value; reference/README.md
describes the files. Loaders only read: any check of the paper against itself or against our
own fits lives in the tests and the ``rsm`` commands.
"""

import tomllib
from pathlib import Path

import pandas as pd

from . import REFERENCE_DIR

TABLES = {
    "factors": "table1_factors.csv",
    "screen_anova": "table3_screen_anova.csv",
    "ascent": "table4_steepest_ascent.csv",
    "box_behnken": "table5_box_behnken.csv",
    "bbd_anova": "table6_bbd_anova.csv",
    "eq11": "eq11_coefficients.csv",
    "peaks": "fig9_peaks.csv",
}


def path(name: str) -> Path:
    """Path of a reference table by short name (see ``TABLES``) or file name."""
    filename = TABLES.get(name, name)
    candidate = REFERENCE_DIR / filename
    if not candidate.is_file():
        raise ValueError(f"reference: unknown table {name!r}; known: {', '.join(TABLES)}")
    return candidate


def table(name: str) -> pd.DataFrame:
    """One reference table as a DataFrame (``p_reported`` kept as text: the paper prints '<0.001')."""
    return pd.read_csv(path(name), dtype={"p_reported": str})


def scalars() -> dict:
    """reference/paper.toml as nested dicts; each leaf is {value, unit, source}."""
    with open(REFERENCE_DIR / "paper.toml", "rb") as fh:
        return tomllib.load(fh)


def value(dotted: str) -> float:
    """The value of one scalar, e.g. ``value("test.measured_shear_force")`` -> 28.9."""
    node = scalars()
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            raise ValueError(f"reference: no scalar {dotted!r} in paper.toml")
        node = node[part]
    if not isinstance(node, dict) or "value" not in node:
        raise ValueError(f"reference: {dotted!r} is a group, not a scalar")
    return node["value"]


def factor_centres() -> dict[str, float]:
    """Table 1 centre values (natural units) by coded name X1..X21."""
    df = table("factors")
    return dict(zip(df["code"], df["centre_value"].astype(float)))


def eq11() -> dict[str, float]:
    """Eq. 11 coefficients by term name (Intercept, X3, X3:X8, X3^2, ...)."""
    df = table("eq11")
    return dict(zip(df["term"], df["coefficient_N"].astype(float)))


def bbd_bounds() -> dict[str, tuple[float, float]]:
    """Natural (low, high) of the Box-Behnken factors, coded -1 and +1 (ascent trials 1 and 3)."""
    bbd = scalars()["bbd"]
    return {f"X{n}": (bbd[f"x{n}_low"]["value"], bbd[f"x{n}_high"]["value"]) for n in (3, 8, 21)}


def optimum() -> dict[str, float]:
    """The paper's published optimum, natural units, by coded name."""
    opt = scalars()["optimum"]
    return {f"X{key[1:]}": entry["value"] for key, entry in opt.items()}
