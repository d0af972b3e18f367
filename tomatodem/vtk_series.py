"""A run's frames as a ParaView time series: ``run.pvd`` and one XML PolyData file (.vtp) per
frame and part, written by hand like the specimen's VTK files (tomatodem/specimen/vtk.py:
ASCII, 17 significant digits, no VTK library needed to write).

Parts of every frame (``part`` in the .pvd; ParaView shows each as a block):
  0 particles: one vertex per particle; radius_m, layer, velocity_m_s (3), speed_m_s, force_N
    (magnitude of the particle's total force: contacts and bonds), id (1-based), and from its
    intact bonds max_stress_ratio (the largest of their stress ratios) and bond_force_sum_N (the
    sum of their force magnitudes), 0 for a particle without
  1 bonds: the bonds intact at the frame, lines between the particles; bond (specimen index),
    bond_type, bond_force_N, sigma_ratio, tau_ratio, separation_ratio, stress_ratio
    (docs/frames.md)
  2 broken: the bonds broken at or before the frame; bond, break_step, break_time_s
  3 blade, 4 anvil: their triangles where they are at the frame
Parts 0-2 share the frame's particle positions as points. Use a Glyph filter (sphere, scale by
radius_m, factor 2) on the particles.
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .frames import BOND_VALUES, RunFrames, particle_bond_load
from .specimen.vtk import _rows

PARTS = ("particles", "bonds", "broken", "blade", "anvil")


def _array(name: str, values, vtk_type: str = "Float64") -> list[str]:
    values = np.asarray(values)
    comps = 1 if values.ndim == 1 else values.shape[1]
    fmt = "%d" if vtk_type.startswith("Int") else "%.17g"
    return [f'<DataArray type="{vtk_type}" Name={quoteattr(name)} NumberOfComponents="{comps}" format="ascii">',
            *_rows(values, fmt), "</DataArray>"]


def _cells(kind: str, connectivity: np.ndarray, size: int) -> list[str]:
    offsets = np.arange(1, len(connectivity) + 1, dtype=np.int64) * size
    return [f"<{kind}>", *_array("connectivity", connectivity.reshape(-1), "Int64"),
            *_array("offsets", offsets, "Int64"), f"</{kind}>"]


def polydata(points: np.ndarray, *, verts=None, lines=None, polys=None, point_data=(), cell_data=()) -> str:
    """One .vtp document. ``verts`` (m,), ``lines`` (m, 2), ``polys`` (m, 3): point indices;
    ``point_data`` / ``cell_data``: (name, values, vtk type) for the one kind of cell given."""
    counts = {"Verts": 0, "Lines": 0, "Polys": 0}
    body = []
    for kind, cells, size in (("Verts", verts, 1), ("Lines", lines, 2), ("Polys", polys, 3)):
        if cells is not None:
            cells = np.asarray(cells, np.int64).reshape(-1, size)
            counts[kind] = len(cells)
            body += _cells(kind, cells, size)
    lines_out = ['<?xml version="1.0"?>',
                 '<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" header_type="UInt64">',
                 "<PolyData>",
                 f'<Piece NumberOfPoints="{len(points)}" NumberOfVerts="{counts["Verts"]}" '
                 f'NumberOfLines="{counts["Lines"]}" NumberOfStrips="0" NumberOfPolys="{counts["Polys"]}">']
    for tag, data in (("PointData", point_data), ("CellData", cell_data)):
        lines_out.append(f"<{tag}>")
        for name, values, vtk_type in data:
            lines_out += _array(name, values, vtk_type)
        lines_out.append(f"</{tag}>")
    lines_out += ["<Points>", *_array("Points", np.asarray(points, float).reshape(-1, 3)), "</Points>"]
    lines_out += body + ["</Piece>", "</PolyData>", "</VTKFile>"]
    return "\n".join(lines_out) + "\n"


def frame_parts(frames: RunFrames, f: int) -> dict[str, str]:
    """The five .vtp documents of frame ``f``."""
    pos = frames.positions[f]
    n = len(pos)
    bonds = frames.bonds
    intact = frames.intact(f)
    broken = np.flatnonzero(~intact)
    kept = np.flatnonzero(intact)
    vel, force = frames.velocities[f], frames.forces[f]
    triangles = {"blade": frames.blade[f], "anvil": frames.anvil}
    particle_data = [
        ("radius_m", frames.radii, "Float64"), ("layer", frames.layer, "Int32"),
        ("velocity_m_s", vel, "Float64"), ("speed_m_s", np.linalg.norm(vel, axis=1), "Float64"),
        ("force_N", np.linalg.norm(force, axis=1), "Float64"), ("id", np.arange(1, n + 1), "Int64")]
    bond_data = [("bond", kept, "Int64"), ("bond_type", frames.bond_type[kept], "Int32")]
    if frames.bond_values is not None:   # runs written before the solvers wrote bond frames have none
        values = frames.bond_values[f, kept]
        bond_data += [(name, values[:, k], "Float64") for k, name in enumerate(BOND_VALUES)]
        largest, total = particle_bond_load(n, bonds[kept], frames.bond_value("stress_ratio", f)[kept],
                                            frames.bond_value("bond_force_N", f)[kept])
        particle_data += [("max_stress_ratio", largest, "Float64"), ("bond_force_sum_N", total, "Float64")]
    parts = {
        "particles": polydata(pos, verts=np.arange(n), point_data=particle_data),
        "bonds": polydata(pos, lines=bonds[kept], cell_data=bond_data),
        "broken": polydata(pos, lines=bonds[broken], cell_data=[
            ("bond", broken, "Int64"), ("break_step", frames.broken_at[broken], "Int64"),
            # Steps to test time as the history does (time is linear in the step).
            ("break_time_s", frames.broken_at[broken] * _time_per_step(frames), "Float64")]),
    }
    for name, tris in triangles.items():
        parts[name] = polydata(np.asarray(tris).reshape(-1, 3), polys=np.arange(3 * len(tris)))
    return parts


def _time_per_step(frames: RunFrames) -> float:
    later = np.flatnonzero(frames.steps > 0)
    return float(frames.time_s[later[0]] / frames.steps[later[0]]) if len(later) else 0.0


def write_series(frames: RunFrames, directory, name: str = "run") -> Path:
    """Write ``<name>.pvd`` and its frame files into ``directory``; return the .pvd's path."""
    directory = Path(directory)
    (directory / f"{name}-frames").mkdir(parents=True, exist_ok=True)
    entries = []
    for f, t in enumerate(frames.time_s):
        for p, (part, text) in enumerate(frame_parts(frames, f).items()):
            rel = f"{name}-frames/{part}_{f:05d}.vtp"
            (directory / rel).write_text(text, encoding="ascii")
            entries.append(f'  <DataSet timestep="{float(t):.17g}" part="{p}" name="{part}" file={quoteattr(rel)}/>')
    pvd = directory / f"{name}.pvd"
    pvd.write_text("\n".join(['<?xml version="1.0"?>', '<VTKFile type="Collection" version="0.1">', "<Collection>",
                              *entries, "</Collection>", "</VTKFile>"]) + "\n", encoding="ascii")
    return pvd
