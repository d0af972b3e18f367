"""The calibration campaign on a real solver: re-centre -> screen -> steepest ascent ->
response surface -> optimum -> validation -> report (the paper's workflow; docs/architecture.md).

Step 0, re-centring, is ours, not the paper's. The paper screens +-20 % around Table 1 because
in EDEM those values give about the measured force. In our solvers they give about 2 % of it:
the contacts then carry the load, a +-20 % bond change moves the force less than the packing's
randomness does, and the screen finds nothing (docs/examples/quick-campaign-liggghts, first
version). So the campaign first finds one common multiplier of every bond stiffness (k_n and
k_s, Table 1's ratios kept) that brings the centre's force within ``recentre_tolerance`` of the
target, and screens around that. ``recentre=False`` runs the paper's workflow as published.

Every step's design and results land in the campaign folder as CSV. Runs go through the run
store, so a campaign that is killed and started again, or run a second time, recomputes the
same designs (they are deterministic), finds their runs in the store and only runs what is
missing.
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .. import reference, stiffness
from ..case import load_case
from ..case.factors import FACTORS, factor
from ..doe.anova import analyse_screen
from ..doe.ascent import ascent_path
from ..doe.levels import bounded_to_natural, natural_column_name
from ..doe.plots import half_normal_plot
from ..errors import CaseError
from ..jsonsafe import plain
from ..rsm.fit import fit_second_order
from ..rsm.solve import solve_target
from ..simulate import simulate
from . import steps
from .steps import RESPONSE, code_name

PROBE_FRACTION = 20
# Re-centring: factors on Table 1's stiffnesses it may try, and the fraction of the target below
# which a run's force is taken to be the contacts' rather than the bonds' (no slope through it).
RECENTRE_BOUNDS = (1e-2, 1e4)
RECENTRE_TRUSTED = 0.25


@dataclass
class CampaignConfig:
    case: str = "paper-enhanced"
    traditional_case: str = "paper-traditional"
    solver: str = "liggghts"
    fidelity: str = "quick"
    target_N: float = field(default_factory=lambda: float(reference.value("test.measured_shear_force")))
    factors: list[str] = field(default_factory=lambda: list(FACTORS))
    screen_runs: int = 32
    half_range: float = 0.2
    threshold: float = 0.01
    max_factors: int = 3          # at most this many significant factors go on (the paper: three)
    ascent_points: int = 6
    centre_points: int = 3        # response-surface centre points, each packed with its own seed
    recentre: bool = True         # step 0: a common stiffness multiplier that puts the centre near the target
    recentre_tolerance: float = 0.1
    recentre_runs: int = 8        # at most this many runs in the re-centring search
    validation_seeds: int = 3     # packings the optimum is validated on; the first is the campaign's own
    confirmation_steps: int = 3   # correction runs on the real model when the optimum's run misses the target
    confirmation_tolerance: float = 0.03
    overrides: dict = field(default_factory=dict)   # dotted case fields set on every case (tests, studies)
    jobs: int | None = None
    backend: str = "local"
    scheduler: str | None = None
    allow_failed: bool = False


class Campaign:
    def __init__(self, config: CampaignConfig, store: Path, folder: Path, progress: bool = True):
        self.config = config
        self.store = Path(store)
        self.folder = Path(folder)
        self.progress = progress
        unknown = [c for c in config.factors if c.lower() not in FACTORS]
        if unknown:
            raise CaseError("factors", f"expected codes x1..x21, got {', '.join(unknown)}")
        self.codes = [c.lower() for c in config.factors]
        overrides = {"fidelity.preset": config.fidelity, **config.overrides}
        # As given (Table 1); ``centre`` and ``traditional`` are re-centred by ``recentre``.
        self.published = load_case(config.case).with_values(overrides)
        self.traditional_published = load_case(config.traditional_case).with_values(overrides)
        self.centre, self.traditional = self.published, self.traditional_published
        self.runs_done = 0   # run results used
        self.runs_ran = 0    # of those, solver processes started by this campaign

    # -- side effects -------------------------------------------------------------------

    def say(self, text: str) -> None:
        if self.progress:
            print(text, file=sys.stderr, flush=True)

    def write_csv(self, df: pd.DataFrame, name: str) -> Path:
        path = self.folder / name
        df.to_csv(path, index=False, float_format="%.10g")
        return path

    def outcomes(self, cases, labels, progress: bool | None = None) -> list:
        """Every solver answer of the campaign comes through here (the run store answers repeats)."""
        cfg = self.config
        outcomes = simulate(cases, cfg.solver, store=self.store, labels=labels, jobs=cfg.jobs,
                            backend_name=cfg.backend, scheduler=cfg.scheduler,
                            progress=self.progress if progress is None else progress, allow_failed=cfg.allow_failed)
        self.runs_done += len(outcomes)
        self.runs_ran += sum(o.run is not None and not o.from_store for o in outcomes)
        return outcomes

    def evaluate(self, cases, labels) -> list[dict | None]:
        """Features of each case's test (None for a failed run the user allowed to drop)."""
        return [o.features for o in self.outcomes(cases, labels)]

    def _responses(self, df: pd.DataFrame, feats: list[dict | None]) -> pd.DataFrame:
        df = df.copy()
        df[RESPONSE] = [f["max_force_N"] if f else np.nan for f in feats]
        df["first_peak_force_N"] = [f["first_peak_force_N"] if f else np.nan for f in feats]
        dropped = int(df[RESPONSE].isna().sum())
        if dropped:
            self.say(f"  {dropped} failed run(s) dropped from the fit (--allow-failed)")
        return df

    # -- the time it will take -------------------------------------------------------

    def planned_runs(self) -> int:
        cfg = self.config
        k = min(cfg.max_factors, len(self.codes))
        surface = 2 * k * (k - 1) + cfg.centre_points if k >= 3 else 3**k + max(cfg.centre_points - 1, 0)
        recentre = cfg.recentre_runs if cfg.recentre else 0   # at most
        models = 4 if cfg.recentre else 3                     # + the case as given (Table 1)
        return (recentre + cfg.screen_runs + cfg.ascent_points + surface + cfg.confirmation_steps + models
                + cfg.validation_seeds - 1)

    def estimate_seconds(self) -> dict:
        """Wall time of the whole campaign from a probe: the centre case over 1/PROBE_FRACTION
        of the stroke (solver cost is linear in steps), times the runs, over the parallel slots."""
        import os

        from ..runner.store import RunStore

        probe = self.centre.with_values({"test.stroke_m": self.centre.test.stroke_m / PROBE_FRACTION})
        (outcome,) = simulate([probe], self.config.solver, store=self.store, labels=[{"step": "probe"}], jobs=1,
                              progress=False)
        with RunStore(self.store) as store:
            row = store.get(outcome.run_id)
        per_run = float(row["wall_s"]) * PROBE_FRACTION
        slots = min(self.config.jobs or os.cpu_count() or 1, os.cpu_count() or 1)
        runs = self.planned_runs()
        return {"runs": runs, "per_run_s": per_run, "slots": slots, "total_s": per_run * runs / slots}

    def announce_estimate(self) -> dict:
        est = self.estimate_seconds()
        self.say(f"estimate: {est['runs']} runs of about {est['per_run_s']:.0f} s each on {est['slots']} "
                 f"slot(s): about {est['total_s'] / 60:.0f} min (runs already in the store cost nothing)"
                 + ("; re-estimated after re-centring, whose stiffer bonds may need a smaller time step"
                    if self.config.recentre and self.centre is self.published else ""))
        return est

    # -- the workflow -------------------------------------------------------------------

    def run(self) -> dict:
        self.folder.mkdir(parents=True, exist_ok=True)
        cfg = self.config
        summary = {"config": asdict(cfg), "store": str(self.store), "folder": str(self.folder)}
        summary["recentre"] = self.recentre()
        if cfg.recentre:
            summary["estimate"] = self.announce_estimate()
        summary["screen"] = self.screen()
        summary["ascent"] = self.ascent(summary["screen"]["carried"])
        summary["surface"] = self.surface(summary["ascent"])
        summary["confirmation"] = self.confirm(summary["surface"])
        summary["validation"] = self.validate(summary["confirmation"])
        summary["runs"] = self.runs_done
        summary["ran"] = self.runs_ran
        (self.folder / "campaign.json").write_text(json.dumps(plain(summary), indent=1) + "\n")
        from .report import write_report

        summary["report"] = str(write_report(self.folder, summary))
        return summary

    def recentre(self) -> dict:
        cfg = self.config
        if not cfg.recentre:
            return {"scale": 1.0, "note": "off: the screen is centred on the case as given"}
        self.say(f"[0/5] re-centre: one multiplier of every bond stiffness that gives {cfg.target_N:g} N "
                 f"(within {cfg.recentre_tolerance:.0%}, at most {cfg.recentre_runs} runs)")
        scales, responses = [], []
        scale = 1.0
        while True:
            case = self.published.with_values(stiffness.scaled_values(self.published, scale))
            (feats,) = self.evaluate([case], [{"step": "recentre", "scale": scale}])
            if feats is None or not np.isfinite(feats["max_force_N"]) or feats["max_force_N"] <= 0:
                raise CaseError("recentre", f"the run at stiffness x{scale:g} gave no force: cannot re-centre")
            scales.append(scale)
            responses.append(feats["max_force_N"])
            self.say(f"  x{scale:g}: {responses[-1]:.4g} N")
            close = abs(responses[-1] / cfg.target_N - 1) <= cfg.recentre_tolerance
            if close or len(scales) >= cfg.recentre_runs:
                break
            proposal, why = stiffness.next_scale(list(zip(scales, responses)), cfg.target_N, cfg.recentre_tolerance,
                                                 RECENTRE_BOUNDS, trusted_fraction=RECENTRE_TRUSTED)
            # Three significant figures: the case files a user reads get round numbers.
            scale = float(f"{proposal:.3g}") if proposal is not None else None
            if scale is None or scale in scales:
                self.say(f"  search stopped: {why or 'the next factor rounds to one already run'}")
                break
        best = int(np.argmin(np.abs(np.log(np.asarray(responses) / cfg.target_N))))
        scale = scales[best]
        self.centre = self.published.with_values(stiffness.scaled_values(self.published, scale))
        self.traditional = self.traditional_published.with_values(
            stiffness.scaled_values(self.traditional_published, scale))
        df = pd.DataFrame({"run": np.arange(1, len(scales) + 1), "stiffness_scale": scales, RESPONSE: responses})
        self.write_csv(df, "recentre.csv")
        (self.folder / "centre.toml").write_text(self.centre.to_toml())
        reached = abs(responses[best] / cfg.target_N - 1) <= cfg.recentre_tolerance
        note = (f"every bond stiffness x{scale:g}: {responses[best]:.4g} N at the centre"
                + ("" if reached else f" (not within {cfg.recentre_tolerance:.0%} after {len(scales)} runs)"))
        self.say(f"  {note}")
        return {"scale": scale, "scales": scales, "responses": responses, "reached": reached, "note": note}

    def screen(self) -> dict:
        cfg = self.config
        self.say(f"[1/5] screen: {len(self.codes)} factors in {cfg.screen_runs} runs at +-{cfg.half_range:.0%}")
        design, df = steps.screen_design(self.centre, self.codes, cfg.screen_runs, cfg.half_range)
        cases = [self.centre.with_values(steps.natural_values(row, self.codes)) for _, row in df.iterrows()]
        df = self._responses(df, self.evaluate(cases, [{"step": "screen", "run": int(r)} for r in df["std_order"]]))
        self.write_csv(df, "screen.csv")
        fit_df = df.dropna(subset=[RESPONSE])
        names = [code_name(c) for c in self.codes]
        analysis = analyse_screen(fit_df, RESPONSE, names, threshold=cfg.threshold)
        self.write_csv(analysis.table, "screen_anova.csv")
        half_normal_plot(names, analysis.table["effect"].to_numpy(), analysis.table["significant"].to_numpy(),
                         self.folder / "screen_half_normal.png", title="Screen: half-normal plot of effects")
        ranked = analysis.table.sort_values("p" if "p" in analysis.table else "effect")
        significant = analysis.significant
        if significant:
            carried = [n for n in ranked["term"] if n in significant][: cfg.max_factors]
            note = f"significant at p < {cfg.threshold:g}: {', '.join(significant)}"
        else:
            carried = ranked["term"].tolist()[: cfg.max_factors]
            note = (f"no factor significant at p < {cfg.threshold:g}; the {len(carried)} smallest p-values "
                    f"go on: {', '.join(carried)}")
        self.say(f"  {note}")
        return {"design": design.describe(), "aliases": design.main_effect_aliases(), "analysis": analysis.to_dict(),
                "significant": significant, "carried": carried, "note": note,
                "centre_effects": dict(zip(analysis.table["term"], analysis.table["coefficient"]))}

    def ascent(self, carried: list[str]) -> dict:
        cfg = self.config
        screen = pd.read_csv(self.folder / "screen_anova.csv")
        coefficients = dict(zip(screen["term"], screen["coefficient"]))
        coef = {n: float(coefficients[n]) for n in carried}
        centres = {n: self.centre.get(factor(n.lower()).field) for n in carried}
        # The direction that moves the response towards the target from the screen's mean.
        screen_mean = float(pd.read_csv(self.folder / "screen.csv")[RESPONSE].mean())
        descent = screen_mean > cfg.target_N
        self.say(f"[2/5] steepest {'descent' if descent else 'ascent'} on {', '.join(carried)}: "
                 f"{cfg.ascent_points} points (screen mean {screen_mean:.3g} N, target {cfg.target_N:g} N)")
        key_step = steps.ascent_step(coef, screen_mean, cfg.target_N, cfg.ascent_points, cfg.half_range)
        df = ascent_path(coef, centres, points=cfg.ascent_points, half_range=cfg.half_range, key_step=key_step,
                         descent=descent)
        codes = [n.lower() for n in carried]
        cases = [self.centre.with_values(steps.natural_values(row, codes)) for _, row in df.iterrows()]
        df = self._responses(df, self.evaluate(cases, [{"step": "ascent", "point": int(p)} for p in df["point"]]))
        self.write_csv(df, "ascent.csv")
        b = steps.bracket(df[RESPONSE].tolist(), cfg.target_N)
        lo_row, hi_row = df.iloc[b["low"]], df.iloc[b["high"]]
        bounds = {}
        for n in carried:
            col = natural_column_name(n)
            a, c = float(lo_row[col]), float(hi_row[col])
            bounds[n] = (min(a, c), max(a, c))
        note = (f"closest to {cfg.target_N:g} N: point {b['closest'] + 1} ({df[RESPONSE].iloc[b['closest']]:.3g} N); "
                f"region from points {b['low'] + 1} and {b['high'] + 1}")
        if not b["reached"]:
            note += "; the path never crossed the target, so the region is around its closest point, not a bracket"
        self.say(f"  {note}")
        return {"factors": carried, "mode": df.attrs.get("mode"), "key_step": key_step, "descent": descent, "bracket": b,
                "bounds": bounds, "note": note}

    def surface(self, ascent: dict) -> dict:
        cfg = self.config
        factors = ascent["factors"]
        low = [ascent["bounds"][n][0] for n in factors]
        high = [ascent["bounds"][n][1] for n in factors]
        df = steps.response_surface_design(factors, low, high, cfg.centre_points, seed=self.centre.meta.seed)
        kind = "Box-Behnken" if len(factors) >= 3 else f"3^{len(factors)} factorial"
        self.say(f"[3/5] {kind} on {', '.join(factors)}: {len(df)} runs, {cfg.centre_points} centre points "
                 "with their own packing seeds")
        replicate = steps.centre_replicate_index(df, factors)
        df["packing_seed"] = [self.centre.meta.seed + max(k, 0) for k in replicate]
        codes = [n.lower() for n in factors]
        cases = [self.centre.with_values({**steps.natural_values(row, codes), "meta.seed": int(row["packing_seed"])})
                 for _, row in df.iterrows()]
        df = self._responses(df, self.evaluate(cases, [{"step": "surface", "run": int(r)} for r in df["std_order"]]))
        self.write_csv(df, "surface.csv")
        fit_df = df.dropna(subset=[RESPONSE])
        model = fit_second_order(fit_df, RESPONSE, factors)
        anova = model.anova()
        self.write_csv(anova, "surface_anova.csv")
        solution = solve_target(model, cfg.target_N)
        bounds = list(zip(low, high))
        point = solution["nearest_centre"] if solution["reachable"] else np.asarray(solution["closest_point"])
        natural = bounded_to_natural(np.atleast_2d(point), bounds)[0]
        optimum = {n: float(v) for n, v in zip(factors, natural)}
        self._surface_plots(model, factors, bounds)
        self.surface_model = model
        self.say(f"[4/5] optimum for {cfg.target_N:g} N: " + ", ".join(f"{n} = {v:.4g}" for n, v in optimum.items())
                 + ("" if solution["reachable"] else " (target not reachable: closest point)"))
        return {"factors": factors, "bounds": dict(zip(factors, bounds)), "equation": model.equation(),
                "coefficients": model.coefficients, "statistics": model.statistics(),
                "lack_of_fit": model.lack_of_fit_note(), "solution": {k: v for k, v in solution.items() if k != "samples"},
                "optimum_coded": [float(x) for x in point], "optimum": optimum,
                "as_given": {n: float(self.published.get(factor(n.lower()).field)) for n in factors},
                "predicted_N": float(model.predict(point)[0])}

    def _surface_plots(self, model, factors, bounds) -> None:
        from ..doe.plots import surface_plot

        def predict(levels):
            shape = levels[factors[0]].shape
            return model.predict(np.column_stack([levels[f].ravel() for f in factors])).reshape(shape)

        for i, j in ((0, 1), (0, 2), (1, 2)):
            if j >= len(factors):
                continue
            fixed = {n: 0.0 for k, n in enumerate(factors) if k not in (i, j)}
            surface_plot(predict, (factors[i], factors[j]), fixed,
                         self.folder / f"surface_{factors[i]}_{factors[j]}.png",
                         title=f"{RESPONSE} over {factors[i]}, {factors[j]} (coded; others at 0)",
                         label=f"{RESPONSE} (N)")

    def confirm(self, surface: dict) -> dict:
        """Confirmation runs of the optimum on the campaign's own packing. The surface is fitted
        to runs on that packing plus centre points on others (pure error), so its level is a
        blend of packings; when the run at its optimum misses the target by more than
        ``confirmation_tolerance``, further runs correct the level on the real model (at most
        ``confirmation_steps``), as RSM practice does with a failed confirmation run: Newton
        steps along the surface's gradient until the runs bracket the target, then regula falsi
        between the closest two (``steps.bracketing_step``)."""
        cfg = self.config
        factors, bounds = surface["factors"], [tuple(surface["bounds"][n]) for n in surface["factors"]]
        codes = [n.lower() for n in factors]
        point = np.asarray(surface["optimum_coded"], float)
        lowest = steps.coded_floor([self.centre.get(factor(c).field) for c in codes], bounds)
        rows = []
        while True:
            natural = bounded_to_natural(np.atleast_2d(point), bounds)[0]
            values = {n: float(v) for n, v in zip(factors, natural)}
            case = self.centre.with_values({factor(c).field: values[n] for c, n in zip(codes, factors)})
            (feats,) = self.evaluate([case], [{"step": "confirmation", "run": len(rows)}])
            response = feats["max_force_N"] if feats else float("nan")
            rows.append({"run": len(rows), **{n: float(x) for n, x in zip(factors, point)},
                         **{natural_column_name(n): values[n] for n in factors}, RESPONSE: response})
            error = steps.relative_error(response, cfg.target_N) if np.isfinite(response) else float("inf")
            self.say(f"  confirmation run {len(rows) - 1}: {response:.4g} N ({100 * error:.2f} % from the target)")
            if error <= cfg.confirmation_tolerance or len(rows) > cfg.confirmation_steps or not np.isfinite(response):
                break
            tried = [[r[n] for n in factors] for r in rows]
            point = steps.bracketing_step(tried, [r[RESPONSE] for r in rows], cfg.target_N)
            if point is None:
                grad = self.surface_model.gradient(tried[-1])[0]
                point = steps.confirmation_step(tried[-1], grad, response, cfg.target_N, lowest)
        df = pd.DataFrame(rows)
        self.write_csv(df, "confirmation.csv")
        best = int(np.nanargmin(np.abs(df[RESPONSE].to_numpy(float) - cfg.target_N)))
        chosen = df.iloc[best]
        return {"runs": df.to_dict(orient="records"), "chosen": best,
                "optimum": {n: float(chosen[natural_column_name(n)]) for n in factors},
                "optimum_coded": [float(chosen[n]) for n in factors]}

    def validate(self, confirmation: dict) -> dict:
        cfg = self.config
        self.say("[5/5] validation: optimum, centre (pre-optimised) and traditional models")
        optimised = self.centre.with_values({factor(n.lower()).field: v for n, v in confirmation["optimum"].items()})
        (self.folder / "optimised.toml").write_text(optimised.to_toml())
        models = {"optimised": optimised, "pre_optimised": self.centre, "traditional": self.traditional}
        if cfg.recentre:
            models["table1"] = self.published
        seed = optimised.meta.seed
        replicas = [optimised.with_values({"meta.seed": seed + k}) for k in range(1, cfg.validation_seeds)]
        outcomes = self.outcomes(list(models.values()) + replicas,
                                 [{"step": "validation", "model": m} for m in models]
                                 + [{"step": "validation", "model": "optimised", "seed": r.meta.seed} for r in replicas])
        feats = [o.features for o in outcomes]
        by_model = dict(zip(models, feats))
        seeds = pd.DataFrame({"packing_seed": [seed] + [r.meta.seed for r in replicas],
                              RESPONSE: [f["max_force_N"] if f else np.nan
                                         for f in [by_model["optimised"]] + feats[len(models):]]})
        self.write_csv(seeds, "validation_seeds.csv")
        peaks = reference.table("peaks")
        physical = peaks[peaks["model"] == "physical"].set_index("peak")
        measured = {"first_force_N": float(physical.loc["first", "force_N"]),
                    "first_time_s": float(physical.loc["first", "time_s"]),
                    "second_force_N": float(physical.loc["second", "force_N"]),
                    "second_time_s": float(physical.loc["second", "time_s"])}
        table = steps.validation_table({m: f or {} for m, f in by_model.items()}, measured)
        self.write_csv(table, "validation.csv")
        self._validation_curves(dict(zip(models, outcomes)))
        best = by_model["optimised"]["max_force_N"] if by_model["optimised"] else float("nan")
        error = 100 * steps.relative_error(best, cfg.target_N)
        self.say(f"  optimised model: {best:.4g} N against {cfg.target_N:g} N ({error:.2f} %)")
        spread = seeds[RESPONSE].dropna()
        across = {"mean_N": float(spread.mean()), "sd_N": float(spread.std(ddof=1)) if spread.size > 1 else float("nan"),
                  "n": int(spread.size)}
        across["mean_error_pct"] = 100 * steps.relative_error(across["mean_N"], cfg.target_N)
        if spread.size > 1:
            self.say(f"  over {spread.size} packings: {across['mean_N']:.4g} +- {across['sd_N']:.2g} N "
                     f"({across['mean_error_pct']:.1f} % from the target)")
        return {"measured": measured, "features": by_model, "optimised_force_N": best,
                "optimised_error_pct": error, "table": table.to_dict(orient="records"), "across_packings": across}

    def _validation_curves(self, outcomes: dict) -> None:
        from ..curves import plot_force_curves

        curves = {name: o.history.table for name, o in outcomes.items() if o.ok}
        peaks = reference.table("peaks")
        phys = peaks[peaks["model"] == "physical"]
        plot_force_curves(curves, self.folder / "validation_curves.png", title="Validation: force against time",
                          peaks={"measured peaks (Fig. 9)": list(zip(phys["time_s"], phys["force_N"]))})

