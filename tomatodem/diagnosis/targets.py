"""What a candidate is fitted to and judged on: a measured curve, or measured peaks.

Both targets answer the same questions of a prediction (a simulated curve already put through
the measurement effects): its loss on the fitting part and on the held-out part, its errors
feature by feature, and whether a candidate beats the baseline by more than the noise.

Curve: the measured samples up to the end of the simulated stroke, split into interleaved
contiguous blocks; candidates are fitted on the even blocks and judged on the odd ones.
Peaks: fitted on the first peak (force and time), judged on the held-out second peak.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ..effects import sample
from ..errors import CaseError
from ..features import features
from . import stats
from .measured import PEAK_FEATURES, Measured

COMPARED_FEATURES = ("first_peak_force_N", "first_peak_time_s", "max_force_N", "max_force_time_s",
                     "initial_slope_N_m", "work_J")


def curve_features(time_s, force_N, speed_m_s: float, window: int | None = None) -> dict:
    """Features of a recorded curve; crosshead travel = time x test speed. ``window``: the peak
    finder's smoothing in samples, if not its 0.1 mm of this curve's own travel (``features``)."""
    t = np.asarray(time_s, float)
    table = pd.DataFrame({"time_s": t, "displacement_m": t * speed_m_s, "force_N": np.asarray(force_N, float)})
    return features(table, window=window)


class CurveTarget:
    kind = "curve"

    def __init__(self, measured: Measured, window_end_s: float, speed_m_s: float, blocks: int = 10):
        self.speed = speed_m_s
        inside = measured.time_s <= window_end_s
        self.time_s = measured.time_s[inside]
        self.force_N = measured.force_N[inside]
        if self.time_s.size < 2 * blocks:
            raise CaseError("measured", f"only {self.time_s.size} samples lie within the simulated stroke "
                                        f"(t <= {window_end_s:.4g} s); expected at least {2 * blocks}")
        fit = stats.interleaved_blocks(self.time_s.size, blocks)
        self.parts = {"fit": fit, "held_out": ~fit, "all": np.ones_like(fit)}
        self.noise_sd_N = stats.noise_sd(self.force_N)
        self.measured_features = curve_features(self.time_s, self.force_N, speed_m_s)

    def predict(self, time_s, force_N) -> np.ndarray:
        return sample(time_s, force_N, self.time_s)

    def residual(self, prediction) -> np.ndarray:
        return self.force_N - prediction

    def loss(self, prediction, part: str = "fit", impulse: bool = False) -> float:
        """Mean square residual on ``part``. With ``impulse``, of the running integral of the
        residual over ``part`` (N s): the low-frequency content of the curve, which is what a
        changed physical parameter moves; pointwise, two DEM runs a small parameter step apart
        differ by their chaotic bond-by-bond scatter, which hides the trend (measured here)."""
        r = self.residual(prediction)
        if not impulse:
            return float(np.mean(r[self.parts[part]] ** 2))
        dt = np.gradient(self.time_s)
        return float(np.mean(np.cumsum(np.where(self.parts[part], r * dt, 0.0)) ** 2))

    def rmse(self, prediction) -> float:
        return math.sqrt(self.loss(prediction, "all"))

    def work_rmse(self, prediction) -> float:
        """RMSE (J) between the measured and the model's cumulative cutting work W(x) = int_0^x F dx'
        over the crosshead travel x = v t of the whole compared window: the running impulse times
        the speed. The error measure of the report's headline (docs/diagnosis.md): pointwise, two
        DEM runs a parameter step of 0.001 apart differ by 0.09-0.28 N RMS (measured here), as much
        as a model that misses the effect entirely, so a pointwise RMSE cannot tell a right
        parameter from a wrong one; the work curve can, and its noise floor is the white noise's
        random walk, sigma v dt sqrt(n / 2) (2 uJ for the tests' data), far below any model error."""
        return self.speed * math.sqrt(self.loss(prediction, "all", impulse=True))

    headline_error = work_rmse
    headline_unit = "J (RMSE of the cumulative work)"

    def features(self, prediction) -> dict:
        return curve_features(self.time_s, prediction, self.speed)

    def judge(self, baseline, candidate, k: int) -> dict:
        r = self.residual(candidate)
        n_eff = stats.effective_n(r)
        held = self.parts["held_out"]
        n_eff_held = stats.effective_n(r[held])
        ms_b_held, ms_c_held = self.loss(baseline, "held_out"), self.loss(candidate, "held_out")
        threshold = stats.NOISE_SIGMAS * self.noise_sd_N**2 * math.sqrt(2.0 / n_eff_held)
        return {"n_eff": n_eff, "delta_bic": stats.delta_bic_curve(self.loss(candidate, "all"), self.loss(baseline, "all"), n_eff, k),
                "held_out_error": math.sqrt(ms_c_held), "held_out_gain": ms_b_held - ms_c_held,
                "noise_threshold": threshold, "error_unit": "N", "gain_unit": "N^2 of held-out mean square"}


class PeaksTarget:
    kind = "peaks"

    def __init__(self, measured: Measured, speed_m_s: float, force_sd_N: float, time_sd_s: float,
                 model_window: int | None = None):
        self.speed = speed_m_s
        # A recorded model curve keeps the model's samples one for one (measurement effects move
        # times only), so its peaks are found with the smoothing window of the model's own travel:
        # over crosshead travel the window would average a snap-back's samples, which all stand at
        # one recorded time (measured: half the samples of the calibrated quick optimum through a
        # 9,042 N/m machine, whose smoothed peak then read 24.67 N instead of its 28.97 N).
        self.model_window = model_window
        self.measured_features = dict(measured.peaks)
        self.sd = {}
        for force, time in PEAK_FEATURES.values():
            self.sd[force], self.sd[time] = force_sd_N, time_sd_s
        self.parts = {"fit": list(PEAK_FEATURES["first"]), "held_out": list(PEAK_FEATURES["second"]),
                      "all": [n for pair in PEAK_FEATURES.values() for n in pair]}
        self.noise_sd_N = force_sd_N

    def predict(self, time_s, force_N) -> dict:
        return curve_features(time_s, force_N, self.speed, self.model_window)

    def z(self, prediction, part: str) -> np.ndarray:
        """Residuals in units of their measurement uncertainty; a missing peak counts as the
        measured value itself missed (prediction 0)."""
        names = self.parts[part]
        pred = np.array([prediction[n] if np.isfinite(prediction[n]) else 0.0 for n in names])
        meas = np.array([self.measured_features[n] for n in names])
        return (meas - pred) / np.array([self.sd[n] for n in names])

    def loss(self, prediction, part: str = "fit", impulse: bool = False) -> float:
        """chi^2 of the peaks of ``part`` (``impulse`` has no meaning for peaks)."""
        return float(np.sum(self.z(prediction, part) ** 2))

    def rmse(self, prediction) -> float:
        """RMS of the standardised peak residuals (no curve to take an RMSE of)."""
        return math.sqrt(self.loss(prediction, "all") / len(self.parts["all"]))

    def features(self, prediction) -> dict:
        return dict(prediction)

    # Peaks carry no curve to integrate: the standardised RMS is their one error measure.
    headline_error = rmse
    headline_unit = "sd (RMS of standardised peak residuals)"

    def judge(self, baseline, candidate, k: int) -> dict:
        n_held = len(self.parts["held_out"])
        chi_b_held, chi_c_held = self.loss(baseline, "held_out"), self.loss(candidate, "held_out")
        return {"n_eff": float(len(self.parts["all"])),
                "delta_bic": stats.delta_bic_known(self.loss(candidate, "all"), self.loss(baseline, "all"),
                                                   len(self.parts["all"]), k),
                "held_out_error": math.sqrt(chi_c_held / n_held), "held_out_gain": chi_b_held - chi_c_held,
                # the standard deviation of a chi-square with n_held degrees of freedom
                "noise_threshold": stats.NOISE_SIGMAS * math.sqrt(2.0 * n_held), "error_unit": "sd",
                "gain_unit": "of held-out chi^2"}
