"""The diagnosis (docs/diagnosis.md): residual -> candidate effects fitted -> compared on held-out data
and by an information criterion -> the winner added, the residual diagnosed again -> the accepted
effects refitted jointly -> error before and after, or "unexplained".

The model is an ensemble of ``packings`` (cases differing only in ``meta.seed``): every model, the
baseline and each candidate value, is run on all of them, and the data are compared with the
ensemble's mean through the ensemble's spread and the measurement noise together (targets.py).

Fitting, per kind of effect:
- measurement effects transform the one baseline curve, so their parameter is fitted by a dense
  1-D search and a bounded polish (``stats.grid_then_refine``), no solver run;
- physical effects need the solver: a few runs on a fixed grid over the effect's search range
  (the same grid for any measured data, so repeats and other data sets are served from the run
  store), the parabola through the best grid point and its neighbours, and one run at its vertex.
  Their loss is the mean square of the running integral of the residual (the impulse), because
  a new run is a new chaotic realisation of the DEM's bond-by-bond scatter: only the curve's
  low-frequency content moves smoothly with a physical parameter.

Every candidate is fitted on the fitting part of the data and judged on the held-out part, by
the Gaussian deviance of the data about the ensemble (a misfit another packing would also show
is inside the spread, so no evidence). A candidate is accepted when (1) BIC, with the
standardised residual's samples counted as n_eff = n (1 - rho) / (1 + rho) from its lag-1
autocorrelation, falls by more than 6 and (2) its held-out deviance falls by more than twice the
chance scatter of that error. The accepted candidate with the lowest BIC is added and the
residual diagnosed again, up to ``MAX_EFFECTS``. The verdict: the effects added, if the data
then lie within the model; "no effect needed" if they did from the start; "unexplained" if a
misfit remains that no candidate removes (its size, place and shape reported). A physical
effect is then recalibrated: the bond stiffnesses refitted so the model meets the calibrated
response again (recalibrate.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..effects import EFFECTS_CATALOG, MEASUREMENT, measured_curve, physical_only, with_effects
from ..errors import CaseError
from ..experiments import experiment, tool
from ..features import smoothing_window
from ..simulate import PackingCache, deck_request, ensemble, simulate
from . import stats
from .measured import check_window
from .recalibrate import RESPONSES, Recalibration, recalibrate
from .targets import CurveTarget, PeaksTarget, Prediction

# Runs per physical effect before the vertex run. A DEM curve depends chaotically on its
# parameters in detail (neighbouring grid values differ by 0.13-0.3 N RMS on the 3 mm test
# specimen, measured here), so the parabola needs enough points to see the trend through that
# scatter: 5-point grids missed by up to 30 %, 7-point grids by under 10 % (measured here).
GRID_POINTS = 7
# Packings of the ensemble (docs/diagnosis.md, "Choosing N": measured on the small calibrated-regime case).
PACKINGS = 8
# Effects added one after another at most; beyond, the residual is reported as unexplained.
MAX_EFFECTS = 3
# Rounds of the joint refit of the accepted measurement effects (coordinate descent).
JOINT_ROUNDS = 3


def packings(case, n: int) -> list:
    """``n`` cases differing only in the packing seed: the case's own seed and the next n - 1."""
    return ensemble(case, range(case.meta.seed, case.meta.seed + n))


