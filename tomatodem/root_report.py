"""The files of `tomatodem roots calibrate` and `validate`: the calibrated case, CSVs of every run
and root, a Markdown report and the plots. Computation is `tomatodem.root_calibration`."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import root_calibration as rc  # noqa: E402
from .bending_features import bending_features  # noqa: E402
from .brace_roots import read_curve  # noqa: E402
from .campaign.ensemble import band, summary  # noqa: E402
from .held_out import prediction_errors  # noqa: E402
from .jsonsafe import plain  # noqa: E402

MUST_MAX_LOAD_REL_ERROR = 0.25


def _write_csv(path: Path, rows: list[dict]) -> None:
    rows = [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def calibrated_case(base, solution: dict, speedup, centre_stiffness: float, chosen: list, data: Path, packings: int):
    """The base case with the calibrated factors, at the speed-up that is as quasi-static for the
    calibrated tissue as the design's was at its centre (rc.quasi_static_speedup)."""
    values = rc.tissue_values(base, solution["stiffness"], solution["strength"])
    star = speedup if speedup is not None else base.fidelity.speedup
    values["fidelity.speedup"] = rc.quasi_static_speedup(star, centre_stiffness, solution["stiffness"])
    values["meta.name"] = f"{base.meta.name}-calibrated"[:64]
    head = (f"{base.meta.name} tissue calibrated on slope and max load of {len(chosen)} training roots of "
            f"{Path(data).name} (by plant, {packings} packings): bonds k x {solution['stiffness']:.4g}, "
            f"strength x {solution['strength']:.4g}")
    names = f"; roots {', '.join(m.root.name for m in chosen)}"
    # The case rules allow 200 characters: the roots' IDs when they fit (the report lists them).
    values["meta.description"] = head + names if len(head) + len(names) <= 200 else head[:200]
    return base.with_values(values)


def arm_exponents(rows: list[dict], design: list[tuple]) -> list[dict]:
    """Per root and response, each factor's exponent from the arm and the centre on the same
    packing (d log y / d log factor, one packing pair each): the design's assumption, measured."""
    (k0, s0, _), (k1, _, arm_seeds), (_, s1, _) = design
    out = []
    for root in sorted({r["root"] for r in rows}):
        for seed in arm_seeds:
            at = {(r["stiffness"], r["strength"]): r for r in rows
                  if r["root"] == root and r["seed"] == seed and r["ok"]}
            if not all(p in at for p in ((k0, s0), (k1, s0), (k0, s1))):
                continue
            row = {"root": root, "seed": seed}
            for resp in rc.RESPONSES:
                y0 = at[(k0, s0)][resp]
                row[f"{resp}_vs_stiffness"] = math.log(at[(k1, s0)][resp] / y0) / math.log(k1 / k0)
                row[f"{resp}_vs_strength"] = math.log(at[(k0, s1)][resp] / y0) / math.log(s1 / s0)
            out.append(row)
    return out


