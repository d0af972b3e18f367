"""A small bonded beam in three-point bending on both solvers, through simulate: its elastic slope
follows beam theory's span law, slope = 48 E I / L^3, over packings.

The beam is a 2 mm rod of 0.5 mm particles (about 380 of them, four across), bonds 100 times
Table 1's stiffness so the bonds, not the contacts, carry the bending. Its modulus is not known
beforehand (that of a bonded packing is an outcome, not an input), so the test is on what beam
theory says whatever E is: at two spans on the same specimens, slope ~ L^-n with n = 3. Shear
deflection (about 9 % at these spans: 12 E I / (kappa G A L^2)) and the tools' indentation lower
n; the packing's few particles across make each specimen's EI vary along x. Tolerance: n within
[2.4, 3.6] for the exponent fitted to the seeds' slopes (measured: docs/journal.md).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tomatodem import REPO_ROOT
from tomatodem.case import load_case
from tomatodem.simulate import ensemble, simulate

pytestmark = pytest.mark.solver

SPANS_M = (8e-3, 12e-3)
SEEDS = {"liggghts": (1, 2), "yade": (1,)}   # YADE's runs cost about four LIGGGHTS ones
BEAM = load_case(REPO_ROOT / "reference" / "measured" / "tiny-bending-beam.toml")


@pytest.fixture(scope="module", params=sorted(SEEDS))
def slopes(request, tmp_path_factory):
    solver, seeds = request.param, SEEDS[request.param]
    store = tmp_path_factory.mktemp("store")
    cases = [c.with_values({"bending.span_m": span}) for span in SPANS_M for c in ensemble(BEAM, seeds)]
    outcomes = simulate(cases, solver, store=store, test="three_point_bending", jobs=1, progress=False)
    values = np.array([o.features["initial_slope_N_m"] for o in outcomes]).reshape(len(SPANS_M), len(seeds))
    return values, outcomes


def test_slope_follows_the_beam_span_law(slopes):
    values, _ = slopes
    assert np.all(values > 0)
    logs = np.log(values)
    n = -float(np.polyfit(np.repeat(np.log(SPANS_M), values.shape[1]), logs.ravel(), 1)[0])
    assert 2.4 <= n <= 3.6, (n, values)


def test_the_curve_is_read_as_a_measured_one(slopes):
    _, outcomes = slopes
    for o in outcomes:
        table = o.history.table
        f = o.features
        # The nose meets the beam after its gap; the load then rises to the end of the stroke
        # (elastic: no bond breaks in 0.3 mm).
        assert BEAM.bending.initial_gap_m * 0.5 < f["contact_deflection_m"] < 0.2e-3
        assert f["max_load_N"] == pytest.approx(table["force_N"].max())
        assert f["work_to_max_J"] > 0 and math.isfinite(f["deflection_at_max_m"])
