"""`tomatodem bend`: one three-point bending test, run through the store, with its curve and
features; ``--specimen-table FILE --specimen ID`` runs one root of a measured table at its own
section (tomatodem.brace_roots)."""

from pathlib import Path

import click

from ..brace_roots import find_root, read_table, root_case
from ..case import load_case
from ..errors import CaseError
from ..history import save_csv
from ..simulate import default_store, simulate
from ..solvers import SOLVERS
from ._frames import frames_options, with_frames, write_pvd
from ._output import emit, json_option

TEST = "three_point_bending"


def bending_case(case_name: str, table: Path | None, specimen: str | None):
    """The case, at one root's section when a table and an ID are given (both or neither)."""
    case = load_case(case_name)
    if (table is None) != (specimen is None):
        raise CaseError("--specimen" if table is not None else "--specimen-table",
                        "give --specimen-table FILE and --specimen ID together (a root of the table), or neither")
    if table is None:
        return case
    return root_case(case, find_root(read_table(table), specimen, table.name))


def specimen_options(command):
    """``--specimen-table FILE --specimen ID``: one root of a measured table (``bending_case``)."""
    command = click.option("--specimen", default=None,
                           help="The root's ID in the table: Row-PPlant-WWhorl-Root-WR, e.g. 1267-P2-W1-1-MWR.")(command)
    return click.option("--specimen-table", "table", type=click.Path(dir_okay=False, exists=True, path_type=Path),
                        default=None, help="Per-root table (CSV with Row, Plant, WR_number, Root, WR, ao, bo, ai2, bi2, "
                                           "UL): the case at one root's section.")(command)


@click.command()
@click.option("--solver", type=click.Choice(SOLVERS), required=True)
@click.option("--case", "case_name", default="maize-brace-root", show_default=True,
              help="Built-in case name or TOML file (with a [bending] section).")
@specimen_options
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder for history.csv (default: ./bend-<case>-<solver>).")
@click.option("--store", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Run store (default: $TOMATODEM_STORE or ./runs).")
@frames_options
@click.option("--no-progress", is_flag=True)
@json_option
def bend(solver, case_name, table, specimen, out, store, frames, vtk_dir, no_progress, as_json):
    """Run the three-point bending test of CASE (or of one root of a table) on SOLVER; print
    the curve's features (initial slope, maximum load and its deflection, load at break, work)."""
    case = with_frames(bending_case(case_name, table, specimen), frames, vtk_dir)
    out = out or Path(f"bend-{case.meta.name}-{solver}")
    (outcome,) = simulate([case], solver, store=store or default_store(), test=TEST, labels=[{"command": "bend"}],
                          jobs=1, progress=not no_progress)
    result, spec, history = outcome.run, outcome.specimen, outcome.history
    out.mkdir(parents=True, exist_ok=True)
    save_csv(history, out / "history.csv")
    pvd = write_pvd(result.folder, vtk_dir)
    feats = result.features
    report = {"case": case.meta.name, "description": case.meta.description, "solver": solver, "test": TEST,
              "run_id": result.run_id, "from_store": result.from_store, "run_folder": str(result.folder),
              "history_csv": str(out / "history.csv"), "particles": len(spec.radii), "bonds": len(spec.bonds),
              "features": feats, "pvd": None if pvd is None else str(pvd)}
    text = "\n".join([f"{case.meta.name}: {case.meta.description}",
                      f"run {result.run_id[:12]} ({'from the store' if result.from_store else 'ran'}), "
                      f"{len(spec.radii)} particles, {len(spec.bonds)} bonds"]
                     + [f"  {k:<28} {v:.6g}" for k, v in feats.items()]
                     + [f"curve: {out / 'history.csv'}"]
                     + ([] if pvd is None else [f"ParaView: {pvd}"]))
    emit(report, as_json, text=text)
