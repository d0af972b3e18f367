"""What could give the measured second, larger Fig. 9 peak (issue 19): paired runs on the 12 mm
quick segment, common packing seeds, around the two committed optima.

The measured curve rises to 20.8 N at 2.63 s and, as the blade nears the anvil, to a larger
28.9 N at 3.93 s. The calibrated models fail once (one peak at 1.6-2.0 s, then about 2 N).
``studies/failure_travel.py`` found one hint: the particles' contact modulus G x0.1 gave, on one
packing of three, a second peak of 20.8 N at 3.89 s. Tested here, each setting against its own
base on the same packings:

- the bases: ``Q`` the quick optimum (docs/examples/quick-campaign-liggghts/optimised.toml) and
  ``F`` the whole-test campaign's (docs/examples/fig9-campaign-liggghts/optimised.toml);
- G x0.1 on more packings (a property of the model, or one packing's accident?);
- a tougher outer ring: the epidermis' (and the xylem's) bonds break at a larger stretch than the
  pith's (``bonds.<pair>.extra_separation_factor``, docs/bond-model.md), so the wall far from the
  blade can survive the first failure and be cut later, against the anvil;
- fibres: bonds along the stem axis stiffer (``[effects.anisotropy] axial_ratio``).

Per run: the four Fig. 9 numbers, the largest smoothed force once the blade is within 0.7 mm of
the anvil (after 3.5 s; ``failure_travel.late_peak``), the trough between the first peak and it
(a second peak is a rise out of that trough) and CPU time. Writes docs/journal-data/
second_peak.csv (one row per run), second_peak_summary.csv (per setting: mean, sd over the
packings, the paired change from the base), second_peak_bands.csv (the mean and sd of the
smoothed curves on a common time grid) and docs/figures/second_peak.png.

    .venv/bin/python studies/second_peak.py [--store runs] [--only NAME,NAME] [--seeds 1,2,3] [--summarise]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from failure_travel import LATE_S  # noqa: E402
from shearcli import FIG9, case_with, optimum, run_shear  # noqa: E402
from tomatodem.case import load_case  # noqa: E402
from tomatodem.features import moving_average, smoothing_window  # noqa: E402

DATA = Path("docs/journal-data")
FIGURE = Path("docs/figures/second_peak.png")
FIG9_OPTIMUM = Path(__file__).resolve().parent.parent / "docs/examples/fig9-campaign-liggghts/optimised.toml"
GRID_S = np.linspace(0.0, 4.1, 206)   # the stroke's 8.2 mm at 2 mm/s, every 0.02 s
RING = ("xylem_epidermis", "epidermis_epidermis")
FAR_Z_M = 1.9e-3   # the stem lies on z = 0: its xylem and epidermis on the anvil side are below this
CUT_X_M = 1.5e-3   # the blade's 1 mm and the slot's clearance, with a particle either side
WALL = ("pith_xylem", "xylem_xylem", *RING)


def separation(pairs, extra: float) -> dict:
    return {f"bonds.{p}.extra_separation_factor": extra for p in pairs}


def settings() -> dict:
    """{name: (base, what, level, case values, seeds)}; each setting is paired with its base's
    ``optimum`` row on the same seeds."""
    q, f = optimum(), load_case(FIG9_OPTIMUM)
    six = (1, 2, 3, 4, 5, 6)
    return {
        "Q:optimum": ("Q", "none", "-", {}, six),
        "Q:G0.1": ("Q", "contact modulus G", "x0.1 (3.4 MPa)", {"material.shear_modulus_Pa": 0.1 * q.material.shear_modulus_Pa}, six),
        "F:optimum": ("F", "none", "-", {}, (1, 2, 3)),
        # the names give the break factor, 1.25 + extra
        "F:ring2": ("F", "break factor, ring", "epidermis, xylem-epidermis +0.75 (breaks at 2.0, from 1.25)",
                    separation(RING, 0.75), (1, 2, 3)),
        "F:wall2": ("F", "break factor, wall", "xylem, epidermis and their pairs +0.75 (2.0)", separation(WALL, 0.75), (1, 2, 3)),
        "F:ring1.5": ("F", "break factor, ring", "epidermis, xylem-epidermis +0.25 (1.5)", separation(RING, 0.25), (1, 2, 3)),
        "F:ring1.75": ("F", "break factor, ring", "epidermis, xylem-epidermis +0.5 (1.75)", separation(RING, 0.5), (1, 2, 3)),
        "F:fibres3": ("F", "fibres (axial bonds)", "axial_ratio 3", {"effects.anisotropy.axial_ratio": 3.0}, (1, 2, 3)),
    }, {"Q": q, "F": f}


def smoothed(history_csv: Path) -> tuple[np.ndarray, np.ndarray]:
    t = pd.read_csv(history_csv)
    return t["time_s"].to_numpy(), moving_average(t["force_N"].to_numpy(), smoothing_window(t["displacement_m"].to_numpy()))


def late_and_trough(time_s: np.ndarray, smooth: np.ndarray, first_time_s: float) -> dict:
    """The largest smoothed force after LATE_S, its time, and the least force between the first
    peak and it: a second peak is a rise from that trough."""
    late = time_s >= LATE_S
    if not late.any():
        return {"late_force_N": float("nan"), "late_time_s": float("nan"), "trough_N": float("nan")}
    i = int(np.argmax(np.where(late, smooth, -np.inf)))
    between = (time_s > first_time_s) & (time_s < time_s[i])
    trough = float(smooth[between].min()) if between.any() else float(smooth[i])
    return {"late_force_N": float(smooth[i]), "late_time_s": float(time_s[i]), "trough_N": trough}


def far_wall(run_folder: Path, first_time_s: float) -> dict:
    """When the wall on the anvil side lets go: the breaks of its bonds (types xylem-xylem,
    xylem-epidermis, epidermis-epidermis, centres below FAR_Z_M) within CUT_X_M of the cut plane,
    their median time and the share broken by the first peak + 0.3 s. A second peak at the anvil
    needs that wall to hold until the blade reaches it."""
    meta = json.loads((run_folder / "run.json").read_text())
    b = pd.read_csv(run_folder / "breaks.csv")
    t = b["time_s"].to_numpy() * meta["speedup"]   # the log's time is the sped-up solver time
    far = (b["type"].to_numpy() >= 3) & (b["z_m"].to_numpy() < FAR_Z_M) & (np.abs(b["x_m"].to_numpy()) < CUT_X_M)
    n = int(far.sum())
    return {"far_wall_breaks": n, "far_wall_median_s": float(np.median(t[far])) if n else float("nan"),
            "far_wall_by_first_pct": 100.0 * float((t[far] <= first_time_s + 0.3).mean()) if n else float("nan")}


def band(curves: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Mean and sd (n - 1; 0 for one curve) of the smoothed curves on GRID_S."""
    on_grid = np.array([np.interp(GRID_S, t, f, right=np.nan) for t, f in curves])
    mean = np.nanmean(on_grid, axis=0)
    sd = np.nanstd(on_grid, axis=0, ddof=1) if len(curves) > 1 else np.zeros_like(mean)
    return mean, sd


