"""Realisation scatter against specimen length at the committed quick optimum (issue 19).

Runs the committed optimum (docs/examples/quick-campaign-liggghts/optimised.toml, bonds x28.8
Table 1) on LIGGGHTS through the CLI, on packing seeds 1-10 of the 12 mm segment, 1-6 of a
25 mm segment and 1-5 of the whole 50 mm stem (``--full-length``), everything else the quick
preset. Per run: the four Fig. 9 features (first peak and largest force, each with its time) and
the solver's CPU time. Per length: mean, sd, CV, standard error and the packings needed for a
standard error of 2 % of the mean, and the CPU seconds per run.

Writes docs/journal-data/realisation_scatter.csv (one row per run, appended as runs finish) and
docs/journal-data/realisation_scatter_summary.csv, and the figure docs/figures/realisation_scatter.png. Runs go through the store, so a second call
only re-reads them.

    .venv/bin/python studies/realisation_scatter.py [--store runs] [--lengths 12,25,50] [--summarise]
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from shearcli import FIG9, optimum, run_shear, summary  # noqa: E402

SEEDS = {12: range(1, 11), 25: range(1, 7), 50: range(1, 6)}   # length (mm): packing seeds
FIELDS = ["length_mm", "seed", *FIG9, "cpu_s", "wall_s", "particles", "bonds", "bonds_broken", "run_id"]
DATA = Path("docs/journal-data")
FIGURE = Path("docs/figures/realisation_scatter.png")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", type=Path, default=Path("runs"))
    ap.add_argument("--lengths", default="12,25,50")
    ap.add_argument("--summarise", action="store_true", help="no runs: the tables of the rows CSV")
    args = ap.parse_args()

    base = optimum()
    DATA.mkdir(parents=True, exist_ok=True)
    rows_path = DATA / "realisation_scatter.csv"
    lengths = [] if args.summarise else [int(x) for x in args.lengths.split(",")]
    old = pd.read_csv(rows_path).to_dict("records") if rows_path.exists() else []
    rows = [r for r in old if r["length_mm"] not in lengths]   # other lengths' rows are kept
    cpu_per_particle = None
    for length in lengths:
        seeds = SEEDS[length]
        if cpu_per_particle:
            guess = cpu_per_particle * 4314 * length / 12
            print(f"[{length} mm] {len(seeds)} runs, estimate {guess:.0f} CPU-s each, "
                  f"{len(seeds) * guess / 60:.1f} CPU-min", flush=True)
        for seed in seeds:
            values = {"meta.seed": seed}
            if length not in (12, 50):
                values["fidelity.segment_length_m"] = length / 1000
            case = base.with_values(values)
            t0 = time.monotonic()
            r = run_shear(case, args.store, args.store / "cases", full_length=length == 50)
            row = {"length_mm": length, "seed": seed, **{k: r[k] for k in FIELDS[2:]}}
            rows.append(row)
            cpu_per_particle = r["cpu_s"] / r["particles"]
            print(f"[{length} mm] seed {seed}: first peak {r['first_peak_force_N']:.2f} N at "
                  f"{r['first_peak_time_s']:.3f} s, largest {r['max_force_N']:.2f} N at "
                  f"{r['max_force_time_s']:.3f} s; {r['particles']} particles, cpu {r['cpu_s']:.0f} s, "
                  f"wall {r['wall_s']:.0f} s{' (store)' if r['from_store'] else ''} "
                  f"[{time.monotonic() - t0:.0f} s]", flush=True)
            with rows_path.open("w", newline="") as fh:
                w = csv.DictWriter(fh, FIELDS)
                w.writeheader()
                w.writerows(rows)

    table = []
    for length in sorted({r["length_mm"] for r in rows}):
        mine = [r for r in rows if r["length_mm"] == length]
        cpu = summary([r["cpu_s"] for r in mine])
        for feature in FIG9:
            s = summary([r[feature] for r in mine])
            table.append({"length_mm": length, "feature": feature, **s, "cpu_s_per_run": cpu["mean"]})
    with (DATA / "realisation_scatter_summary.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, list(table[0]))
        w.writeheader()
        w.writerows(table)
    plot(rows)
    print(f"{'length':>6} {'feature':20} {'n':>2} {'mean':>8} {'sd':>7} {'CV%':>6} {'se':>7} {'n(se 2%)':>8} {'cpu s':>6}")
    for t in table:
        print(f"{t['length_mm']:>6} {t['feature']:20} {t['n']:>2} {t['mean']:8.3f} {t['sd']:7.3f} "
              f"{100 * t['cv']:6.1f} {t['se']:7.3f} {t['n_for_se_2pct']:>8} {t['cpu_s_per_run']:6.0f}")


def plot(rows) -> None:
    """Largest force against its time, one point per packing, per length, over the Fig. 9 peaks."""
    fig, ax = plt.subplots(figsize=(6, 4))
    for length in sorted({r["length_mm"] for r in rows}):
        mine = [r for r in rows if r["length_mm"] == length]
        ax.plot([r["max_force_time_s"] for r in mine], [r["max_force_N"] for r in mine], "o", alpha=0.7,
                label=f"{length} mm ({len(mine)} packings)")
    ax.plot([FIG9["first_peak_time_s"], FIG9["max_force_time_s"]],
            [FIG9["first_peak_force_N"], FIG9["max_force_N"]], "k*", ms=12, label="measured (Fig. 9 peaks)")
    ax.set_xlabel("time of the largest force (s)")
    ax.set_ylabel("largest force (N)")
    ax.set_title("Committed quick optimum (bonds x28.8), LIGGGHTS: one point per packing", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    FIGURE.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(FIGURE, dpi=90)
    print(f"figure: {FIGURE}")


if __name__ == "__main__":
    main()
