"""Why the campaign re-centres: the quick segment's force at 1x, 30x and 100x Table 1's bond
stiffnesses, over several packing seeds (docs/figures/stiffness_regimes.png).

Runs go through the run store, so a second call only plots. Prints, per stiffness, each seed's
largest force, first peak and mean cut-phase force with their coefficient of variation.

    .venv/bin/python studies/stiffness_regimes.py [--store runs] [--out docs/figures/stiffness_regimes.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tomatodem.stiffness import scaled_values  # noqa: E402
from tomatodem.case import load_case  # noqa: E402
from tomatodem.features import SMOOTH_M, features, moving_average  # noqa: E402
from tomatodem.simulate import simulate  # noqa: E402

SCALES = {1.0: range(1, 7), 30.0: range(1, 5), 100.0: range(1, 5)}   # stiffness multiplier: packing seeds
# The segment and speed-up the figure in docs/bond-model.md was made with (the quick preset of
# the time); pinned so the figure repeats whatever the preset becomes.
PINNED = {"fidelity.segment_length_m": 4e-3, "fidelity.speedup": 250.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="paper-enhanced")
    ap.add_argument("--store", type=Path, default=Path("runs"))
    ap.add_argument("--out", type=Path, default=Path("docs/figures/stiffness_regimes.png"))
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()

    base = load_case(args.case).with_values(PINNED)
    labels = [(scale, seed) for scale, seeds in SCALES.items() for seed in seeds]
    cases = [base.with_values({**scaled_values(base, scale), "meta.seed": seed}) for scale, seed in labels]
    tables = [o.history.table for o in simulate(cases, "liggghts", store=args.store, jobs=args.jobs)]

    anvil_mm = 1e3 * (base.test.initial_gap_m + base.stem.diameter_m)
    fig, axes = plt.subplots(1, len(SCALES), figsize=(13, 3.8), sharex=True)
    for ax, scale in zip(axes, SCALES):
        rows = [(seed, t) for (s, seed), t in zip(labels, tables) if s == scale]
        summary = {"largest": [], "first peak": [], "mean cut": []}
        for seed, t in rows:
            x, f = t["displacement_m"].to_numpy(), t["force_N"].to_numpy()
            window = max(1, int(round(SMOOTH_M / np.median(np.diff(x)))))
            ax.plot(1e3 * x, moving_average(f, window), lw=0.7, label=f"packing seed {seed}")
            feats = features(t)
            summary["largest"].append(feats["max_force_N"])
            summary["first peak"].append(feats["first_peak_force_N"])
            summary["mean cut"].append(f[(x > 1e-3) & (1e3 * x < anvil_mm - 0.5)].mean())
        print(f"stiffness x{scale:g}:")
        for name, values in summary.items():
            v = np.asarray(values)
            print(f"  {name:10s} " + " ".join(f"{a:7.3f}" for a in v)
                  + f"  N   mean {v.mean():.3g}, CV {100 * v.std(ddof=1) / v.mean():.0f} %")
        ax.axvline(anvil_mm, color="0.5", ls=":", lw=1)
        ax.set_title(f"bond stiffness x{scale:g} Table 1")
        ax.set_xlabel("blade travel (mm)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(f"force on the blade (N, {1e3 * SMOOTH_M:g} mm average)")
    axes[0].legend(fontsize=7)
    fig.suptitle("Quick segment (LIGGGHTS): at Table 1 the contacts carry a plateau and the anvil pinch decides "
                 "the peak; with stiffer bonds the stem fails at a clear peak (dotted: anvil top)", fontsize=9)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=90)
    print(f"figure: {args.out}")


if __name__ == "__main__":
    main()