class Simulator:
    """Curves of cases in one test on one solver through the run store (the diagnosis' only side
    effect), on the test's recorded axis: time from where its recorder reads zero (the blade's
    start; a bending nose's contact)."""

    def __init__(self, store, solver: str = "liggghts", jobs: int | None = None, progress: bool = False,
                 test: str = "blade_shear"):
        self.store, self.solver, self.jobs, self.progress = store, solver, jobs, progress
        self.test = experiment(test).name
        self.requested: set = set()   # distinct run ids asked for, from the store or fresh
        self.ran: set = set()         # of which the solver ran (a set: a batch may ask for one run twice)

    @property
    def fresh(self) -> int:
        return len(self.ran)

    def refusal(self, case) -> str | None:
        """Why the solver cannot run ``case`` (e.g. YADE has no viscous bond damping), or None."""
        case = physical_only(case)
        try:
            deck_request(case, self.solver, PackingCache(self.store).specimen(case), test=self.test)
        except CaseError as exc:
            return str(exc)
        return None

    def curves(self, cases: list) -> list[tuple[np.ndarray, np.ndarray] | str]:
        """The simulated (time_s, force_N) of each case, before any measurement effect; for a
        run that failed, the runner's reason instead (a candidate's value can be beyond what
        the solver survives: damped bonds at the re-centred stiffness lose atoms), or the case
        rules' if they refuse it once its physical effects are applied (a blunt blade's fillet
        too short an arc for LIGGGHTS)."""
        if not cases:
            return []
        # Measurement effects never reach a solver: a case with one is the same run as without.
        outcomes = simulate([physical_only(c) for c in cases], self.solver, store=self.store, test=self.test,
                            labels=[{"command": "diagnose"}] * len(cases), jobs=self.jobs,
                            progress=self.progress, allow_failed=True)
        out = []
        kind = experiment(self.test)
        for case, o in zip(cases, outcomes):
            if o.run is not None:
                self.requested.add(o.run_id)
                if not o.from_store:
                    self.ran.add(o.run_id)
            if not o.ok:
                out.append(o.reason or "failed")
                continue
            t = o.history.table
            zero_s = kind.recorder_zero_m(case) / tool(case, self.test).speed_m_s
            out.append((t["time_s"].to_numpy(float) - zero_s, t["force_N"].to_numpy(float)))
        return out


@dataclass
class Candidate:
    name: str
    kind: str
    parameter: str
    value: float                  # fitted on the fitting part
    curve: tuple                  # (time_s, force_N) as recorded, at ``value``, of the first packing
    prediction: Prediction        # the ensemble's, on the target's axis or its features
    judged: dict = field(default_factory=dict)
    accepted: bool = False
    reason: str = ""
    tried: list = field(default_factory=list)   # physical: [(value, fit loss, all loss)] of its runs
    step: int = 1                 # the diagnosis step (1 = against the case as given)
    value_all: float | None = None  # an accepted one's, refitted on all the data


@dataclass
class Diagnosis:
    target: object
    baseline_curve: tuple
    baseline: Prediction
    candidates: list              # of the first step, ranked, best (lowest delta BIC) first
    winner: Candidate | None      # the first effect added
    final_value: float | None     # the winner's parameter after the joint refit on all the data
    final_curve: tuple
    final_prediction: Prediction
    diagnosed_case: object | None  # the case to use next: with the effects (recalibrated if adopted)
    runs: int                     # distinct solver runs the diagnosis used
    fresh_runs: int               # of which the solver ran (the rest came from the store)
    skipped: dict = field(default_factory=dict)   # candidate -> why the solver cannot run it
    recalibration: Recalibration | None = None    # a physical effect's stiffness recalibration
    verdict: str = "no effect needed"             # "effects", "no effect needed" or "unexplained"
    added: dict = field(default_factory=dict)     # {effect: {parameter: value}} after the joint refit
    steps: list = field(default_factory=list)     # per step: its ranked candidates
    consistency_before: dict = field(default_factory=dict)
    consistency_after: dict = field(default_factory=dict)
    plausibility: dict = field(default_factory=dict)   # effect -> the flag of a value outside its typical range
    packings: int = 1


# BIC differences below this are a tie: the report says so instead of ranking on round-off.
BIC_TIE = 0.1


def make_target(measured, case, window_end_s: float, force_sd_N: float, time_sd_s: float, blocks: int = 10,
                model_window: int | None = None, test: str = "blade_shear"):
    speed = tool(case, test).speed_m_s
    if measured.kind == "curve":
        return CurveTarget(measured, window_end_s, speed, blocks, test)
    return PeaksTarget(measured, speed, force_sd_N, time_sd_s, model_window)


