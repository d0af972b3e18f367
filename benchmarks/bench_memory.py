"""What limits LIGGGHTS' cost per particle as the specimen grows: the machine's caches.

Two measurements, printed side by side:

1. This machine's load latency against working-set size (``memory_latency.c``, built here):
   where it jumps is the cache this process can really use, whatever the CPU's data sheet
   says (a virtual machine shares its L3 with other guests).
2. The bonded shear decks of ``--lengths`` under valgrind's cache simulator (cachegrind),
   machine-independent counts per particle-step of the time loop (a ``--steps`` deck minus a
   one-step deck, as benchlib costs them): instructions, first-level data misses, and misses
   of a last-level cache of each of ``--llc-mb`` sizes. Instructions per particle-step that
   stay flat while the misses of a cache the size of this machine's grow mean the cost grows
   from memory traffic, not from work.

    .venv/bin/python benchmarks/bench_memory.py [--lengths 10e-3 25e-3 50e-3] [--steps 100]
        [--llc-mb 0.5 4 8 16 32] [--sizes-mb ...] [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from benchlib import load_line, segment_case, specimen_of, write_deck

from tomatodem import REPO_ROOT

HERE = Path(__file__).resolve().parent
SOLVER = REPO_ROOT / "build" / "liggghts-tomatodem"
LINE = 64


def latency_curve(sizes_mb: list[float], folder: Path) -> list[tuple[float, float]]:
    exe = folder / "memory_latency"
    subprocess.run(["cc", "-O2", "-o", str(exe), str(HERE / "memory_latency.c")], check=True)
    out = subprocess.run([str(exe), *map(str, sizes_mb)], capture_output=True, text=True, check=True).stdout
    return [(float(a), float(b)) for a, b, _ in (line.split() for line in out.splitlines())]


def usable_cache_mb(curve: list[tuple[float, float]]) -> float:
    """The largest working set whose latency is within twice that of the smallest set above
    the L2 (1 MB): beyond it, loads go to memory."""
    base = min(ns for mb, ns in curve if mb >= 1.0)
    return max(mb for mb, ns in curve if ns <= 2.0 * base)


def cachegrind(deck: Path, llc_mb: float) -> dict:
    llc = int(llc_mb * 1048576)
    out = deck / f"cachegrind-{llc}.out"
    proc = subprocess.run(["valgrind", "--tool=cachegrind", "--cache-sim=yes", f"--I1=32768,8,{LINE}",
                           f"--D1=32768,8,{LINE}", f"--LL={llc},16,{LINE}", f"--cachegrind-out-file={out}",
                           str(SOLVER), "-in", "deck.lmp", "-log", "log.liggghts", "-screen", "/dev/null"],
                          cwd=deck, capture_output=True, text=True, check=True)
    counts = {}
    for key, name in (("I   refs", "instructions"), ("D1  misses", "d1_misses"), ("LL misses", "ll_misses")):
        counts[name] = int(re.search(re.escape(key) + r":\s+([\d,]+)", proc.stderr).group(1).replace(",", ""))
    return counts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lengths", type=float, nargs="+", default=[10e-3, 25e-3, 50e-3], help="m")
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--llc-mb", type=float, nargs="+", default=[0.5, 4.0, 8.0, 16.0, 32.0])
    ap.add_argument("--sizes-mb", type=float, nargs="+", default=[0.25, 0.5, 1, 2, 4, 6, 8, 12, 16, 24, 32, 64])
    ap.add_argument("--quick", action="store_true", help="small sizes, few steps (smoke test)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.quick:
        args.lengths, args.steps, args.llc_mb, args.sizes_mb = [2e-3, 4e-3], 20, [0.5, 32.0], [0.5, 1, 2, 8]
    if not shutil.which("valgrind") or not SOLVER.exists():
        raise SystemExit("needs valgrind and build/liggghts-tomatodem: run `make setup`")

    with tempfile.TemporaryDirectory(prefix="bench-memory-") as tmp:
        folder = Path(tmp)
        curve = latency_curve(args.sizes_mb, folder)
        cases = [segment_case(length) for length in args.lengths]
        decks = [write_deck(folder, f"{length * 1e3:g}mm", case, specimen_of(case), args.steps)
                 for length, case in zip(args.lengths, cases)]
        jobs = [(d, kind, mb) for d in decks for kind in ("long", "short") for mb in args.llc_mb]
        with ThreadPoolExecutor(max_workers=2) as pool:  # one valgrind per core
            counts = list(pool.map(lambda job: cachegrind(getattr(job[0], job[1]), job[2]), jobs))
    table = {(d.label, kind, mb): c for (d, kind, mb), c in zip(jobs, counts)}
    sizes = []
    for d, length in zip(decks, args.lengths):
        per = d.extra_steps * d.particles

        def loop(name, mb):
            return (table[(d.label, "long", mb)][name] - table[(d.label, "short", mb)][name]) / per

        first = args.llc_mb[0]
        sizes.append({"length_m": length, "particles": d.particles, "bonds": d.bonds,
                      "instructions_per_particle_step": loop("instructions", first),
                      "d1_misses_per_particle_step": loop("d1_misses", first),
                      "llc_misses_per_particle_step": {str(mb): loop("ll_misses", mb) for mb in args.llc_mb}})
    result = {"latency_ns": curve, "usable_cache_mb": usable_cache_mb(curve), "sizes": sizes,
              "steps": decks[0].extra_steps, "load": load_line()}
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"load latency on this machine ({result['load']}):")
    print("  " + "  ".join(f"{mb:g} MB {ns:.1f} ns" for mb, ns in curve))
    print(f"  usable cache: about {result['usable_cache_mb']:g} MB (latency within 2x of the 1 MB set's)")
    print(f"bonded shear decks under cachegrind, per particle-step of the time loop ({result['steps']} steps):")
    print(f"{'length mm':>9} {'particles':>9} {'instr':>7} {'D1 miss':>8} "
          + " ".join(f"{f'LLC {mb:g} MB':>11}" for mb in args.llc_mb))
    for s in sizes:
        print(f"{s['length_m'] * 1e3:9.3g} {s['particles']:9d} {s['instructions_per_particle_step']:7.0f} "
              f"{s['d1_misses_per_particle_step']:8.1f} "
              + " ".join(f"{v:11.2f}" for v in s["llc_misses_per_particle_step"].values()))


if __name__ == "__main__":
    main()
