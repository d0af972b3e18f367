"""Training and held-out roots, and how a prediction on the held-out ones is judged.

The split is by plant (field row and plant number), never by root: roots of one plant share
genotype, age and growing conditions, so a root held out beside its siblings in training would
flatter any model. It is deterministic and does not depend on which other plants are in the
data: a plant is held out when the first byte of sha256("<row>-<plant>") is below
``HELD_OUT_FRACTION`` of 256 (about a third of the plants).
"""

from __future__ import annotations

import hashlib

import numpy as np

HELD_OUT_FRACTION = 1 / 3


def is_held_out(plant: tuple[int, int], fraction: float = HELD_OUT_FRACTION) -> bool:
    row, number = plant
    return hashlib.sha256(f"{row}-{number}".encode()).digest()[0] < fraction * 256


def prediction_errors(predicted, measured) -> dict:
    """Median absolute error (in the values' unit and relative to each measured value), bias (mean
    of predicted - measured, and the median relative error) and R2 = 1 - SS_res / SS_tot about
    the measured mean (negative when the prediction is worse than that mean; NaN when the
    measured values do not vary, e.g. one root)."""
    p, m = np.asarray(predicted, float), np.asarray(measured, float)
    err = p - m
    ss_tot = float(np.sum((m - m.mean()) ** 2))
    return {
        "n": int(m.size),
        "median_abs_error": float(np.median(np.abs(err))),
        "median_abs_rel_error": float(np.median(np.abs(err) / np.abs(m))),
        "bias": float(np.mean(err)),
        "median_rel_error": float(np.median(err / m)),
        "r2": float(1.0 - np.sum(err**2) / ss_tot) if ss_tot > 0 else float("nan"),
    }


__all__ = ["HELD_OUT_FRACTION", "is_held_out", "prediction_errors"]
