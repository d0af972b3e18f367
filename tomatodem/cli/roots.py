"""`tomatodem roots`: a bending case's tissue calibrated on measured roots (each at its own CT
section, `tomatodem.brace_roots.root_case`) and validated on the held-out ones, through the store.
The numerics are `tomatodem.root_calibration`; the files `tomatodem.root_report`."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import click

from .. import root_calibration as rc
from .. import root_report
from ..brace_roots import measured_roots, root_case
from ..case import load_case
from ..errors import CaseError
from ..experiments import experiment
from ..held_out import is_held_out
from ..simulate import PackingCache, default_store, ensemble, simulate
from ..solvers import SOLVERS
from ..timestep import time_step
from ._output import emit, json_option, with_options

TEST = "three_point_bending"


def _factor_pair(text: str, option: str) -> tuple[float, float]:
    try:
        pair = tuple(float(v) for v in str(text).split(","))
    except ValueError:
        pair = ()
    if len(pair) != 2 or not all(math.isfinite(v) and v > 0 for v in pair):
        raise CaseError(option, f"expected STIFFNESS,STRENGTH: two numbers > 0, got {text!r}")
    return pair


def _named(measured: list, names: tuple[str, ...], held_out: bool, data: Path) -> list:
    """The measured roots called ``names``, each on the right side of the split (else CaseError)."""
    by_name = {m.root.name.lower(): m for m in measured}
    out = []
    for name in names:
        m = by_name.get(name.strip().lower())
        if m is None:
            raise CaseError("--root", f"no curve of {data} joins a root named {name!r} with geometry "
                                      f"(names are Row-PPlant-WWhorl-Root-WR, e.g. {measured[0].root.name})")
        if is_held_out(m.root.plant) != held_out:
            side = "held out" if not held_out else "a training root"
            raise CaseError("--root", f"{m.root.name} is {side} (the split is by plant, tomatodem.held_out): "
                                      f"{'calibrate on training roots only' if not held_out else 'validate on held-out roots only'}")
        out.append(m)
    return out


def _cost_key(base):
    """Relative run cost of a root under ``base`` (for choosing the cheapest root of a plant)."""
    ref = (1e-5, base.stem.length_m, base.layers["uniform"].particle_diameter_m)

    def cost(m):
        case = root_case(base, m.root)
        return rc.run_cost(rc.tube_area_m2(m.root.geometry_mm), case.stem.length_m,
                           case.layers["uniform"].particle_diameter_m, ref)
    return cost


def _point_case(base, m, stiffness, strength, speedup):
    """``base`` at root ``m``'s section, its tissue times the factors, at the speed-up."""
    case = root_case(base, m.root)
    values = rc.tissue_values(case, stiffness, strength)
    if speedup is not None:
        values["fidelity.speedup"] = speedup
    return case.with_values(values)


def _estimate(cases, store) -> list[dict]:
    """Per case: particles, steps and estimated CPU seconds (packs each specimen once, into the
    store's cache, where the runs take it from)."""
    cache = PackingCache(store)
    out = []
    for case in cases:
        spec = cache.specimen(case)
        step = time_step(case, spec)["dt_s"]
        b = case.bending
        steps = (b.stroke_m + b.initial_gap_m) / (b.speed_m_s * case.fidelity.speedup) / step
        out.append({"particles": len(spec.radii), "steps": steps,
                    "cpu_s": rc.CPU_S_PER_PARTICLE_STEP * len(spec.radii) * steps})
    return out


def _run(cases, labels, solver, store, jobs, progress):
    outcomes = simulate(cases, solver, store=store, test=TEST, labels=labels, jobs=jobs, progress=progress,
                        allow_failed=True)
    rows = []
    for case, label, o in zip(cases, labels, outcomes):
        meta = {}
        if o.run is not None and o.run.folder is not None and (Path(o.run.folder) / "tomatodem-run.json").exists():
            meta = json.loads((Path(o.run.folder) / "tomatodem-run.json").read_text())
        # From the history, not the store's copy: a run stored under an older definition of the
        # features (tomatodem.bending_features) is read with today's.
        feats = experiment(TEST).features(o.history) if o.ok else {}
        rows.append({**label, "seed": case.meta.seed, "ok": bool(o.ok), "reason": "" if o.ok else str(o.reason),
                     "run_id": o.run_id if o.run is not None else "", "from_store": bool(o.run is not None and o.from_store),
                     "cpu_s": meta.get("cpu_s", float("nan")),
                     **{k: feats.get(k, float("nan")) for k in rc.FEATURE_COLUMNS}, "_outcome": o})
    return rows


