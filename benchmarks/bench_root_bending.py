"""One brace root in three-point bending at the calibrated case's own fidelity: its CPU seconds
against issue 23's target of 2 minutes on one core.

The run goes through `tomatodem.simulate` into a fresh store (so it really runs), on LIGGGHTS;
its CPU time is the solver's (user + system of the child, `cpu_s` of the run folder's
tomatodem-run.json), which a shared machine moves far less than wall time. Printed beside it:
particles, steps, and CPU microseconds per particle-step (the figure the estimates of `tomatodem
roots` use). ``--quick`` runs the tiny root of the tests instead (seconds).

    .venv/bin/python benchmarks/bench_root_bending.py [--case maize-brace-root-calibrated]
        [--specimen-table FILE --specimen ID] [--seed 1] [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from tomatodem import REPO_ROOT
from tomatodem.brace_roots import find_root, read_table, root_case
from tomatodem.case import load_case
from tomatodem.simulate import simulate

TARGET_CPU_S = 120.0   # issue 23: one root at the preset fidelity in at most 2 min on one core


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="maize-brace-root-calibrated")
    ap.add_argument("--specimen-table", type=Path, default=None)
    ap.add_argument("--specimen", default=None)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--quick", action="store_true", help="the tests' tiny root (seconds)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    case = load_case(REPO_ROOT / "reference" / "measured" / "tiny-bending-root.toml" if args.quick else args.case)
    if args.specimen_table is not None:
        case = root_case(case, find_root(read_table(args.specimen_table), args.specimen, args.specimen_table.name))
    case = case.with_values({"meta.seed": args.seed})
    with tempfile.TemporaryDirectory(prefix="tomatodem-bench-root-") as store:
        (o,) = simulate([case], "liggghts", store=store, test="three_point_bending", jobs=1, progress=False)
        if not o.ok:
            raise SystemExit(f"the run failed: {o.reason}")
        record = json.loads((Path(o.run.folder) / "tomatodem-run.json").read_text())
        meta = json.loads((Path(o.run.folder) / "run.json").read_text())
    cpu = float(record["cpu_s"])
    result = {"case": case.meta.name, "particles": meta["particles"], "steps": meta["n_steps"],
              "speedup": case.fidelity.speedup, "cpu_s": cpu, "wall_s": float(record["wall_s"]),
              "cpu_us_per_particle_step": 1e6 * cpu / (meta["particles"] * meta["n_steps"]),
              "target_cpu_s": TARGET_CPU_S, "within_target": cpu <= TARGET_CPU_S}
    if args.json:
        print(json.dumps(result, indent=1))
        return
    print(f"{result['case']}: {result['particles']} particles, {result['steps']:,} steps at {result['speedup']:g}x")
    print(f"CPU {cpu:.1f} s (wall {result['wall_s']:.1f} s on the shared machine); "
          f"{result['cpu_us_per_particle_step']:.3f} us per particle-step")
    print(f"target: {TARGET_CPU_S:.0f} s on one core: {'met' if result['within_target'] else 'NOT met'} "
          f"({cpu / TARGET_CPU_S:.2f} of it)")


if __name__ == "__main__":
    main()
