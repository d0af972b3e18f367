"""The campaign report: Markdown beside the CSVs and PNGs of the campaign folder, with the
paper's own numbers next to ours. Every response is an ensemble mean over the campaign's
packings, shown as mean +- sd (n)."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from .. import reference
from .targets import FEATURES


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


def _pm(mean, sd, n) -> str:
    """mean +- sd (n); a single packing has no sd."""
    if not (isinstance(mean, float) and math.isfinite(mean)):
        return "–"
    if not (isinstance(sd, float) and math.isfinite(sd)):
        return f"{mean:.4g} ({int(n)})" if isinstance(n, (int, float)) and math.isfinite(n) else f"{mean:.4g}"
    return f"{mean:.4g} ± {sd:.2g} ({int(n)})"


def ensemble_table(df: pd.DataFrame, factors: list[str], features=FEATURES) -> str:
    """A design's points: factors, then each Fig. 9 number as mean ± sd (n), then the objective."""
    columns = [c for c in factors if c in df] + list(features) + ["objective"]
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for _, row in df.iterrows():
        cells = [_fmt(row[c]) for c in factors if c in df]
        cells += [_pm(row[f], row[f"{f}_sd"], row[f"{f}_n"]) for f in features]
        cells.append(_fmt(row["objective"]))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _recentre_section(folder: Path, recentre: dict) -> list[str]:
    if "scales" not in recentre:
        return ["Step 0 (re-centring) was off: the screen is centred on the case's values as given.", ""]
    return [
        "## 0. Re-centring (ours, not the paper's)",
        "",
        "At Table 1's values our solvers give a few per cent of the measured force: the contacts carry the "
        "load and the bonds barely matter, so a ±20 % screen there sees only the packing's randomness. One "
        "common multiplier of every bond's k_n and k_s (Table 1's ratios kept) is searched first, on the "
        "ensemble mean of the largest force, and the whole workflow below runs around it (`centre.toml`).",
        "",
        md_table(pd.read_csv(folder / "recentre.csv")),
        "",
        f"{recentre['note']}.",
        "",
    ]


def _targets_section(summary: dict) -> list[str]:
    cfg = summary["config"]
    rows = "\n".join(f"| {t['feature']} | {t['measured']:.4g} | {t['u']:.3g} |" for t in summary["targets"])
    n = cfg["packings"]
    return [
        "## Targets, objective and ensembles",
        "",
        f"Targets (`{'reference/measured/fig9_physical_peaks.csv' if cfg['targets'] == 'fig9' else Path(cfg['targets']).name}`), "
        "each with its standard uncertainty u:",
        "",
        "| feature | measured | u |",
        "|---|---|---|",
        rows,
        "",
        "Objective: J = Σ ((mean − measured) / s)², s² = u² + se², se the standard error of the ensemble mean. "
        "A least-squares on standardised residuals, not a desirability: a desirability folds every miss into one "
        "number in (0, 1) and a compromise (one target met, one missed badly) hides behind a middling score; "
        "each z = (mean − measured) / s reads as that target's miss in its own uncertainty, and J about the "
        "number of targets means the model meets the test within them.",
        "",
        f"Every design point is run on {n} packing(s), seeds {', '.join(map(str, summary['seeds']))}, the same "
        "at every point (common random numbers): an effect is a difference within each packing, so the packing's "
        "own offset (a stronger or weaker random network) cancels from it. Responses are ensemble means, shown "
        "as mean ± sd (n); the packings' spread is the pure error of every fit, (N − 1) × points degrees of "
        "freedom (conservative for effects: it still holds the packing offset the effects no longer carry). "
        f"The optimum is validated on {len(summary['validation_seeds'])} seeds the campaign never ran "
        f"({', '.join(map(str, summary['validation_seeds']))}).",
        "",
    ]


def _resolution_words(resolution) -> str:
    if resolution >= 5:
        return "main effects and two-factor interactions clear of each other"
    if resolution >= 4:
        return "main effects clear of two-factor interactions, which are aliased with each other"
    return "main effects aliased with two-factor interactions"


def _scales_lines(scales: dict) -> list[str]:
    """How each extra factor's coded level maps to its natural value (a log factor's X is linear
    in log10 of it)."""
    if not scales:
        return []
    return ["Coded levels of the extra factors (X = -1 and +1 the screen's low and high):", "",
            *[f"- {name}: {text}" for name, text in scales.items()], ""]


def _main_effects(folder: Path) -> list[str]:
    """Which factor moves which Fig. 9 number, effect ± its standard error (from the packings)."""
    eff = pd.read_csv(folder / "main_effects.csv")
    responses = [r for r in FEATURES if r in set(eff["response"])]
    lines = ["| factor | " + " | ".join(responses) + " |", "|" + "---|" * (len(responses) + 1)]
    for name, group in eff.groupby("factor", sort=False):
        g = group.set_index("response")
        cells = []
        for r in responses:
            e, se, sig = g.loc[r, "effect"], g.loc[r, "se"], bool(g.loc[r, "significant"])
            cells.append(f"{'**' if sig else ''}{e:+.3g} ± {se:.2g}{'**' if sig else ''}")
        lines.append(f"| {name} {g['label'].iloc[0]} | " + " | ".join(cells) + " |")
    return ["Main effects per Fig. 9 number (high minus low level, ± its standard error from the packings; "
            "bold: significant). Read a column to see which factors can move that number, and by how much over "
            "the screened range:", "", *lines, ""]


