"""`tomatodem check`: the runs that justify a fidelity preset, on ensembles of packings."""

from pathlib import Path

import click

from ..case import load_case
from ..checks import JUDGED, ROUNDOFF_TIMESTEP, RULE, compare_settings, loading_changes, overall
from ..errors import CaseError
from ..experiments import KINDS
from ..simulate import default_store, ensemble, full_length, simulate
from ..solvers import SOLVERS
from ._output import emit, json_option, with_options

SPEEDUP_TOLERANCE_PCT = 3.0
SEGMENT_TOLERANCE_PCT = 5.0
# Three packings: with two, Student's t is 12.7 and no interval is narrower than 9 sd of the paired
# differences; with three it is 4.30 (2.5 sd), enough for the speed-up's paired differences
# (sd about 0.5 % up to failure, journal "Fidelity presets"); more are a choice of CPU.
DEFAULT_PACKINGS = 3


def _outcomes(cases, solver, store, jobs, progress, test):
    return simulate(cases, solver, store=store or default_store(), labels=[{"command": "check"}] * len(cases),
                    jobs=jobs, progress=progress, test=test)


_common = [
    click.option("--case", "case_name", required=True, help="Built-in case name or TOML file."),
    click.option("--solver", type=click.Choice(SOLVERS), default="liggghts", show_default=True),
    click.option("--test", type=click.Choice(sorted(KINDS)), default="blade_shear", show_default=True,
                 help="The test kind run in both settings."),
    click.option("--packings", "--seeds", "packings", type=click.IntRange(1, 100), default=DEFAULT_PACKINGS,
                 show_default=True, help="Packing seeds (the case's seed and the next ones), the same in both "
                                         "settings, so each difference is within a packing."),
    click.option("--store", type=click.Path(file_okay=False, path_type=Path), default=None),
    click.option("--jobs", type=click.IntRange(1, 1024), default=2, show_default=True),
    click.option("--no-progress", is_flag=True),
    json_option,
]


common = with_options(_common)


@click.group()
def check():
    """Justify a fidelity preset with real runs."""


def _value(entry: dict) -> str:
    return f"{entry['mean']:.4g} +- {entry['sd']:.2g} ({entry['n']})"


def _rows(features: dict, names: tuple[str, str], floor: bool) -> list[str]:
    head = f"{'feature':<26} {names[0]:>24} {names[1]:>24} {'difference':>20}"
    lines = [head + (f" {'round-off floor':>16}" if floor else "") + "  verdict"]
    for name, e in features.items():
        d = e["difference"]
        line = (f"{name:<26} {_value(e[names[0]]):>24} {_value(e[names[1]]):>24} "
                f"{d['mean_pct']:>+8.2f} +- {d['se_pct']:<5.2f} %")
        if floor:
            line += f" {e['roundoff_floor']['rms_pct']:>12.2f} % rms"
        j = e.get("judgement")
        if j:
            line += f"  {j['verdict']} (+-{j['half_width_pct']:.2f} %" + (
                f", {j['packings_needed']} packings would decide" if j["packings_needed"] else "") + ")"
        lines.append(line)
    return lines


def _footer(verdict: str, tolerance: float, n: int) -> str:
    return (f"verdict over {n} packing(s): {verdict.upper() if verdict == 'outside' else verdict} {tolerance:g} % "
            f"(rule: {RULE})")


