"""`tomatodem calibrate`: the paper's calibration workflow on a real solver, on ensembles of
packings and against the whole measured test (docs/campaign.md)."""

from pathlib import Path

import click

from ..campaign.lock import campaign_lock
from ..campaign.run import Campaign, CampaignConfig
from ..campaign.targets import FEATURES, FIG9, MAX_FORCE
from ..case.factors import ALL_FACTORS
from ..errors import CaseError
from ..runner.clusters import open_cluster
from ..simulate import default_store
from ..solvers import SOLVERS
from ._cluster import batch_options, cluster_options, dry_run
from ._output import emit, json_option


def _factor_list(text: str | None) -> list[str] | None:
    if text is None:
        return None
    codes = [c.strip().lower() for c in text.split(",") if c.strip()]
    unknown = [c for c in codes if c not in ALL_FACTORS]
    if unknown or not codes:
        raise CaseError("factors", f"expected a comma-separated list of x1..x{len(ALL_FACTORS)}, got {text!r}")
    return codes


def result_document(summary: dict) -> dict:
    """What ``calibrate --json`` prints: the optimum and its held-out validation, per Fig. 9 number
    ``validation.features.<name>`` with measured, mean, sd, n and error_pct."""
    val = summary["validation"]
    return {"report": summary["report"], "targets": summary["targets"], "packings": summary["config"]["packings"],
            "stiffness_scale": summary["recentre"]["scale"], "factor_scales": summary["screen"].get("scales", {}),
            "optimum": summary["confirmation"]["optimum"],
            "validation": {"seeds": val["seeds"], "segment_length_m": val["segment_length_m"],
                           "objective": val["objective"], "features": val["features"]},
            "runs": summary["runs"]}


@click.command()
@click.option("--case", "case_name", default="paper-enhanced", show_default=True)
@click.option("--traditional", "traditional_case", default="paper-traditional", show_default=True,
              help="The baseline single-particle-type case for validation.")
@click.option("--solver", type=click.Choice(SOLVERS), default="liggghts", show_default=True)
@click.option("--fidelity", type=click.Choice(["quick", "paper"]), default="quick", show_default=True)
@click.option("--jobs", type=click.IntRange(1, 1024), default=None, help="Solver runs at a time (default: cores).")
@click.option("--targets", "targets", default=FIG9, show_default=True,
              help=f"What to calibrate to: a peaks CSV (first and second peak, force and time; optional force_u_N, "
                   f"time_u_s columns), a curve CSV, {FIG9} (the paper's measured peaks, "
                   f"reference/measured/fig9_physical_peaks.csv) or {MAX_FORCE} (the paper's single number).")
@click.option("--target", type=float, default=None, help=f"With --targets {MAX_FORCE}: a target force (N) instead "
                                                         "of the paper's 28.9 N.")
@click.option("--packings", type=click.IntRange(1, 1000), default=3, show_default=True,
              help="Packings (seeds) per design point, the same seeds at every point.")
@click.option("--validation-packings", type=click.IntRange(1, 1000), default=5, show_default=True,
              help="Held-out packings the optimum is validated on (seeds the campaign never ran).")
@click.option("--validation-length", "validation_length_m", type=float, default=None,
              help="Segment length (m) of the validation runs at quick fidelity (default: the campaign's).")
@click.option("--factors", "factors", default=None,
              help=f"Comma-separated factor codes to screen (default: x1..x{len(ALL_FACTORS)}; `tomatodem case schema` lists them).")
@click.option("--screen-runs", type=click.IntRange(4, 1024), default=32, show_default=True,
              help="Points of the two-level screen (a power of two above the number of factors).")
@click.option("--max-factors", type=click.IntRange(1, 24), default=3, show_default=True,
              help="At most this many significant screen factors go on to the path and the surface (the paper: 3; "
                   "2 makes the surface a 3^2 factorial of 9 points instead of a 13-point Box-Behnken).")
@click.option("--ascent-points", type=click.IntRange(2, 100), default=6, show_default=True,
              help="Points of the steepest path (the paper: 6).")
@click.option("--baseline", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder of a finished --targets max-force campaign: its held-out validation is the baseline row "
                   "of this report's Fig. 9 table.")
@click.option("--store", type=click.Path(file_okay=False, path_type=Path), default=None)
@click.option("--folder", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Campaign folder (default: campaigns/<case>-<solver>-<fidelity>).")
@click.option("--allow-failed", is_flag=True, help="Drop failed runs from the fits instead of stopping.")
@click.option("--no-recentre", is_flag=True,
              help="Screen around the case's values as given (the paper's workflow), without step 0's common "
                   "bond-stiffness multiplier.")
@click.option("--no-progress", is_flag=True)
@cluster_options
@json_option
def calibrate(case_name, traditional_case, solver, fidelity, jobs, targets, target, packings, validation_packings,
              validation_length_m, factors, screen_runs, max_factors, ascent_points, baseline, store, folder, runner, allow_failed, no_recentre,
              no_progress, as_json):
    """Re-centre -> screen -> steepest descent -> response surfaces -> optimum -> held-out validation -> report."""
    if target is not None and targets != MAX_FORCE:
        raise CaseError("target", f"a single target force goes with --targets {MAX_FORCE}")
    if dry_run(runner):
        return
    options = batch_options(runner)
    with open_cluster(runner["cluster"], jobs, options, runner["dashboard"]) as address:
        scheduler = runner["scheduler"] or address
        config = CampaignConfig(case=case_name, traditional_case=traditional_case, solver=solver, fidelity=fidelity,
                                jobs=jobs, backend="dask" if scheduler else "local", scheduler=scheduler,
                                slots=options.jobs * options.cores if options else None,
                                allow_failed=allow_failed, recentre=not no_recentre, targets=targets, packings=packings,
                                validation_packings=validation_packings,
                                validation_segment_length_m=validation_length_m, screen_runs=screen_runs,
                                max_factors=max_factors, ascent_points=ascent_points,
                                baseline=str(baseline) if baseline else None)
        if target is not None:
            config.target_N = target
        chosen = _factor_list(factors)
        if chosen:
            config.factors = chosen
        folder = folder or Path("campaigns") / f"{Path(case_name).stem}-{solver}-{fidelity}"
        campaign = Campaign(config, store=store or default_store(), folder=folder, progress=not no_progress)
        with campaign_lock(folder):   # before the estimate's runs: a refused campaign writes nothing
            campaign.announce_estimate()
            summary = campaign.run()
    val = summary["validation"]
    emit(result_document(summary), as_json,
         text=("optimum: " + ", ".join(f"{k} = {v:.4g}" for k, v in summary["confirmation"]["optimum"].items())
               + "\nvalidation on held-out packings:\n"
               + "\n".join(f"  {k}: {val['features'][k]['mean']:.4g} +- {val['features'][k]['sd']:.2g} "
                           f"({val['features'][k]['n']}) against {val['features'][k]['measured']:g} "
                           f"({val['features'][k]['error_pct']:.1f} %)" for k in FEATURES)
               + f"\nreport: {summary['report']}"))