# Issue 19's acceptance: each held-out mean within 5 % of the measured value, its standard error
# at most 2 % of it.
ACCEPT_ERROR_PCT = 5.0
ACCEPT_SE_PCT = 2.0


def packings_for_se(sd: float, measured: float, se_pct: float = ACCEPT_SE_PCT) -> int | None:
    """Packings for a standard error of the mean of ``se_pct`` % of the measured value at this sd:
    n = (sd / (se_pct / 100 x measured))^2, rounded up (None without an sd)."""
    if not (math.isfinite(sd) and measured):
        return None
    return max(2, math.ceil((sd / (se_pct / 100 * abs(measured))) ** 2))


def _verdict_lines(feats: dict) -> list[str]:
    """Plainly, per Fig. 9 number: met or not (error of the mean, its standard error), and the
    packings its scatter needs for the standard error."""
    out = []
    for k in FEATURES:
        f = feats[k]
        se = f["sd"] / math.sqrt(f["n"]) if f["n"] > 1 and math.isfinite(f["sd"]) else float("nan")
        se_pct = 100 * se / abs(f["measured"]) if math.isfinite(se) else float("nan")
        met_error, met_se = f["error_pct"] <= ACCEPT_ERROR_PCT, se_pct <= ACCEPT_SE_PCT
        need = packings_for_se(f["sd"], f["measured"])
        verdict = ("**met**" if met_error and met_se else "**not met**: " + "; ".join(
            [*([] if met_error else [f"the mean misses by {f['error_pct']:.1f} % (> {ACCEPT_ERROR_PCT:g} %)"]),
             *([] if met_se else [f"its standard error is {_fmt(se_pct)} % (> {ACCEPT_SE_PCT:g} %)"])]))
        out.append(f"- {k}: {verdict}" + (f" ({need} packings of this length for a {ACCEPT_SE_PCT:g} % standard "
                                          f"error at this sd)" if need and not met_se else ""))
    return [f"Against issue 19's acceptance (mean within {ACCEPT_ERROR_PCT:g} %, standard error at most "
            f"{ACCEPT_SE_PCT:g} % of the measured value):", "", *out, ""]


def _validation_section(folder: Path, val: dict) -> list[str]:
    feats = val["features"]
    lines = ["| Fig. 9 number | measured | ours: mean ± sd (n) | error of the mean | se of the mean |",
             "|---|---|---|---|---|"]
    for k in FEATURES:
        f = feats[k]
        se = f["sd"] / math.sqrt(f["n"]) if f["n"] > 1 and math.isfinite(f["sd"]) else float("nan")
        se_pct = 100 * se / abs(f["measured"]) if math.isfinite(se) else float("nan")
        lines.append(f"| {k} | {f['measured']:g} | {_pm(f['mean'], f['sd'], f['n'])} | {f['error_pct']:.1f} % | "
                     f"{_fmt(se_pct)} % |")
    length = val.get("segment_length_m")
    return [
        "## 5. Held-out validation against the measured test (Fig. 9)",
        "",
        f"The optimum on {len(val['seeds'])} packings the campaign never ran (seeds "
        f"{', '.join(map(str, val['seeds']))})" + (f", on a {length * 1e3:g} mm segment" if length else "")
        + f"; objective J = {_fmt(val['objective'])}. Per-packing values: `validation_packings.csv`.",
        "",
        *lines,
        "",
        *_verdict_lines(feats),
        "Beside the paper's models (Fig. 9) and ours (the optimum over the held-out packings; the other models "
        "on the first held-out packing only, for context):",
        "",
        md_table(pd.read_csv(folder / "validation.csv"),
                 ["model", "source", "n"] + [c for k in FEATURES for c in (k, f"{k}_error_pct")]),
        "",
        "![validation curves](validation_curves.png)",
        "",
        *_cut_lines(val.get("cut")),
        "The band is the ensemble mean ± sd of the held-out curves (`validation_band.csv`). A miss the main-effects "
        "table shows no screened factor can close is a missing effect: "
        "`tomatodem diagnose --case optimised.toml --measured reference/measured/fig9_physical_peaks.csv`.",
        "",
    ]


