"""What a candidate is fitted to and judged on: a measured curve, or measured peaks.

The model is an ensemble: a prediction is the model's recorded curve of every packing (cases
differing only in ``meta.seed``) read on the target's axis, with their mean and spread. Both
targets answer the same questions of a prediction: its standardised residual (measured minus
ensemble mean, over the ensemble's spread and the measurement noise together), its loss on the
fitting and the held-out part, its errors feature by feature, whether the data lie within what
the ensemble and the noise allow, and whether a candidate beats the baseline by more than
chance. A difference another packing would also show is inside the spread, so it is never
evidence for an effect.

Curve: the measured samples up to the end of the simulated stroke, split into interleaved
contiguous blocks; candidates are fitted on the even blocks and judged on the odd ones.
Peaks: fitted on the first peak (force and time), judged on the held-out second peak.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..effects import sample
from ..errors import CaseError
from ..experiments import experiment
from . import stats
from .measured import PEAK_FEATURES, Measured


def curve_features(time_s, force_N, speed_m_s: float, window: int | None = None, test: str = "blade_shear") -> dict:
    """Features of a recorded curve of ``test``; crosshead travel = time x test speed. ``window``:
    the shear's peak finder's smoothing in samples, if not its 0.1 mm of this curve's own travel
    (``features``)."""
    t = np.asarray(time_s, float)
    table = pd.DataFrame({"time_s": t, "displacement_m": t * speed_m_s, "force_N": np.asarray(force_N, float)})
    return experiment(test).curve_features(table, window)


def member_features(time_s, force_N, speed_m_s: float, test: str) -> dict:
    """A model curve's features, NaN where its curve has none to read (a bending curve that never
    rises through its slope band: ``bending_features`` says why; the mean over packings is NaN)."""
    try:
        return curve_features(time_s, force_N, speed_m_s, test=test)
    except ValueError:
        return dict.fromkeys(experiment(test).compared, float("nan"))


# The data lie within the model when their chi-square, counted with n_eff samples, is below its
# 99th percentile: beyond it, a residual that large comes from the ensemble and the noise once in
# a hundred data sets.
CONSISTENT_QUANTILE = 0.99
# A curve's ensemble variance is pooled over this fraction of the window (stats.pooled).
POOL_PARTS = 20


@dataclass
class Prediction:
    """The ensemble's predictions of one model: each packing's, their mean and variance."""
    members: list        # per packing: an array on the target's axis (curve) or a feature dict (peaks)
    mean: object
    var: object

    @property
    def n(self) -> int:
        return len(self.members)


def spread_factor(n: int) -> float:
    """The variance of data from a new packing about an n-member mean: the members' variance
    plus that of the mean, var (1 + 1/n)."""
    return 1.0 + 1.0 / n


def _chi2_limit(dof: float) -> float:
    from scipy.stats import chi2

    return float(chi2.ppf(CONSISTENT_QUANTILE, max(dof, 1.0)))


def residual_shape(time_s, residual, sd, mean_curve) -> dict:
    """Which simple shape a residual r(t) has, weighted by its sd: a level (a constant), a delay
    (r = -delta dF/dt of the model's mean curve: an offset in time), a slope (a ramp in t) or a
    scale (r proportional to the mean force). Each fitted alone by weighted least squares; the
    one explaining the largest share of the weighted square is the shape, with its size."""
    t = np.asarray(time_s, float)
    r, w = np.asarray(residual, float), 1.0 / np.asarray(sd, float) ** 2
    bases = {"level": (np.ones_like(t), "N"), "delay": (-np.gradient(mean_curve, t), "s"),
             "slope": (t - t[0], "N/s"), "scale": (np.asarray(mean_curve, float), "x the model's force")}
    total = float(np.sum(w * r * r))
    out = {}
    for name, (b, unit) in bases.items():
        bb = float(np.sum(w * b * b))
        coef = float(np.sum(w * b * r)) / bb if bb > 0 else 0.0
        left = float(np.sum(w * (r - coef * b) ** 2))
        out[name] = {"size": coef, "unit": unit, "explained": 1.0 - left / total if total > 0 else 0.0}
    best = max(out, key=lambda k: out[k]["explained"])
    return {"shape": best, **out[best], "all": out}


class CurveTarget:
    kind = "curve"

    def __init__(self, measured: Measured, window_end_s: float, speed_m_s: float, blocks: int = 10,
                 test: str = "blade_shear"):
        self.speed, self.test = speed_m_s, test
        self.compared = experiment(test).compared
        inside = measured.time_s <= window_end_s
        self.time_s = measured.time_s[inside]
        self.force_N = measured.force_N[inside]
        if self.time_s.size < 2 * blocks:
            raise CaseError("measured", f"only {self.time_s.size} samples lie within the simulated stroke "
                                        f"(t <= {window_end_s:.4g} s); expected at least {2 * blocks}")
        self.blocks = blocks
        fit = stats.interleaved_blocks(self.time_s.size, blocks)
        self.parts = {"fit": fit, "held_out": ~fit, "all": np.ones_like(fit)}
        self.noise_sd_N = stats.noise_sd(self.force_N)
        try:
            self.measured_features = curve_features(self.time_s, self.force_N, speed_m_s, test=test)
        except ValueError as exc:   # within a window that measurement effects shortened below check_window's
            raise CaseError(f"measured {measured.source}".strip(), f"no {experiment(test).description} features within "
                                                                   f"the simulated stroke (t <= {window_end_s:.4g} s): {exc}") from None

    def predict(self, time_s, force_N) -> np.ndarray:
        return sample(time_s, force_N, self.time_s)

    def ensemble(self, curves) -> Prediction:
        """The prediction of the recorded curves of every packing."""
        members = [self.predict(*c) for c in curves]
        stack = np.vstack(members)
        var = stack.var(axis=0, ddof=1) if len(members) > 1 else np.zeros(stack.shape[1])
        return Prediction(members, stack.mean(axis=0), stats.pooled(var, max(1, stack.shape[1] // POOL_PARTS)))

    def sd(self, p: Prediction) -> np.ndarray:
        # a floor of a thousandth of the noise keeps a noiseless synthetic curve finite
        noise = max(self.noise_sd_N, 1e-9)
        return np.sqrt(p.var * spread_factor(p.n) + noise**2)

    def residual(self, p: Prediction) -> np.ndarray:
        return self.force_N - p.mean

    def z(self, p: Prediction) -> np.ndarray:
        return self.residual(p) / self.sd(p)

    def loss(self, p: Prediction, part: str = "fit") -> float:
        """The Gaussian deviance per sample on ``part``, mean of z^2 + ln sd^2: the variance is the
        candidate's own ensemble spread, and without its log a candidate that only spreads the
        packings apart (a trigger offset moving the drops) would lower z^2 by widening sd."""
        sd = self.sd(p)[self.parts[part]]
        return float(np.mean((self.residual(p)[self.parts[part]] / sd) ** 2 + 2.0 * np.log(sd)))

    def impulse_loss(self, p: Prediction, part: str = "fit") -> float:
        """Mean square of the running integral of the ensemble mean's residual over ``part`` (N s):
        what a physical candidate's grid is fitted on. It is the curve's low-frequency content a
        changed physical parameter moves; pointwise, two DEM runs a small parameter step apart
        differ by their chaotic bond-by-bond scatter, which hides the trend (measured here)."""
        dt = np.gradient(self.time_s)
        return float(np.mean(np.cumsum(np.where(self.parts[part], self.residual(p) * dt, 0.0)) ** 2))

    def rmse(self, p: Prediction) -> float:
        """Pointwise RMSE (N) of the ensemble mean."""
        return math.sqrt(float(np.mean(self.residual(p) ** 2)))

    def work_rmse(self, p: Prediction) -> float:
        """RMSE (J) between the measured and the ensemble mean's cumulative cutting work
        W(x) = int_0^x F dx' over the crosshead travel x = v t of the whole compared window: the
        low-frequency content a physical parameter moves (docs/diagnosis.md); its noise floor is
        the white noise's random walk, sigma v dt sqrt(n / 2)."""
        return self.speed * math.sqrt(self.impulse_loss(p, "all"))

    headline_error = work_rmse
    headline_unit = "J (RMSE of the cumulative work)"

    def features(self, p: Prediction) -> dict:
        """The features of each packing's curve, averaged."""
        rows = [member_features(self.time_s, m, self.speed, self.test) for m in p.members]
        return {k: float(np.nanmean([r[k] for r in rows])) if all(np.isfinite(r[k]) for r in rows) else float("nan")
                for k in rows[0]}

    def consistency(self, p: Prediction) -> dict:
        """Whether the data lie within the ensemble and the noise: chi^2 = n_eff mean z^2 against
        its 99th percentile with n_eff degrees of freedom; how large the misfit is (RMS z, in
        ensemble + noise sd), where (the tenth of the window with the largest mean z^2) and its
        shape."""
        z = self.z(p)
        n_eff = stats.effective_n(z)
        mean_z2 = float(np.mean(z**2))
        # with the spread estimated from p.n packings, z is Student-t, not normal
        limit = _chi2_limit(n_eff) / n_eff * stats.t_inflation(p.n)
        edges = np.linspace(0, z.size, self.blocks + 1).round().astype(int)
        worst = max(range(self.blocks), key=lambda b: float(np.mean(z[edges[b]:edges[b + 1]] ** 2)))
        peak = int(np.argmax(np.abs(z)))
        return {"consistent": mean_z2 <= limit, "mean_z2": mean_z2, "limit_mean_z2": limit, "n_eff": n_eff,
                "rms_sd": math.sqrt(mean_z2), "max_sd": float(abs(z[peak])), "max_at_s": float(self.time_s[peak]),
                "worst_window_s": (float(self.time_s[edges[worst]]), float(self.time_s[edges[worst + 1] - 1])),
                "shape": residual_shape(self.time_s, self.residual(p), self.sd(p), p.mean)}

    def judge(self, baseline: Prediction, candidate: Prediction, k: int) -> dict:
        """BIC with the variances known (ensemble + noise): n_eff (mean deviance of the candidate -
        of the baseline) + k ln n_eff, n_eff from the candidate's standardised residual; the
        held-out gain in mean deviance against the scatter of a mean of n_eff chi^2_1 terms."""
        z = self.z(candidate)
        n_eff = stats.effective_n(z)
        held = self.parts["held_out"]
        n_eff_held = stats.effective_n(z[held])
        ms_b_held, ms_c_held = self.loss(baseline, "held_out"), self.loss(candidate, "held_out")
        return {"n_eff": n_eff,
                "delta_bic": n_eff * (self.loss(candidate, "all") - self.loss(baseline, "all")) + k * math.log(n_eff),
                "held_out_error": math.sqrt(float(np.mean(z[held] ** 2))), "held_out_gain": ms_b_held - ms_c_held,
                "noise_threshold": stats.NOISE_SIGMAS * math.sqrt(2.0 / n_eff_held), "error_unit": "sd",
                "gain_unit": "of held-out mean deviance"}


class PeaksTarget:
    kind = "peaks"
    test = "blade_shear"    # the paper's Fig. 9 peaks: the blade shear's features
    compared = tuple(n for pair in PEAK_FEATURES.values() for n in pair)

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
        """The peaks of one recorded curve; a missing peak counts as the measured value itself
        missed (prediction 0)."""
        f = curve_features(time_s, force_N, self.speed, self.model_window)
        return {n: (f[n] if np.isfinite(f[n]) else 0.0) for n in self.parts["all"]}

    def ensemble(self, curves) -> Prediction:
        members = [self.predict(*c) for c in curves]
        names = self.parts["all"]
        stack = np.array([[m[n] for n in names] for m in members])
        var = stack.var(axis=0, ddof=1) if len(members) > 1 else np.zeros(len(names))
        return Prediction(members, dict(zip(names, stack.mean(axis=0))), dict(zip(names, var)))

    def z(self, p: Prediction, part: str) -> np.ndarray:
        """Residuals in units of the measurement uncertainty and the ensemble spread together."""
        names = self.parts[part]
        meas = np.array([self.measured_features[n] for n in names])
        mean = np.array([p.mean[n] for n in names])
        return (meas - mean) / np.sqrt(self.variance(p, part))

    def variance(self, p: Prediction, part: str) -> np.ndarray:
        return np.array([self.sd[n] ** 2 + p.var[n] * spread_factor(p.n) for n in self.parts[part]])

    def loss(self, p: Prediction, part: str = "fit") -> float:
        """The Gaussian deviance of the peaks of ``part``: chi^2 + sum ln(variance), the variance
        the measurement's and the candidate's own ensemble spread (see CurveTarget.loss)."""
        return float(np.sum(self.z(p, part) ** 2 + np.log(self.variance(p, part))))

    def impulse_loss(self, p: Prediction, part: str = "fit") -> float:
        """Peaks have no curve to integrate: a physical candidate is fitted on their deviance."""
        return self.loss(p, part)

    def rmse(self, p: Prediction) -> float:
        """RMS of the standardised peak residuals (no curve to take an RMSE of)."""
        return math.sqrt(float(np.mean(self.z(p, "all") ** 2)))

    def features(self, p: Prediction) -> dict:
        return dict(p.mean)

    # Peaks carry no curve to integrate: the standardised RMS is their one error measure.
    headline_error = rmse
    headline_unit = "sd (RMS of standardised peak residuals)"

    def consistency(self, p: Prediction) -> dict:
        z = self.z(p, "all")
        names = self.parts["all"]
        chi2 = float(np.sum(z**2))
        worst = int(np.argmax(np.abs(z)))
        forces = [i for i, n in enumerate(names) if n.endswith("_N")]
        times = [i for i, n in enumerate(names) if n.endswith("_s")]
        # the shape of a peaks residual: both forces off alike (a level) or both times (a delay)
        level = float(np.mean([self.measured_features[names[i]] - p.mean[names[i]] for i in forces]))
        delay = float(np.mean([self.measured_features[names[i]] - p.mean[names[i]] for i in times]))
        same_sign = lambda idx: len({np.sign(z[i]) for i in idx}) == 1   # noqa: E731
        shape = ("delay" if abs(z[times]).sum() >= abs(z[forces]).sum() else "level")
        coherent = same_sign(times if shape == "delay" else forces)
        limit = _chi2_limit(len(names)) * stats.t_inflation(p.n)
        return {"consistent": chi2 <= limit, "chi2": chi2, "limit_chi2": limit,
                "n_eff": float(len(names)), "rms_sd": math.sqrt(chi2 / len(names)), "max_sd": float(abs(z[worst])),
                "worst_feature": names[worst], "z": dict(zip(names, z.tolist())),
                "shape": {"shape": shape if coherent else "mixed", "size": delay if shape == "delay" else level,
                          "unit": "s" if shape == "delay" else "N"}}

    def judge(self, baseline: Prediction, candidate: Prediction, k: int) -> dict:
        n_held = len(self.parts["held_out"])
        chi_b_held, chi_c_held = self.loss(baseline, "held_out"), self.loss(candidate, "held_out")
        z_held = self.z(candidate, "held_out")
        return {"n_eff": float(len(self.parts["all"])),
                "delta_bic": stats.delta_bic_known(self.loss(candidate, "all"), self.loss(baseline, "all"),
                                                   len(self.parts["all"]), k),
                "held_out_error": math.sqrt(float(np.mean(z_held**2))), "held_out_gain": chi_b_held - chi_c_held,
                # the standard deviation of a chi-square with n_held degrees of freedom
                "noise_threshold": stats.NOISE_SIGMAS * math.sqrt(2.0 * n_held), "error_unit": "sd",
                "gain_unit": "of held-out deviance"}
