"""Measured-like curves from the real model: a solver run with effects switched on, the
measurement effects applied, resampled like a recorder, with seeded Gaussian noise on force_N."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..effects import EFFECTS_CATALOG, effect, sample
from ..errors import CaseError


def parse_effect(text: str) -> tuple[str, str, float]:
    """``NAME=VALUE`` (the effect's fitted parameter) or ``NAME.PARAMETER=VALUE``."""
    if "=" not in text:
        raise CaseError("effect", f"expected NAME=VALUE or NAME.PARAMETER=VALUE, got {text!r}")
    key, value = text.split("=", 1)
    name, _, parameter = key.partition(".")
    e = effect(name)
    parameter = parameter or e.fit
    if parameter not in e.parameters:
        raise CaseError(f"effects.{name}", f"unknown parameter {parameter!r}; allowed: {', '.join(e.parameters)}")
    try:
        number = float(value)
    except ValueError:
        raise CaseError(f"effects.{name}.{parameter}", f"expected {e.parameters[parameter].range_text()}, got {value!r}") from None
    return name, parameter, number


def effects_table(texts) -> dict:
    out: dict = {}
    for text in texts:
        name, parameter, value = parse_effect(text)
        out.setdefault(name, {})[parameter] = value
    for name, params in out.items():
        missing = set(EFFECTS_CATALOG[name].parameters) - set(params)
        if missing:
            raise CaseError(f"effects.{name}", f"missing {', '.join(sorted(missing))}")
    return out


def recorder_axis(end_s: float, interval_s: float) -> np.ndarray:
    """Sample times a recorder started at t = 0 writes up to ``end_s``."""
    return np.arange(0.0, end_s + 0.5 * interval_s, interval_s)


def noisy_curve(time_s, force_N, interval_s: float, noise_N: float, seed: int) -> pd.DataFrame:
    """The recorded curve resampled on the recorder's axis, plus N(0, noise_N^2) on the force."""
    if not (np.isfinite(noise_N) and noise_N >= 0):
        raise CaseError("noise", f"expected a number >= 0 N, got {noise_N!r}")
    t = np.asarray(time_s, float)
    axis = recorder_axis(t[-1], interval_s)
    force = sample(t, force_N, axis) + np.random.default_rng(seed).normal(0.0, noise_N, axis.size)
    return pd.DataFrame({"time_s": axis, "force_N": force})
