"""`tomatodem diagnose`: which missing effect explains the residual against measured data."""

import json
from pathlib import Path

import click

from ..diagnosis import report
from ..diagnosis.pictures import before_after
from ..diagnosis.core import GRID_POINTS, MAX_EFFECTS, PACKINGS, Simulator, diagnose as run_diagnosis
from ..diagnosis.measured import check_window, load_measured
from ..diagnosis.recalibrate import RESPONSES
from ..effects import EFFECTS_CATALOG
from ..errors import CaseError
from ..experiments import KINDS, tool
from ..simulate import default_store
from ..solvers import SOLVERS
from ..jsonsafe import plain
from ._output import emit, json_option
from .bend import bending_case, specimen_options


def _positive(field, value):
    if not value > 0:
        raise CaseError(field, f"expected a number > 0, got {value!r}")
    return value


@click.command()
@click.option("--case", "case_name", required=True, help="The calibrated case (built-in name or TOML file).")
@click.option("--measured", "measured_path", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Curve CSV (time_s, displacement_m or extension_mm; force_N or load_N) or peaks CSV "
                   "(peak, force_N, time_s).")
@click.option("--solver", type=click.Choice(SOLVERS), default="liggghts", show_default=True)
@click.option("--test", type=click.Choice(list(KINDS)), default="blade_shear", show_default=True,
              help="The test the measured data come from.")
@specimen_options
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder for report.md, PNGs, diagnosis.json and diagnosed-case.toml (default: ./diagnosis-<case>).")
@click.option("--candidate", "candidates", multiple=True, type=click.Choice(list(EFFECTS_CATALOG)),
              help="Only these candidate effects (repeatable; default: every effect the case does not declare).")
@click.option("--grid-points", type=click.IntRange(3, 9), default=GRID_POINTS, show_default=True,
              help="Solver runs per physical effect before the vertex run.")
@click.option("--peak-force-sd", "force_sd_N", type=float, default=1.0, show_default=True,
              help="Peaks data: uncertainty of a measured peak force (N).")
@click.option("--peak-time-sd", "time_sd_s", type=float, default=0.1, show_default=True,
              help="Peaks data: uncertainty of a measured peak time (s).")
@click.option("--recalibrate-on", type=click.Choice(RESPONSES), default=RESPONSES[0], show_default=True,
              help="The response the case was calibrated to; after a physical effect is added, the bond "
                   "stiffnesses are refitted so the model meets its measured value again.")
@click.option("--packings", "n_packings", type=click.IntRange(1, 64), default=PACKINGS, show_default=True,
              help="Packings (meta.seed, seed+1, ...) the model is run on: its ensemble.")
@click.option("--max-effects", type=click.IntRange(1, 5), default=MAX_EFFECTS, show_default=True,
              help="Effects added one after another at most.")
@click.option("--jobs", type=click.IntRange(1, 1024), default=None, help="Solver processes at a time (default: cores).")
@click.option("--store", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Run store (default: $TOMATODEM_STORE or ./runs).")
@click.option("--no-progress", is_flag=True)
@click.option("--check", "check_only", is_flag=True,
              help="Only check the case and the measured file (exit 2 naming what is wrong); run nothing, write nothing.")
@json_option
def diagnose(case_name, measured_path, solver, test, table, specimen, out, candidates, grid_points, force_sd_N, time_sd_s,
             recalibrate_on, n_packings, max_effects, jobs, store, no_progress, check_only, as_json):
    """Fit each missing effect to MEASURED, keep the one that beats the noise, report before/after."""
    if table is not None and test != "three_point_bending":
        raise CaseError("--specimen-table", "a root of a table is a bending specimen: give --test three_point_bending")
    case = bending_case(case_name, table, specimen)
    _positive("peak-force-sd", force_sd_N)
    _positive("peak-time-sd", time_sd_s)
    measured = load_measured(measured_path, tool(case, test).speed_m_s)
    check_window(measured, case, test)
    if check_only:
        n = measured.time_s.size if measured.kind == "curve" else len(measured.peaks) // 2
        emit({"measured": measured.source, "kind": measured.kind, "samples": n, "ok": True}, as_json,
             text=f"{measured.source}: a {measured.kind} of {n} {'samples' if measured.kind == 'curve' else 'peaks'}, "
                  f"within the stroke of {case.meta.name}: ok")
        return
    out = out or Path(f"diagnosis-{case.meta.name}")
    sim = Simulator(store or default_store(), solver, jobs=jobs, progress=not no_progress, test=test)
    d = run_diagnosis(case, measured, sim, candidates=list(candidates) or None, force_sd_N=force_sd_N,
                      time_sd_s=time_sd_s, grid_points=grid_points, recalibrate_on=recalibrate_on,
                      n_packings=n_packings, max_effects=max_effects)
    pictures = before_after(case, d.diagnosed_case, sim.store, solver, out, jobs=jobs, progress=not no_progress, test=test)
    s = report.write(d, out, case.meta.name, measured.source, pictures)
    (out / "diagnosis.json").write_text(_json(s))
    rows = [f"  step {r['step']} {r['rank']}. {r['effect']:<16} {r['parameter']} = {r['value']:<11.4g} dBIC {r['delta_bic']:+9.1f}  "
            f"{'accepted' if r['accepted'] else 'refused'}" for step in s["steps"] for r in step]
    r = s["recalibration"]
    recal = [] if r is None else [
        f"recalibration on {r['response']}: stiffness factor {r['stiffness_factor']:.4g}, "
        f"{r['value_before']:.4g} -> {r['value_after']:.4g} N (measured {r['target']:.4g} N), "
        f"{'adopted' if r['adopted'] else 'not adopted'}"]
    text = "\n".join([f"verdict: {s['verdict']}",
                      f"headline error: {s['headline_error_before']:.4g} -> {s['headline_error_after']:.4g} {s['headline_unit']}",
                      f"error: {s['error_before']:.4g} -> {s['error_after']:.4g} {s['error_unit']}"] + recal + rows
                     + [f"report: {out / 'report.md'}"])
    emit(s, as_json, text=text)


def _json(s: dict) -> str:
    return json.dumps(plain(s), indent=1) + "\n"
