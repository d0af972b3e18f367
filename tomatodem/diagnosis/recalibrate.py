"""Recalibration after a physical effect is added (docs/diagnosis.md).

The case was calibrated, without the effect, to one response: a peak force (the campaign's
F_N is the largest force of the curve). A physical effect changes forces, so the calibrated
model with the effect added misses that response again. The recalibration restores it with one
global factor on every bond's normal and tangential stiffness (kn, ks of all five layer pairs):
the paper's significant factors x3 and x8 are stiffnesses, and the bond strengths do not move
the tests' stem at all (sigma_max, tau_max x 0.5 .. 2 gave byte-identical curves, measured
here: its bonds break by separation). A calibrated case records no campaign factors, so the
global factor is the one knob every calibrated case has.

The search (``tomatodem.stiffness``, shared with the campaign's re-centring) is a secant on
ln(response) against ln(factor), safeguarded as false position once the target is bracketed,
each step one solver run through the run store. It stops when the
response is within ``REL_TOL`` of the target, after ``MAX_RUNS`` runs, or when the response does
not rise with the stiffness (a DEM response can be dominated by its chaotic scatter: on the 3 mm
test specimen the largest peak moves by +-0.5 N between runs a stiffness step of 10 % apart,
measured here). The recalibrated model is the run closest to the target.

It is adopted only if it fits the measured data as a whole no worse than the model before it
(the target's headline error: the cumulative work of a curve, all peaks of a peaks file). One
feature of a curve is not worth the rest of it: on the 3 mm test specimen, meeting a largest
peak that is one chaotic realisation took the stiffness from the truth's 1.0 to 0.70 and made
the cumulative-work error 6.6 times worse (measured here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..stiffness import next_scale as _next_scale
from ..stiffness import scaled as stiffness_scaled

# The responses a calibration can have targeted (tomatodem.features names).
RESPONSES = ("max_force_N", "first_peak_force_N")
MAX_RUNS = 4          # solver runs of the search beyond the diagnosed model itself
REL_TOL = 0.01        # |response / target - 1| at which the search stops
# The factor stays within these: a 4x stiffer bond needs a 2x smaller time step (and run), and a
# factor beyond them is a different material, not a recalibration.
SCALE_BOUNDS = (0.25, 4.0)


def next_scale(history: list[tuple[float, float]], target: float) -> tuple[float | None, str]:
    """The recalibration's next factor, or (None, why it stops) (``tomatodem.stiffness.next_scale``)."""
    return _next_scale(history, target, REL_TOL, SCALE_BOUNDS)


@dataclass
class Recalibration:
    response: str                 # the feature recalibrated, e.g. max_force_N
    target: float                 # its measured value
    scale: float                  # the factor on kn, ks of the recalibrated model
    runs: list                    # [(factor, response)], the diagnosed model (1.0) first
    stop: str                     # why the search ended
    case: object                  # the recalibrated case
    curve: tuple                  # its recorded curve
    prediction: object            # on the target's axis or its features
    error_before: float           # the target's headline error of the model before (factor 1)
    error_after: float            # ... and of the recalibrated model

    @property
    def adopted(self) -> bool:
        """The recalibrated case replaces the diagnosed one: a factor was found and the data as a
        whole are fitted no worse."""
        return self.scale != 1.0 and self.error_after <= self.error_before

    @property
    def value_before(self) -> float:
        return self.runs[0][1]

    @property
    def value_after(self) -> float:
        return dict(self.runs)[self.scale]


def _positive(v: float) -> bool:
    return math.isfinite(v) and v > 0


def recalibrate(case, response: str, target: float, start, evaluate, error) -> Recalibration:
    """Search the stiffness factor of ``case`` (the effect already added) so that ``response``
    meets ``target``. ``start`` is (curve, prediction, value) of ``case`` itself; ``evaluate(case)``
    runs a case and returns the same triple; ``error(prediction)`` is the headline error."""
    points = {1.0: (case, *start)}
    history = [(1.0, start[2])]
    before = error(start[1])
    if not _positive(target):
        return Recalibration(response, target, 1.0, history, f"the measured data has no {response} to recalibrate to",
                             case, *start[:2], before, before)
    while True:
        if not _positive(history[-1][1]):
            stop = f"the run at factor {history[-1][0]:.4g} has no {response}"
            break
        if len(history) > MAX_RUNS:
            stop = f"{MAX_RUNS} runs used"
            break
        scale, stop = next_scale(history, target)
        if scale is None:
            break
        scaled = stiffness_scaled(case, scale)
        points[scale] = (scaled, *evaluate(scaled))
        history.append((scale, points[scale][3]))
    usable = [(s, v) for s, v in history if _positive(v)]
    best = min(usable, key=lambda sv: abs(math.log(sv[1] / target)))[0] if usable else 1.0
    chosen, curve, prediction, _ = points[best]
    return Recalibration(response, target, best, history, stop, chosen, curve, prediction, before, error(prediction))