def write_report(folder: Path, summary: dict) -> Path:
    folder = Path(folder)
    cfg = summary["config"]
    screen, ascent, surface, val = summary["screen"], summary["ascent"], summary["surface"], summary["validation"]
    recentre = summary.get("recentre", {"scale": 1.0})
    carried = screen["carried"]
    out = [
        f"# Calibration of `{cfg['case']}` on {cfg['solver']} ({cfg['fidelity']} fidelity)",
        "",
        f"{summary['runs']} run results used (store: `{summary['store']}`). Every table below is a CSV in this "
        "folder.",
        "",
        *_targets_section(summary),
        *_recentre_section(folder, recentre),
        "## 1. Two-level screen",
        "",
        f"{screen['design']['runs']} points × {cfg['packings']} packings, {len(screen['design']['factors'])} "
        f"factors (x1..x21 at ±{cfg['half_range']:.0%}, x22.. over their own ranges), resolution "
        f"{screen['design']['resolution']} ({_resolution_words(screen['design']['resolution'])}: see "
        "`campaign.json` for every alias set). Each Fig. 9 number has its ANOVA against the packings' pure error "
        f"(`screen_anova_<number>.csv`, {screen['pure_error_df']} df).",
        "",
        *_scales_lines(screen.get("scales", {})),
        *_main_effects(folder),
        f"{screen['note']}. The paper found X3, X8 and X21 on the largest force alone (Table 3).",
        "",
        *[f"![half-normal plot](screen_half_normal_{f}.png)" for f in screen["analysis"]
          if (folder / f"screen_half_normal_{f}.png").exists()],
        "",
        "Aliases of the factors carried on: " + "; ".join(
            f"{n} = {' = '.join(screen['aliases'].get(n, [])[:4]) or '(none of order 2)'}" for n in carried),
        "",
        "## 2. Steepest descent of the objective",
        "",
        "The path follows minus the objective's gradient, from each response's screen plane: the direction that "
        "lowers every standardised miss at once, weighted by how far each is off.",
        "",
        ensemble_table(pd.read_csv(folder / "ascent.csv"), carried),
        "",
        f"{ascent['note']}. The paper's Table 4 went from 27.4 N to 38.5 N and used trials 1 and 3.",
        "",
        "## 3. Response surfaces (one per target)",
        "",
        *[f"- `{eq}` (coded); R² = {_fmt(surface['statistics'][f]['r2'])}, pure error "
          f"{_fmt(surface['statistics'][f]['pure_error_ss'])} on {surface['statistics'][f]['pure_error_df']} df; "
          f"{surface['lack_of_fit'][f]}" for f, eq in surface["equations"].items()],
        *([f"- {', '.join(surface['constant'])}: the same at every run of the region, so no surface; left out of "
           "the optimum (it does not depend on these factors here)."] if surface.get("constant") else []),
        "",
        md_table(pd.read_csv(folder / "surface_anova.csv")),
        "",
        "The paper's Eq. 11 (largest force only): F = 29.8 + 1.9 X3 + 0.0625 X8 + 0.2875 X21 − 0.125 X3X8 "
        "+ 0.025 X3X21 + 0.4 X8X21 + 0.4 X3² − 0.125 X8² − 0.175 X21², R² = 0.986, pure error 0 (one seed).",
        "",
    ]
    out += [f"![surface]({p.name})" for p in sorted(folder.glob("surface_*.png"))]
    paper_opt = reference.optimum()
    out += [
        "",
        "## 4. Optimum",
        "",
        "| factor | ours | ours / the case as given | paper |",
        "|---|---|---|---|",
    ]
    as_given = surface.get("as_given", {})
    confirmation = summary["confirmation"]
    for n, v in confirmation["optimum"].items():
        ratio = v / as_given[n] if as_given.get(n) else float("nan")
        out.append(f"| {n} | {v:.4g} | {_fmt(ratio)} | {_fmt(paper_opt.get(n, float('nan')))} |")
    out += [
        "",
        f"{surface['solution']['message']}; predicted: "
        + ", ".join(f"{f} {v:.4g}" for f, v in surface["predicted"].items()) + ".",
        "",
        "On the campaign's own packings (`confirmation.csv`; with one target, further points correct the level "
        "on the real model until the ensemble mean is within 3 %):",
        "",
        ensemble_table(pd.read_csv(folder / "confirmation.csv"), surface["factors"]),
        "",
        *[f"Point {h['run']}: {h['factor']} held at {h['held_at']:.4g}, the bound of its valid range (the step "
          f"went to {h['wanted']:.4g}).\n" for h in confirmation.get("held_at_bound", [])],
        *_fallback_lines(confirmation.get("fallback")),
        *_validation_section(folder, val),
    ]
    path = folder / "report.md"
    path.write_text("\n".join(out) + "\n")
    return path


def _cut_lines(cut: dict | None) -> list[str]:
    if not cut:
        return []
    counts = "; ".join(f"{p['time_s']:.2f} s: {p['particles']} particles in the blade's slab, "
                       f"{p['broken_bonds']} broken bonds" for p in cut["pictures"])
    return [f"The optimum's section under the blade at its first and largest peak (held-out seed {cut['seed']}, "
            f"{cut['frames']} frames; layers by colour, broken bonds as red crosses): {counts}.", "",
            f"![the cut]({cut['path']})", ""]


def _fallback_lines(fallback: dict | None) -> list[str]:
    if not fallback:
        return []
    return [f"**The surface's optimum failed its confirmation**: on the same packings it is worse than "
            f"{fallback['step']} point {fallback['index']} (objective {fallback['objective']:.4g}), which is "
            "therefore the optimum validated below. The quadratic surfaces do not describe the region well "
            "enough to be trusted between the points run (see their lack of fit).", ""]

