"""How LIGGGHTS' cost per step grows with the specimen: three stem lengths, a power-law fit.

The paper-enhanced specimen cut to each of ``--lengths`` (quick fidelity: the same radii,
layers and time step, only longer), each with the case's bonds and blade, run for
``--steps`` steps; cost = CPU seconds per step (benchlib). The fit is
cost = a * particles^p by least squares on the logarithms; linear growth is p = 1, the
target p <= 1.1. The same decks with plain contacts (no bond fix) run side by side, unless
``--no-plain``: their exponent is stock LIGGGHTS' own growth, and the bonded cost minus the
plain one is what the bond fix adds.

    .venv/bin/python benchmarks/bench_scaling.py [--lengths 10e-3 25e-3 50e-3] [--steps 1500]
        [--repeat 2] [--no-plain] [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
from benchlib import load_line, measure_all, segment_case, specimen_of, write_deck

TARGET_EXPONENT = 1.1


def fit_power_law(particles, cost) -> tuple[float, float]:
    """(p, a) of cost = a * particles^p, least squares in log-log."""
    p, log_a = np.polyfit(np.log(particles), np.log(cost), 1)
    return float(p), float(np.exp(log_a))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lengths", type=float, nargs="+", default=[10e-3, 25e-3, 50e-3], help="m")
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--no-plain", action="store_true", help="skip the plain-contact decks")
    ap.add_argument("--quick", action="store_true", help="tiny specimens and few steps (smoke test)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.quick:
        args.lengths, args.steps, args.repeat = [2e-3, 3e-3, 4e-3], 300, 1

    with tempfile.TemporaryDirectory(prefix="bench-scaling-") as tmp:
        decks, plain = [], []
        for length in args.lengths:
            case = segment_case(length)
            specimen = specimen_of(case)
            decks.append(write_deck(Path(tmp), f"{length * 1e3:g}mm", case, specimen, args.steps))
            if not args.no_plain:
                plain.append(write_deck(Path(tmp), f"{length * 1e3:g}mm-plain", case, specimen, args.steps,
                                        bonded=False))
        measure_all(decks + plain, args.repeat)

    particles = np.array([d.particles for d in decks], float)
    cost = np.array([d.step_s for d in decks])
    p, a = fit_power_law(particles, cost)
    # Between neighbouring sizes: a step from one cache level to the next shows as one
    # high value, a cost that keeps growing faster than linear as all of them high.
    local = [float(np.log(cost[k + 1] / cost[k]) / np.log(particles[k + 1] / particles[k]))
             for k in range(len(decks) - 1)]
    result = {
        "sizes": [{"length_m": length, "particles": d.particles, "bonds": d.bonds, "us_per_step": 1e6 * d.step_s,
                   "particle_steps_per_s": d.particle_steps_per_s} for length, d in zip(args.lengths, decks)],
        "exponent": p, "prefactor_s": a, "local_exponents": local, "steps": decks[0].extra_steps, "repeat": args.repeat, "load": load_line(),
    }
    if plain:
        plain_cost = np.array([d.step_s for d in plain])
        for size, c in zip(result["sizes"], plain_cost):
            size["plain_us_per_step"] = 1e6 * c
            size["bond_ns_per_bond_step"] = 1e9 * (size["us_per_step"] * 1e-6 - c) / size["bonds"]
        result["plain_exponent"] = fit_power_law(particles, plain_cost)[0]
        result["bond_part_exponent"] = fit_power_law(particles, cost - plain_cost)[0]
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"LIGGGHTS with bonds, {result['steps']} steps, best of {args.repeat}, CPU time per step; {result['load']}")
    extra = "plain_exponent" in result
    print(f"{'length mm':>9} {'particles':>9} {'bonds':>7} {'us/step':>9} {'M p-steps/s':>12}"
          + (f" {'plain us/step':>14} {'ns/bond-step':>13}" if extra else ""))
    for s in result["sizes"]:
        print(f"{s['length_m'] * 1e3:9.3g} {s['particles']:9d} {s['bonds']:7d} {s['us_per_step']:9.1f} "
              f"{s['particle_steps_per_s'] / 1e6:12.3f}"
              + (f" {s['plain_us_per_step']:14.1f} {s['bond_ns_per_bond_step']:13.1f}" if extra else ""))
    print(f"fit: cost per step = {a:.3g} s * particles^{p:.3f} "
          f"(target exponent <= {TARGET_EXPONENT}: {'met' if p <= TARGET_EXPONENT else 'NOT met'})")
    print("exponent between neighbouring sizes: " + ", ".join(
        f"{decks[k].particles}->{decks[k + 1].particles}: {e:.3f}" for k, e in enumerate(local)))
    if extra:
        print(f"plain contacts alone (stock LIGGGHTS): particles^{result['plain_exponent']:.3f}; "
              f"what the bonds add (bonded - plain): particles^{result['bond_part_exponent']:.3f}")


if __name__ == "__main__":
    main()
