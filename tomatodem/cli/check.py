"""`tomatodem check`: the runs that justify a fidelity preset."""

from pathlib import Path

import click

from ..case import load_case
from ..checks import ROUNDOFF_TIMESTEP, segment_verdict, speedup_verdict
from ..experiments import KINDS
from ..simulate import default_store, ensemble, full_length, simulate
from ..solvers import SOLVERS
from ._output import emit, json_option, with_options

SPEEDUP_TOLERANCE_PCT = 3.0
SEGMENT_TOLERANCE_PCT = 5.0


def _outcomes(cases, solver, store, jobs, progress, test="blade_shear"):
    return simulate(cases, solver, store=store or default_store(), labels=[{"command": "check"}] * len(cases),
                    jobs=jobs, progress=progress, test=test)


_common = [
    click.option("--case", "case_name", required=True, help="Built-in case name or TOML file."),
    click.option("--solver", type=click.Choice(SOLVERS), default="liggghts", show_default=True),
    click.option("--store", type=click.Path(file_okay=False, path_type=Path), default=None),
    click.option("--jobs", type=click.IntRange(1, 1024), default=2, show_default=True),
    click.option("--no-progress", is_flag=True),
    json_option,
]


common = with_options(_common)


@click.group()
def check():
    """Justify a fidelity preset with real runs."""


@check.command()
@common
@click.option("--test", type=click.Choice(sorted(KINDS)), default="blade_shear", show_default=True,
              help="The test kind whose tool the speed-up accelerates.")
def speedup(case_name, solver, store, jobs, no_progress, as_json, test):
    """The case at its quasi-static speed-up, at half of it, and at its own speed-up with a
    round-off change of the time step (the chaos floor): how far the curve moves."""
    case = load_case(case_name)
    half = case.with_values({"fidelity.speedup": max(case.fidelity.speedup / 2, 1.0)})
    twin = case.with_values({"fidelity.timestep_safety": case.fidelity.timestep_safety * (1 + ROUNDOFF_TIMESTEP)})
    fast, slow, fast_twin = (o.history.table for o in _outcomes([case, half, twin], solver, store, jobs,
                                                                 not no_progress, test))
    verdict = speedup_verdict(slow, fast, fast_twin, SPEEDUP_TOLERANCE_PCT)
    result = {"case": case.meta.name, "test": test, "speedup": case.fidelity.speedup, "half_speedup": half.fidelity.speedup,
              **verdict, "tolerance_pct": SPEEDUP_TOLERANCE_PCT}
    load, whole, floor = verdict["to_failure"], verdict["whole"], verdict["roundoff_floor"]
    emit(result, as_json, text=(
        f"speed-up {case.fidelity.speedup:g} against {half.fidelity.speedup:g}, up to failure "
        f"({1e3 * load['end_m']:.2f} mm): curve RMS change {load['rms_change_pct']:.2f} %; peak "
        f"{whole['reference_peak_N']:.2f} -> {whole['other_peak_N']:.2f} N, {whole['peak_change_pct']:+.2f} % "
        f"(tolerance {SPEEDUP_TOLERANCE_PCT:g} % for both; round-off floor of the peak "
        f"{floor['peak_change_pct']:+.2f} %); whole curve: RMS {whole['rms_change_pct']:.2f} %, against "
        f"{floor['rms_change_pct']:.2f} % between two runs at the same speed-up whose time steps differ by "
        f"{ROUNDOFF_TIMESTEP:g} (after failure the fragments are chaotic): "
        f"{'within' if verdict['within_tolerance'] else 'OUTSIDE'} {SPEEDUP_TOLERANCE_PCT:g} %"))


@check.command()
@common
@click.option("--seeds", type=click.IntRange(1, 100), default=3, show_default=True,
              help="Packing seeds per length (the case's seed and the next ones); the means are compared.")
def segment(case_name, solver, store, jobs, no_progress, as_json, seeds):
    """The quick segment's peak force against the full-length stem's, as means over packing seeds."""
    case = load_case(case_name).with_values({"fidelity.preset": "quick"})
    cases = ensemble(case, range(case.meta.seed, case.meta.seed + seeds))
    outcomes = _outcomes(cases + [full_length(c) for c in cases], solver, store, jobs, not no_progress)
    peaks = [o.features["max_force_N"] for o in outcomes]
    verdict = segment_verdict(peaks[:seeds], peaks[seeds:], SEGMENT_TOLERANCE_PCT)
    result = {"case": case.meta.name, "segment_length_m": case.fidelity.segment_length_m,
              "full_length_m": case.stem.length_m, "seeds": seeds, **verdict, "tolerance_pct": SEGMENT_TOLERANCE_PCT}
    se = verdict["standard_error_pct"]
    emit(result, as_json, text=(
        f"segment {1e3 * case.fidelity.segment_length_m:g} mm against {1e3 * case.stem.length_m:g} mm over {seeds} "
        f"packing seed(s): mean peak {verdict['segment_mean_N']:.4g} N against {verdict['full_mean_N']:.4g} N "
        f"({verdict['peak_change_pct']:+.2f} %" + (f", standard error {se:.1f} %" if se == se else "")
        + f"; {'within' if verdict['within_tolerance'] else 'OUTSIDE'} {SEGMENT_TOLERANCE_PCT:g} %)"))
