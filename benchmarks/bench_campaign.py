"""Projected wall time of the calibration campaign on LIGGGHTS, from measured costs per step.

For each fidelity (paper: the whole 50 mm stem; quick: the case's segment), the specimen the
campaign would run, its time step and step count from the case (``tomatodem.timestep``,
``tomatodem.rig``), its CPU cost per step and start-up measured on ``--steps`` steps
(benchlib), and the campaign's run count (``Campaign.planned_points`` x packings: screen,
ascent, response surface; plus ``planned_validation_runs`` scaled by their length). Projection = runs x (steps x cost per step + start-up) /
slots, with each of the ``--slots`` parallel runs on a core of its own. The costs come from
the first ``--steps`` steps (approach and first cut); a whole quick run, cut included,
measured about 10 % above them (benchmarks/README.md). The target and the
factor by which a run must get cheaper to meet it are printed; the cost of a run is
proportional to steps (1 / blade speed-up, 1 / time-step safety) and about to particles.

    .venv/bin/python benchmarks/bench_campaign.py [--steps 1500] [--repeat 2] [--slots 2]
        [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from benchlib import STORE, load_line, measure_all, specimen_of, write_deck

from tomatodem.campaign.run import Campaign, CampaignConfig
from tomatodem.case import load_case
from tomatodem.rig import build_rig
from tomatodem.timestep import time_step

TARGET_S = {"paper": 3 * 3600.0, "quick": 30 * 60.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="paper-enhanced")
    ap.add_argument("--steps", type=int, default=1500, help="steps measured per fidelity")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--slots", type=int, default=2, help="runs in parallel")
    ap.add_argument("--quick", action="store_true",
                    help="measure on a 3 mm segment and project both fidelities from it (smoke test)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.quick:
        args.steps, args.repeat = 300, 1

    plans = {}
    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as tmp:
        for fidelity in TARGET_S:
            case = load_case(args.case).with_values({"fidelity.preset": fidelity})
            specimen = specimen_of(case)
            dt = time_step(case, specimen)["dt_s"]
            n_steps = build_rig(case, specimen, dt).n_steps
            config = CampaignConfig(case=args.case, fidelity=fidelity)
            campaign = Campaign(config, STORE, Path(tmp), progress=False)
            runs = (campaign.planned_points() * config.packings
                    + campaign.planned_validation_runs() * campaign.validation_length_ratio())
            measured = case
            if args.quick:
                measured = case.with_values({"fidelity.preset": "quick", "fidelity.segment_length_m": 3e-3})
            deck = write_deck(Path(tmp), fidelity, measured, specimen_of(measured), args.steps)
            plans[fidelity] = {"case": case, "deck": deck, "dt_s": dt, "n_steps": n_steps, "runs": runs,
                               "particles": len(specimen.radii), "bonds": len(specimen.bonds)}
        measure_all([p["deck"] for p in plans.values()], args.repeat)

    result = {"slots": args.slots, "measured_steps": args.steps, "repeat": args.repeat, "load": load_line(),
              "measured_on_3mm": args.quick}
    for fidelity, p in plans.items():
        d = p["deck"]
        startup_s = min(d.short_s)
        run_s = p["n_steps"] * d.step_s + startup_s
        total_s = p["runs"] * run_s / args.slots
        result[fidelity] = {
            "particles": p["particles"], "bonds": p["bonds"], "dt_s": p["dt_s"], "n_steps": p["n_steps"],
            "speedup": p["case"].fidelity.speedup, "runs": p["runs"], "us_per_step": 1e6 * d.step_s,
            "startup_s": startup_s, "run_s": run_s, "campaign_s": total_s,
            "target_s": TARGET_S[fidelity], "needed_factor": total_s / TARGET_S[fidelity],
        }
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"campaign projection on LIGGGHTS, {args.slots} runs in parallel, costs measured over {args.steps} steps "
          f"(best of {args.repeat}){' on a 3 mm segment' if args.quick else ''}; {result['load']}")
    for fidelity in TARGET_S:
        r = result[fidelity]
        print(f"{fidelity:>5}: {r['particles']} particles, {r['bonds']} bonds; dt {r['dt_s']:.3g} s, "
              f"{r['n_steps']} steps (blade x{r['speedup']:g}); {r['us_per_step']:.0f} us/step + "
              f"{r['startup_s']:.1f} s start-up = {r['run_s'] / 60:.1f} min per run")
        verdict = ("within target" if r["needed_factor"] <= 1 else
                   f"runs must get {r['needed_factor']:.2f}x cheaper to meet it")
        # validation runs count by their length: a 25 mm run is about two 12 mm ones
        print(f"       {r['runs']:.0f} runs / {args.slots} slots = {r['campaign_s'] / 3600:.2f} h "
              f"(target {r['target_s'] / 3600:g} h): {verdict}")


if __name__ == "__main__":
    main()
