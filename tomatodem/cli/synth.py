"""`tomatodem synth`: measured-like data from the real model with effects switched on."""

from pathlib import Path

import click

from ..case import load_case
from ..diagnosis.core import Simulator
from ..diagnosis.synth import effects_table, noisy_curve
from ..effects import measured_curve, with_effects
from ..errors import SolverError
from ..simulate import default_store
from ..solvers import SOLVERS
from ._output import emit, json_option


@click.command()
@click.option("--case", "case_name", required=True, help="Built-in case name or TOML file.")
@click.option("--effect", "effect_texts", multiple=True, metavar="NAME=VALUE",
              help="Switch an effect on: NAME=VALUE sets its main parameter, NAME.PARAMETER=VALUE any one. Repeatable.")
@click.option("--noise", "noise_N", type=float, default=0.0, show_default=True, help="Gaussian noise SD on force_N (N).")
@click.option("--seed", type=int, default=0, show_default=True, help="Noise seed.")
@click.option("--packing-seed", type=click.IntRange(0, 2**31 - 1), default=None,
              help="Make the data from this packing (meta.seed) instead of the case's own: measured data never "
                   "come from the model's packing.")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), required=True, help="CSV to write (time_s, force_N).")
@click.option("--solver", type=click.Choice(SOLVERS), default="liggghts", show_default=True)
@click.option("--store", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Run store (default: $TOMATODEM_STORE or ./runs).")
@click.option("--no-progress", is_flag=True)
@json_option
def synth(case_name, effect_texts, noise_N, seed, packing_seed, out, solver, store, no_progress, as_json):
    """Write a measured-like force curve of CASE with effects on (a real solver run)."""
    case = load_case(case_name)
    if packing_seed is not None:
        case = case.with_values({"meta.seed": packing_seed})
    case = with_effects(case, effects_table(effect_texts))
    sim = Simulator(store or default_store(), solver, jobs=1, progress=not no_progress)
    (result,) = sim.curves([case])
    if isinstance(result, str):
        raise SolverError(f"the run of {case.meta.name} with these effects failed: {result}")
    t, f = result
    t, f = measured_curve(t, f, case.effects.to_dict(), case.test.speed_m_s)
    table = noisy_curve(t, f, case.fidelity.output_interval_s, noise_N, seed)
    out.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(out, index=False, float_format="%.10g")
    report = {"out": str(out), "case": case.meta.name, "solver": solver, "effects": case.effects.to_dict(),
              "noise_N": noise_N, "seed": seed, "packing_seed": case.meta.seed, "samples": len(table), "end_time_s": float(table["time_s"].iloc[-1]),
              "max_force_N": float(table["force_N"].max()), "fresh_runs": sim.fresh}
    emit(report, as_json, text=f"{out}: {len(table)} samples to {report['end_time_s']:.4g} s, "
                               f"effects {report['effects'] or 'none'}, noise {noise_N:g} N (seed {seed})")
