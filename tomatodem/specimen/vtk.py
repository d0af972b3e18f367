"""Legacy-ASCII VTK files of a specimen, for ParaView.

``particles.vtk``: POLYDATA, one vertex per particle, point data ``radius_m`` and ``layer``
(use a Glyph filter, sphere, scale by radius_m with factor 2 for the diameter).
``bonds.vtk``: POLYDATA, the same points and one line per bond, cell data ``bond_type`` and
``bond_radius_m``. The id -> name tables are in each file's title line. Floats are written with
17 significant digits, so the files hold the exact coordinates.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _header(title: str) -> list[str]:
    # The legacy format allows one title line of at most 256 characters.
    return ["# vtk DataFile Version 3.0", title[:255], "ASCII", "DATASET POLYDATA"]


def _rows(array: np.ndarray, fmt: str) -> list[str]:
    a = np.asarray(array)
    if a.ndim == 1:
        a = a[:, None]
    line = " ".join([fmt] * a.shape[1])
    return [line % tuple(row) for row in a.tolist()]


def _points(specimen) -> list[str]:
    return [f"POINTS {len(specimen.radii)} double", *_rows(specimen.positions, "%.17g")]


def _field(arrays: list[tuple[str, str, np.ndarray, str]]) -> list[str]:
    """A FIELD block: unlike repeated SCALARS, every array in it is read by default."""
    lines = [f"FIELD FieldData {len(arrays)}"]
    for name, vtk_type, values, fmt in arrays:
        lines += [f"{name} 1 {len(values)} {vtk_type}", *_rows(values, fmt)]
    return lines


def _names(kind: str, names) -> str:
    return f"{kind} " + " ".join(f"{k}={n}" for k, n in enumerate(names))


def particles_vtk(specimen) -> str:
    n = len(specimen.radii)
    cells = np.column_stack([np.ones(n, dtype=np.int64), np.arange(n)])
    lines = _header(f"tomatodem specimen {specimen.digest()[:16]} particles, SI units; {_names('layer', specimen.layer_names)}")
    lines += _points(specimen)
    lines += [f"VERTICES {n} {2 * n}", *_rows(cells, "%d")]
    lines += [f"POINT_DATA {n}", *_field([("radius_m", "double", specimen.radii, "%.17g"),
                                           ("layer", "int", specimen.layer.astype(np.int64), "%d")])]
    return "\n".join(lines) + "\n"


def bonds_vtk(specimen) -> str:
    m = len(specimen.bond_type)
    cells = np.column_stack([np.full(m, 2, dtype=np.int64), specimen.bonds.astype(np.int64)])
    lines = _header(f"tomatodem specimen {specimen.digest()[:16]} bonds, SI units; {_names('bond_type', specimen.bond_type_names)}")
    lines += _points(specimen)
    lines += [f"LINES {m} {3 * m}", *_rows(cells, "%d")]
    lines += [f"CELL_DATA {m}", *_field([("bond_type", "int", specimen.bond_type.astype(np.int64), "%d"),
                                          ("bond_radius_m", "double", specimen.bond_radius, "%.17g")])]
    return "\n".join(lines) + "\n"


def write_vtk(specimen, directory) -> list[Path]:
    """Write particles.vtk and bonds.vtk into ``directory`` (created if needed); return their paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    out = []
    for name, text in (("particles.vtk", particles_vtk(specimen)), ("bonds.vtk", bonds_vtk(specimen))):
        path = directory / name
        path.write_text(text, encoding="ascii")
        out.append(path)
    return out