def write_calibration(out: Path, base, calibrated, chosen, rows, fits, solution, sigma, design, counts, elapsed_s,
                      estimate, confirmed=()) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    case_path = out / f"{calibrated.meta.name}.toml"
    case_path.write_text(calibrated.to_toml(), encoding="utf-8")
    _write_csv(out / "runs.csv", rows)
    exps = arm_exponents(rows, design)
    if exps:
        _write_csv(out / "exponents.csv", exps)
    per_root = []
    for m in chosen:
        name = m.root.name
        row = {"root": name, "I_mm4": rc.second_moment_mm4(m)}
        for resp, fit in fits.items():
            row[f"measured_{resp}"] = m.features[resp]
            row[f"fitted_{resp}"] = math.exp(fit.predict_log(name, solution["stiffness"], solution["strength"]))
            row[f"z_{resp}"] = solution["z"][name][resp]
            runs = [r[resp] for r in confirmed if r["root"] == name and r["ok"]]
            s = summary(runs)
            row[f"confirmed_{resp}"], row[f"confirmed_{resp}_sd"], row["confirmed_packings"] = s["mean"], s["sd"], s["n"]
        per_root.append(row)
    if confirmed:
        _write_csv(out / "confirmation_runs.csv", list(confirmed))
    _write_csv(out / "training_roots.csv", per_root)
    cpu = [r["cpu_s"] for r in [*rows, *confirmed] if math.isfinite(r["cpu_s"])]
    confirm_scores = {}
    done = [p for p in per_root if p["confirmed_packings"]]
    if done:
        for resp in rc.RESPONSES:
            confirm_scores[resp] = prediction_errors([p[f"confirmed_{resp}"] for p in done],
                                                     [p[f"measured_{resp}"] for p in done])
            confirm_scores[resp]["mean_log_residual"] = float(np.mean(
                [math.log(p[f"confirmed_{resp}"] / p[f"measured_{resp}"]) for p in done]))
    result = {
        "case": calibrated.meta.name, "case_file": str(case_path), "description": calibrated.meta.description,
        "base_case": base.meta.name, "stiffness_factor": solution["stiffness"], "strength_factor": solution["strength"],
        "objective_J": solution["J"], "objective_terms": solution["n_terms"],
        "fits": {resp: {"exponent_stiffness": float(f.exponents[0]), "exponent_strength": float(f.exponents[1]),
                        "se_stiffness": float(f.exponent_se[0]), "se_strength": float(f.exponent_se[1]),
                        "residual_log_sd": f.residual_sd, "dof": f.dof} for resp, f in fits.items()},
        "design": [{"stiffness": k, "strength": s, "seeds": list(seeds)} for k, s, seeds in design],
        "training_roots": per_root, "sigma_log": sigma, "arm_exponents": exps,
        "confirmation": confirm_scores, "confirmation_runs": len(confirmed),
        "runs": len(rows) + len(confirmed), "failed_runs": sum(not r["ok"] for r in [*rows, *confirmed]),
        "from_store": sum(r["from_store"] for r in [*rows, *confirmed]), "cpu_s_total": float(np.sum(cpu)) if cpu else float("nan"),
        "cpu_s_estimated": float(sum(e["cpu_s"] for e in estimate)), "wall_s": elapsed_s, "data_counts": counts,
    }
    (out / "calibration.json").write_text(json.dumps(plain(result), indent=1) + "\n", encoding="utf-8")
    (out / "report.md").write_text(_calibration_md(result), encoding="utf-8")
    return result


