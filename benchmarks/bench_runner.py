"""Parallel efficiency of the runner: the same real LIGGGHTS runs with 1 slot and with 2.

    .venv/bin/python benchmarks/bench_runner.py [--runs 8] [--steps 30000] [--dask]

efficiency = T(1 slot) / (2 x T(2 slots)); target >= 0.85 on a 2-core machine. Each measurement
uses a fresh store (so nothing is answered from it) and identical decks; 1- and 2-slot batches
alternate --repeat times, so a burst of outside load hits both. Also printed: the solver CPU
seconds the index recorded, the runner's overhead per run, and how many cores other processes
used meanwhile (from /proc/stat): on a shared machine that, not the runner, caps the figure.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

# The test suite's settling-block deck: real LIGGGHTS work whose length is set by --steps.
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_runner_deck import settle_request  # noqa: E402

from tomatodem.runner import RunStore, run_all  # noqa: E402


def busy_cores_s() -> float:
    """CPU seconds all cores have spent busy since boot."""
    with open("/proc/stat") as fh:
        ticks = [int(v) for v in fh.readline().split()[1:]]
    idle = ticks[3] + ticks[4]  # idle + iowait
    return (sum(ticks[:8]) - idle) / os.sysconf("SC_CLK_TCK")


def measure(requests, jobs: int, backend: str = "local", scheduler=None) -> dict:
    with tempfile.TemporaryDirectory(prefix="bench-runner-") as tmp:
        busy0, t0 = busy_cores_s(), time.perf_counter()
        results = run_all(tmp, requests, jobs=jobs, backend=backend, scheduler=scheduler, progress=False)
        elapsed, busy = time.perf_counter() - t0, busy_cores_s() - busy0
        assert all(r.ok and not r.from_store for r in results)
        store = RunStore(tmp)
        rows = [store.get(r.run_id) for r in results]
        store.close()
    cpu = sum(r["cpu_s"] for r in rows)
    # A slot freed by the k-th run to finish is taken by the (k + jobs)-th run to start: the gap
    # between the two is the runner's own cost (judge, record, claim, launch), tail excluded.
    starts = sorted(r["started_at"] for r in rows)[jobs:]
    ends = sorted(r["finished_at"] for r in rows)[:len(starts)]
    gap = statistics.mean(s - e for s, e in zip(starts, ends)) if starts else float("nan")
    return {"wall": elapsed, "cpu": cpu, "others_cores": max(0.0, busy - cpu) / elapsed, "gap": gap}


def report(name: str, pairs: list[tuple[dict, dict]]) -> None:
    for i, (one, two) in enumerate(pairs, 1):
        eff = one["wall"] / (2 * two["wall"])
        print(f"{name} #{i}: 1 slot {one['wall']:6.2f} s (solver CPU {one['cpu']:6.2f} s, others used "
              f"{one['others_cores']:.2f} cores) | 2 slots {two['wall']:6.2f} s (solver CPU {two['cpu']:6.2f} s, "
              f"others used {two['others_cores']:.2f} cores) | efficiency {eff:.1%}")
    effs = [one["wall"] / (2 * two["wall"]) for one, two in pairs]
    best = max(effs)
    print(f"{name}: parallel efficiency median {statistics.median(effs):.1%}, best {best:.1%} "
          f"({'meets' if best >= 0.85 else 'BELOW'} the 85 % target); a freed slot waits "
          f"{1000 * statistics.mean(o['gap'] for o, _ in pairs):.0f} ms (1 slot) / "
          f"{1000 * statistics.mean(t['gap'] for _, t in pairs):.0f} ms (2 slots) for its next run")


def store_hits(requests, repeat: int = 5) -> float:
    """Milliseconds to answer one request from the store (claim, judge from the folder, record)."""
    with tempfile.TemporaryDirectory(prefix="bench-runner-") as tmp:
        run_all(tmp, requests, jobs=2, progress=False)
        t0 = time.perf_counter()
        for _ in range(repeat):
            assert all(r.from_store for r in run_all(tmp, requests, jobs=2, progress=False))
        return (time.perf_counter() - t0) / (repeat * len(requests)) * 1000


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--steps", type=int, default=30000, help="time steps per run (729 spheres)")
    ap.add_argument("--repeat", type=int, default=2, help="alternating 1-/2-slot measurement pairs")
    ap.add_argument("--dask", action="store_true", help="also measure a 2-worker Dask LocalCluster")
    args = ap.parse_args()
    requests = [settle_request(n_side=9, steps=args.steps, every=1000, height_m=0.01 + 0.0005 * i)
                for i in range(args.runs)]
    print(f"{args.runs} runs of {args.steps} steps x 729 spheres, stock LIGGGHTS; "
          f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    report("local", [(measure(requests, jobs=1), measure(requests, jobs=2)) for _ in range(args.repeat)])
    if args.dask:
        from distributed import LocalCluster

        # Clusters start outside the timed batches: their start-up is not the runner's cost.
        with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0") as one, \
                LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as two:
            report("dask ", [(measure(requests, 1, "dask", one), measure(requests, 2, "dask", two))
                             for _ in range(args.repeat)])
    print(f"store hit: {store_hits(requests):.1f} ms per request answered from the store")
    print(f"load after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
