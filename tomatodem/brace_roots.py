"""Measured three-point bending of maize brace roots (Hostetler, Erndwein et al., Annals of
Botany 2022, doi 10.1093/aob/mcac029): reading the curves and the per-root table, and joining
a curve to its root. The data layout is reference/measured/maize-brace-root/README.md.

A curve's machine label ``1267 P2 W1 1`` names field row 1267, plant 2, whorl 1, root 1 (a
suffix such as ``(4 samples)`` is the operator's note). The table has a few keys twice (the same
root number on two whorls, ``WR`` MWR and BWR, and one repeated root), and a few curves share a
key too (a repeated test). So a curve joins the row of its key whose ``UL`` (the source's maximum
load, printed from the same curve) equals the curve's own maximum to ``UL_MATCH_N``; a curve
with no such row is left out, never guessed.
"""

from __future__ import annotations

import csv
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .bending_features import bending_features
from .case.validate import TUBE_WALL_PARTICLES
from .errors import CaseError

LABEL = re.compile(r"^\s*(\d+)\s+P(\d+)\s+W(\d+)\s+(\d+)\b")
UL_MATCH_N = 1e-3
GEOMETRY = ("ao", "bo", "ai2", "bi2")   # mm: outer and inner semi-axes (a: minor, b: major)


@dataclass(frozen=True)
class Root:
    """One row of the per-root table: its key, its CT geometry (mm; None where the source has
    none, ``problem`` says why) and the source's maximum load."""

    key: tuple[int, int, int, int]   # (Row, Plant, WR_number, Root)
    whorl: str                       # WR: MWR, BWR, ...
    geometry_mm: tuple[float, float, float, float] | None   # ao, bo, ai2, bi2
    max_load_N: float | None         # UL
    line: int                        # 1-based line of the table file
    problem: tuple[str, str] | None = None   # (column, message) when geometry_mm is None

    @property
    def plant(self) -> tuple[int, int]:
        return self.key[:2]

    @property
    def name(self) -> str:
        row, plant, whorl, root = self.key
        return f"{row}-P{plant}-W{whorl}-{root}-{self.whorl}"

    def section_mm(self) -> tuple[float, float, float, float]:
        """(ao, bo, ai2, bi2), or CaseError naming the column and line that lack them."""
        if self.geometry_mm is None:
            raise CaseError(*self.problem)
        return self.geometry_mm


def parse_label(label: str) -> tuple[int, int, int, int] | None:
    """(Row, Plant, WR_number, Root) from a machine label, or None when it has none."""
    m = LABEL.match(label or "")
    return tuple(int(g) for g in m.groups()) if m else None