@check.command()
@common
def speedup(case_name, solver, test, packings, store, jobs, no_progress, as_json):
    """The case at its quasi-static speed-up, at half of it, and at its own speed-up with a
    round-off change of the time step (the chaos floor), on the same packings: how far the
    features and the curve move."""
    case = load_case(case_name)
    seeded = ensemble(case, range(case.meta.seed, case.meta.seed + packings))
    half = [c.with_values({"fidelity.speedup": max(c.fidelity.speedup / 2, 1.0)}) for c in seeded]
    twin = [c.with_values({"fidelity.timestep_safety": c.fidelity.timestep_safety * (1 + ROUNDOFF_TIMESTEP)})
            for c in seeded]
    outcomes = _outcomes(seeded + half + twin, solver, store, jobs, not no_progress, test)
    fast, slow, fast_twin = (outcomes[k * packings:(k + 1) * packings] for k in range(3))
    features = compare_settings(("half_speedup", [o.features for o in slow]), ("speedup", [o.features for o in fast]),
                                JUDGED[test], SPEEDUP_TOLERANCE_PCT,
                                floor=("roundoff_twin", [o.features for o in fast_twin]))
    curves = loading_changes(*([o.history.table for o in group] for group in (slow, fast, fast_twin)),
                             SPEEDUP_TOLERANCE_PCT)
    verdict = overall([e["judgement"]["verdict"] for e in features.values() if "judgement" in e]
                      + [curves["judgement"]["verdict"]])
    result = {"case": case.meta.name, "test": test, "speedup": case.fidelity.speedup,
              "half_speedup": half[0].fidelity.speedup, "packings": packings, "seeds": [c.meta.seed for c in seeded],
              "roundoff_timestep": ROUNDOFF_TIMESTEP, "features": features, "curves": curves, "judged": list(JUDGED[test]),
              "rule": RULE, "verdict": verdict, "within_tolerance": verdict == "within",
              "tolerance_pct": SPEEDUP_TOLERANCE_PCT}
    load, whole, floor = curves["loading_rms_pct"], curves["whole_rms_pct"], curves["whole_floor_rms_pct"]
    j = curves["judgement"]
    emit(result, as_json, text="\n".join([
        f"{test}: speed-up {case.fidelity.speedup:g} against {half[0].fidelity.speedup:g} on packings "
        f"{seeded[0].meta.seed}-{seeded[-1].meta.seed}; difference = {case.fidelity.speedup:g}x - "
        f"{half[0].fidelity.speedup:g}x per packing, mean +- se in % of the {half[0].fidelity.speedup:g}x mean; "
        f"round-off floor: the RMS change of a time step changed by {ROUNDOFF_TIMESTEP:g}",
        *_rows(features, ("half_speedup", "speedup"), floor=True),
        f"curve up to failure: RMS change {_value(load)} %, floor {_value(curves['loading_floor_rms_pct'])} %: "
        f"{j['verdict']} (+-{j['half_width_pct']:.2f} %)",
        f"whole curve (after failure the fragments are chaotic; not judged): RMS {_value(whole)} % against "
        f"{_value(floor)} % at round-off",
        _footer(verdict, SPEEDUP_TOLERANCE_PCT, packings)]))


@check.command()
@common
def segment(case_name, solver, test, packings, store, jobs, no_progress, as_json):
    """The quick segment against the whole stem on the same packing seeds: each length's features
    as mean +- sd over the packings and their paired difference. A segment and a stem of one seed
    are different packings, so the pairing keeps the seeds common, not the realisation; the
    difference's uncertainty carries both lengths' scatter."""
    case = load_case(case_name).with_values({"fidelity.preset": "quick"})
    if not case.fidelity.segment_length_m < case.stem.length_m:
        raise CaseError("fidelity.segment_length_m", f"expected less than stem.length_m ({case.stem.length_m:g} m) "
                                                     f"for a segment check, got {case.fidelity.segment_length_m:g} m: "
                                                     "the segment is the whole specimen")
    cases = ensemble(case, range(case.meta.seed, case.meta.seed + packings))
    outcomes = _outcomes(cases + [full_length(c) for c in cases], solver, store, jobs, not no_progress, test)
    features = compare_settings(("full", [o.features for o in outcomes[packings:]]),
                                ("segment", [o.features for o in outcomes[:packings]]),
                                JUDGED[test], SEGMENT_TOLERANCE_PCT)
    verdict = overall(e["judgement"]["verdict"] for e in features.values() if "judgement" in e)
    result = {"case": case.meta.name, "test": test, "segment_length_m": case.fidelity.segment_length_m,
              "full_length_m": case.stem.length_m, "packings": packings, "seeds": [c.meta.seed for c in cases],
              "features": features, "judged": list(JUDGED[test]), "rule": RULE, "verdict": verdict,
              "within_tolerance": verdict == "within", "tolerance_pct": SEGMENT_TOLERANCE_PCT}
    emit(result, as_json, text="\n".join([
        f"{test}: segment {1e3 * case.fidelity.segment_length_m:g} mm against the {1e3 * case.stem.length_m:g} mm "
        f"stem on packing seeds {cases[0].meta.seed}-{cases[-1].meta.seed}; difference = segment - stem per seed, "
        "mean +- se in % of the stem's mean",
        *_rows(features, ("full", "segment"), floor=False),
        _footer(verdict, SEGMENT_TOLERANCE_PCT, packings)]))