def _effect_case(case, effect, value):
    return with_effects(case, {effect.name: {effect.fit: float(value)}})


def _vertex_value(effect, values, losses) -> float:
    to, back = (np.log, np.exp) if effect.log_search else (lambda v: v, lambda v: v)
    return float(back(stats.quadratic_vertex(to(np.asarray(values, float)), np.asarray(losses, float))))


class _Fitter:
    """Fits candidates of one diagnosis step: the measured target, the step's model (the case with
    the effects added so far) on every packing, the physical runs so far."""

    def __init__(self, sim, case, declared: dict, target, bare: list, recalibrate_on: str, n: int):
        self.sim, self.case, self.target, self.bare = sim, case, target, bare
        self.recalibrate_on = recalibrate_on   # the feature a recalibration restores
        self.declared = declared               # measurement effects of the step's model
        self.n = n
        self.speed = tool(case, sim.test).speed_m_s
        self.points: dict = {}    # physical effect -> {value: (curve, prediction)}
        self.failed: dict = {}    # physical effect -> [(value, why its run failed)]

    def record(self, t, f, extra: dict | None = None):
        """What the recorder sees of a simulated curve, with the model's measurement effects."""
        return measured_curve(t, f, {**self.declared, **(extra or {})}, self.speed)

    def run(self, cases: list) -> list:
        """Each case's ensemble: (first packing's recorded curve, prediction), or why a run failed."""
        results = self.sim.curves([c for case in cases for c in packings(case, self.n)])
        out = []
        for k in range(len(cases)):
            group = results[k * self.n:(k + 1) * self.n]
            why = next((r for r in group if isinstance(r, str)), None)
            if why is not None:
                out.append(why)
                continue
            curves = [self.record(*r) for r in group]
            out.append((curves[0], self.target.ensemble(curves)))
        return out

    def add_runs(self, pairs: list) -> None:
        """Run (effect, value) pairs (in parallel) into ``points``; a failed run goes to ``failed``."""
        pairs = [(e, v) for e, v in pairs if v not in self.points.setdefault(e.name, {})]
        for (e, v), result in zip(pairs, self.run([_effect_case(self.case, e, v) for e, v in pairs])):
            if isinstance(result, str):
                self.failed.setdefault(e.name, []).append((v, result))
                continue
            self.points[e.name][v] = result

    def measurement(self, extra: dict):
        """(first packing's curve, prediction) of the step's model with measurement effects ``extra``."""
        curves = [self.record(*b, extra) for b in self.bare]
        return curves[0], self.target.ensemble(curves)

    def fit_measurement(self, e, part: str, others: dict | None = None) -> float:
        others = others or {}
        return stats.grid_then_refine(
            lambda v: self.target.loss(self.measurement({**others, e.name: {e.fit: v}})[1], part),
            *e.search, e.log_search)

    def fit_physical(self, effects, part: str) -> dict:
        """One more run per effect, at the parabola vertex of its ``part`` losses; the best value
        run so far for each effect."""
        vertices = []
        for e in effects:
            values = sorted(self.points[e.name])
            vertices.append((e, _vertex_value(e, values, [self.loss(e, v, part) for v in values])))
        self.add_runs(vertices)
        return {e.name: min(self.points[e.name], key=lambda v: self.loss(e, v, part)) for e in effects}

    def evaluate(self, case) -> tuple:
        """(recorded curve, prediction, value of the recalibrated response) of one more model; a
        failed run has no response (NaN), which ends the recalibration's search."""
        (result,) = self.run([case])
        if isinstance(result, str):
            return None, None, float("nan")
        curve, prediction = result
        return curve, prediction, self.response(prediction)

    def response(self, prediction) -> float:
        return float(self.target.features(prediction)[self.recalibrate_on])

    def loss(self, e, value, part):
        """A physical candidate's fitting loss: on the impulse, not pointwise (targets.py)."""
        return self.target.impulse_loss(self.points[e.name][value][1], part)


