"""`tomatodem deck`: write a runnable deck folder for one solver."""

import shutil
from pathlib import Path

import click

from ..case import load_case
from ..experiments import KINDS
from ..simulate import PackingCache, deck_request, default_store, full_length
from ..solvers import SOLVERS, backend
from ._output import emit, fail, json_option


@click.command()
@click.option("--solver", type=click.Choice(SOLVERS), required=True)
@click.option("--case", "case_name", required=True, help="Built-in case name or TOML file.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True, help="Folder to create.")
@click.option("--full-length", "whole", is_flag=True, help="The whole stem (paper fidelity) instead of the case's preset.")
@click.option("--plain-contacts", is_flag=True, help="No bonds: plain Hertz contacts only (for cost comparisons).")
@click.option("--store", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Where specimens are cached (default: $TOMATODEM_STORE or ./runs).")
@click.option("--test", type=click.Choice(sorted(KINDS)), default="blade_shear", show_default=True,
              help="The test kind whose rig the deck builds (three_point_bending: `tomatodem bend` runs it).")
@json_option
def deck(solver, case_name, out, whole, plain_contacts, store, test, as_json):
    """Write the deck of CASE's test (the shear test unless --test) for SOLVER into a new folder OUT."""
    case = load_case(case_name)
    if whole:
        case = full_length(case)
    if out.exists() and any(out.iterdir()):
        fail(f"--out: {out} exists and is not empty; choose a new folder")
    _, profile = backend(solver)
    specimen = PackingCache(store or default_store()).specimen(case)
    # The very request `tomatodem shear` runs: the same bytes, physical effects included.
    request = deck_request(case, solver, specimen, test=test, bonded=not plain_contacts)
    # Written beside the target and renamed into place, so a failure leaves nothing half-written.
    tmp = out.with_name(out.name + ".partial")
    if tmp.exists():
        fail(f"--out: {tmp} is left from an interrupted write; remove it first")
    try:
        names = list(request.files)
        for name, data in request.files.items():
            (tmp / name).parent.mkdir(parents=True, exist_ok=True)
            (tmp / name).write_bytes(data)
        if out.exists():
            out.rmdir()
        tmp.rename(out)
    except BaseException:  # a full disk, Ctrl-C: leave nothing half-written
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    argv = profile.argv(out)
    emit({"solver": solver, "folder": str(out), "files": names, "particles": len(specimen.radii),
          "bonds": 0 if plain_contacts else len(specimen.bonds), "run": argv},
         as_json, text=f"wrote {out} ({', '.join(names)})\nrun it there with: {' '.join(argv)}")