def _number(text: str) -> float | None:
    """A finite positive number, or None (the source leaves blanks, ``*`` and ``#VALUE!``)."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) and value > 0 else None


def _geometry(row: dict, where: str):
    values = [_number(row[c]) for c in GEOMETRY]
    for column, value in zip(GEOMETRY, values):
        if value is None:
            return None, (column, f"{where}: expected a number > 0 (mm), got {row[column]!r}")
    ao, bo, ai, bi = values
    if ai >= ao or bi >= bo:
        return None, ("ai2", f"{where}: the inner semi-axes (ai2 {ai}, bi2 {bi}) must be smaller than the outer "
                             f"ones (ao {ao}, bo {bo})")
    return (ao, bo, ai, bi), None


def read_table(path: Path) -> list[Root]:
    """The per-root table (the source's specimens CSV). A missing column or a bad key raises
    CaseError naming the column (and line); a row without usable geometry is kept, with why."""
    path = Path(path)
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        missing = [c for c in ("Row", "Plant", "WR_number", "Root", "WR", "UL", *GEOMETRY)
                   if c not in (reader.fieldnames or [])]
        if missing:
            raise CaseError(missing[0], f"{path.name}: missing column(s) {', '.join(missing)}")
        roots = []
        for line, row in enumerate(reader, start=2):
            where = f"{path.name} line {line}"
            key = []
            for column in ("Row", "Plant", "WR_number", "Root"):
                value = _number(row[column])
                if value is None or value != int(value):
                    raise CaseError(column, f"{where}: expected a whole number > 0, got {row[column]!r}")
                key.append(int(value))
            geometry, problem = _geometry(row, where)
            roots.append(Root(tuple(key), row["WR"], geometry, _number(row["UL"]), line, problem))
    return roots


def read_curve(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time s, crosshead extension m, load N) of one measured curve (columns time_s,
    extension_mm, load_N)."""
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if data.shape[1] != 3 or data.shape[0] < 10:
        raise CaseError("curve", f"{Path(path).name}: expected >= 10 rows of time_s, extension_mm, load_N")
    return data[:, 0], data[:, 1] * 1e-3, data[:, 2]


def join(label: str, curve_max_N: float, roots: list[Root]) -> Root | None:
    """The root a curve belongs to (see the module text), or None."""
    key = parse_label(label)
    matches = [r for r in roots if r.key == key and r.max_load_N is not None
               and abs(r.max_load_N - curve_max_N) <= UL_MATCH_N]
    return matches[0] if len(matches) == 1 else None


def read_index(folder: Path) -> list[dict]:
    """The curves of a data folder: its curves_index.csv rows with the path of each curve."""
    folder = Path(folder)
    with open(folder / "curves_index.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    for row in rows:
        row["path"] = folder / row["file"]
    return rows


@dataclass(frozen=True)
class MeasuredRoot:
    """A curve joined to its root (with geometry): the root, the curve's file and its features
    (tomatodem.bending_features, SI units)."""

    root: Root
    curve: Path
    features: dict


def table_path(folder: Path) -> Path:
    """The per-root table of a data folder: specimens_2019.csv (the full source) or specimens.csv
    (reference/measured/maize-brace-root/)."""
    for name in ("specimens_2019.csv", "specimens.csv"):
        if (Path(folder) / name).exists():
            return Path(folder) / name
    raise CaseError("--data", f"{folder}: no specimens_2019.csv or specimens.csv (the per-root table)")


def measured_roots(folder: Path) -> tuple[list[MeasuredRoot], dict]:
    """Every curve of a data folder that joins a root with CT geometry, with its features, and
    the counts of what was left out (``curves``, ``unjoined``, ``no_geometry``)."""
    folder = Path(folder)
    if not (folder / "curves_index.csv").exists():
        raise CaseError("--data", f"{folder}: no curves_index.csv (the layout of reference/measured/maize-brace-root/)")
    roots = read_table(table_path(folder))
    out, counts = [], {"curves": 0, "unjoined": 0, "no_geometry": 0}
    for row in read_index(folder):
        counts["curves"] += 1
        _, x, f = read_curve(row["path"])
        root = join(row["label"], float(f.max()), roots)
        if root is None:
            counts["unjoined"] += 1
        elif root.geometry_mm is None:
            counts["no_geometry"] += 1
        else:
            out.append(MeasuredRoot(root, Path(row["path"]), bending_features(x, f)))
    return out, counts


def find_root(roots: list[Root], name: str, table_name: str) -> Root:
    """The root called ``name`` (``Root.name``, any case), or CaseError naming the option."""
    found = [r for r in roots if r.name.lower() == str(name).strip().lower()]
    if len(found) != 1:
        sample = ", ".join(r.name for r in roots[:3])
        what = "no root" if not found else f"{len(found)} roots"
        raise CaseError("--specimen", f"{what} named {name!r} in {table_name}; names are Row-PPlant-WWhorl-Root-WR, "
                                      f"e.g. {sample}")
    return found[0]


def root_case(case, root: Root):
    """``case`` at ``root``'s own section: its tube from the CT ellipses (mm to m; ``a`` along
    the load), the stem (the circle the tube is carved from) just enclosing it, and the particles
    made finer where the wall would otherwise be thinner than ``TUBE_WALL_PARTICLES`` of them.
    Everything else, the span and the tissue among it, stays the case's.

    Finer particles keep the tissue: the bond radius shrinks with the particle diameter (ratio q)
    and every bond's k_n, k_s (per area, N/m^3) grow by 1/q. A bond is then the same spring per
    unit length of the network (k_n pi R_b^2 over a bond length ~ d scales as q^0 per d^2 of
    section), so the tube's modulus and its stresses at a given load are the case's; with the bond
    radius kept, the modulus would grow as 1/q and thin-walled roots would be stiffer tissue.
    Why: a bond's axial spring k_n pi R_b^2 (scales as q) over its length (q) per section area it
    carries (q^2) is a modulus that does not change; its force at sigma_max per area does not either."""
    ao, bo, ai, bi = (v * 1e-3 for v in root.section_mm())
    if case.stem.model != "traditional":
        raise CaseError("stem.model", f"expected 'traditional' for a root (one tissue), got {case.stem.model!r}")
    doc = tomllib.loads(case.to_toml())
    radius = max(ao, bo)
    doc["stem"]["diameter_m"] = 2 * radius
    doc["layers"]["uniform"]["outer_radius_m"] = radius
    # The case's particles, or finer where the root's wall would hold fewer than the tube rule's.
    wall = min(ao - ai, bo - bi)
    particle = doc["layers"]["uniform"]["particle_diameter_m"]
    finer = min(particle, wall / TUBE_WALL_PARTICLES)
    doc["layers"]["uniform"]["particle_diameter_m"] = finer
    q = finer / particle
    if q < 1.0:
        doc["bonds"]["radius_m"] *= q
        for pair in case.bond_type_names:
            doc["bonds"][pair]["kn_N_m3"] /= q
            doc["bonds"][pair]["ks_N_m3"] /= q
    doc["tube"] = {"outer_a_m": ao, "outer_b_m": bo, "inner_a_m": ai, "inner_b_m": bi}
    doc["meta"]["name"] = f"{case.meta.name}-{root.name.lower()}"[:64]
    suffix = f" (root {root.name}, table line {root.line})"
    # The case rule's 200 characters: the case's own description gives way to the root's name.
    doc["meta"]["description"] = case.meta.description[:200 - len(suffix)] + suffix
    return type(case)(doc)


__all__ = ["GEOMETRY", "MeasuredRoot", "Root", "measured_roots", "table_path", "UL_MATCH_N", "find_root", "join", "parse_label", "read_curve", "read_index",
           "read_table", "root_case"]
