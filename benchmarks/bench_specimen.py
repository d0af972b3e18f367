"""Building the paper's full 50 mm specimens: time per stage, counts against the paper, quality.

    .venv/bin/python benchmarks/bench_specimen.py [--seeds 1 2 3] [--case paper-enhanced] [--json]

For each seed: packing time, bond search time, total; particles and bonds against
the paper's 18,018 and 79,286; solid fraction per layer; the largest overlap. The requirement
is a full build under 60 s on the project's 2-core machine. Other processes on the machine
(``load`` is printed before and after) lengthen the times.
"""

from __future__ import annotations

import argparse
import json
import os
import time

from tomatodem.case import load_case
from tomatodem.specimen import build_packing, specimen_from_packing

PAPER_PARTICLES = 18018
PAPER_BONDS = 79286


def build_timed(case) -> tuple[object, dict]:
    """build_specimen's two stages, timed: the packing, then the bond network and parameters."""
    c0, t0 = time.process_time(), time.perf_counter()
    packing = build_packing(case, case.stem.length_m)
    t1 = time.perf_counter()
    s = specimen_from_packing(packing, case)
    c2, t2 = time.process_time(), time.perf_counter()
    # CPU time as well as wall time: on a shared machine the wall time mostly measures the load.
    return s, {"packing_s": t1 - t0, "bonds_s": t2 - t1, "total_s": t2 - t0, "cpu_total_s": c2 - c0}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="paper-enhanced")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    base = load_case(args.case)
    enhanced = base.stem.model == "enhanced"
    load_before = os.getloadavg()[0]
    rows = []
    for seed in args.seeds:
        s, times = build_timed(base.with_values({"meta.seed": seed}))
        absolute, relative = s.largest_overlap()
        rows.append({"seed": seed, **times, "particles": len(s.radii), "bonds": len(s.bonds),
                     # the paper's counts are of its enhanced (three-layer) model
                     "particles_vs_paper": len(s.radii) / PAPER_PARTICLES - 1 if enhanced else None,
                     "bonds_vs_paper": len(s.bonds) / PAPER_BONDS - 1 if enhanced else None,
                     "counts": s.counts(), "solid_fraction": s.solid_fractions(),
                     "largest_overlap_m": absolute, "largest_overlap_relative": relative})
    load_after = os.getloadavg()[0]
    if args.json:
        print(json.dumps({"case": args.case, "load_before": load_before, "load_after": load_after, "runs": rows}, indent=2))
        return
    print(f"{args.case}, full length {base.stem.length_m * 1e3:g} mm; load {load_before:.2f} before, {load_after:.2f} after")
    for r in rows:
        print(f"\nseed {r['seed']}: build {r['total_s']:.1f} s wall (packing {r['packing_s']:.1f} s, "
              f"bonds {r['bonds_s']:.1f} s), {r['cpu_total_s']:.1f} s CPU")
        vs_paper = enhanced and f" ({100 * r['particles_vs_paper']:+.1f} % vs paper {PAPER_PARTICLES})"
        print(f"  particles {r['particles']}{vs_paper or ''}: "
              + ", ".join(f"{k} {v}" for k, v in r["counts"]["particles"].items()))
        vs_paper = enhanced and f" ({100 * r['bonds_vs_paper']:+.1f} % vs paper {PAPER_BONDS})"
        print(f"  bonds {r['bonds']}{vs_paper or ''}: "
              + ", ".join(f"{k} {v}" for k, v in r["counts"]["bonds"].items()))
        print("  solid fraction " + ", ".join(f"{k} {v:.4f}" for k, v in r["solid_fraction"].items()))
        print(f"  largest overlap {r['largest_overlap_m'] * 1e6:.2f} um = {100 * r['largest_overlap_relative']:.2f} % of the smaller radius")


if __name__ == "__main__":
    main()
