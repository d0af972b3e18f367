"""`tomatodem calibrate`: the paper's calibration workflow on a real solver."""

from pathlib import Path

import click

from ..campaign.run import Campaign, CampaignConfig
from ..simulate import default_store
from ..solvers import SOLVERS
from ._output import emit, json_option


@click.command()
@click.option("--case", "case_name", default="paper-enhanced", show_default=True)
@click.option("--traditional", "traditional_case", default="paper-traditional", show_default=True,
              help="The baseline single-particle-type case for validation.")
@click.option("--solver", type=click.Choice(SOLVERS), default="liggghts", show_default=True)
@click.option("--fidelity", type=click.Choice(["quick", "paper"]), default="quick", show_default=True)
@click.option("--jobs", type=click.IntRange(1, 1024), default=None, help="Solver runs at a time (default: cores).")
@click.option("--target-from", type=click.Choice(["reference"]), default="reference", show_default=True,
              help="Where the target shear force comes from: the paper's measured 28.9 N.")
@click.option("--target", type=float, default=None, help="A target force (N) instead of the reference.")
@click.option("--store", type=click.Path(file_okay=False, path_type=Path), default=None)
@click.option("--folder", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Campaign folder (default: campaigns/<case>-<solver>-<fidelity>).")
@click.option("--scheduler", default=None, help="Dask scheduler address tcp://HOST:PORT.")
@click.option("--cluster", type=click.Choice(["local"]), default=None, help="Start a Dask LocalCluster.")
@click.option("--allow-failed", is_flag=True, help="Drop failed runs from the fits instead of stopping.")
@click.option("--no-recentre", is_flag=True,
              help="Screen around the case's values as given (the paper's workflow), without step 0's common "
                   "bond-stiffness multiplier.")
@click.option("--no-progress", is_flag=True)
@json_option
def calibrate(case_name, traditional_case, solver, fidelity, jobs, target_from, target, store, folder, scheduler,
              cluster, allow_failed, no_recentre, no_progress, as_json):
    """Screen -> steepest ascent -> response surface -> optimum -> validation -> report."""
    config = CampaignConfig(case=case_name, traditional_case=traditional_case, solver=solver, fidelity=fidelity,
                            jobs=jobs, backend="dask" if (scheduler or cluster) else "local", scheduler=scheduler,
                            allow_failed=allow_failed, recentre=not no_recentre)
    if target is not None:
        config.target_N = target
    folder = folder or Path("campaigns") / f"{Path(case_name).stem}-{solver}-{fidelity}"
    campaign = Campaign(config, store=store or default_store(), folder=folder, progress=not no_progress)
    campaign.announce_estimate()
    summary = campaign.run()
    val = summary["validation"]
    emit({"report": summary["report"], "stiffness_scale": summary["recentre"]["scale"],
          "optimum": summary["confirmation"]["optimum"],
          "optimised_force_N": val["optimised_force_N"], "target_N": config.target_N,
          "optimised_error_pct": val["optimised_error_pct"], "runs": summary["runs"]}, as_json,
         text=("optimum: " + ", ".join(f"{k} = {v:.4g}" for k, v in summary["confirmation"]["optimum"].items())
               + f"\nvalidation: {val['optimised_force_N']:.4g} N against {config.target_N:g} N "
               f"({val['optimised_error_pct']:.2f} %)\nreport: {summary['report']}"))