def diagnose(case, measured, sim: Simulator, candidates: list[str] | None = None, force_sd_N: float = 1.0,
             time_sd_s: float = 0.1, blocks: int = 10, grid_points: int = GRID_POINTS,
             recalibrate_on: str = RESPONSES[0], n_packings: int = PACKINGS, max_effects: int = MAX_EFFECTS) -> Diagnosis:
    """``recalibrate_on``: the response the case was calibrated to (the campaign's is the largest
    force, ``max_force_N``), restored after a physical effect is added. ``n_packings``: the
    ensemble's size; ``max_effects``: how many effects are added one after another at most."""
    if recalibrate_on not in RESPONSES:
        raise CaseError("recalibrate-on", f"expected one of {', '.join(RESPONSES)}, got {recalibrate_on!r}")
    if not 1 <= n_packings <= 64:
        raise CaseError("packings", f"expected an integer in [1, 64], got {n_packings!r}")
    check_window(measured, case, sim.test)   # before any solver run
    declared = case.effects.to_dict()
    kinds = [n for n in EFFECTS_CATALOG if EFFECTS_CATALOG[n].applies_to(sim.test)]
    unknown = [n for n in (candidates or []) if n not in kinds]
    if unknown:
        raise CaseError("candidates", f"expected effects of the {experiment(sim.test).description} among "
                                      f"{', '.join(kinds)}, got {', '.join(unknown)}")
    effects = [EFFECTS_CATALOG[n] for n in (candidates or kinds) if n not in declared]
    # A physical candidate the solver cannot run (at the far end of its search) is left out, with the reason.
    skipped = {}
    for e in effects:
        if e.kind != MEASUREMENT:
            why = sim.refusal(_effect_case(case, e, e.search[1]))
            if why:
                skipped[e.name] = why
    effects = [e for e in effects if e.name not in skipped]

    state = _State(sim, case, declared, measured, force_sd_N, time_sd_s, blocks, recalibrate_on, n_packings)
    baseline_curve, baseline = state.model()
    before = state.target.consistency(baseline)
    steps, added, accepted = [], {}, []
    while len(accepted) < max_effects:
        remaining = [e for e in effects if e.name not in added and e.name not in skipped]
        if not remaining:
            break
        ranked = state.step(remaining, grid_points, skipped, len(steps) + 1)
        steps.append(ranked)
        winner = next((c for c in ranked if c.accepted), None)
        if winner is None:
            break
        accepted.append(winner)
        added[winner.name] = {winner.parameter: winner.value_all}
        state.add(winner)

    final_curve, final_prediction, diagnosed, recalibration = baseline_curve, baseline, None, None
    if accepted:
        added = state.refit_jointly(added)
        diagnosed = with_effects(case, added)
        final_curve, final_prediction = state.model_of(added)
        if any(EFFECTS_CATALOG[n].kind != MEASUREMENT for n in added):
            # A physical effect changed forces: the bond stiffnesses, calibrated without it, are
            # refitted so the model with it meets the calibrated response again (kept if the data
            # as a whole are fitted no worse).
            fitter = state.fitter
            recalibration = recalibrate(diagnosed, recalibrate_on, state.target.measured_features[recalibrate_on],
                                        (final_curve, final_prediction, fitter.response(final_prediction)),
                                        fitter.evaluate, state.target.headline_error)
            if recalibration.adopted:
                diagnosed = recalibration.case
    after = state.target.consistency(final_prediction)
    verdict = ("effects" if accepted and after["consistent"] else
               "no effect needed" if not accepted and after["consistent"] else "unexplained")
    plausibility = {}
    for name, params in added.items():
        e = EFFECTS_CATALOG[name]
        flag = e.typical.flag(f"{name} {e.fit}", params[e.fit]) if e.typical else None
        if flag:
            plausibility[name] = flag
    first = steps[0] if steps else []
    winner = accepted[0] if accepted else None
    return Diagnosis(state.target, baseline_curve, baseline, first, winner,
                     added[winner.name][winner.parameter] if winner else None, final_curve, final_prediction,
                     diagnosed, len(sim.requested), sim.fresh, skipped, recalibration, verdict, added, steps,
                     before, after, plausibility, n_packings)


