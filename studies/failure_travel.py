"""What moves the failure travel (issue 19): quantities outside the paper's x1..x21 around the
committed quick optimum, on the 12 mm segment, packing seeds 1-3 each.

The optimum (docs/examples/quick-campaign-liggghts/optimised.toml, bonds x28.8 Table 1) fails at
about 1.57 s; the measured stem has a first peak of 20.8 N at 2.63 s and its largest, 28.9 N, at
3.93 s as the blade meets the anvil. Tried, singly and in a few pairs, each pair with a common
bond-stiffness rescale (every k_n, k_s; Table 1's ratios kept) chosen from the power law of
docs/bond-model.md to bring the largest force back near 28.9 N:

- the particles' contact modulus, ``material.shear_modulus_Pa`` (one value for all layers: the
  case has no per-layer modulus);
- the separation rule's ``bonds.contact_radius_factor`` (bonding range and break stretch,
  docs/bond-model.md);
- a void pith, ``[effects.void_pith] void_radius_m``;
- pith softness: the pith-pith and pith-xylem bond stiffnesses far below the paper's +-20 %;
- bond strengths low enough to bind: every sigma_max and tau_max scaled down until a bond reaches
  its stress limit before its contact spheres part.

Per run: the four Fig. 9 numbers, the largest smoothed force after 3.5 s (the blade at the
anvil: a second peak there or not) and its time, and CPU time. Writes
docs/journal-data/failure_travel.csv (one row per run) and failure_travel_effects.csv (per
setting: mean, sd over the packings, and the change from the optimum), and prints both.

    .venv/bin/python studies/failure_travel.py [--store runs] [--only NAME,NAME] [--seeds 1,2,3] [--summarise]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd

from shearcli import FIG9, case_with, optimum, run_shear, summary
from tomatodem.features import moving_average, smoothing_window
from tomatodem.stiffness import scaled_values

DATA = Path("docs/journal-data")
LATE_S = 3.5   # blade travel 7.0 mm: the edge within 0.7 mm of the anvil top (7.7 mm)


def strengths(case, scale: float) -> dict:
    return {f"bonds.{p}.{k}": scale * getattr(case.bonds[p], k)
            for p in case.bond_type_names for k in ("sigma_max_Pa", "tau_max_Pa")}


def pith_soft(case, scale: float) -> dict:
    return {f"bonds.{p}.{k}": scale * getattr(case.bonds[p], k)
            for p in ("pith_pith", "pith_xylem") for k in ("kn_N_m3", "ks_N_m3")}


def settings(base) -> dict:
    """{name: (factor, level, case values)}; levels are relative to the optimum."""
    g = base.material.shear_modulus_Pa

    def bonds(s):
        return scaled_values(base, s)
    return {
        "optimum": ("none", "-", {}),
        "G0.3": ("contact modulus G", "x0.3 (10.2 MPa)", {"material.shear_modulus_Pa": 0.3 * g}),
        "G0.1": ("contact modulus G", "x0.1 (3.4 MPa)", {"material.shear_modulus_Pa": 0.1 * g}),
        "G0.3+void1": ("contact modulus + void pith", "G x0.3, void 1 mm",
                       {"material.shear_modulus_Pa": 0.3 * g, "effects.void_pith.void_radius_m": 1.0e-3}),
        "crf1.5": ("contact radius factor", "1.5 (from 1.25)", {"bonds.contact_radius_factor": 1.5}),
        "void1": ("void pith radius", "1.0 mm (pith 2 mm)", {"effects.void_pith.void_radius_m": 1.0e-3}),
        "pith0.1": ("pith softness", "pith-pith, pith-xylem kn,ks x0.1", pith_soft(base, 0.1)),
        "str0.01": ("bond strengths", "sigma,tau x0.01", strengths(base, 0.01)),
        "bonds0.4": ("bond stiffness (rescale alone)", "kn,ks x0.4", bonds(0.4)),
        "crf1.5+b0.4": ("contact radius factor + rescale", "1.5, kn,ks x0.4",
                        {"bonds.contact_radius_factor": 1.5, **bonds(0.4)}),
        "G0.3+b0.18": ("contact modulus + rescale", "G x0.3, kn,ks x0.18",
                       {"material.shear_modulus_Pa": 0.3 * g, **bonds(0.18)}),
        "G0.3+void1+b0.16": ("modulus + void pith + rescale", "G x0.3, void 1 mm, kn,ks x0.16",
                             {"material.shear_modulus_Pa": 0.3 * g, "effects.void_pith.void_radius_m": 1.0e-3,
                              **bonds(0.16)}),
        # the cumulative single-packing trail: factor 1.75, G x0.3, bonds x0.2, then a void pith
        "crf1.75+G0.3+b0.2": ("radius factor + modulus + rescale", "1.75, G x0.3, kn,ks x0.2",
                              {"bonds.contact_radius_factor": 1.75, "material.shear_modulus_Pa": 0.3 * g, **bonds(0.2)}),
        "crf1.75+G0.3+void1+b0.2": ("radius factor + modulus + void pith + rescale", "1.75, G x0.3, void 1 mm, kn,ks x0.2",
                                    {"bonds.contact_radius_factor": 1.75, "material.shear_modulus_Pa": 0.3 * g,
                                     "effects.void_pith.void_radius_m": 1.0e-3, **bonds(0.2)}),
        "crf1.75+G0.3+void1+b0.16": ("radius factor + modulus + void pith + rescale", "1.75, G x0.3, void 1 mm, kn,ks x0.16",
                                     {"bonds.contact_radius_factor": 1.75, "material.shear_modulus_Pa": 0.3 * g,
                                      "effects.void_pith.void_radius_m": 1.0e-3, **bonds(0.16)}),
        "str0.01+b0.3": ("strengths + rescale", "sigma,tau x0.01, kn,ks x0.3", {**strengths(base, 0.01), **bonds(0.3)}),
    }


def late_peak(history_csv: Path) -> tuple[float, float]:
    """The largest smoothed force after LATE_S and its time."""
    t = pd.read_csv(history_csv)
    smooth = moving_average(t["force_N"].to_numpy(), smoothing_window(t["displacement_m"].to_numpy()))
    late = t["time_s"].to_numpy() >= LATE_S
    if not late.any():
        return float("nan"), float("nan")
    i = int(np.argmax(np.where(late, smooth, -np.inf)))
    return float(smooth[i]), float(t["time_s"].iloc[i])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", type=Path, default=Path("runs"))
    ap.add_argument("--only", default="", help="comma-separated setting names (default: all)")
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--summarise", action="store_true", help="no runs: the tables of the rows CSV")
    args = ap.parse_args()

    base = optimum()
    table = settings(base)
    names = [] if args.summarise else [n for n in args.only.split(",") if n] or list(table)
    seeds = [int(s) for s in args.seeds.split(",")]
    DATA.mkdir(parents=True, exist_ok=True)
    rows_path = DATA / "failure_travel.csv"
    old = pd.read_csv(rows_path).to_dict("records") if rows_path.exists() else []
    rows = [r for r in old if r["setting"] not in names]
    print(f"{len(names)} settings x {len(seeds)} packings = {len(names) * len(seeds)} runs "
          f"(about 30 CPU-s each at the optimum; softer bonds and particles take longer steps)", flush=True)
    for name in names:
        factor, level, values = table[name]
        for seed in seeds:
            case = case_with(base, {**values, "meta.seed": seed})
            t0 = time.monotonic()
            r = run_shear(case, args.store, args.store / "cases")
            late_f, late_t = late_peak(args.store / "cases" / f"out-{case.digest[:16]}" / "history.csv")
            rows.append({"setting": name, "factor": factor, "level": level, "seed": seed,
                         **{k: r[k] for k in FIG9}, "late_force_N": late_f, "late_time_s": late_t,
                         "n_peaks": r["n_peaks"], "bonds_broken": r["bonds_broken"], "cpu_s": r["cpu_s"],
                         "run_id": r["run_id"]})
            print(f"{name:18s} seed {seed}: first {r['first_peak_force_N']:6.2f} N {r['first_peak_time_s']:.2f} s | "
                  f"max {r['max_force_N']:6.2f} N {r['max_force_time_s']:.2f} s | late {late_f:6.2f} N {late_t:.2f} s | "
                  f"peaks {r['n_peaks']} broken {r['bonds_broken']} cpu {r['cpu_s']:.0f} s "
                  f"[{time.monotonic() - t0:.0f} s]", flush=True)
            pd.DataFrame(rows).to_csv(rows_path, index=False)

    df = pd.DataFrame(rows)
    measures = [*FIG9, "late_force_N", "late_time_s"]
    ref = {m: df[df.setting == "optimum"][m].mean() for m in measures} if (df.setting == "optimum").any() else None
    effects = []
    for name, group in df.groupby("setting", sort=False):
        row = {"setting": name, "factor": group.factor.iloc[0], "level": group.level.iloc[0], "n": len(group)}
        for m in measures:
            s = summary(group[m])
            row[f"{m}_mean"], row[f"{m}_sd"] = s["mean"], s["sd"]
            # the change from the optimum within the same packings (common random numbers)
            if ref is not None:
                paired = group.merge(df[df.setting == "optimum"][["seed", m]], on="seed", suffixes=("", "_opt"))
                d = paired[m] - paired[f"{m}_opt"]
                row[f"{m}_delta"], row[f"{m}_delta_sd"] = d.mean(), d.std(ddof=1) if len(d) > 1 else float("nan")
        row["cpu_s_mean"] = group.cpu_s.mean()
        effects.append(row)
    pd.DataFrame(effects).to_csv(DATA / "failure_travel_effects.csv", index=False)
    short = {"first_peak_force_N": "first peak N", "first_peak_time_s": "first peak s",
             "max_force_N": "largest N", "max_force_time_s": "largest s",
             "late_force_N": "after 3.5 s N", "late_time_s": "after 3.5 s s"}
    print("mean +- sd over the packings; [change from the optimum, same packings, mean +- sd]")
    print("| setting | level | n | " + " | ".join(short.values()) + " | CPU s |")
    print("|---" * (len(short) + 4) + "|")
    for e in effects:
        cells = []
        for m in short:
            cell = f"{e[m + '_mean']:.2f} ± {e[m + '_sd']:.2f}"
            if e["setting"] != "optimum" and f"{m}_delta" in e:
                cell += f" [{e[m + '_delta']:+.2f} ± {e[m + '_delta_sd']:.2f}]"
            cells.append(cell)
        print(f"| {e['setting']} | {e['level']} | {e['n']} | " + " | ".join(cells) + f" | {e['cpu_s_mean']:.0f} |")

if __name__ == "__main__":
    main()
