"""The campaign report: Markdown beside the CSVs and PNGs of the campaign folder, with the
paper's own numbers next to ours."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from .. import reference


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "–" if not math.isfinite(v) else f"{v:.4g}"
    return str(v)


def md_table(df: pd.DataFrame, columns: list[str] | None = None) -> str:
    columns = columns or list(df.columns)
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for _, row in df.iterrows():
        lines.append("| " + " | ".join(_fmt(row[c]) for c in columns) + " |")
    return "\n".join(lines)


def _recentre_section(folder: Path, recentre: dict) -> list[str]:
    if "scales" not in recentre:
        return ["Step 0 (re-centring) was off: the screen is centred on the case's values as given.", ""]
    return [
        "## 0. Re-centring (ours, not the paper's)",
        "",
        "At Table 1's values our solvers give a few per cent of the measured force: the contacts carry the "
        "load and the bonds barely matter, so a ±20 % screen there sees only the packing's randomness. One "
        "common multiplier of every bond's k_n and k_s (Table 1's ratios kept) is searched first, and the "
        "whole workflow below runs around it (`centre.toml`).",
        "",
        md_table(pd.read_csv(folder / "recentre.csv")),
        "",
        f"{recentre['note']}.",
        "",
    ]


def _confirmation_section(folder: Path, confirmation: dict) -> list[str]:
    runs = confirmation["runs"]
    if not runs:
        return []
    lines = ["Confirmation on the campaign's own packing (`confirmation.csv`): run 0 is the surface's optimum; "
             "when it misses the target by more than 3 %, Newton steps along the fitted surface's gradient "
             "correct the level on the real model (the surface is fitted to a blend of packings through "
             "its centre points, so its slope is trusted and its level is not), and once two runs lie on "
             "either side of the target the next is where the line between them meets it.", "",
             md_table(pd.read_csv(folder / "confirmation.csv")), ""]
    if len(runs) > 1:
        lines += [f"The optimum above is run {confirmation['chosen']}.", ""]
    return lines


def _across_packings(across: dict | None, target: float) -> list[str]:
    """The optimum on other packings: what a user can expect on a stem the campaign did not see."""
    if not across or across["n"] < 2:
        return []
    return [
        f"The same optimum on {across['n']} packing seeds (`validation_seeds.csv`, the first is the campaign's "
        f"own): {across['mean_N']:.4g} ± {across['sd_N']:.2g} N (mean ± standard deviation), "
        f"{across['mean_error_pct']:.1f} % from {target:g} N. The campaign fits one packing, as the paper "
        "did; this spread is the part of any single run's error that no calibration on one packing removes.",
        "",
    ]


def _peak_shape(val: dict) -> list[str]:
    """What the single calibrated number leaves out: where the curve's peaks are."""
    opt = val["features"].get("optimised") or {}
    meas = val["measured"]
    if not opt or not math.isfinite(opt.get("first_peak_force_N", float("nan"))):
        return []
    one = opt["first_peak_time_s"] == opt["max_force_time_s"]
    shape = ("its largest force is its first peak" if one else
             f"its first peak is {opt['first_peak_force_N']:.3g} N at {opt['first_peak_time_s']:.3g} s")
    return [
        "### What the calibrated number leaves out",
        "",
        f"The campaign fits one number, the largest force. The optimised model meets it, but {shape} "
        f"({opt['max_force_N']:.3g} N at {opt['max_force_time_s']:.3g} s), while the measured curve rises to "
        f"{meas['first_force_N']:g} N at {meas['first_time_s']:g} s and to its maximum {meas['second_force_N']:g} N "
        f"at {meas['second_time_s']:g} s. The paper's models show the same kind of miss in their first peak "
        "(17.6 N against 20.8 N). This residual is what `tomatodem diagnose` is for: "
        "`tomatodem diagnose --case optimised.toml --measured reference/measured/fig9_physical_peaks.csv`.",
        "",
    ]