def _calibration_md(r: dict) -> str:
    lines = [f"# Calibration of `{r['base_case']}` on measured roots", "", r["description"], "",
             f"- stiffness factor (every k_n, k_s): **{r['stiffness_factor']:.4g}**",
             f"- strength factor (every sigma_max, tau_max): **{r['strength_factor']:.4g}**",
             f"- objective J = {r['objective_J']:.3g} over {r['objective_terms']} standardised log residuals",
             f"- runs: {r['runs']} ({r['failed_runs']} failed, {r['from_store']} from the store), "
             f"{r['cpu_s_total'] / 60:.1f} CPU-min (estimated {r['cpu_s_estimated'] / 60:.1f})", "",
             "## Planes fitted (log response on a root offset and the two log factors)", "",
             "| response | exponent on stiffness | exponent on strength | residual sd (log) | dof |", "|---|---|---|---|---|"]
    for resp, f in r["fits"].items():
        lines.append(f"| {resp} | {f['exponent_stiffness']:.3f} +- {f['se_stiffness']:.3f} | "
                     f"{f['exponent_strength']:.3f} +- {f['se_strength']:.3f} | {f['residual_log_sd']:.3f} | {f['dof']} |")
    if r["arm_exponents"]:
        lines += ["", "Exponents per root from the arms (same packing as the centre):", "",
                  "| root | seed | slope vs stiffness | slope vs strength | max load vs stiffness | max load vs strength |",
                  "|---|---|---|---|---|---|"]
        for e in r["arm_exponents"]:
            lines.append(f"| {e['root']} | {e['seed']} | {e['initial_slope_N_m_vs_stiffness']:.3f} | "
                         f"{e['initial_slope_N_m_vs_strength']:.3f} | {e['max_load_N_vs_stiffness']:.3f} | "
                         f"{e['max_load_N_vs_strength']:.3f} |")
    lines += ["", "## Training roots at the calibrated factors", "",
              "Fitted: the planes' prediction; run: the calibrated case itself (mean +- sd over its packings).", "",
              "| root | I (mm^4) | slope measured (N/mm) | fitted | z | run | max load measured (N) | fitted | z | run |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for t in r["training_roots"]:
        run = {resp: _mean_sd(t[f"confirmed_{resp}"], t[f"confirmed_{resp}_sd"], t["confirmed_packings"], scale)
               for resp, scale in (("initial_slope_N_m", 1e-3), ("max_load_N", 1.0))}
        lines.append(f"| {t['root']} | {t['I_mm4']:.2f} | {t['measured_initial_slope_N_m'] / 1e3:.2f} | "
                     f"{t['fitted_initial_slope_N_m'] / 1e3:.2f} | {t['z_initial_slope_N_m']:+.2f} | {run['initial_slope_N_m']} | "
                     f"{t['measured_max_load_N']:.2f} | {t['fitted_max_load_N']:.2f} | {t['z_max_load_N']:+.2f} | {run['max_load_N']} |")
    for resp, c in r["confirmation"].items():
        lines.append(f"\nThe calibrated case on the training roots, {resp}: mean log residual {c['mean_log_residual']:+.3f}, "
                     f"median abs error {100 * c['median_abs_rel_error']:.0f} %, R2 {c['r2']:.2f}.")
    return "\n".join(lines) + "\n"


def _mean_sd(mean, sd, n, scale) -> str:
    """``mean +- sd`` over packings, the mean alone for one packing, ``-`` for none."""
    if not n:
        return "-"
    return f"{mean * scale:.2f}" + (f" +- {sd * scale:.2f}" if n > 1 else " (1 packing)")


def calibration_text(r: dict) -> str:
    lines = [f"{r['case']}: stiffness x {r['stiffness_factor']:.4g}, strength x {r['strength_factor']:.4g} "
             f"(J {r['objective_J']:.3g} over {r['objective_terms']} terms)"]
    for resp, f in r["fits"].items():
        lines.append(f"  {resp}: ~ stiffness^{f['exponent_stiffness']:.2f} strength^{f['exponent_strength']:.2f} "
                     f"(residual sd {f['residual_log_sd']:.3f} in log)")
    lines.append(f"runs {r['runs']} ({r['failed_runs']} failed), {r['cpu_s_total'] / 60:.1f} CPU-min; case: {r['case_file']}")
    return "\n".join(lines)


# --- validation ------------------------------------------------------------------------------

def _aligned(displacement, force):
    """The curve against deflection from its own contact point (the toe-compensated curve)."""
    f = bending_features(displacement, force)
    return np.asarray(displacement) - f["contact_deflection_m"], np.asarray(force)


def write_validation(out: Path, case, chosen, training, held, rows, counts, bands, elapsed_s, estimate, data) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    span = case.bending.span_m
    moduli = rc.beam_moduli_Pa(training, span)
    baselines = {"beam_median_modulus": float(np.median(moduli)), "beam_mean_modulus": float(np.mean(moduli))}
    per_root = []
    for m in chosen:
        mine = [r for r in rows if r["root"] == m.root.name]
        row = {"root": m.root.name, "plant": "%d-P%d" % m.root.plant, "I_mm4": rc.second_moment_mm4(m),
               "packings": sum(r["ok"] for r in mine)}
        for resp in ("initial_slope_N_m", "max_load_N", "deflection_at_max_m"):
            s = summary([r[resp] for r in mine if r["ok"]])
            row.update({f"model_{resp}": s["mean"], f"model_{resp}_sd": s["sd"], f"measured_{resp}": m.features[resp]})
        for name, modulus in baselines.items():
            row[f"{name}_initial_slope_N_m"] = rc.beam_slope_N_m(m, modulus, span)
        row["cpu_s"] = float(np.nansum([r["cpu_s"] for r in mine]))
        per_root.append(row)
    _write_csv(out / "validation_roots.csv", per_root)
    _write_csv(out / "runs.csv", rows)
    ok = [p for p in per_root if p["packings"] > 0]
    scores = {}
    if ok:
        for resp in ("initial_slope_N_m", "max_load_N"):
            scores[f"model_{resp}"] = prediction_errors([p[f"model_{resp}"] for p in ok], [p[f"measured_{resp}"] for p in ok])
        for name in baselines:
            scores[f"{name}_initial_slope_N_m"] = prediction_errors(
                [p[f"{name}_initial_slope_N_m"] for p in ok], [p["measured_initial_slope_N_m"] for p in ok])
    # The baseline on every held-out root too (beam theory costs nothing): is the subset typical?
    scores_all = {name: prediction_errors([rc.beam_slope_N_m(m, e, span) for m in held],
                                          [m.features["initial_slope_N_m"] for m in held]) for name, e in baselines.items()}
    cpu = [r["cpu_s"] for r in rows if math.isfinite(r["cpu_s"])]
    verdict = {}
    if ok:
        model, beam = scores["model_initial_slope_N_m"], scores["beam_median_modulus_initial_slope_N_m"]
        verdict = {"slope_at_least_as_good_as_beam": model["median_abs_error"] <= beam["median_abs_error"],
                   "max_load_within_25pct": scores["model_max_load_N"]["median_abs_rel_error"] <= MUST_MAX_LOAD_REL_ERROR}
    result = {"case": case.meta.name, "description": case.meta.description, "span_m": span,
              "roots": len(chosen), "held_out_roots": len(held), "held_out_plants": len({m.root.plant for m in held}),
              "plants_covered": len({m.root.plant for m in chosen}), "baseline_moduli_Pa": baselines,
              "training_roots_for_baseline": len(training), "scores": scores, "beam_on_all_held_out": scores_all,
              "verdict": verdict, "per_root": per_root, "runs": len(rows), "failed_runs": sum(not r["ok"] for r in rows),
              "cpu_s_total": float(np.sum(cpu)) if cpu else float("nan"),
              "cpu_s_estimated": float(sum(e["cpu_s"] for e in estimate)), "wall_s": elapsed_s, "data_counts": counts}
    if ok:
        _plot_scatter(out / "predicted_vs_measured.png", ok)
    result["band_plots"] = [str(p) for p in _plot_bands(out, chosen, rows, bands)]
    (out / "validation.json").write_text(json.dumps(plain(result), indent=1) + "\n", encoding="utf-8")
    (out / "report.md").write_text(_validation_md(result), encoding="utf-8")
    return result


def _plot_scatter(path: Path, per_root: list[dict]) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.4), dpi=120)
    for ax, resp, unit, scale in ((axes[0], "initial_slope_N_m", "N/mm", 1e-3), (axes[1], "max_load_N", "N", 1.0)):
        meas = np.array([p[f"measured_{resp}"] for p in per_root]) * scale
        mod = np.array([p[f"model_{resp}"] for p in per_root]) * scale
        sd = np.nan_to_num(np.array([p[f"model_{resp}_sd"] for p in per_root]) * scale)
        ax.errorbar(meas, mod, yerr=sd, fmt="o", color="C0", label="DEM, calibrated (mean +- sd over packings)")
        if resp == "initial_slope_N_m":
            for k, (name, label) in enumerate((("beam_median_modulus", "beam, training median E"),
                                               ("beam_mean_modulus", "beam, training mean E")), start=1):
                ax.plot(meas, np.array([p[f"{name}_{resp}"] for p in per_root]) * scale, "s^"[k - 1], color=f"C{k}",
                        label=label, alpha=0.8)
        hi = max(ax.get_xlim()[1], ax.get_ylim()[1])
        ax.plot([0, hi], [0, hi], "k--", lw=0.8, label="predicted = measured")
        ax.set_xlabel(f"measured {resp.replace('_N_m', '').replace('_N', '').replace('_', ' ')} ({unit})")
        ax.set_ylabel(f"predicted ({unit})")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_yscale("log")
    axes[0].set_xscale("log")
    fig.suptitle("Held-out roots, each at its own section")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _plot_bands(out: Path, chosen, rows, count) -> list[Path]:
    """``count`` roots spread over I: the measured curve and the model's mean +- sd over packings,
    both against deflection from their own contact point."""
    done = [m for m in sorted(chosen, key=rc.second_moment_mm4)
            if any(r["ok"] for r in rows if r["root"] == m.root.name)]
    if not done or count == 0:
        return []
    pick = [done[i] for i in sorted({round(i * (len(done) - 1) / max(count - 1, 1)) for i in range(min(count, len(done)))})]
    paths = []
    for m in pick:
        curves = []
        for r in rows:
            if r["root"] == m.root.name and r["ok"]:
                table = r["_outcome"].history.table
                curves.append(_aligned(table["displacement_m"].to_numpy(float), table["force_N"].to_numpy(float)))
        grid = np.linspace(0.0, max(c[0][-1] for c in curves), 300)
        b = band(curves, grid)
        _, x, f = read_curve(m.curve)
        xm, fm = _aligned(x, f)
        fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=120)
        ax.fill_between(grid * 1e3, b["mean"] - np.nan_to_num(b["sd"]), b["mean"] + np.nan_to_num(b["sd"]),
                        color="C0", alpha=0.25, lw=0)
        ax.plot(grid * 1e3, b["mean"], color="C0", lw=1.4, label=f"DEM mean +- sd over {len(curves)} packings")
        ax.plot(xm * 1e3, fm, color="k", lw=1.0, label="measured")
        ax.set_xlim(left=0)
        ax.set_xlabel("deflection from the contact point (mm)")
        ax.set_ylabel("load (N)")
        ax.set_title(f"{m.root.name} (I = {rc.second_moment_mm4(m):.1f} mm^4)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        path = out / f"band_{m.root.name}.png"
        fig.savefig(path)
        plt.close(fig)
        paths.append(path)
    return paths


def _score_line(name, s, unit, scale):
    return (f"| {name} | {s['n']} | {s['median_abs_error'] * scale:.2f} {unit} ({100 * s['median_abs_rel_error']:.0f} %) | "
            f"{s['bias'] * scale:+.2f} {unit} | {100 * s['median_rel_error']:+.0f} % | {s['r2']:.2f} |")


def _validation_md(r: dict) -> str:
    lines = [f"# Validation of `{r['case']}` on held-out roots", "", r["description"], "",
             f"{r['roots']} held-out roots ({r['plants_covered']} of {r['held_out_plants']} held-out plants; "
             f"{r['held_out_roots']} held-out roots in all), each at its own CT section, against its own curve. "
             f"Baseline: Euler-Bernoulli 48 E I / L^3 with each root's own I and the modulus of the "
             f"{r['training_roots_for_baseline']} training roots (median {r['baseline_moduli_Pa']['beam_median_modulus'] / 1e6:.0f} MPa, "
             f"mean {r['baseline_moduli_Pa']['beam_mean_modulus'] / 1e6:.0f} MPa).", "",
             "| prediction | n | median abs error | bias | median relative error | R2 |", "|---|---|---|---|---|---|"]
    s = r["scores"]
    if s:
        lines.append(_score_line("DEM initial slope", s["model_initial_slope_N_m"], "N/mm", 1e-3))
        lines.append(_score_line("beam (median E) initial slope", s["beam_median_modulus_initial_slope_N_m"], "N/mm", 1e-3))
        lines.append(_score_line("beam (mean E) initial slope", s["beam_mean_modulus_initial_slope_N_m"], "N/mm", 1e-3))
        lines.append(_score_line("DEM maximum load", s["model_max_load_N"], "N", 1.0))
    lines += ["", "Beam baseline on every held-out root (for how typical the subset is):", "",
              "| prediction | n | median abs error | bias | median relative error | R2 |", "|---|---|---|---|---|---|"]
    for name, sc in r["beam_on_all_held_out"].items():
        lines.append(_score_line(name.replace("_", " "), sc, "N/mm", 1e-3))
    if r["verdict"]:
        v = r["verdict"]
        lines += ["", f"- DEM slope median abs error <= the beam's (median E): **{'yes' if v['slope_at_least_as_good_as_beam'] else 'no'}**",
                  f"- DEM maximum load within 25 % median abs error: **{'yes' if v['max_load_within_25pct'] else 'no'}**"]
    lines += ["", "| root | I (mm^4) | packings | slope measured (N/mm) | DEM | beam (median E) | max load measured (N) | DEM | "
              "deflection at max measured (mm) | DEM | CPU s |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for p in r["per_root"]:
        lines.append(
            f"| {p['root']} | {p['I_mm4']:.2f} | {p['packings']} | {p['measured_initial_slope_N_m'] / 1e3:.2f} | "
            f"{_mean_sd(p['model_initial_slope_N_m'], p['model_initial_slope_N_m_sd'], p['packings'], 1e-3)} | "
            f"{p['beam_median_modulus_initial_slope_N_m'] / 1e3:.2f} | {p['measured_max_load_N']:.2f} | "
            f"{_mean_sd(p['model_max_load_N'], p['model_max_load_N_sd'], p['packings'], 1.0)} | "
            f"{p['measured_deflection_at_max_m'] * 1e3:.2f} | {p['model_deflection_at_max_m'] * 1e3:.2f} | {p['cpu_s']:.0f} |")
    lines += ["", f"Runs: {r['runs']} ({r['failed_runs']} failed), {r['cpu_s_total'] / 60:.1f} CPU-min "
                  f"(estimated {r['cpu_s_estimated'] / 60:.1f})."]
    return "\n".join(lines) + "\n"


def validation_text(r: dict) -> str:
    lines = [f"{r['case']} on {r['roots']} held-out roots ({r['plants_covered']} of {r['held_out_plants']} plants)"]
    s = r["scores"]
    for key, unit, scale in (("model_initial_slope_N_m", "N/mm", 1e-3), ("beam_median_modulus_initial_slope_N_m", "N/mm", 1e-3),
                             ("beam_mean_modulus_initial_slope_N_m", "N/mm", 1e-3), ("model_max_load_N", "N", 1.0)):
        if key in s:
            e = s[key]
            lines.append(f"  {key:<40} median |error| {e['median_abs_error'] * scale:.2f} {unit} "
                         f"({100 * e['median_abs_rel_error']:.0f} %), bias {e['bias'] * scale:+.2f} {unit}, R2 {e['r2']:.2f}")
    for k, v in r["verdict"].items():
        lines.append(f"  {k}: {'yes' if v else 'no'}")
    lines.append(f"runs {r['runs']} ({r['failed_runs']} failed), {r['cpu_s_total'] / 60:.1f} CPU-min")
    return "\n".join(lines)
