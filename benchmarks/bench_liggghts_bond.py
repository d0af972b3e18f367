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
import re
import tempfile
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from tomatodem.solvers.liggghts.bondfile import write_bond_file
from tomatodem.solvers.liggghts.profile import DECK, LOG, PROFILE, build
from tomatodem.solvers.liggghts.template import write_particles
from tomatodem.solvers.render import render

RADIUS_M = 3.75e-4
DENSITY = 960.5
DT_S = 1e-6


def lattice(n: int):
    spacing = 2 * RADIUS_M * (1 - 1e-3)
    idx = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    positions = idx * spacing
    ids = np.arange(n**3).reshape(n, n, n) + 1
    pairs = np.concatenate([
        np.stack([ids[:-1, :, :].ravel(), ids[1:, :, :].ravel()], axis=1),
        np.stack([ids[:, :-1, :].ravel(), ids[:, 1:, :].ravel()], axis=1),
        np.stack([ids[:, :, :-1].ravel(), ids[:, :, 1:].ravel()], axis=1),
    ])
    return positions, pairs


def write_case(directory: Path, n: int, steps: int, bonded: bool) -> int:
    positions, pairs = lattice(n)
    lo, hi = positions.min() - 10 * RADIUS_M, positions.max() + 10 * RADIUS_M
    specimen = SimpleNamespace(radii=np.full(len(positions), RADIUS_M), positions=positions,
                               layer=np.zeros(len(positions), dtype=np.int64), layer_names=["xylem"])
    write_particles(directory / "particles.data", specimen, [lo] * 3, [hi] * 3, DENSITY)
    m = len(pairs)
    write_bond_file(directory / "bonds.txt", pairs[:, 0], pairs[:, 1], np.full(m, 3), np.full(m, 2e8),
                    np.full(m, 1.3e8), np.full(m, 4e7), np.full(m, 3.2e7), np.full(m, 3.25e-4))
    deck = render("liggghts/bench_bond_lattice.lmp.j2", skin=0.5 * RADIUS_M, bonded=bonded,
                  ramp_velocity=1e-2, box_lo=float(positions.min()), box_hi=float(positions.max()),
                  dt=DT_S, steps=steps)
    (directory / DECK).write_text(deck)
    return m


def loop_time(directory: Path) -> float:
    text = (directory / LOG).read_text()
    return float(re.search(r"^Loop time of (\S+) on 1 procs", text, re.M).group(1))


def _timed_run(directory: Path) -> float:
    PROFILE.run(directory, timeout_s=600)
    return loop_time(directory)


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
            result["bonds"] = write_case(dirs[key], args.n, args.steps, key == "bonded")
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
