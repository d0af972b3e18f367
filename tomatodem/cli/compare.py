"""`tomatodem compare`: the same specimen and shear test on both solvers, and the report."""

from __future__ import annotations

import math
from pathlib import Path

import click

from .. import compare as cmp
from ..case import load_case
from ..curves import plot_force_curves
from ..history import read_meta
from ..runner.store import RunStore
from ..simulate import default_store, simulate
from ._output import emit, json_option


def run_both(case, store: Path, jobs: int, progress: bool):
    """Both solvers on one specimen, in one simulate call so they run side by side."""
    outcomes = simulate([case] * len(cmp.SOLVERS), list(cmp.SOLVERS), store=store,
                        labels=[{"command": "compare"}] * len(cmp.SOLVERS), jobs=jobs, progress=progress)
    return dict(zip(cmp.SOLVERS, outcomes))


def _fmt(value) -> str:
    if isinstance(value, float) and not math.isfinite(value):
        return "–"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _plot_breaks(series: dict, path: Path) -> Path:
    """Cumulative broken bonds per type against test time, one line style per solver."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    for style, (solver, table) in zip(("-", "--"), series.items()):
        for k, name in enumerate(c for c in table.columns if c not in ("time_s",)):
            ax.plot(table["time_s"], table[name], style, color=f"C{k}", lw=1.2, label=f"{name} ({solver})")
    ax.set_xlabel("time in the physical test (s)")
    ax.set_ylabel("bonds broken")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def write_report(out: Path, case, mode: str, overrides, specimen, results, report: dict, histories: dict) -> Path:
    """report.md, features.csv, bonds_broken.csv, <solver>-history.csv, force.png, bonds.png in
    ``out``; every path inside is relative to ``out``."""
    import pandas as pd

    ref, oth = cmp.SOLVERS
    out.mkdir(parents=True, exist_ok=True)
    plot_force_curves({s: histories[s] for s in cmp.SOLVERS}, out / "force.png",
                      title=f"{case.meta.name}, {mode} mode: {len(specimen.radii)} particles, {len(specimen.bonds)} bonds")
    _plot_breaks(report["breaks_over_time"], out / "bonds.png")
    for s in cmp.SOLVERS:
        histories[s].to_csv(out / f"{s}-history.csv", index=False, float_format="%.10g")
    pd.DataFrame(report["differences"]).to_csv(out / "features.csv", index=False, float_format="%.10g")
    over_time = pd.concat([t.assign(solver=s) for s, t in report["breaks_over_time"].items()], ignore_index=True)
    over_time.to_csv(out / "bonds_broken.csv", index=False, float_format="%.10g")

    fid = case.fidelity
    lines = [f"# {case.meta.name}: LIGGGHTS against YADE, {mode} mode", "",
             f"Specimen: {len(specimen.radii)} particles, {len(specimen.bonds)} bonds "
             f"({1e3 * fid.segment_length_m:g} mm segment at {fid.preset} fidelity, speed-up {fid.speedup:g}). "
             "Both solvers ran the same specimen, rig and time step "
             f"(runs {results[ref].run_id[:12]} and {results[oth].run_id[:12]}). "
             f"Differences are {oth} minus {ref}; relative ones are of the {ref} value.", ""]
    if overrides:
        lines += ["## Matched-mode overrides", "", "| field | value | why |", "| --- | --- | --- |"]
        lines += [f"| `{f}` | {v!r} | {why} |" for f, v, why in overrides]
        lines += ["", "Still different (the case cannot set them): "
                  + "; ".join(d["aspect"] for d in cmp.MODEL_DIFFERENCES if not d["matched"]) + ".", ""]
    else:
        lines += ["Native mode: the case as given, each solver with its own model of the paper's physics.", ""]
    lines += ["![force](force.png)", "", "## Features", "",
              f"The cut peak is the largest smoothed force while the blade edge is more than one largest-particle "
              f"diameter above the anvil (travel ≤ {1e3 * report['cut_phase_end_m']:.2f} mm): the paper's first "
              "peak without the final pinch at the anvil, which is stochastic (docs/compare.md).", "",
              f"| feature | unit | {ref} | {oth} | difference | relative |", "| --- | --- | --- | --- | --- | --- |"]
    for row in report["differences"]:
        lines.append(f"| {row['feature']} | {row['unit']} | {_fmt(row[ref])} | {_fmt(row[oth])} | "
                     f"{_fmt(row['difference'])} | {_fmt(row['relative_pct'])} % |")
    whole, cut = report["rmse"]["whole_curve"], report["rmse"]["cut_phase"]
    lines += ["", "## Whole-curve RMSE", "",
              f"- whole stroke: {whole['rmse_N']:.4g} N = {whole['rmse_pct_of_reference_peak']:.1f} % of the "
              f"{ref} peak ({whole['reference_peak_N']:.4g} N; {oth}: {whole['other_peak_N']:.4g} N)",
              f"- cut phase only: {cut['rmse_N']:.4g} N = {cut['rmse_pct_of_reference_peak']:.1f} % of its {ref} peak "
              f"({cut['reference_peak_N']:.4g} N)", "",
              "## Bonds broken", "", "![bonds](bonds.png)", "",
              "| bond type | " + " | ".join(cmp.SOLVERS) + " |", "| --- | --- | --- |"]
    for name in case.bond_type_names:
        lines.append(f"| {name} | " + " | ".join(str(report["breaks"][s]["by_type"][name]) for s in cmp.SOLVERS) + " |")
    for key, label in (("logged", "all (break log)"), ("from_bonds_intact", "all (bonds_intact history)")):
        lines.append(f"| {label} | " + " | ".join(str(report["breaks"][s][key]) for s in cmp.SOLVERS) + " |")
    lines.append("| by criterion | " + " | ".join(
        ", ".join(f"{c} {n}" for c, n in report["breaks"][s]["by_criterion"].items()) or "–" for s in cmp.SOLVERS) + " |")
    lines += ["", "Over time (cumulative, per type): `bonds_broken.csv`.", "", "## Cost", "",
              "| solver | particles | steps | wall s | CPU s | wall µs per particle-step | CPU µs per particle-step |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
    for s in cmp.SOLVERS:
        c = report["cost"][s]
        lines.append(f"| {s} | {c['particles']} | {c['steps']} | {_fmt(c['wall_s'])} | {_fmt(c['cpu_s'])} | "
                     f"{_fmt(c['wall_us_per_particle_step'])} | {_fmt(c['cpu_us_per_particle_step'])} |")
    lines += ["", "Timings are the solver process's, set-up included, on a shared machine (wall time includes "
              "waiting for a core).", "", "## Model-form differences between the solvers", "",
              f"| aspect | {ref} | {oth} | removed in matched mode |", "| --- | --- | --- | --- |"]
    lines += [f"| {d['aspect']} | {d['liggghts']} | {d['yade']} | {'yes' if d['matched'] else 'no'} |"
              for d in cmp.MODEL_DIFFERENCES]
    lines += ["", "Files: `features.csv`, `bonds_broken.csv`, "
              + ", ".join(f"`{s}-history.csv`" for s in cmp.SOLVERS) + ", `force.png`, `bonds.png`.", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path


@click.command()
@click.option("--case", "case_name", required=True, help="Built-in case name or TOML file.")
@click.option("--mode", type=click.Choice(cmp.MODES), default="native", show_default=True,
              help="matched: only what both solvers express exactly; native: the case as given.")
@click.option("--store", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Run store (default: $TOMATODEM_STORE or ./runs).")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Report folder (default: ./compare-<case>-<mode>).")
@click.option("--jobs", type=click.IntRange(1, 2), default=2, show_default=True,
              help="Solver processes at a time (2: both solvers side by side).")
@click.option("--no-progress", is_flag=True)
@json_option
def compare(case_name, mode, store, out, jobs, no_progress, as_json):
    """Run the shear test of CASE on LIGGGHTS and YADE; report how the results differ."""
    case, overrides = cmp.mode_case(load_case(case_name), mode)
    store = store or default_store()
    out = out or Path(f"compare-{case.meta.name}-{mode}")
    results = run_both(case, store, jobs, not no_progress)
    specimen = results[cmp.SOLVERS[0]].specimen
    with RunStore(store) as opened:
        rows = {s: opened.get(o.run_id) for s, o in results.items()}
    histories = {s: o.history.table for s, o in results.items()}
    events = {s: o.breaks for s, o in results.items()}
    metas = {s: read_meta(o.folder) for s, o in results.items()}
    report = cmp.compare(histories, events, metas, rows, case)
    path = write_report(out, case, mode, overrides, specimen, results, report, histories)
    result = {"case": case.meta.name, "mode": mode,
              "overrides": [{"field": f, "value": v, "why": why} for f, v, why in overrides],
              "particles": len(specimen.radii), "bonds": len(specimen.bonds),
              "runs": {s: {"run_id": r.run_id, "from_store": r.from_store} for s, r in results.items()},
              "report": str(path),
              **{k: v for k, v in report.items() if k != "breaks_over_time"},
              "breaks_over_time": {s: t.to_dict(orient="list") for s, t in report["breaks_over_time"].items()},
              "model_differences": list(cmp.MODEL_DIFFERENCES)}
    ref, oth = cmp.SOLVERS
    text = [f"{case.meta.name}, {mode} mode: {len(specimen.radii)} particles, {len(specimen.bonds)} bonds",
            f"  {'feature':<28} {ref:>12} {oth:>12} {'relative':>10}"]
    text += [f"  {d['feature']:<28} {_fmt(d[ref]):>12} {_fmt(d[oth]):>12} {_fmt(d['relative_pct']):>8} %"
             for d in report["differences"]]
    text += [f"curve RMSE {report['rmse']['whole_curve']['rmse_N']:.4g} N "
             f"({report['rmse']['whole_curve']['rmse_pct_of_reference_peak']:.1f} % of the {ref} peak)",
             f"report: {path}"]
    emit(result, as_json, text="\n".join(text))
