"""`tomatodem shear`: one blade shear test, run through the store, with its curve and features."""

from pathlib import Path

import click

from ..case import load_case
from ..curves import plot_force_curves
from ..history import save_csv
from ..simulate import default_store, full_length, simulate
from ..solvers import SOLVERS
from ._frames import frames_options, with_frames, write_pvd
from ._output import emit, json_option


@click.command()
@click.option("--solver", type=click.Choice(SOLVERS), required=True)
@click.option("--case", "case_name", required=True, help="Built-in case name or TOML file.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder for history.csv and force.png (default: ./shear-<case>-<solver>).")
@click.option("--full-length", "whole", is_flag=True, help="The whole stem (paper fidelity) instead of the case's preset.")
@click.option("--store", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Run store (default: $TOMATODEM_STORE or ./runs).")
@frames_options
@click.option("--no-progress", is_flag=True)
@json_option
def shear(solver, case_name, out, whole, store, frames, vtk_dir, no_progress, as_json):
    """Run the shear test of CASE on SOLVER; print the curve's features."""
    case = load_case(case_name)
    if whole:
        case = full_length(case)
    case = with_frames(case, frames, vtk_dir)
    out = out or Path(f"shear-{case.meta.name}-{solver}")
    (outcome,) = simulate([case], solver, store=store or default_store(), labels=[{"command": "shear"}], jobs=1,
                          progress=not no_progress)
    result, specimen, history = outcome.run, outcome.specimen, outcome.history
    out.mkdir(parents=True, exist_ok=True)
    save_csv(history, out / "history.csv")
    plot_force_curves({f"{case.meta.name} ({solver})": history.table}, out / "force.png",
                      title=f"Blade shear test, {len(specimen.radii)} particles")
    pvd = write_pvd(result.folder, vtk_dir)
    feats = result.features
    report = {"case": case.meta.name, "description": case.meta.description, "solver": solver, "run_id": result.run_id, "from_store": result.from_store,
              "run_folder": str(result.folder), "history_csv": str(out / "history.csv"),
              "plot_png": str(out / "force.png"), "particles": len(specimen.radii), "bonds": len(specimen.bonds),
              "features": feats, "pvd": None if pvd is None else str(pvd)}
    text = "\n".join([f"{case.meta.name}: {case.meta.description}",
                      f"run {result.run_id[:12]} ({'from the store' if result.from_store else 'ran'}), "
                      f"{len(specimen.radii)} particles, {len(specimen.bonds)} bonds"]
                     + [f"  {k:<28} {v:.6g}" if isinstance(v, float) else f"  {k:<28} {v}" for k, v in feats.items()]
                     + [f"curve: {out / 'history.csv'}, {out / 'force.png'}"]
                     + ([] if pvd is None else [f"ParaView: {pvd}"]))
    emit(report, as_json, text=text)