def _estimate_and_run(cases, labels, solver, store, jobs, progress, estimate_only, what):
    """Print the runs' estimated cost first, then run them: (rows, estimate, wall s), or None
    when only the estimate was asked for."""
    est = _estimate(cases, store)
    cpu = sum(e["cpu_s"] for e in est)
    click.echo(f"estimate: {len(est)} runs ({what}), {sum(e['particles'] for e in est) / len(est):.0f} particles and "
               f"{sum(e['steps'] for e in est) / len(est):,.0f} steps a run on average; {cpu / 60:.1f} CPU-min, about "
               f"{cpu / 60 / jobs:.0f} min wall on {jobs} free core(s)", err=True)
    if estimate_only:
        return None
    t0 = time.time()
    rows = _run(cases, labels, solver, store, jobs, progress)
    return rows, est, time.time() - t0


_common = [
    click.option("--data", type=click.Path(file_okay=False, exists=True, path_type=Path), required=True,
                 help="Folder of measured roots: curves_index.csv, curves/, the per-root table "
                      "(layout of reference/measured/maize-brace-root/)."),
    click.option("--solver", type=click.Choice(SOLVERS), default="liggghts", show_default=True),
    click.option("--root", "names", multiple=True, help="A root to use by its ID (repeat); default: the rule below."),
    click.option("--packings", type=click.IntRange(1, 50), default=2, show_default=True,
                 help="Packings (seeds 1..N, the same at every point: common random numbers)."),
    click.option("--speedup", type=float, default=None,
                 help="Quasi-static speed-up of the nose for these runs (default: the case's)."),
    click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True),
    click.option("--store", type=click.Path(file_okay=False, path_type=Path), default=None),
    click.option("--jobs", type=click.IntRange(1, 64), default=1, show_default=True),
    click.option("--estimate-only", is_flag=True, help="Print the runs' estimated cost and stop."),
    click.option("--no-progress", is_flag=True),
    json_option,
]


common = with_options(_common)


@click.group()
def roots():
    """Calibrate a bending case on measured roots and validate it on held-out ones."""


def _check_speedup(speedup):
    if speedup is not None and not (math.isfinite(speedup) and 1.0 <= speedup <= 1e5):
        raise CaseError("--speedup", f"expected a number in [1, 1e5], got {speedup}")


@roots.command()
@common
@click.option("--case", "case_name", default="maize-brace-root", show_default=True,
              help="The bending case whose tissue is calibrated (one tissue: stem.model = traditional).")
@click.option("--train", "count", type=int, default=4, show_default=True,
              help="How many training roots (one per plant: each plant's cheapest root, the plants spread "
                   "over the roots' second moment of area).")
@click.option("--centre", default="3500,0.8", show_default=True,
              help="Design centre STIFFNESS,STRENGTH: factors on the case's bond k_n, k_s and sigma_max, tau_max.")
@click.option("--step", type=float, default=2.0, show_default=True, help="Each factor's step of the star (> 1).")
@click.option("--arm-packings", type=int, default=1, show_default=True,
              help="Packings of each arm of the star (seeds 1..N, the centre's first ones).")
@click.option("--confirm-packings", type=click.IntRange(0, 50), default=1, show_default=True,
              help="Run the calibrated case on every training root on this many packings (0: none): "
                   "how far the planes' prediction is from the model at the optimum.")