def second_peak(rows: pd.DataFrame) -> pd.Series:
    """A second peak at the anvil: the force after LATE_S peaks inside the window (not at its
    start, which is the tail of the first failure) and rises from the trough after the first
    peak by at least a quarter of the first peak's force (the measured curve: 28.9 N after 20.8 N)."""
    return (rows.late_time_s > LATE_S + 0.02) & (rows.late_rise_N > 0.25 * rows.first_peak_force_N) \
        & (rows.first_peak_time_s < LATE_S)


def with_band(bands: pd.DataFrame, name: str, setting: tuple, bases: dict, store: Path, rows: list) -> pd.DataFrame:
    """``bands`` with the band of ``name`` over every packing it has a row for (replaced if there)."""
    base, _, _, values, _ = setting
    seeds = sorted({int(x["seed"]) for x in rows if x["setting"] == name})
    curves = [smoothed(store / "cases" / f"out-{case_with(bases[base], {**values, 'meta.seed': s}).digest[:16]}"
                       / "history.csv") for s in seeds]
    mean, sd = band(curves)
    kept = bands[bands.setting != name] if len(bands) else bands
    return pd.concat([kept, pd.DataFrame({"setting": name, "time_s": GRID_S, "mean_N": mean, "sd_N": sd,
                                          "n": len(curves)})], ignore_index=True)


