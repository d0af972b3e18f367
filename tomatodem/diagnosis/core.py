"""The diagnosis (docs/diagnosis.md): residual -> candidate effects fitted -> compared on held-out data
and by an information criterion -> the winner added and refitted -> error before and after.

Fitting, per kind of effect:
- measurement effects transform the one baseline curve, so their parameter is fitted by a dense
  1-D search and a bounded polish (``stats.grid_then_refine``), no solver run;
- physical effects need the solver: a few runs on a fixed grid over the effect's search range
  (the same grid for any measured data, so repeats and other data sets are served from the run
  store), the parabola through the best grid point and its neighbours, and one run at its vertex.
  Their loss is the mean square of the running integral of the residual (the impulse), because
  a new run is a new chaotic realisation of the DEM's bond-by-bond scatter: only the curve's
  low-frequency content moves smoothly with a physical parameter.

Every candidate is fitted on the fitting part of the data and judged on the held-out part
(targets.py). A candidate is accepted when (1) BIC, with the curve's samples counted as
n_eff = n (1 - rho) / (1 + rho) from the lag-1 autocorrelation of its residual, falls by more
than 6 and (2) its held-out error falls by more than twice the noise's own scatter of that error.
The accepted candidate with the lowest BIC wins; none accepted means no effect is needed.
A physical winner is then recalibrated: the bond stiffnesses refitted so the model with the
effect meets the calibrated response again (recalibrate.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..effects import EFFECTS_CATALOG, MEASUREMENT, measured_curve, physical_only, with_effects
from ..errors import CaseError
from ..features import smoothing_window
from ..simulate import PackingCache, deck_request, simulate
from . import stats
from .measured import check_window
from .recalibrate import RESPONSES, Recalibration, recalibrate
from .targets import CurveTarget, PeaksTarget

# Runs per physical effect before the vertex run. A DEM curve depends chaotically on its
# parameters in detail (neighbouring grid values differ by 0.13-0.3 N RMS on the 3 mm test
# specimen, measured here), so the parabola needs enough points to see the trend through that
# scatter: 5-point grids missed by up to 30 %, 7-point grids by under 10 % (measured here).
GRID_POINTS = 7


class Simulator:
    """Curves of cases on one solver through the run store (the diagnosis' only side effect)."""

    def __init__(self, store, solver: str = "liggghts", jobs: int | None = None, progress: bool = False):
        self.store, self.solver, self.jobs, self.progress = store, solver, jobs, progress
        self.requested: set = set()   # distinct run ids asked for, from the store or fresh
        self.ran: set = set()         # of which the solver ran (a set: a batch may ask for one run twice)

    @property
    def fresh(self) -> int:
        return len(self.ran)

    def refusal(self, case) -> str | None:
        """Why the solver cannot run ``case`` (e.g. YADE has no viscous bond damping), or None."""
        case = physical_only(case)
        try:
            deck_request(case, self.solver, PackingCache(self.store).specimen(case))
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
        outcomes = simulate([physical_only(c) for c in cases], self.solver, store=self.store,
                            labels=[{"command": "diagnose"}] * len(cases), jobs=self.jobs,
                            progress=self.progress, allow_failed=True)
        out = []
        for o in outcomes:
            if o.run is not None:
                self.requested.add(o.run_id)
                if not o.from_store:
                    self.ran.add(o.run_id)
            if not o.ok:
                out.append(o.reason or "failed")
                continue
            t = o.history.table
            out.append((t["time_s"].to_numpy(float), t["force_N"].to_numpy(float)))
        return out


@dataclass
class Candidate:
    name: str
    kind: str
    parameter: str
    value: float                  # fitted on the fitting part
    curve: tuple                  # (time_s, force_N) as recorded, at ``value``
    prediction: object            # on the target's axis (array) or its features (dict)
    judged: dict = field(default_factory=dict)
    accepted: bool = False
    reason: str = ""
    tried: list = field(default_factory=list)   # physical: [(value, fit loss, all loss)] of its runs


@dataclass
class Diagnosis:
    target: object
    baseline_curve: tuple
    baseline: object
    candidates: list              # ranked, best (lowest delta BIC) first
    winner: Candidate | None
    final_value: float | None     # the winner's parameter refitted on all the data
    final_curve: tuple
    final_prediction: object
    diagnosed_case: object | None  # the case to use next: with the effect (recalibrated if adopted)
    runs: int                     # distinct solver runs the diagnosis used
    fresh_runs: int               # of which the solver ran (the rest came from the store)
    skipped: dict = field(default_factory=dict)   # candidate -> why the solver cannot run it
    recalibration: Recalibration | None = None    # a physical winner's stiffness recalibration


# BIC differences below this are a tie: the report says so instead of ranking on round-off.
BIC_TIE = 0.1


def make_target(measured, case, window_end_s: float, force_sd_N: float, time_sd_s: float, blocks: int = 10,
                model_window: int | None = None):
    speed = case.test.speed_m_s
    if measured.kind == "curve":
        return CurveTarget(measured, window_end_s, speed, blocks)
    return PeaksTarget(measured, speed, force_sd_N, time_sd_s, model_window)


def _effect_case(case, effect, value):
    return with_effects(case, {effect.name: {effect.fit: float(value)}})


def _vertex_value(effect, values, losses) -> float:
    to, back = (np.log, np.exp) if effect.log_search else (lambda v: v, lambda v: v)
    return float(back(stats.quadratic_vertex(to(np.asarray(values, float)), np.asarray(losses, float))))


class _Fitter:
    """Fits candidates of one diagnosis: the measured target, the baseline curve, the runs so far."""

    def __init__(self, sim, case, target, bare, recalibrate_on: str):
        self.sim, self.case, self.target, self.bare = sim, case, target, bare
        self.recalibrate_on = recalibrate_on   # the feature a recalibration restores
        self.declared = case.effects.to_dict()
        self.speed = case.test.speed_m_s
        self.points: dict = {}    # physical effect -> {value: (curve, prediction)}
        self.failed: dict = {}    # physical effect -> [(value, why its run failed)]

    def record(self, t, f):
        """What the recorder sees of a simulated curve, with the case's declared measurement effects."""
        return measured_curve(t, f, self.declared, self.speed)

    def add_runs(self, pairs: list) -> None:
        """Run (effect, value) pairs (in parallel) into ``points``; a failed run goes to ``failed``."""
        pairs = [(e, v) for e, v in pairs if v not in self.points.setdefault(e.name, {})]
        for (e, v), result in zip(pairs, self.sim.curves([_effect_case(self.case, e, v) for e, v in pairs])):
            if isinstance(result, str):
                self.failed.setdefault(e.name, []).append((v, result))
                continue
            curve = self.record(*result)
            self.points[e.name][v] = (curve, self.target.predict(*curve))

    def measurement_curve(self, e, value):
        return measured_curve(*self.bare, {**self.declared, e.name: {e.fit: value}}, self.speed)

    def fit_measurement(self, e, part: str) -> float:
        return stats.grid_then_refine(lambda v: self.target.loss(self.target.predict(*self.measurement_curve(e, v)), part),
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
        """(recorded curve, prediction, value of the recalibrated response) of one more run; a
        failed run has no response (NaN), which ends the recalibration's search."""
        (result,) = self.sim.curves([case])
        if isinstance(result, str):
            return None, None, float("nan")
        curve = self.record(*result)
        prediction = self.target.predict(*curve)
        return curve, prediction, self.response(prediction)

    def response(self, prediction) -> float:
        return float(self.target.features(prediction)[self.recalibrate_on])

    def loss(self, e, value, part):
        """A physical candidate's fitting loss: on the impulse, not pointwise (targets.py)."""
        return self.target.loss(self.points[e.name][value][1], part, impulse=True)


def diagnose(case, measured, sim: Simulator, candidates: list[str] | None = None, force_sd_N: float = 1.0,
             time_sd_s: float = 0.1, blocks: int = 10, grid_points: int = GRID_POINTS,
             recalibrate_on: str = RESPONSES[0]) -> Diagnosis:
    """``recalibrate_on``: the response the case was calibrated to (the campaign's is the largest
    force, ``max_force_N``), restored after a physical effect is added."""
    if recalibrate_on not in RESPONSES:
        raise CaseError("recalibrate-on", f"expected one of {', '.join(RESPONSES)}, got {recalibrate_on!r}")
    check_window(measured, case)   # before any solver run
    declared = case.effects.to_dict()
    unknown = [n for n in (candidates or []) if n not in EFFECTS_CATALOG]
    if unknown:
        raise CaseError("candidates", f"expected effects among {', '.join(EFFECTS_CATALOG)}, got {', '.join(unknown)}")
    effects = [EFFECTS_CATALOG[n] for n in (candidates or EFFECTS_CATALOG) if n not in declared]
    measurement = [e for e in effects if e.kind == MEASUREMENT]
    # A physical candidate the solver cannot run (at the far end of its search) is left out, with the reason.
    skipped = {}
    for e in effects:
        if e.kind != MEASUREMENT:
            why = sim.refusal(_effect_case(case, e, e.search[1]))
            if why:
                skipped[e.name] = why
    physical = [e for e in effects if e.kind != MEASUREMENT and e.name not in skipped]

    grid = [(e, float(v)) for e in physical for v in stats.search_grid(*e.search, grid_points, e.log_search)]
    # The baseline and every physical grid run at once, so the runner keeps all cores busy;
    # the grid is read back from the store below, once the target exists.
    bare = sim.curves([case] + [_effect_case(case, e, v) for e, v in grid])[0]
    if isinstance(bare, str):
        raise CaseError("case", f"the model's own run failed: {bare}")
    recorded = measured_curve(*bare, declared, case.test.speed_m_s)
    target = make_target(measured, case, recorded[0][-1], force_sd_N, time_sd_s, blocks,
                         model_window=smoothing_window(bare[0] * case.test.speed_m_s))
    baseline = target.predict(*recorded)
    fitter = _Fitter(sim, case, target, bare, recalibrate_on)
    fitter.add_runs(grid)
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
        curve = fitter.measurement_curve(e, value)
        found.append(Candidate(e.name, e.kind, e.fit, value, curve, target.predict(*curve)))
    best = fitter.fit_physical(physical, "fit")
    for e in physical:
        curve, prediction = fitter.points[e.name][best[e.name]]
        found.append(Candidate(e.name, e.kind, e.fit, best[e.name], curve, prediction,
                               tried=[(v, fitter.loss(e, v, "fit"), fitter.loss(e, v, "all"))
                                      for v in sorted(fitter.points[e.name])]))

    for c in found:
        c.judged = target.judge(baseline, c.prediction, k=1)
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

    final_value, final_curve, final_prediction, diagnosed, recalibration = None, recorded, baseline, None, None
    if winner is not None:
        # The winner's parameter refitted on all the data (fitting and held-out parts).
        e = EFFECTS_CATALOG[winner.name]
        if e.kind == MEASUREMENT:
            final_value = fitter.fit_measurement(e, "all")
            final_curve = fitter.measurement_curve(e, final_value)
            final_prediction = target.predict(*final_curve)
        else:
            final_value = fitter.fit_physical([e], "all")[e.name]
            final_curve, final_prediction = fitter.points[e.name][final_value]
        diagnosed = _effect_case(case, e, final_value)
        if e.kind != MEASUREMENT:
            # The effect changed forces: the bond stiffnesses, calibrated without it, are refitted
            # so the model with it meets the calibrated response again (kept if the data as a
            # whole are fitted no worse).
            recalibration = recalibrate(diagnosed, recalibrate_on, target.measured_features[recalibrate_on],
                                        (final_curve, final_prediction, fitter.response(final_prediction)),
                                        fitter.evaluate, target.headline_error)
            if recalibration.adopted:
                diagnosed = recalibration.case
    return Diagnosis(target, recorded, baseline, found, winner, final_value, final_curve, final_prediction,
                     diagnosed, len(sim.requested), sim.fresh, skipped, recalibration)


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