def calibrate(data, solver, names, packings, speedup, out, store, jobs, estimate_only, no_progress, as_json,
              case_name, count, centre, step, arm_packings, confirm_packings):
    """Fit the tissue's stiffness and strength factors to the training roots' initial slope and
    maximum load (least squares on standardised log residuals); write the calibrated case."""
    base = load_case(case_name)
    if "bending" not in base:
        raise CaseError("--case", f"{case_name}: no [bending] section (a three-point bending case is needed)")
    centre = _factor_pair(centre, "--centre")
    if not (math.isfinite(step) and 1.0 < step <= 100.0):
        raise CaseError("--step", f"expected a number in (1, 100], got {step}")
    _check_speedup(speedup)
    if count < 1:
        raise CaseError("--train", f"expected at least 1 root, got {count}")
    store = store or default_store()
    measured, counts = measured_roots(data)
    training, _ = rc.split(measured)
    chosen = _named(measured, names, False, data) if names else rc.pick_per_plant(training, _cost_key(base), count)
    if not 1 <= arm_packings <= packings:
        raise CaseError("--arm-packings", f"expected 1 to --packings ({packings}), got {arm_packings}")
    design = rc.star_design(centre, step, packings, arm_packings)
    cases, labels = [], []
    for m in chosen:
        for stiffness, strength, seeds in design:
            for case in ensemble(_point_case(base, m, stiffness, strength, speedup), seeds):
                cases.append(case)
                labels.append({"command": "roots calibrate", "root": m.root.name, "stiffness": stiffness,
                               "strength": strength})
    click.echo(f"training roots ({len(chosen)} of {len(training)}; split by plant, tomatodem.held_out): "
               + ", ".join(m.root.name for m in chosen), err=True)
    done = _estimate_and_run(cases, labels, solver, store, jobs, not no_progress, estimate_only,
                             f"{len(chosen)} roots x (centre on {packings} + 2 arms on {arm_packings} packings)")
    if done is None:
        return
    rows, est, elapsed = done
    fits = {resp: rc.fit_plane([r for r in rows if r["ok"]], resp) for resp in rc.RESPONSES}
    targets = {m.root.name: {r: m.features[r] for r in rc.RESPONSES} for m in chosen}
    sigma = rc.sigma_at_centre([r for r in rows if r["ok"]], centre)
    solution = rc.solve(fits, targets, sigma)
    calibrated = root_report.calibrated_case(base, solution, speedup, centre[0], chosen, data, packings)
    click.echo(f"calibrated: stiffness x {solution['stiffness']:.4g}, strength x {solution['strength']:.4g}, "
               f"speed-up {calibrated.fidelity.speedup:g}", err=True)
    confirmed = []
    if confirm_packings:
        cases, labels = [], []
        for m in chosen:
            for case in ensemble(_point_case(calibrated, m, 1.0, 1.0, None), range(1, confirm_packings + 1)):
                cases.append(case)
                labels.append({"command": "roots calibrate", "root": m.root.name, "confirm": True})
        confirmed, more, extra_s = _estimate_and_run(cases, labels, solver, store, jobs, not no_progress, False,
                                                     f"the calibrated case on {len(chosen)} roots x {confirm_packings} packings")
        est, elapsed = est + more, elapsed + extra_s
    result = root_report.write_calibration(out, base, calibrated, chosen, rows, fits, solution, sigma, design,
                                           counts, elapsed, est, confirmed)
    emit(result, as_json, text=root_report.calibration_text(result))


@roots.command()
@common
@click.option("--case", "case_name", required=True, help="The calibrated bending case (built-in name or TOML).")
@click.option("--per-plant", type=click.IntRange(1, 100), default=1, show_default=True,
              help="Held-out roots per plant (each plant's cheapest first), every held-out plant.")
@click.option("--bands", type=click.IntRange(0, 20), default=3, show_default=True,
              help="Roots whose curves are drawn with the model's ensemble band.")
def validate(data, solver, names, packings, speedup, out, store, jobs, estimate_only, no_progress, as_json,
             case_name, per_plant, bands):
    """Run each held-out root at its own section and compare slope and maximum load with its own
    curve, beside Euler-Bernoulli with the training roots' modulus and each root's own I."""
    base = load_case(case_name)
    if "bending" not in base:
        raise CaseError("--case", f"{case_name}: no [bending] section (a three-point bending case is needed)")
    _check_speedup(speedup)
    store = store or default_store()
    measured, counts = measured_roots(data)
    training, held = rc.split(measured)
    if not held:
        raise CaseError("--data", f"{data}: no held-out root (the split is by plant, tomatodem.held_out)")
    if not training:
        raise CaseError("--data", f"{data}: no training root for the beam baseline's modulus")
    if names:
        chosen = _named(measured, names, True, data)
    else:
        cost = _cost_key(base)
        chosen = []
        for _ in range(per_plant):
            left = [m for m in held if m not in chosen]
            chosen += rc.pick_per_plant(left, cost) if left else []
        chosen.sort(key=lambda m: m.root.name)
    cases, labels = [], []
    for m in chosen:
        for case in ensemble(_point_case(base, m, 1.0, 1.0, speedup), range(1, packings + 1)):
            cases.append(case)
            labels.append({"command": "roots validate", "root": m.root.name})
    click.echo(f"held-out roots ({len(chosen)} of {len(held)}, {len({m.root.plant for m in chosen})} of "
               f"{len({m.root.plant for m in held})} held-out plants): " + ", ".join(m.root.name for m in chosen), err=True)
    done = _estimate_and_run(cases, labels, solver, store, jobs, not no_progress, estimate_only,
                             f"{len(chosen)} roots x {packings} packings")
    if done is None:
        return
    rows, est, elapsed = done
    result = root_report.write_validation(out, base, chosen, training, held, rows, counts, bands, elapsed, est, data)
    emit(result, as_json, text=root_report.validation_text(result))