class _State:
    """The diagnosis between steps: the case with the physical effects added so far, the recorder's
    measurement effects, the target (made once, from the baseline's window)."""

    def __init__(self, sim, case, declared, measured, force_sd_N, time_sd_s, blocks, recalibrate_on, n):
        self.sim, self.case0, self.n = sim, case, n
        self.case, self.declared = case, dict(declared)
        self.recalibrate_on = recalibrate_on
        bare = sim.curves(packings(case, n))
        why = next((b for b in bare if isinstance(b, str)), None)
        if why is not None:
            raise CaseError("case", f"the model's own run failed: {why}")
        speed = tool(case, sim.test).speed_m_s
        recorded = [measured_curve(*b, declared, speed) for b in bare]
        self.target = make_target(measured, case, min(r[0][-1] for r in recorded), force_sd_N, time_sd_s, blocks,
                                  model_window=smoothing_window(bare[0][0] * speed), test=sim.test)
        self.fitter = _Fitter(sim, case, self.declared, self.target, bare, recalibrate_on, n)

    def model(self):
        return self.fitter.measurement({})

    def add(self, c: Candidate) -> None:
        """The step's model becomes the model with ``c`` added."""
        if c.kind == MEASUREMENT:
            self.declared[c.name] = {c.parameter: c.value_all}
            self.fitter = _Fitter(self.sim, self.case, self.declared, self.target, self.fitter.bare,
                                  self.recalibrate_on, self.n)
            return
        self.case = with_effects(self.case, {c.name: {c.parameter: c.value_all}})
        bare = self.sim.curves(packings(physical_only(self.case), self.n))
        self.fitter = _Fitter(self.sim, self.case, self.declared, self.target, bare, self.recalibrate_on, self.n)

    def model_of(self, added: dict):
        """(first packing's curve, prediction) of the case with effects ``added`` (over the case's own)."""
        physical = {n: p for n, p in added.items() if EFFECTS_CATALOG[n].kind != MEASUREMENT}
        measurement = {n: p for n, p in added.items() if EFFECTS_CATALOG[n].kind == MEASUREMENT}
        case = with_effects(self.case0, physical) if physical else self.case0
        # the recorder of this model, for any later run of it (the recalibration's)
        self.fitter = _Fitter(self.sim, case, {**self.case0.effects.to_dict(), **measurement}, self.target,
                              self.sim.curves(packings(physical_only(case), self.n)), self.recalibrate_on, self.n)
        return self.fitter.measurement({})

    def refit_jointly(self, added: dict) -> dict:
        """The accepted effects refitted on all the data together: the measurement effects by
        coordinate descent on the model with the physical ones (whose values, fitted with their
        runs step by step, are kept: a joint physical refit would need a grid of runs per pair)."""
        physical = {n: p for n, p in added.items() if EFFECTS_CATALOG[n].kind != MEASUREMENT}
        measurement = {n: dict(p) for n, p in added.items() if EFFECTS_CATALOG[n].kind == MEASUREMENT}
        if measurement:
            self.model_of(physical)   # the recorder without the measurement effects, which are refitted
            for _ in range(JOINT_ROUNDS):
                for name in measurement:
                    e = EFFECTS_CATALOG[name]
                    others = {n: p for n, p in measurement.items() if n != name}
                    measurement[name] = {e.fit: self.fitter.fit_measurement(e, "all", others)}
        return {n: (measurement.get(n) or physical[n]) for n in added}

    def step(self, effects, grid_points: int, skipped: dict, number: int) -> list:
        """Every candidate fitted on top of the step's model and judged against it, ranked."""
        fitter = self.fitter
        _, baseline = fitter.measurement({})
        measurement = [e for e in effects if e.kind == MEASUREMENT]
        physical = [e for e in effects if e.kind != MEASUREMENT]
        fitter.add_runs([(e, float(v)) for e in physical for v in stats.search_grid(*e.search, grid_points, e.log_search)])
        # A candidate whose grid the solver did not survive is left out, with the reason: part of a
        # grid cannot place a parabola's vertex honestly.
        for e in physical:
            if e.name in fitter.failed:
                values = ", ".join(f"{v:.3g}" for v, _ in fitter.failed[e.name])
                skipped[e.name] = (f"{len(fitter.failed[e.name])} of its {grid_points} runs failed or were refused "
                                   f"({e.fit} = {values}): {fitter.failed[e.name][0][1]}")
        physical = [e for e in physical if e.name not in skipped]
        found = []
        for e in measurement:
            value = fitter.fit_measurement(e, "fit")
            curve, prediction = fitter.measurement({e.name: {e.fit: value}})
            found.append(Candidate(e.name, e.kind, e.fit, value, curve, prediction, step=number))
        best = fitter.fit_physical(physical, "fit")
        for e in physical:
            curve, prediction = fitter.points[e.name][best[e.name]]
            found.append(Candidate(e.name, e.kind, e.fit, best[e.name], curve, prediction, step=number,
                                   tried=[(v, fitter.loss(e, v, "fit"), fitter.loss(e, v, "all"))
                                          for v in sorted(fitter.points[e.name])]))
        for c in found:
            c.judged = self.target.judge(baseline, c.prediction, k=1)
            c.accepted, c.reason = _verdict(c.judged)
        found.sort(key=lambda c: c.judged["delta_bic"])
        winner = next((c for c in found if c.accepted), None)
        for c in found:
            if c.accepted and c is not winner:
                if c.judged["delta_bic"] - winner.judged["delta_bic"] < BIC_TIE:
                    # Measured: a model with one peak fitted on the first measured peak's time is moved
                    # there by compliance and by an offset alike, so both predict the same peaks.
                    c.reason += (f"; ties with {winner.name} on BIC (the data do not tell them apart), "
                                 f"{winner.name} is taken as the one listed first")
                else:
                    c.reason += f"; but {winner.name} explains the data better (lower BIC)"
        if winner is not None and winner.kind == MEASUREMENT:
            # the step's value from all the data (the joint refit at the end refines it again)
            winner.value_all = fitter.fit_measurement(EFFECTS_CATALOG[winner.name], "all")
        elif winner is not None:
            winner.value_all = fitter.fit_physical([EFFECTS_CATALOG[winner.name]], "all")[winner.name]
        return found


def _verdict(j: dict) -> tuple[bool, str]:
    bic_ok = j["delta_bic"] < stats.DELTA_BIC_STRONG
    gain_ok = j["held_out_gain"] > j["noise_threshold"]
    if bic_ok and gain_ok:
        return True, (f"BIC falls by {-j['delta_bic']:.1f} (> {-stats.DELTA_BIC_STRONG:g}) and the held-out error "
                      f"falls by {j['held_out_gain']:.3g} {j['gain_unit']} (> noise {j['noise_threshold']:.3g})")
    why = []
    if not bic_ok:
        why.append(f"BIC changes by {j['delta_bic']:+.1f} (needs < {stats.DELTA_BIC_STRONG:g})")
    if not gain_ok:
        why.append(f"held-out gain {j['held_out_gain']:.3g} {j['gain_unit']} does not beat the noise "
                   f"({j['noise_threshold']:.3g})")
    return False, "; ".join(why)