def tabulate(df: pd.DataFrame) -> pd.DataFrame:
    measures = [*FIG9, "late_force_N", "late_time_s", "trough_N", "late_rise_N", "far_wall_median_s",
                "far_wall_by_first_pct"]
    out = []
    for name, group in df.groupby("setting", sort=False):
        base = df[df.setting == f"{group.base.iloc[0]}:optimum"]
        row = {"setting": name, "base": group.base.iloc[0], "factor": group.factor.iloc[0],
               "level": group.level.iloc[0], "n": len(group), "seeds": " ".join(str(s) for s in group.seed),
               "second_peak_packings": int(second_peak(group).sum()),
               "late_above_first_packings": int((group.late_force_N > group.first_peak_force_N).sum())}
        for m in measures:
            # a run from before a column existed has NaN there: the packings that have it
            row[f"{m}_mean"], row[f"{m}_sd"] = group[m].mean(), group[m].std(ddof=1)
            paired = group.merge(base[["seed", m]], on="seed", suffixes=("", "_base"))
            d = paired[m] - paired[f"{m}_base"]
            row[f"{m}_delta"] = d.mean() if len(d) else float("nan")
            row[f"{m}_delta_sd"] = d.std(ddof=1) if len(d) > 1 else float("nan")
            row[f"{m}_paired_n"] = len(d)
        row["cpu_s_mean"] = group.cpu_s.mean()
        out.append(row)
    return pd.DataFrame(out)


