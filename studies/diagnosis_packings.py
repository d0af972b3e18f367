"""How many packings the diagnosis' ensemble needs (docs/diagnosis.md, "Choosing N"): on the small
calibrated-regime case, data from other packings (clean, with one measurement effect, and with a
force scaling outside the catalog) diagnosed with N packings; prints each verdict.

Runs go through the run store, so a second call with another N reruns only what is new.

    .venv/bin/python studies/diagnosis_packings.py --packings 4 8 [--store runs]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from tomatodem.case import load_case
from tomatodem.diagnosis import report
from tomatodem.diagnosis.core import Simulator, diagnose
from tomatodem.diagnosis.measured import curve_from_table
from tomatodem.diagnosis.synth import noisy_curve
from tomatodem.effects import measured_curve, with_effects

CASE = Path(__file__).resolve().parent.parent / "reference" / "measured" / "tiny-calibrated-case.toml"
CANDIDATES = ["compliance", "trigger_offset", "zero_offset", "load_cell_filter"]
NOISE_N = 0.05
# (label, effects, packing seed of the data, force factor outside the catalog)
DATA = [("clean", {}, 101, 1.0), ("clean", {}, 102, 1.0), ("clean", {}, 103, 1.0),
        ("zero offset 0.5 N", {"zero_offset": {"force_N": 0.5}}, 104, 1.0),
        ("compliance 20 kN/m", {"compliance": {"stiffness_N_m": 2e4}}, 105, 1.0),
        ("force x 1.3", {}, 106, 1.3)]


def data(case, sim, effects, seed, factor):
    c = with_effects(case.with_values({"meta.seed": seed}), effects)
    (run,) = sim.curves([c])
    t, f = measured_curve(*run, c.effects.to_dict(), c.test.speed_m_s)
    table = noisy_curve(t, factor * f, c.fidelity.output_interval_s, NOISE_N, seed)
    return curve_from_table(table, c.test.speed_m_s, "synthetic")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--packings", type=int, nargs="+", default=[4, 8])
    ap.add_argument("--store", type=Path, default=Path("runs"))
    args = ap.parse_args()
    case = load_case(CASE)
    sim = Simulator(args.store, "liggghts", jobs=1)
    for n in args.packings:
        for label, effects, seed, factor in DATA:
            d = diagnose(case, data(case, sim, effects, seed, factor), sim, candidates=CANDIDATES, n_packings=n)
            print(f"N={n} | {label} (packing {seed}) | {report.verdict_text(d)}", flush=True)


if __name__ == "__main__":
    main()