def write_report(folder: Path, summary: dict) -> Path:
    folder = Path(folder)
    cfg = summary["config"]
    screen, ascent, surface, val = summary["screen"], summary["ascent"], summary["surface"], summary["validation"]
    recentre = summary.get("recentre", {"scale": 1.0})
    paper_peaks = reference.table("peaks")
    out = [
        f"# Calibration of `{cfg['case']}` on {cfg['solver']} ({cfg['fidelity']} fidelity)",
        "",
        f"Target: the measured shear force {cfg['target_N']:g} N (paper, Results). {summary['runs']} run results "
        f"used (store: `{summary['store']}`). Every table below is a CSV in this folder.",
        "",
        *_recentre_section(folder, recentre),
        "## 1. Two-level screen",
        "",
        f"{screen['design']['runs']} runs, {len(screen['design']['factors'])} factors at ±{cfg['half_range']:.0%}, "
        f"resolution {screen['design']['resolution']} (main effects aliased with two-factor interactions: "
        "see `campaign.json` for every alias set). Response F_N: the largest force of each curve.",
        "",
        md_table(pd.read_csv(folder / "screen_anova.csv"),
                 [c for c in ("term", "effect", "sum_sq", "F", "p", "significant") if c in pd.read_csv(folder / "screen_anova.csv")]),
        "",
        f"{screen['note']}. The paper found X3, X8 and X21 (Table 3).",
        "",
        "![half-normal plot](screen_half_normal.png)",
        "",
        "Aliases of the factors carried on: " + "; ".join(
            f"{n} = {' = '.join(screen['aliases'].get(n, [])[:4]) or '(none of order 2)'}" for n in screen["carried"]),
        "",
        "## 2. Steepest ascent",
        "",
        md_table(pd.read_csv(folder / "ascent.csv")),
        "",
        f"{ascent['note']}. The paper's Table 4 went from 27.4 N to 38.5 N and used trials 1 and 3.",
        "",
        "## 3. Response surface",
        "",
        f"`{surface['equation']}` (coded factors). R² = {_fmt(surface['statistics']['r2'])}, "
        f"adjusted {_fmt(surface['statistics']['adj_r2'])}, predicted {_fmt(surface['statistics']['pred_r2'])}; "
        f"{surface['lack_of_fit']}.",
        "",
        md_table(pd.read_csv(folder / "surface_anova.csv")),
        "",
        "The paper's Eq. 11: F = 29.8 + 1.9 X3 + 0.0625 X8 + 0.2875 X21 − 0.125 X3X8 + 0.025 X3X21 + 0.4 X8X21 "
        "+ 0.4 X3² − 0.125 X8² − 0.175 X21², R² = 0.986, pure error 0 (one seed).",
        "",
    ]
    out += [f"![surface]({p.name})" for p in sorted(folder.glob("surface_*.png"))]
    paper_opt = reference.optimum()
    out += [
        "",
        "## 4. Optimum",
        "",
        "| factor | ours | ours / the case as given (Table 1) | paper |",
        "|---|---|---|---|",
    ]
    as_given = surface.get("as_given", {})
    confirmation = summary.get("confirmation", {"optimum": surface["optimum"], "runs": []})
    for n, v in confirmation["optimum"].items():
        ratio = v / as_given[n] if as_given.get(n) else float("nan")
        out.append(f"| {n} | {v:.4g} | {_fmt(ratio)} | {_fmt(paper_opt.get(n, float('nan')))} |")
    out += [
        "",
        f"Predicted by the fitted surface: {surface['predicted_N']:.4g} N. {surface['solution']['message']}.",
        "",
        *_confirmation_section(folder, confirmation),
        "## 5. Validation against the measured peaks (Fig. 9)",
        "",
        f"Optimised model: {val['optimised_force_N']:.4g} N against {cfg['target_N']:g} N, "
        f"an error of {val['optimised_error_pct']:.2f} %.",
        "",
        *_across_packings(val.get("across_packings"), cfg["target_N"]),
        md_table(pd.read_csv(folder / "validation.csv")),
        "",
        "The paper's own values (Fig. 9):",
        "",
        md_table(paper_peaks, ["model", "peak", "force_N", "time_s"]),
        "",
        "![validation curves](validation_curves.png)",
        "",
        *_peak_shape(val),
    ]
    path = folder / "report.md"
    path.write_text("\n".join(out) + "\n")
    return path