def plot(bands: pd.DataFrame, names: list[str]) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, base in zip(axes, ("Q", "F")):
        for name in [n for n in names if n.startswith(base + ":")]:
            b = bands[bands.setting == name]
            line, = ax.plot(b.time_s, b.mean_N, lw=1.4, label=f"{name.split(':', 1)[1]} (n={int(b.n.iloc[0])})")
            ax.fill_between(b.time_s, b.mean_N - b.sd_N, b.mean_N + b.sd_N, color=line.get_color(), alpha=0.18, lw=0)
        for (force, when), marker in zip(((FIG9["first_peak_force_N"], FIG9["first_peak_time_s"]),
                                          (FIG9["max_force_N"], FIG9["max_force_time_s"])), ("o", "s")):
            ax.plot(when, force, marker, color="k", ms=7, zorder=5)
        ax.axvline(LATE_S, color="grey", ls=":", lw=1)
        ax.set_xlabel("time (s)")
        ax.set_title({"Q": "quick optimum (Q)", "F": "whole-test optimum (F)"}[base])
        ax.legend(fontsize=7, loc="upper left")
    axes[0].set_ylabel("blade force, smoothed (N): mean ± sd over packings")
    fig.suptitle("12 mm segment, LIGGGHTS; black: measured Fig. 9 peaks; dotted: blade within 0.7 mm of the anvil",
                 fontsize=9)
    fig.tight_layout()
    FIGURE.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(FIGURE, dpi=130)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", type=Path, default=Path("runs"))
    ap.add_argument("--only", default="", help="comma-separated setting names (default: all)")
    ap.add_argument("--seeds", default="", help="comma-separated seeds (default: each setting's own)")
    ap.add_argument("--summarise", action="store_true", help="no runs: the tables and figure from the CSVs")
    args = ap.parse_args()

    table, bases = settings()
    names = [] if args.summarise else [n for n in args.only.split(",") if n] or list(table)
    DATA.mkdir(parents=True, exist_ok=True)
    rows_path, bands_path = DATA / "second_peak.csv", DATA / "second_peak_bands.csv"
    rows = pd.read_csv(rows_path).to_dict("records") if rows_path.exists() else []
    bands = pd.read_csv(bands_path) if bands_path.exists() else pd.DataFrame()
    jobs = [(n, s) for n in names for s in ([int(x) for x in args.seeds.split(",")] if args.seeds else table[n][4])]
    print(f"{len(jobs)} runs, about 30 CPU-s each (G x0.1 about 36); the store answers repeated ones", flush=True)
    for name in names:
        base, factor, level, values, default_seeds = table[name]
        seeds = [int(x) for x in args.seeds.split(",")] if args.seeds else list(default_seeds)
        for seed in seeds:
            case = case_with(bases[base], {**values, "meta.seed": seed})
            t0 = time.monotonic()
            r = run_shear(case, args.store, args.store / "cases")
            t, smooth = smoothed(args.store / "cases" / f"out-{case.digest[:16]}" / "history.csv")
            late = late_and_trough(t, smooth, r["first_peak_time_s"])
            wall = far_wall(Path(r["run_folder"]), r["first_peak_time_s"])
            rows = [x for x in rows if not (x["setting"] == name and x["seed"] == seed)]
            rows.append({"setting": name, "base": base, "factor": factor, "level": level, "seed": seed,
                         **{k: r[k] for k in FIG9}, **late, "late_rise_N": late["late_force_N"] - late["trough_N"],
                         **wall, "n_peaks": r["n_peaks"], "bonds": r["bonds"], "bonds_broken": r["bonds_broken"],
                         "cpu_s": r["cpu_s"], "run_id": r["run_id"]})
            print(f"{name:16s} seed {seed}: first {r['first_peak_force_N']:6.2f} N {r['first_peak_time_s']:.2f} s | "
                  f"max {r['max_force_N']:6.2f} N {r['max_force_time_s']:.2f} s | after {LATE_S} s "
                  f"{late['late_force_N']:6.2f} N {late['late_time_s']:.2f} s (trough {late['trough_N']:.2f}) | "
                  f"broken {r['bonds_broken']}/{r['bonds']} cpu {r['cpu_s']:.0f} s [{time.monotonic() - t0:.0f} s]",
                  flush=True)
            pd.DataFrame(rows).to_csv(rows_path, index=False)
        bands = with_band(bands, name, table[name], bases, args.store, rows)
        bands.to_csv(bands_path, index=False, float_format="%.5g")
    # a setting whose runs were stopped before its band was drawn: from the curves its runs left
    for name in sorted({x["setting"] for x in rows} - set(bands.setting if len(bands) else ())):
        bands = with_band(bands, name, table[name], bases, args.store, rows)
        bands.to_csv(bands_path, index=False, float_format="%.5g")

    df = pd.DataFrame(rows)
    known = df.setting.isin(list(table))   # the table's wording, also for rows written before it changed
    df.loc[known, "factor"] = df.setting[known].map(lambda n: table[n][1])
    df.loc[known, "level"] = df.setting[known].map(lambda n: table[n][2])
    missing = df["far_wall_breaks"].isna() if "far_wall_breaks" in df else pd.Series(True, index=df.index)
    for i in df.index[missing]:   # rows from before the column: their run folders in the store
        folder = args.store / "runs" / df.at[i, "run_id"][:2] / df.at[i, "run_id"]
        for k, v in far_wall(folder, df.at[i, "first_peak_time_s"]).items():
            df.at[i, k] = v
    df.to_csv(rows_path, index=False)
    order = [n for n in table if n in set(df.setting)]
    df = df.set_index("setting").loc[order].reset_index()
    summary_table = tabulate(df)
    summary_table.to_csv(DATA / "second_peak_summary.csv", index=False)
    plot(bands, [n for n in order if n in set(bands.setting)])
    short = {"first_peak_force_N": "first peak N", "first_peak_time_s": "first peak s", "max_force_N": "largest N",
             "max_force_time_s": "largest s", "late_force_N": f"after {LATE_S} s N", "late_time_s": f"after {LATE_S} s s",
             "late_rise_N": "rise from trough N", "far_wall_median_s": "far wall breaks, median s",
             "far_wall_by_first_pct": "far wall broken by first + 0.3 s %"}
    print("mean ± sd over the packings; [paired change from the base's optimum, same packings: mean ± sd]")
    print("| setting | level | n | " + " | ".join(short.values()) + " | 2nd peak | late > first | CPU s |")
    print("|---" * (len(short) + 6) + "|")
    for _, e in summary_table.iterrows():
        cells = []
        for m in short:
            cell = f"{e[m + '_mean']:.2f} ± {e[m + '_sd']:.2f}"
            if not e["setting"].endswith(":optimum") and e[f"{m}_paired_n"] > 0:
                cell += f" [{e[m + '_delta']:+.2f} ± {e[m + '_delta_sd']:.2f}]"
            cells.append(cell)
        print(f"| {e['setting']} | {e['level']} | {e['n']} | " + " | ".join(cells) +
              f" | {e['second_peak_packings']}/{e['n']} | {e['late_above_first_packings']}/{e['n']} | {e['cpu_s_mean']:.0f} |")


if __name__ == "__main__":
    main()
