"""The diagnosis as files: a summary dict (the --json document), a Markdown report, PNGs, and the
diagnosed case TOML when an effect was added."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..effects import EFFECTS_CATALOG, MEASUREMENT, PHYSICAL, sample  # noqa: E402
from ..experiments import experiment  # noqa: E402
from . import stats  # noqa: E402
from .targets import CONSISTENT_QUANTILE  # noqa: E402

RECALIBRATION = {
    MEASUREMENT: "its parameter refitted on all the data. The calibrated bond parameters stay: a "
                 "measurement effect moves times, not forces, and the paper's calibration targets a force, "
                 "so re-running the campaign would return the same optimum.",
    PHYSICAL: "its parameter refitted on all the data with one more solver run at the parabola vertex; "
              "then, because a physical effect changes forces too, every bond's kn and ks multiplied by one "
              "factor, found by a secant search of a few solver runs, so the model with the effect meets the "
              "calibrated response again (below).",
}


def recalibration_summary(d) -> dict | None:
    r, t = d.recalibration, d.target
    if r is None:
        return None
    return {"response": r.response, "target": r.target, "stiffness_factor": r.scale,
            "value_before": r.value_before, "value_after": r.value_after,
            "abs_error_before": abs(r.value_before - r.target), "abs_error_after": abs(r.value_after - r.target),
            "runs": [{"stiffness_factor": f, r.response: v} for f, v in r.runs], "stop": r.stop,
            "headline_error_before": r.error_before, "headline_error_after": r.error_after, "adopted": r.adopted,
            "error_after": t.rmse(r.prediction), "features": feature_errors(t, d.final_prediction, r.prediction)}


def feature_errors(target, before, after) -> list[dict]:
    names = [n for n in target.compared if n in target.measured_features]
    fb, fa = target.features(before), target.features(after)
    rows = []
    for n in names:
        m = target.measured_features[n]
        rows.append({"feature": n, "measured": m, "before": fb[n], "after": fa[n],
                     "abs_error_before": abs(fb[n] - m), "abs_error_after": abs(fa[n] - m)})
    return rows


def _ranking(candidates) -> list[dict]:
    out = []
    for rank, c in enumerate(candidates, 1):
        e = EFFECTS_CATALOG[c.name]
        out.append({"rank": rank, "step": c.step, "effect": c.name, "kind": c.kind, "parameter": c.parameter,
                    "value": c.value, "accepted": c.accepted, "reason": c.reason, **c.judged,
                    "runs": [{"value": v, "fit_loss": lf, "all_loss": la} for v, lf, la in c.tried],
                    "signature": e.signature})
    return out


def misfit_text(c: dict, kind: str) -> str:
    """How large a misfit is, where and what shape (the "unexplained" verdict's words)."""
    shape = c["shape"]
    where = (f"worst in t = {c['worst_window_s'][0]:.3g} .. {c['worst_window_s'][1]:.3g} s, largest "
             f"{c['max_sd']:.3g} sd at t = {c['max_at_s']:.3g} s" if kind == "curve" else
             f"worst at {c['worst_feature']} ({c['max_sd']:.3g} sd)")
    share = f", {shape['explained']:.0%} of it" if "explained" in shape else ""
    return (f"the residual is {c['rms_sd']:.3g} sd RMS of the ensemble spread and noise together; {where}; "
            f"its shape: a {shape['shape']} of {shape['size']:.3g} {shape['unit']}{share}")


def verdict_text(d) -> str:
    effects = "; ".join(f"{n}: {', '.join(f'{k} = {v:.6g}' for k, v in p.items())}" for n, p in d.added.items())
    if d.verdict == "no effect needed":
        return "no effect needed"
    if d.verdict == "effects":
        flags = "; ".join(d.plausibility.values())
        return effects + (f". Implausible as measured: {flags}" if flags else "")
    partly = f" (partly explained by {effects}, which leaves it)" if d.added else ""
    return f"unexplained: {misfit_text(d.consistency_after, d.target.kind)}{partly}"


def summary(d, case_name: str, measured_source: str) -> dict:
    t = d.target
    w = d.winner
    return {
        "case": case_name, "measured": measured_source, "measured_kind": t.kind,
        "split": ("fit on the even of 10 interleaved time blocks, judged on the odd ones" if t.kind == "curve"
                  else "fit on the first peak (force, time), judged on the held-out second peak"),
        "noise_sd_N": t.noise_sd_N, "packings": d.packings,
        "rule": (f"the model is an ensemble of {d.packings} packings; the data are compared with its mean through its "
                 "spread and the noise together (Gaussian deviance). A candidate is added only if BIC (n_eff from "
                 f"lag-1 autocorrelation) falls by more than {-stats.DELTA_BIC_STRONG:g} and the held-out deviance falls "
                 f"by more than {stats.NOISE_SIGMAS:g} standard deviations of its chance scatter; then the residual is "
                 "diagnosed again. The data lie within the model when their chi^2 with n_eff samples is below its "
                 f"{100 * CONSISTENT_QUANTILE:g}th percentile (Student-t widened for the packings' estimated spread); "
                 "a misfit left that no candidate removes is reported as unexplained"),
        "verdict_kind": d.verdict, "verdict": verdict_text(d), "effects": d.added, "plausibility": d.plausibility,
        "consistency_before": d.consistency_before, "consistency_after": d.consistency_after,
        "winner": None if w is None else {"effect": w.name, "kind": w.kind, "parameter": w.parameter,
                                          "value_fit_part": w.value,
                                          "value_all_data": d.final_value, "recalibration": RECALIBRATION[w.kind]},
        "error_before": t.rmse(d.baseline), "error_after": t.rmse(d.final_prediction),
        "headline_error_before": t.headline_error(d.baseline), "headline_error_after": t.headline_error(d.final_prediction),
        "headline_unit": t.headline_unit,
        "error_unit": "N (whole-curve RMSE)" if t.kind == "curve" else "sd (RMS of standardised peak residuals)",
        "features": feature_errors(t, d.baseline, d.final_prediction),
        "recalibration": recalibration_summary(d),
        "ranking": _ranking(d.candidates), "steps": [_ranking(step) for step in d.steps],
        "skipped": d.skipped, "runs": d.runs, "fresh_runs": d.fresh_runs,
        "run_loss": ("mean square standardised residual" if t.kind == "curve" else "chi^2 of the peaks"),
    }


def _measured_peaks(t) -> list[tuple[float, float]]:
    f = t.measured_features
    return [(f["first_peak_time_s"], f["first_peak_force_N"]), (f["max_force_time_s"], f["max_force_N"])]


def _finish(fig, ax, path: Path, ylabel: str, xlabel: str | None = "time in the physical test (s)") -> None:
    if xlabel:
        ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_curves(d, path: Path) -> None:
    """Measured data, the model before and the model with the added effect."""
    fig, ax = plt.subplots(figsize=(7.5, 4.2), dpi=110)
    t = d.target
    if t.kind == "curve":
        ax.plot(t.time_s, t.force_N, color="0.6", lw=0.6, label="measured")
    else:
        ax.plot(*zip(*_measured_peaks(t)), "k*", ms=11, label="measured peaks")
    ax.plot(*d.baseline_curve, lw=1.0, label="model before (first packing)")
    if t.kind == "curve":
        ax.plot(t.time_s, d.baseline.mean, lw=1.0, ls="--", label=f"model before, mean of {d.packings} packings")
    if d.winner is not None:
        ax.plot(*d.final_curve, lw=1.0, label=f"model + {', '.join(d.added)}")
    if d.recalibration is not None and d.recalibration.scale != 1.0:
        adopted = "" if d.recalibration.adopted else " (not adopted)"
        ax.plot(*d.recalibration.curve, lw=1.0, label=f"model + {d.winner.name}, recalibrated{adopted}")
    _finish(fig, ax, path, f"{experiment(t.test).tool_name} force (N)")


def plot_residual(d, path: Path) -> None:
    """Curve: measured minus model, before and after. Peaks: the standardised peak residuals."""
    t = d.target
    fig, ax = plt.subplots(figsize=(7.5, 3.6), dpi=110)
    if t.kind == "curve":
        held = np.where(t.parts["held_out"], t.residual(d.baseline), np.nan)
        ax.plot(t.time_s, t.residual(d.baseline), lw=0.7, label="before (fitting blocks)")
        ax.plot(t.time_s, held, lw=0.7, label="before (held-out blocks)")
        if d.winner is not None:
            ax.plot(t.time_s, t.residual(d.final_prediction), lw=0.7, label=f"after (+ {', '.join(d.added)})")
        sd = t.sd(d.baseline)
        ax.fill_between(t.time_s, -sd, sd, color="0.85", label="+- ensemble and noise SD (before)")
        _finish(fig, ax, path, "measured - model force (N)")
        return
    names = t.parts["all"]
    x = np.arange(len(names))
    ax.bar(x - 0.2, t.z(d.baseline, "all"), 0.4, label="before")  # in ensemble + measurement sd
    ax.bar(x + 0.2, t.z(d.final_prediction, "all"), 0.4, label="after")
    ax.set_xticks(x, names, fontsize=7)
    _finish(fig, ax, path, "(measured - model) / uncertainty", xlabel=None)


def plot_signatures(d, path: Path) -> None:
    """Each candidate's signature: what it changes in the model curve (fitted value minus
    baseline), drawn over the residual it has to explain."""
    n = len(d.candidates)
    cols = 2
    rows = max(1, (n + 1) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(9, 2.3 * rows), dpi=100, squeeze=False, sharex=True)
    t = d.target
    grid = np.linspace(0.0, d.baseline_curve[0][-1], 600)
    base = sample(*d.baseline_curve, grid)
    for ax, c in zip(axes.flat, d.candidates):
        if t.kind == "curve":
            ax.plot(t.time_s, t.residual(d.baseline), color="0.75", lw=0.5, label="residual before")
        ax.plot(grid, sample(*c.curve, grid) - base, lw=0.9, label=f"{c.parameter} = {c.value:.3g}")
        ax.set_title(f"{c.name} ({'accepted' if c.accepted else 'refused'}, dBIC {c.judged['delta_bic']:.0f})", fontsize=8)
        ax.legend(fontsize=6)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.supxlabel("time in the physical test (s)", fontsize=8)
    fig.supylabel("change of force (N)", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _fmt(v) -> str:
    return "n/a" if v is None or (isinstance(v, float) and not np.isfinite(v)) else f"{v:.4g}"


def markdown(s: dict) -> str:
    lines = [f"# Diagnosis of {s['case']} against {s['measured']}", "",
             f"**Verdict: {s['verdict']}.**", ""]
    lines += [f"- **Plausibility of {name}**: {flag}." for name, flag in s["plausibility"].items()]
    cb, ca = s["consistency_before"], s["consistency_after"]
    lines += [f"- the data against the model's ensemble ({s['packings']} packings) and the noise: before "
              f"{cb['rms_sd']:.3g} sd RMS ({'within' if cb['consistent'] else 'outside'} what they allow), after "
              f"{ca['rms_sd']:.3g} sd RMS ({'within' if ca['consistent'] else 'outside'})",
             f"- measured data: {s['measured_kind']}; split: {s['split']}",
             f"- noise SD: {s['noise_sd_N']:.4g} N" + (" (stated uncertainty of a peak force)" if s["measured_kind"] == "peaks" else
                                                       " (from the measured curve's second differences)"),
             f"- rule: {s['rule']}",
             f"- solver runs: {s['runs']} used, {s['fresh_runs']} run fresh, the rest served from the store", "",
             "## Error before and after", "",
             f"**Headline: {_fmt(s['headline_error_before'])} -> {_fmt(s['headline_error_after'])} {s['headline_unit']}** "
             "(the model before against the model with the effect, before any recalibration)."]
    if s["measured_kind"] == "curve":
        lines += ["", f"Pointwise: {_fmt(s['error_before'])} -> {_fmt(s['error_after'])} {s['error_unit']}.", "",
                  "The headline is the RMSE between the measured and the model's cumulative cutting work "
                  "W(x) = int_0^x F dx' over the crosshead travel, on the whole compared window. A physical effect is "
                  "fitted with new solver runs, each a new chaotic realisation of the DEM's bond-by-bond scatter: "
                  "two runs a parameter step of 0.001 apart differ pointwise by 0.09-0.28 N on the test specimen, "
                  "as much as a model without the effect, so the pointwise RMSE keeps that scatter however right "
                  "the parameter is. The work curve is what the parameter moves; its noise floor is the noise's "
                  "random walk."]
    lines += ["",
             "| feature | measured | before | after | abs. error before | abs. error after |",
             "|---|---|---|---|---|---|"]
    for r in s["features"]:
        lines.append(f"| {r['feature']} | {_fmt(r['measured'])} | {_fmt(r['before'])} | {_fmt(r['after'])} | "
                     f"{_fmt(r['abs_error_before'])} | {_fmt(r['abs_error_after'])} |")
    if s["winner"]:
        w = s["winner"]
        added = ", ".join(f"`[effects.{n}] {k} = {v:.6g}`" for n, p in s["effects"].items() for k, v in p.items())
        lines += ["", "## Added effects and recalibration", "",
                  f"{added}, refitted jointly on all the data (the first, {w['effect']}, from the fitting part alone: "
                  f"{w['value_fit_part']:.6g}); written to `diagnosed-case.toml`.", "",
                  f"Recalibration ({w['kind']} effect): {w['recalibration']}"]
    r = s["recalibration"]
    if r:
        verdict = ("**adopted**: `diagnosed-case.toml` is the recalibrated model" if r["adopted"] else
                   "not adopted: `diagnosed-case.toml` keeps the calibrated stiffnesses, " +
                   ("no factor was found" if r["stiffness_factor"] == 1.0 else
                    "because the recalibrated model fits the measured data as a whole worse"))
        lines += ["", f"Recalibrated response: {r['response']}, measured {_fmt(r['target'])} N. Best bond stiffness factor "
                      f"{r['stiffness_factor']:.4g}: {r['response']} {_fmt(r['value_before'])} -> {_fmt(r['value_after'])} N "
                      f"(abs. error {_fmt(r['abs_error_before'])} -> {_fmt(r['abs_error_after'])} N); search stopped: "
                      f"{r['stop']}. Headline error {_fmt(r['headline_error_before'])} -> "
                      f"{_fmt(r['headline_error_after'])} {s['headline_unit']}, pointwise {_fmt(r['error_after'])} "
                      f"{s['error_unit']}; {verdict}.",
                  "", "| run | stiffness factor | " + r["response"] + " |", "|---|---|---|"]
        lines += [f"| {i} | {run['stiffness_factor']:.4g} | {_fmt(run[r['response']])} |"
                  for i, run in enumerate(r["runs"])]
    lines += ["", "## Candidates, ranked by BIC, step by step", "",
              "| step | rank | effect | kind | fitted | held-out error | dBIC | n_eff | verdict |",
              "|---|---|---|---|---|---|---|---|---|"]
    for r in [r for step in s["steps"] for r in step]:
        lines.append(f"| {r['step']} | {r['rank']} | {r['effect']} | {r['kind']} | {r['parameter']} = {r['value']:.4g} | "
                     f"{r['held_out_error']:.4g} {r['error_unit']} | {r['delta_bic']:+.1f} | {r['n_eff']:.0f} | "
                     f"{'**accepted**' if r['accepted'] else 'refused'}: {r['reason']} |")
    lines += [f"| – | – | {name} | physical | not tried | – | – | – | the solver cannot run it: {why} |"
              for name, why in s["skipped"].items()]
    lines += ["", "Signatures (what each effect does to a force curve):", ""]
    lines += [f"- **{r['effect']}**: {r['signature']}" for r in s["ranking"]]
    lines += ["", "![curves](curves.png)", "", "![residual](residual.png)", "", "![signatures](signatures.png)", ""]
    lines += _cut_lines(s.get("cut_pictures"))
    return "\n".join(lines)


def _cut_lines(cut: dict | None) -> list[str]:
    if not cut:
        return []
    lines = ["## The cut, before and after", "",
             f"The model's section under the blade at its own first and largest peak (packing seed {cut['seed']}, "
             f"{cut['frames']} frames; layers by colour, broken bonds as red crosses).", ""]
    for name in ("before", "after"):
        p = cut.get(name)
        if p is None:
            continue
        if "failed" in p:
            lines += [f"- {name}: the framed run failed ({p['failed']}).", ""]
            continue
        if p.get("same_stem"):
            lines += ["- after: the effects added are measurement effects, which never reach the solver: the stem "
                      "is the same as before, only the recorded curve changes.", ""]
        lines += [f"![cut {name}]({p['path']})", ""]
    return lines


def write(d, out: Path, case_name: str, measured_source: str, pictures: dict | None = None) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    s = summary(d, case_name, measured_source)
    s["cut_pictures"] = pictures
    plot_curves(d, out / "curves.png")
    plot_residual(d, out / "residual.png")
    plot_signatures(d, out / "signatures.png")
    files = {"report": out / "report.md", "curves_png": out / "curves.png", "residual_png": out / "residual.png",
             "signatures_png": out / "signatures.png"}
    if d.diagnosed_case is not None:
        files["diagnosed_case"] = out / "diagnosed-case.toml"
        files["diagnosed_case"].write_text(d.diagnosed_case.to_toml())
    (out / "report.md").write_text(markdown(s))
    s["files"] = {k: str(v) for k, v in files.items()}
    return s
