"""The calibration campaign on a real solver: re-centre -> screen -> steepest ascent ->
response surface -> optimum -> validation -> report (the paper's workflow; docs/architecture.md).

Step 0, re-centring, is ours, not the paper's. The paper screens +-20 % around Table 1 because
in EDEM those values give about the measured force. In our solvers they give about 2 % of it:
the contacts then carry the load, a +-20 % bond change moves the force less than the packing's
randomness does, and the screen finds nothing (docs/examples/quick-campaign-liggghts, first
version). So the campaign first finds one common multiplier of every bond stiffness (k_n and
k_s, Table 1's ratios kept) that brings the centre's force within ``recentre_tolerance`` of the
target, and screens around that. ``recentre=False`` runs the paper's workflow as published.

Ensembles (issue 19). Every design point is run on ``packings`` packings, seeds s0 .. s0 + N - 1
(s0 the case's meta.seed), the same seeds at every point: common random numbers, so an effect
is a difference within each packing and the packing's own offset cancels from it. A point's
response is the ensemble mean, reported as mean +- sd (n); the packings' spread is the pure
error, (N - 1) x points degrees of freedom, of the screen's ANOVA, the surface's ANOVA and its
lack of fit (``ensemble``). The optimum is validated on ``validation_packings`` seeds the
campaign never ran, optionally on a longer segment (``validation_segment_length_m``).

Targets (``targets``): the paper's single number (``max-force``) or the whole measured test (a
peaks or curve CSV: first and second peak, force and time). The objective is the least-squares
sum of standardised residuals (``ensemble`` says why, not a desirability). Every Fig. 9 number is
measured at every run; the screen tests each one's effects, the path follows the objective's
gradient, the surface is fitted per target and the optimum minimises the objective over it.

Every step's design and results land in the campaign folder as CSV (``<step>.csv`` the ensemble
means, ``<step>_packings.csv`` every packing). Runs go through the run store, so a campaign that is
killed and started again, or run a second time, recomputes the same designs (they are
deterministic), finds their runs in the store and only runs what is missing.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from .. import reference, stiffness
from ..case import load_case
from ..case.factors import ALL_FACTORS, EXTRA_FACTORS, FACTORS, factor, with_factor_values
from ..doe.anova import analyse_screen
from ..doe.levels import natural_column_name
from ..doe.plots import half_normal_plot
from ..errors import CaseError
from ..jsonsafe import plain
from ..rsm.fit import fit_second_order
from ..rsm.solve import least_squares_optimum
from ..simulate import ensemble as on_packings
from ..simulate import simulate
from . import ensemble, steps
from .lock import campaign_lock
from .steps import code_name
from .targets import FEATURES, FIG9, load_targets

PROBE_FRACTION = 20
# Frames of the optimum's cut pictures: about one per 0.1 s of the quick test, so the nearest
# frame to a peak is at most 0.05 s from it (with 5, the first-peak picture snaps to t = 0).
CUT_FRAMES = 60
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
    targets: str = FIG9   # the Fig. 9 peaks; "max-force" (the paper's number) or a peaks / curve CSV (campaign.targets)
    factors: list[str] = field(default_factory=lambda: list(FACTORS) + list(EXTRA_FACTORS))
    packings: int = 3             # packings (seeds) per design point, the same at every point
    validation_packings: int = 5  # held-out seeds after every seed the campaign ran
    validation_segment_length_m: float | None = None   # validation segment (quick fidelity); None: the campaign's
    baseline: str | None = None   # folder of a finished `--targets max-force` campaign: the baseline row of validation
    screen_runs: int = 32
    half_range: float = 0.2
    threshold: float = 0.01
    max_factors: int = 3          # at most this many significant factors go on (the paper: three)
    ascent_points: int = 6
    centre_points: int = 3        # surface centre points; with one packing each is packed with its own seed, with more one (the packings replicate)
    recentre: bool = True         # step 0: a common stiffness multiplier that puts the centre near the target
    recentre_tolerance: float = 0.1
    recentre_runs: int = 8        # at most this many runs in the re-centring search
    confirmation_steps: int = 3   # correction runs on the real model when the optimum's run misses the target
    confirmation_tolerance: float = 0.03
    overrides: dict = field(default_factory=dict)   # dotted case fields set on every case (tests, studies)
    jobs: int | None = None
    backend: str = "local"
    scheduler: str | None = None
    slots: int | None = None      # runs at a time on a batch cluster (its workers, maybe still queued); None: counted
    allow_failed: bool = False


def _check_config(cfg: CampaignConfig) -> None:
    """Refuse a config a campaign cannot honour, naming the field and its range."""
    for name, lo in (("packings", 1), ("validation_packings", 1), ("screen_runs", 4), ("ascent_points", 2),
                     ("centre_points", 1), ("max_factors", 1)):
        value = getattr(cfg, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < lo:
            raise CaseError(name, f"expected an integer >= {lo}, got {value!r}")
    length = cfg.validation_segment_length_m
    if length is not None and not (isinstance(length, (int, float)) and 0 < length <= 1.0):
        raise CaseError("validation_segment_length_m", f"expected a length in (0, 1] m, got {length!r}")


def _baseline_features(folder: str) -> dict:
    """The held-out validation of a finished campaign (its ``campaign.json``), per Fig. 9 number."""
    path = Path(folder) / "campaign.json"
    try:
        features = json.loads(path.read_text())["validation"]["features"]
    except (OSError, ValueError, KeyError, TypeError):
        raise CaseError("baseline", f"expected the folder of a finished ensemble campaign (with campaign.json "
                                    f"holding validation.features), got {str(folder)!r}") from None
    if not isinstance(features, dict) or any(not isinstance(features.get(k), dict) for k in FEATURES):
        raise CaseError("baseline", f"{path.name} has no validation features for {', '.join(FEATURES)}")
    return {k: {"mean": _number(features[k].get("mean")), "n": features[k].get("n")} for k in FEATURES}


def _number(value) -> float:
    return float(value) if isinstance(value, (int, float)) else float("nan")


class Campaign:
    def __init__(self, config: CampaignConfig, store: Path, folder: Path, progress: bool = True):
        _check_config(config)
        self.config = config
        self.store = Path(store)
        self.folder = Path(folder)
        self.progress = progress
        unknown = [c for c in config.factors if c.lower() not in ALL_FACTORS]
        if unknown:
            raise CaseError("factors", f"expected codes x1..x{len(ALL_FACTORS)}, got {', '.join(unknown)}")
        self.codes = [c.lower() for c in config.factors]
        overrides = {"fidelity.preset": config.fidelity, **config.overrides}
        # As given (Table 1); ``centre`` and ``traditional`` are re-centred by ``recentre``. The
        # extra factors (x22..) start in the middle of their ranges: that is the screen's centre.
        self.published = load_case(config.case).with_values(overrides)
        self.start = with_factor_values(self.published, steps.extra_mids(self.codes))
        self.traditional_published = load_case(config.traditional_case).with_values(overrides)
        self.centre, self.traditional = self.start, self.traditional_published
        self.targets = load_targets(config.targets, self.published.test.speed_m_s)
        if config.targets == "max-force":
            self.targets = [replace(self.targets[0], measured=float(config.target_N))]
        by_feature = {t.feature: t for t in self.targets}
        # Re-centring matches the largest force: the targets' own, else the paper's.
        self.recentre_N = by_feature["max_force_N"].measured if "max_force_N" in by_feature else config.target_N
        base = self.published.meta.seed
        # Common random numbers: these seeds at every design point. The held-out seeds follow
        # every seed a campaign runs (a one-packing campaign packs its centre points with base + k).
        self.seeds = [base + k for k in range(config.packings)]
        first_held_out = base + (config.packings if config.packings > 1 else config.centre_points)
        self.validation_seeds = [first_held_out + k for k in range(config.validation_packings)]
        self.baseline = _baseline_features(config.baseline) if config.baseline else None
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

    def evaluate(self, cases, labels, seeds=None, curves: bool = False):
        """Features of each case's test on every packing seed of ``seeds`` (meta.seed; None: the
        case's own): per case a list with one features dict per seed (None for a failed run the
        user allowed to drop). With ``curves``, also per case the force-history tables."""
        runs = []
        for case, label in zip(cases, labels):
            if seeds is None:
                runs.append((case, label))
            else:
                runs += [(packed, {**label, "seed": int(s)}) for packed, s in zip(on_packings(case, seeds), seeds)]
        outcomes = self.outcomes([c for c, _ in runs], [lab for _, lab in runs])
        n = 1 if seeds is None else len(seeds)
        feats = [o.features for o in outcomes]
        grouped = [feats[i * n:(i + 1) * n] for i in range(len(cases))]
        if not curves:
            return grouped
        tables = [o.history.table if o.ok else None for o in outcomes]
        return grouped, [tables[i * n:(i + 1) * n] for i in range(len(cases))]

    def _run_points(self, df: pd.DataFrame, cases, labels, name: str, own_seeds: bool = False):
        """Run each design row on the campaign's packings (``own_seeds``: on its case's own seed
        only): (means, packings). ``means`` has per Fig. 9 number its ensemble mean, ``<name>_sd``
        and ``<name>_n``, and the objective; ``packings`` one row per design row and packing.
        Written as ``<name>.csv`` and ``<name>_packings.csv``."""
        feats = self.evaluate(cases, labels, None if own_seeds else self.seeds)
        long_rows, means = [], df.copy().reset_index(drop=True)
        dropped = 0
        for i, per_seed in enumerate(feats):
            for s, f in zip([cases[i].meta.seed] if own_seeds else self.seeds, per_seed):
                dropped += f is None
                long_rows.append({**df.iloc[i].to_dict(), "packing_seed": s,
                                  **{k: (f[k] if f else np.nan) for k in FEATURES}})
        long = pd.DataFrame(long_rows)
        for k in FEATURES:
            stats_ = [ensemble.summary([f[k] if f else np.nan for f in per_seed]) for per_seed in feats]
            means[k] = [s["mean"] for s in stats_]
            means[f"{k}_sd"] = [s["sd"] for s in stats_]
            means[f"{k}_n"] = [s["n"] for s in stats_]
        means["objective"] = [self.point_objective(row) for _, row in means.iterrows()]
        if dropped:
            self.say(f"  {dropped} failed run(s) dropped from the fit (--allow-failed)")
        self.write_csv(means, f"{name}.csv")
        self.write_csv(long, f"{name}_packings.csv")
        return means, long

    def point_objective(self, row) -> float:
        """J of one design point: its ensemble means against the targets, each residual in the
        target's uncertainty and the mean's standard error combined."""
        t = self.targets
        return ensemble.objective([row[x.feature] for x in t], [x.measured for x in t], [x.u for x in t],
                                  [ensemble.standard_error(row[f"{x.feature}_sd"], int(row[f"{x.feature}_n"]))
                                   for x in t])

    def sigmas(self, targets, pure_ms: dict[str, float]) -> np.ndarray:
        """Per target the s of a fitted mean: its uncertainty and sqrt(MS(pure error) / N)."""
        n = self.config.packings
        return np.array([ensemble.combined_uncertainty(
            t.u, math.sqrt(pure_ms[t.feature] / n) if np.isfinite(pure_ms.get(t.feature, np.nan)) else 0.0)
            for t in targets])

    # -- the time it will take -------------------------------------------------------

    def planned_points(self) -> int:
        """Design points of the campaign (each run on ``packings`` seeds)."""
        cfg = self.config
        k = min(cfg.max_factors, len(self.codes))
        centres = cfg.centre_points if cfg.packings == 1 else 1
        surface = 2 * k * (k - 1) + centres if k >= 3 else 3**k + max(centres - 1, 0)
        recentre = cfg.recentre_runs if cfg.recentre else 0   # at most
        confirmation = 1 + (cfg.confirmation_steps if len(self.targets) == 1 else 0)
        return recentre + cfg.screen_runs + cfg.ascent_points + surface + confirmation

    def validation_length_ratio(self) -> float:
        """Cost of a validation run over a campaign run: the particles, so the segment length."""
        length = self.config.validation_segment_length_m
        return 1.0 if length is None else length / self.centre.fidelity.segment_length_m

    def planned_validation_runs(self) -> int:
        """The optimum on every held-out seed, and the other models on the first."""
        # + 1: the optimum once more with frames, for the cut pictures
        return self.config.validation_packings + (3 if self.config.recentre else 2) + 1

    def parallel_slots(self) -> int:
        """Runs at a time: a batch cluster's planned workers, a scheduler's workers now, or this
        machine's cores (more local jobs than cores run no faster)."""
        import os

        if self.config.slots:
            return self.config.slots
        if self.config.scheduler:
            from ..runner.dask_backend import worker_threads

            return max(1, worker_threads(self.config.scheduler))
        return min(self.config.jobs or os.cpu_count() or 1, os.cpu_count() or 1)

    def estimate_seconds(self) -> dict:
        """Wall time of the whole campaign from a probe: the centre case over 1/PROBE_FRACTION
        of the stroke (solver cost is linear in steps), times the runs (design points x packings,
        then the validation runs at their length), over the parallel slots."""
        from ..runner.store import RunStore

        probe = self.centre.with_values({"test.stroke_m": self.centre.test.stroke_m / PROBE_FRACTION})
        (outcome,) = simulate([probe], self.config.solver, store=self.store, labels=[{"step": "probe"}], jobs=1,
                              progress=False)
        with RunStore(self.store) as store:
            row = store.get(outcome.run_id)
        per_run = float(row["wall_s"]) * PROBE_FRACTION
        slots = self.parallel_slots()
        runs = self.planned_points() * self.config.packings
        validation = self.planned_validation_runs()
        ratio = self.validation_length_ratio()
        campaign_s, validation_s = per_run * runs / slots, per_run * ratio * validation / slots
        return {"runs": runs, "packings": self.config.packings, "per_run_s": per_run, "slots": slots,
                "validation_runs": validation, "validation_per_run_s": per_run * ratio,
                "campaign_s": campaign_s, "validation_s": validation_s, "total_s": campaign_s + validation_s}

    def announce_estimate(self) -> dict:
        est = self.estimate_seconds()
        self.say(f"estimate: {est['runs']} runs ({est['runs'] // est['packings']} design points x {est['packings']} "
                 f"packings, at most) of about {est['per_run_s']:.0f} s each on {est['slots']} slot(s): about "
                 f"{est['campaign_s'] / 60:.0f} min; validation {est['validation_runs']} runs of about "
                 f"{est['validation_per_run_s']:.0f} s: about {est['validation_s'] / 60:.0f} min more "
                 "(runs already in the store cost nothing)"
                 + ("; re-estimated after re-centring, whose stiffer bonds may need a smaller time step"
                    if self.config.recentre and self.centre is self.start else ""))
        return est

    # -- the workflow -------------------------------------------------------------------

    def run(self) -> dict:
        self.folder.mkdir(parents=True, exist_ok=True)
        with campaign_lock(self.folder):
            return self._run()

    def _run(self) -> dict:
        cfg = self.config
        summary = {"config": asdict(cfg), "store": str(self.store), "folder": str(self.folder),
                   "targets": [asdict(t) for t in self.targets], "seeds": self.seeds,
                   "validation_seeds": self.validation_seeds}
        summary["recentre"] = self.recentre()
        if cfg.recentre:
            summary["estimate"] = self.announce_estimate()
        summary["screen"] = self.screen()
        summary["ascent"] = self.ascent(summary["screen"])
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
        target = self.recentre_N
        if not cfg.recentre:
            return {"scale": 1.0, "note": "off: the screen is centred on the case as given"}
        self.say(f"[0/5] re-centre: one multiplier of every bond stiffness that gives {target:g} N "
                 f"(ensemble mean of {cfg.packings}; within {cfg.recentre_tolerance:.0%}, at most {cfg.recentre_runs} steps)")
        scales, responses, sds = [], [], []
        scale = 1.0
        while True:
            case = self.start.with_values(stiffness.scaled_values(self.start, scale))
            (feats,) = self.evaluate([case], [{"step": "recentre", "scale": scale}], self.seeds)
            s = ensemble.summary([f["max_force_N"] if f else np.nan for f in feats])
            if not s["n"] or not s["mean"] > 0:
                raise CaseError("recentre", f"the runs at stiffness x{scale:g} gave no force: cannot re-centre")
            scales.append(scale)
            responses.append(s["mean"])
            sds.append(s["sd"])
            self.say(f"  x{scale:g}: {s['mean']:.4g} +- {s['sd']:.2g} N ({s['n']})")
            close = abs(responses[-1] / target - 1) <= cfg.recentre_tolerance
            if close or len(scales) >= cfg.recentre_runs:
                break
            proposal, why = stiffness.next_scale(list(zip(scales, responses)), target, cfg.recentre_tolerance,
                                                 RECENTRE_BOUNDS, trusted_fraction=RECENTRE_TRUSTED)
            # Three significant figures: the case files a user reads get round numbers.
            scale = float(f"{proposal:.3g}") if proposal is not None else None
            if scale is None or scale in scales:
                self.say(f"  search stopped: {why or 'the next factor rounds to one already run'}")
                break
        best = int(np.argmin(np.abs(np.log(np.asarray(responses) / target))))
        scale = scales[best]
        self.centre = self.start.with_values(stiffness.scaled_values(self.start, scale))
        self.traditional = self.traditional_published.with_values(
            stiffness.scaled_values(self.traditional_published, scale))
        df = pd.DataFrame({"run": np.arange(1, len(scales) + 1), "stiffness_scale": scales, "max_force_N": responses,
                           "max_force_N_sd": sds, "packings": cfg.packings})
        self.write_csv(df, "recentre.csv")
        (self.folder / "centre.toml").write_text(self.centre.to_toml())
        reached = abs(responses[best] / target - 1) <= cfg.recentre_tolerance
        note = (f"every bond stiffness x{scale:g}: {responses[best]:.4g} N at the centre (mean of {cfg.packings})"
                + ("" if reached else f" (not within {cfg.recentre_tolerance:.0%} after {len(scales)} steps)"))
        self.say(f"  {note}")
        return {"scale": scale, "scales": scales, "responses": responses, "reached": reached, "note": note}

    def _case_at(self, row, codes, extra: dict | None = None):
        return with_factor_values(self.centre, {**steps.natural_values(row, codes), **(extra or {})})

    def screen(self) -> dict:
        cfg = self.config
        n = cfg.packings
        self.say(f"[1/5] screen: {len(self.codes)} factors in {cfg.screen_runs} points x {n} packings "
                 f"(x1..x21 at +-{cfg.half_range:.0%}, x22.. over their own ranges)")
        design, df = steps.screen_design(self.centre, self.codes, cfg.screen_runs, cfg.half_range)
        cases = [self._case_at(row, self.codes) for _, row in df.iterrows()]
        means, long = self._run_points(df, cases, [{"step": "screen", "run": int(r)} for r in df["std_order"]],
                                       "screen")
        names = [code_name(c) for c in self.codes]
        analyses, effects, pure_ms = {}, [], {}
        for feat in FEATURES:
            fit_df = long.dropna(subset=[feat])
            pe = ensemble.pure_error([g[feat] for _, g in fit_df.groupby("std_order")])
            try:
                analysis = analyse_screen(fit_df, feat, names, threshold=cfg.threshold, error=pe if pe[1] else None)
            except CaseError as exc:
                self.say(f"  {feat}: no screen analysis ({exc.message})")
                continue
            analyses[feat] = analysis
            self.write_csv(analysis.table, f"screen_anova_{feat}.csv")
            if pe[1]:
                pure_ms[feat], se = pe[0] / pe[1], ensemble.effect_standard_error(pe[0] / pe[1], cfg.screen_runs, n)
            elif analysis.lenth:
                pure_ms[feat], se = float("nan"), analysis.lenth["pse"]
            else:
                ms = analysis.residual["mean_sq"]
                pure_ms[feat], se = float("nan"), ensemble.effect_standard_error(ms, cfg.screen_runs, 1)
            for _, r in analysis.table.iterrows():
                effects.append({"factor": r["term"], "label": factor(r["term"].lower()).label, "response": feat,
                                "effect": r["effect"], "se": se, "p": r["p"], "significant": bool(r["significant"])})
        effects = pd.DataFrame(effects)
        self.write_csv(effects, "main_effects.csv")
        targeted = [t for t in self.targets if t.feature in analyses]
        if not targeted:
            raise CaseError("screen", "no target's response could be analysed (too many failed runs)")
        self.targets_fitted = targeted
        for t in targeted:
            table = analyses[t.feature].table
            half_normal_plot(names, table["effect"].to_numpy(), table["significant"].to_numpy(),
                             self.folder / f"screen_half_normal_{t.feature}.png",
                             title=f"Screen: half-normal plot of effects on {t.feature}")
        m0 = np.array([float(means[t.feature].mean()) for t in targeted])
        sigma = self.sigmas(targeted, pure_ms)
        slopes = np.array([analyses[t.feature].table["coefficient"].to_numpy(float) for t in targeted])
        grad = ensemble.objective_gradient(m0, [t.measured for t in targeted], sigma, slopes)
        order = [names[j] for j in np.argsort(-np.abs(grad))]
        significant = sorted({n_ for t in targeted for n_ in analyses[t.feature].significant}, key=order.index)
        if significant:
            carried = significant[: cfg.max_factors]
            note = (f"significant at p < {cfg.threshold:g} on a target: {', '.join(significant)}; the "
                    f"{len(carried)} with the steepest objective go on: {', '.join(carried)}")
        else:
            carried = order[: cfg.max_factors]
            note = (f"no factor significant at p < {cfg.threshold:g} on any target; the {len(carried)} with the "
                    f"steepest objective go on: {', '.join(carried)}")
        self.say(f"  {note}")
        return {"design": design.describe(), "aliases": design.main_effect_aliases(),
                "scales": steps.scales_note(self.codes),
                "analysis": {f: a.to_dict() for f, a in analyses.items()},
                "pure_error_ms": pure_ms, "pure_error_df": (n - 1) * cfg.screen_runs,
                "significant": significant, "carried": carried, "note": note,
                "objective_gradient": dict(zip(names, grad.tolist())),
                "centre_means": dict(zip([t.feature for t in targeted], m0.tolist())), "sigma": sigma.tolist(),
                "slopes": {t.feature: dict(zip(names, s.tolist())) for t, s in zip(targeted, slopes)}}

    def ascent(self, screen: dict) -> dict:
        cfg = self.config
        carried = screen["carried"]
        targeted = self.targets_fitted
        slopes = np.array([[screen["slopes"][t.feature][c] for c in carried] for t in targeted])
        m0 = np.array([screen["centre_means"][t.feature] for t in targeted])
        sigma = np.asarray(screen["sigma"], float)
        measured = [t.measured for t in targeted]
        down = -ensemble.objective_gradient(m0, measured, sigma, slopes)
        if not np.any(down != 0):
            raise CaseError("ascent", "the objective's gradient on the carried factors is zero: no direction to move in")
        direction = down / np.abs(down).max()
        s_star = ensemble.path_minimum(m0, measured, sigma, slopes @ direction)
        codes = [c.lower() for c in carried]
        paper = [factor(c).low is None for c in codes]
        step = steps.path_step(s_star, direction, paper, cfg.ascent_points, cfg.half_range)
        self.say(f"[2/5] steepest descent of the objective on {', '.join(carried)}: {cfg.ascent_points} points, "
                 f"key step {step:.3g} coded units (screen objective {ensemble.objective(m0, measured, sigma, 0 * sigma):.3g})")
        scales = [steps.factor_scale(self.centre, c, cfg.half_range) for c in codes]
        rows, held = [], []
        for i in range(cfg.ascent_points):
            coded = i * step * direction
            wanted = {factor(c).field: steps.natural_level(self.centre, c, x, cfg.half_range)
                      for c, x in zip(codes, coded)}
            natural = steps.clamp_to_valid(wanted, codes)
            held += steps.held_at_bound(wanted, natural, codes, point=i + 1)
            row = {"point": i + 1}
            for c in codes:
                row[code_name(c)] = steps.coded_level(self.centre, c, natural[factor(c).field], cfg.half_range)
            for c in codes:
                row[natural_column_name(code_name(c))] = natural[factor(c).field]
            rows.append(row)
        df = pd.DataFrame(rows)
        cases = [self._case_at(row, codes) for _, row in df.iterrows()]
        df, _ = self._run_points(df, cases, [{"step": "ascent", "point": int(p)} for p in df["point"]], "ascent")
        b = steps.bracket(df["objective"].tolist())
        bounds = steps.region_bounds(df, b, carried, {code_name(c): unit for c, (_, unit) in zip(codes, scales)})
        note = (f"least objective: point {b['closest'] + 1} (J = {df['objective'].iloc[b['closest']]:.3g}); "
                f"region from points {b['low'] + 1} and {b['high'] + 1}")
        if not b["reached"]:
            note += "; the path's least objective is at its end, so the region is around it, not a bracket"
        note += steps.held_note(held)
        self.say(f"  {note}")
        return {"factors": carried, "direction": dict(zip(carried, direction.tolist())), "key_step": step,
                "bracket": b, "bounds": bounds, "held_at_bound": held, "note": note}

    def surface(self, ascent: dict) -> dict:
        cfg = self.config
        factors = ascent["factors"]
        low = [ascent["bounds"][n][0] for n in factors]
        high = [ascent["bounds"][n][1] for n in factors]
        flat = [n for n, lo, hi in zip(factors, low, high) if not hi > lo]
        if flat:
            raise CaseError("surface", f"the path did not move {', '.join(flat)}: no region to fit a surface in")
        ensemble_replicates = cfg.packings > 1
        centres = 1 if ensemble_replicates else cfg.centre_points
        df = steps.response_surface_design(factors, low, high, centres, seed=self.centre.meta.seed)
        kind = "Box-Behnken" if len(factors) >= 3 else f"3^{len(factors)} factorial"
        codes = [n.lower() for n in factors]
        if ensemble_replicates:
            self.say(f"[3/5] {kind} on {', '.join(factors)}: {len(df)} points x {cfg.packings} packings "
                     "(the packings are the replicates)")
            cases = [self._case_at(row, codes) for _, row in df.iterrows()]
            means, long = self._run_points(df, cases, [{"step": "surface", "run": int(r)} for r in df["std_order"]],
                                           "surface")
        else:
            self.say(f"[3/5] {kind} on {', '.join(factors)}: {len(df)} runs, {centres} centre points with their own "
                     "packing seeds")
            replicate = steps.centre_replicate_index(df, factors)
            df["packing_seed"] = [self.centre.meta.seed + max(k, 0) for k in replicate]
            cases = [self._case_at(row, codes, {"meta.seed": int(row["packing_seed"])}) for _, row in df.iterrows()]
            means, long = self._run_points(df, cases, [{"step": "surface", "run": int(r)} for r in df["std_order"]],
                                           "surface", own_seeds=True)
        models, anovas, pure, fitted, flat = {}, [], {}, [], []
        for t in self.targets_fitted:
            fit_df = long.dropna(subset=[t.feature])
            y = fit_df[t.feature].to_numpy(float)
            # A number the same at every run of the region (a time on the history's sampling grid can be)
            # does not depend on the factors there: it cannot steer the optimum, and has no surface.
            if y.size == 0 or np.ptp(y) == 0:
                flat.append(t.feature)
                continue
            model = fit_second_order(fit_df, t.feature, factors)
            models[t.feature] = model
            fitted.append(t)
            anova = model.anova(error="pure_error")
            anova.insert(0, "response", t.feature)
            anovas.append(anova)
            st = model.statistics()
            pure[t.feature] = st["pure_error_ss"] / st["pure_error_df"] if st["pure_error_df"] else float("nan")
        if not fitted:
            raise CaseError("surface", f"no target varies over the surface region ({', '.join(flat)} the same at every "
                                       "run): widen the factors' ranges or screen others")
        if flat:
            self.say(f"  {', '.join(flat)}: the same at every surface run; left out of the optimum (it does not "
                     "depend on the factors in this region)")
        self.write_csv(pd.concat(anovas, ignore_index=True), "surface_anova.csv")
        sigma = self.sigmas(fitted, pure)
        solution = least_squares_optimum(list(models.values()), [t.measured for t in fitted], sigma)
        point = solution["point"]
        bounds = list(zip(low, high))
        natural = steps.between_bounds(codes, point, bounds)[0]
        optimum = {n: float(v) for n, v in zip(factors, natural)}
        self.surface_models = models
        self.surface_sigma = sigma
        for feature, model in models.items():
            self._surface_plots(model, factors, bounds, feature)
        self.say(f"[4/5] optimum (least objective over the region, J = {solution['objective']:.3g}): "
                 + ", ".join(f"{n} = {v:.4g}" for n, v in optimum.items()))
        return {"factors": factors, "bounds": dict(zip(factors, bounds)),
                "equations": {f: m.equation() for f, m in models.items()},
                "coefficients": {f: m.coefficients for f, m in models.items()},
                "statistics": {f: m.statistics() for f, m in models.items()},
                "lack_of_fit": {f: m.lack_of_fit_note() for f, m in models.items()}, "constant": flat,
                "solution": {k: v for k, v in solution.items() if k != "point"},
                "optimum_coded": [float(x) for x in point], "optimum": optimum,
                "as_given": {n: self._as_given(n) for n in factors},
                "predicted": dict(zip(models, solution["predicted"]))}

    def _as_given(self, name: str) -> float:
        """A factor's value in the case as given; an effect the case does not have is off (0)."""
        try:
            return float(self.published.get(factor(name.lower()).field))
        except CaseError:
            return 0.0

    def _surface_plots(self, model, factors, bounds, response: str) -> None:
        from ..doe.plots import surface_plot

        def predict(levels):
            shape = levels[factors[0]].shape
            return model.predict(np.column_stack([levels[f].ravel() for f in factors])).reshape(shape)

        for i, j in ((0, 1), (0, 2), (1, 2)):
            if j >= len(factors):
                continue
            fixed = {n: 0.0 for k, n in enumerate(factors) if k not in (i, j)}
            surface_plot(predict, (factors[i], factors[j]), fixed,
                         self.folder / f"surface_{response}_{factors[i]}_{factors[j]}.png",
                         title=f"{response} over {factors[i]}, {factors[j]} (coded; others at 0)", label=response)

    def confirm(self, surface: dict) -> dict:
        """The surface's optimum on the campaign's packings (ensemble mean). With one target, when
        the mean misses it by more than ``confirmation_tolerance``, further points correct the level
        on the real model (at most ``confirmation_steps``), as RSM practice does with a failed
        confirmation run: Newton steps along the surface's gradient until the points bracket the
        target, then regula falsi between the closest two (``steps.bracketing_step``). With several
        targets the optimum is a least-squares compromise, not a level to hit: one point."""
        cfg = self.config
        factors, bounds = surface["factors"], [tuple(surface["bounds"][n]) for n in surface["factors"]]
        codes = [n.lower() for n in factors]
        point = np.asarray(surface["optimum_coded"], float)
        lowest = steps.coded_floor([self.centre.get(factor(c).field) for c in codes], bounds)
        single = len(self.targets_fitted) == 1
        target = self.targets_fitted[0]
        rows, packings, held = [], [], []
        while True:
            natural = steps.between_bounds(codes, point, bounds)[0]
            wanted = {factor(c).field: float(v) for c, v in zip(codes, natural)}
            values = steps.clamp_to_valid(wanted, codes)
            if values != wanted:   # the point actually run, so the next step starts from it
                held += steps.held_at_bound(wanted, values, codes, run=len(rows))
                point = steps.within_bounds(codes, [values[factor(c).field] for c in codes], bounds)
            row = {"run": len(rows), **{n: float(x) for n, x in zip(factors, point)},
                   **{natural_column_name(n): values[factor(c).field] for c, n in zip(codes, factors)}}
            means, long = self._run_points(pd.DataFrame([row]), [with_factor_values(self.centre, values)],
                                           [{"step": "confirmation", "run": len(rows)}], "confirmation")
            rows.append(means.iloc[0].to_dict())
            packings.append(long)
            response = rows[-1][target.feature]
            self.say(f"  confirmation point {len(rows) - 1}: objective {rows[-1]['objective']:.3g}; "
                     + ", ".join(f"{t.feature} {rows[-1][t.feature]:.4g} +- {rows[-1][t.feature + '_sd']:.2g}"
                                 for t in self.targets_fitted))
            if not single or not np.isfinite(response):
                break
            error = steps.relative_error(response, target.measured)
            if error <= cfg.confirmation_tolerance or len(rows) > cfg.confirmation_steps:
                break
            tried = [[r[n] for n in factors] for r in rows]
            point = steps.bracketing_step(tried, [r[target.feature] for r in rows], target.measured)
            if point is None:
                grad = self.surface_models[target.feature].gradient(tried[-1])[0]
                point = steps.confirmation_step(tried[-1], grad, response, target.measured, lowest)
        df = pd.DataFrame(rows)
        self.write_csv(df, "confirmation.csv")
        self.write_csv(pd.concat(packings, ignore_index=True), "confirmation_packings.csv")
        best = int(np.nanargmin(df["objective"].to_numpy(float)))
        chosen, fallback = df.iloc[best], None
        if not single:
            fallback = self._best_measured_point(factors, float(chosen["objective"]))
            if fallback is not None:
                chosen = fallback["row"]
                self.say(f"  the surface's optimum failed its confirmation (objective {df['objective'].iloc[best]:.3g}); "
                         f"the best point run, {fallback['step']} point {fallback['index']} (objective "
                         f"{fallback['objective']:.3g}), is the optimum")
        return {"runs": df.to_dict(orient="records"), "chosen": best, "held_at_bound": held,
                "optimum": {n: float(chosen[natural_column_name(n)]) for n in factors},
                "optimum_coded": [float(chosen[n]) for n in factors],
                "fallback": None if fallback is None else {k: v for k, v in fallback.items() if k != "row"}}

    def _best_measured_point(self, factors, confirmed: float) -> dict | None:
        """The ascent or surface point with the lowest measured objective, if it beats the
        confirmed one. Every point ran on the same packings, so their ensemble means compare
        directly; a quadratic surface over a region where the stem changes regime (a contact
        radius factor near 1 drops the force tenfold) can put its optimum where the model is
        far worse than at points already run, and the measured point is then the honest answer."""
        best = None
        for step in ("ascent", "surface"):
            path = self.folder / f"{step}.csv"
            if not path.exists():
                continue
            table = pd.read_csv(path)
            if not all(n in table and natural_column_name(n) in table for n in factors):
                continue
            k = int(np.nanargmin(table["objective"].to_numpy(float)))
            value = float(table["objective"].iloc[k])
            if value < confirmed and (best is None or value < best["objective"]):
                best = {"step": step, "index": k + 1, "objective": value, "row": table.iloc[k]}
        return best

    def _validation_length(self, case):
        length = self.config.validation_segment_length_m
        return case if length is None else case.with_values({"fidelity.segment_length_m": float(length)})

    def validate(self, confirmation: dict) -> dict:
        """The optimum on held-out packings (seeds the campaign never ran), optionally on a longer
        segment; the other models, as context, on the first held-out packing."""
        cfg = self.config
        seeds = self.validation_seeds
        self.say(f"[5/5] validation on {len(seeds)} held-out packings (seeds {seeds[0]}..{seeds[-1]})"
                 + (f", {cfg.validation_segment_length_m * 1e3:g} mm segment" if cfg.validation_segment_length_m else ""))
        codes = [n.lower() for n in confirmation["optimum"]]
        optimised = with_factor_values(self.centre, {factor(c).field: v for c, v in zip(codes, confirmation["optimum"].values())})
        fb = confirmation.get("fallback")
        chosen = f"{fb['step']} point {fb['index']}" if fb else "the surface's optimum"
        optimised = optimised.with_values(steps.optimised_meta(
            self.published.meta.name, cfg.targets, self.targets, cfg.packings, cfg.solver, cfg.fidelity, chosen))
        (self.folder / "optimised.toml").write_text(optimised.to_toml())
        others = {"pre_optimised": self.centre, "traditional": self.traditional}
        if cfg.recentre:
            others["table1"] = self.published
        (opt_feats,), (opt_tables,) = self.evaluate([self._validation_length(optimised)],
                                                    [{"step": "validation", "model": "optimised"}], seeds, curves=True)
        other_feats, other_tables = self.evaluate([self._validation_length(c) for c in others.values()],
                                                  [{"step": "validation", "model": m} for m in others], seeds[:1],
                                                  curves=True)
        peaks = reference.table("peaks")
        physical = peaks[peaks["model"] == "physical"].set_index("peak")
        measured = {"first_peak_force_N": float(physical.loc["first", "force_N"]),
                    "first_peak_time_s": float(physical.loc["first", "time_s"]),
                    "max_force_N": float(physical.loc["second", "force_N"]),
                    "max_force_time_s": float(physical.loc["second", "time_s"])}
        measured.update({t.feature: t.measured for t in self.targets})
        features = steps.validation_features({k: [f[k] if f else np.nan for f in opt_feats] for k in FEATURES},
                                             measured)
        pd.DataFrame([{"packing_seed": s, **{k: (f[k] if f else np.nan) for k in FEATURES}}
                      for s, f in zip(seeds, opt_feats)]).to_csv(self.folder / "validation_packings.csv", index=False,
                                                                  float_format="%.10g")
        table = self._validation_table(features, dict(zip(others, [f[0] for f in other_feats])), peaks, measured,
                                       self.baseline)
        self.write_csv(table, "validation.csv")
        self._validation_curves(opt_tables, dict(zip(others, [t[0] for t in other_tables])), peaks)
        for k, v in features.items():
            self.say(f"  {k}: {v['mean']:.4g} +- {v['sd']:.2g} ({v['n']}) against {v['measured']:g} "
                     f"({v['error_pct']:.1f} %)")
        models = {m: f[0] for m, f in zip(others, other_feats)}
        return {"measured": measured, "seeds": seeds, "segment_length_m": cfg.validation_segment_length_m,
                "features": features, "models": models, "objective": self._objective_of(features),
                "table": table.to_dict(orient="records"),
                "cut": self._cut_pictures(self._validation_length(optimised), seeds[0])}

    def _cut_pictures(self, case, seed: int) -> dict | None:
        """The optimum's section under the blade at its own first and largest peak, on the first
        held-out packing. Frames change the deck, so this is one more run (stored like any other:
        a rerun draws the same picture from the store without a solver)."""
        from ..cut_pictures import cut_pictures

        framed = on_packings(case.with_values({"output.frames": CUT_FRAMES}), [seed])[0]
        (outcome,) = self.outcomes([framed], [{"step": "validation", "model": "optimised", "frames": CUT_FRAMES}])
        if not outcome.ok:
            self.say(f"  cut pictures: the framed run failed ({outcome.reason})")
            return None
        f = outcome.features
        info = cut_pictures(outcome, [f["first_peak_time_s"], f["max_force_time_s"]], self.folder / "cut_optimum.png",
                            titles=[f"first peak, {f['first_peak_time_s']:.2f} s",
                                    f"largest force, {f['max_force_time_s']:.2f} s"])
        return {"seed": seed, "frames": CUT_FRAMES, "path": Path(info["path"]).name, "pictures": info["pictures"]}

    def _objective_of(self, features: dict) -> float:
        t = self.targets
        return ensemble.objective([features[x.feature]["mean"] for x in t], [x.measured for x in t], [x.u for x in t],
                                  [ensemble.standard_error(features[x.feature]["sd"], features[x.feature]["n"]) for x in t])

    @staticmethod
    def _validation_table(features: dict, others: dict, peaks: pd.DataFrame, measured: dict,
                          baseline: dict | None = None) -> pd.DataFrame:
        """Fig. 9's numbers: measured, the paper's models, ours (the optimum as mean +- sd over the
        held-out packings; the other models on one packing; a max-force campaign's optimum as the
        baseline when given), each with its error (%)."""
        rows = [{"model": "measured (Fig. 9)", "source": "paper", "n": np.nan, **{k: measured[k] for k in FEATURES}}]
        pairs = {"first": ("first_peak_force_N", "first_peak_time_s"), "second": ("max_force_N", "max_force_time_s")}
        for model in ("traditional", "pre_optimised", "optimised"):
            sub = peaks[peaks["model"] == model].set_index("peak")
            row = {"model": model, "source": "paper", "n": np.nan}
            for peak, (force, time) in pairs.items():
                row[force], row[time] = float(sub.loc[peak, "force_N"]), float(sub.loc[peak, "time_s"])
            rows.append(row)
        rows.append({"model": "optimised", "source": "ours", "n": features["max_force_N"]["n"],
                     **{k: features[k]["mean"] for k in FEATURES}, **{f"{k}_sd": features[k]["sd"] for k in FEATURES}})
        if baseline:
            rows.append({"model": "max-force campaign (baseline)", "source": "ours", "n": baseline["max_force_N"]["n"],
                         **{k: baseline[k]["mean"] for k in FEATURES}})
        for model, f in others.items():
            rows.append({"model": model, "source": "ours", "n": 1 if f else 0,
                         **{k: (f[k] if f else np.nan) for k in FEATURES}})
        df = pd.DataFrame(rows)
        for k in FEATURES:
            df[f"{k}_error_pct"] = 100 * (df[k] - measured[k]).abs() / abs(measured[k])
        return df

    def _validation_curves(self, optimised_tables, other_tables: dict, peaks: pd.DataFrame) -> None:
        from ..curves import plot_force_band

        tables = [t for t in optimised_tables if t is not None]
        # Where every held-out curve has samples: the band's n is then the ensemble's size throughout.
        start = max(float(t["time_s"].iloc[0]) for t in tables)
        end = min(float(t["time_s"].iloc[-1]) for t in tables)
        grid = np.linspace(start, end, 400)
        band = ensemble.band([(t["time_s"].to_numpy(), t["force_N"].to_numpy()) for t in tables], grid)
        pd.DataFrame({"time_s": band["time_s"], "force_mean_N": band["mean"], "force_sd_N": band["sd"],
                      "n": band["n"]}).to_csv(self.folder / "validation_band.csv", index=False, float_format="%.6g")
        markers = {}
        for model in peaks["model"].unique():
            sub = peaks[peaks["model"] == model]
            label = "measured peaks (Fig. 9)" if model == "physical" else f"paper {model} peaks"
            markers[label] = list(zip(sub["time_s"], sub["force_N"]))
        plot_force_band(band, self.folder / "validation_curves.png",
                        label=f"optimised: mean +- sd over {len(tables)} held-out packings",
                        curves={m: t for m, t in other_tables.items() if t is not None},
                        peaks=markers, title="Validation: force against time")
