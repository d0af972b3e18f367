"""Cost of fix tomatodem/bond: particle-steps per second with and without bonds.

A cubic lattice of n^3 touching spheres (0.1 % overlap, so the Hertz contacts are active in
both runs), bonded to its 6 neighbours, sheared by an initial velocity ramp. Times are
LIGGGHTS' own "Loop time" (wall clock, excludes start-up and input parsing), best of
``--repeat`` with plain and bonded runs interleaved; the load average is printed because a
busy machine inflates every figure.

    .venv/bin/python benchmarks/bench_liggghts_bond.py [--n 20] [--steps 2000] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

from benchlib import loop_timers

from tomatodem.solvers.liggghts.lattice import write_lattice_deck
from tomatodem.solvers.liggghts.profile import PROFILE, build


def _timed_run(directory: Path) -> float:
    PROFILE.run(directory, timeout_s=600)
    return loop_timers(directory)["loop"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20, help="lattice edge (particles = n^3)")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    build()
    particles = args.n**3
    result = {"particles": particles, "steps": args.steps, "executable": PROFILE.version}
    with tempfile.TemporaryDirectory() as tmp:
        dirs = {}
        for key in ("plain", "bonded"):
            dirs[key] = Path(tmp) / key
            dirs[key].mkdir()
            result["bonds"] = write_lattice_deck(dirs[key], args.n, args.steps, bonded=key == "bonded",
                                                 gap_fraction=-1e-3)
        times = {key: [] for key in dirs}
        for _ in range(args.repeat):
            for key, d in dirs.items():
                times[key].append(_timed_run(d))
    bonds = result["bonds"]
    for key, t in times.items():
        result[f"{key}_loop_s"] = min(t)
        result[f"{key}_particle_steps_per_s"] = particles * args.steps / min(t)
    result["load_average_1min"] = os.getloadavg()[0]
    extra = result["bonded_loop_s"] - result["plain_loop_s"]
    result["bond_cost_ns_per_bond_step"] = 1e9 * extra / (bonds * args.steps)
    result["slowdown"] = result["bonded_loop_s"] / result["plain_loop_s"]
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"{particles} particles, {bonds} bonds, {args.steps} steps, best of {args.repeat}, one core, "
          f"load average {result['load_average_1min']:.2f}")
    print(f"  plain Hertz : {result['plain_particle_steps_per_s'] / 1e6:7.3f} M particle-steps/s")
    print(f"  + bond fix  : {result['bonded_particle_steps_per_s'] / 1e6:7.3f} M particle-steps/s")
    print(f"  slowdown {result['slowdown']:.2f}x, {result['bond_cost_ns_per_bond_step']:.1f} ns per bond-step")


if __name__ == "__main__":
    main()
