"""``tomatodem specimen``: build a packed, bonded stem specimen and report on it."""

from __future__ import annotations

import time
from pathlib import Path

import click

from ..errors import CaseError
from ._output import emit, fail, json_option


@click.group()
def specimen():
    """Build and inspect the solver-neutral specimen (particles + bonds)."""


def report(s, build_time_s: float | None = None) -> dict:
    counts = s.counts()
    absolute, relative = s.largest_overlap()
    n, m = len(s.radii), len(s.bonds)
    return {
        "length_m": s.length_m,
        "diameter_m": s.diameter_m,
        "seed": s.seed,
        "particles": counts["particles"],
        "particles_total": n,
        "bonds": counts["bonds"],
        "bonds_total": m,
        "bonds_per_particle": 2 * m / n if n else 0.0,
        "solid_fraction": s.solid_fractions(),
        "largest_overlap_m": absolute,
        "largest_overlap_relative": relative,
        "build_time_s": build_time_s,
        "digest": s.digest(),
        "packing_key": s.packing_key,
    }


def report_text(r: dict) -> str:
    lines = [f"specimen {r['digest'][:12]}: length {r['length_m'] * 1e3:g} mm, diameter {r['diameter_m'] * 1e3:g} mm, "
             f"seed {r['seed']}",
             f"{'layer':<12}{'particles':>10}{'solid fraction':>16}"]
    lines += [f"{name:<12}{n:>10}{r['solid_fraction'][name]:>16.4f}" for name, n in r["particles"].items()]
    lines += [f"{'total':<12}{r['particles_total']:>10}", "",
              f"{'bond type':<22}{'bonds':>10}"]
    lines += [f"{name:<22}{m:>10}" for name, m in r["bonds"].items()]
    lines += [f"{'total':<22}{r['bonds_total']:>10}   ({r['bonds_per_particle']:.2f} per particle)", "",
              f"largest overlap: {r['largest_overlap_m'] * 1e6:.3f} um = {100 * r['largest_overlap_relative']:.2f} % "
              f"of the smaller radius"]
    if r.get("build_time_s") is not None:
        lines.append(f"build time: {r['build_time_s']:.1f} s")
    for key, label in (("out", "saved"), ("vtk", "vtk")):
        if r.get(key):
            lines.append(f"{label}: {', '.join(r[key]) if isinstance(r[key], list) else r[key]}")
    return "\n".join(lines)


@specimen.command()
@click.option("--case", "case_name", required=True, help="Built-in case name or TOML file.")
@click.option("--out", type=click.Path(dir_okay=False), help="Save the specimen to this .npz file.")
@click.option("--vtk", "vtk_dir", type=click.Path(file_okay=False), help="Write particles.vtk and bonds.vtk here.")
@click.option("--full-length", is_flag=True, help="Build the whole stem (stem.length_m) whatever the fidelity preset.")
@json_option
def build(case_name, out, vtk_dir, full_length, as_json):
    """Pack and bond the case's specimen; report counts, solid fractions, overlaps, build time."""
    from ..case import load_case
    from ..specimen import build_specimen
    from ..specimen.vtk import write_vtk

    try:
        if out is not None and Path(out).suffix != ".npz":
            raise CaseError("--out", f"expected a file name ending in .npz, got {out!r}")
        case = load_case(case_name)
        start = time.perf_counter()
        s = build_specimen(case, case.stem.length_m if full_length else None)
        elapsed = time.perf_counter() - start
    except CaseError as exc:
        fail(str(exc))
    result = {"case": case.meta.name, "case_digest": case.digest, **report(s, elapsed)}
    if out is not None:
        s.save(out)
        result["out"] = out
    if vtk_dir is not None:
        result["vtk"] = [str(p) for p in write_vtk(s, vtk_dir)]
    emit(result, as_json, text=report_text(result))


@specimen.command()
@click.argument("file", type=click.Path(dir_okay=False))
@json_option
def show(file, as_json):
    """Report on a saved specimen file."""
    from ..specimen import Specimen

    try:
        s = Specimen.load(file)
    except CaseError as exc:
        fail(str(exc))
    result = {"file": file, **report(s)}
    emit(result, as_json, text=report_text(result))
