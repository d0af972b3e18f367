"""A small bonded beam in three-point bending on LIGGGHTS, through simulate: its elastic slope
follows beam theory's span law, slope = 48 E I / L^3, over packings.

The beam is a 2 mm rod of 0.5 mm particles (about 380 of them, four across), bonds 100 times
Table 1's stiffness so the bonds, not the contacts, carry the bending. Its modulus is not known
beforehand (that of a bonded packing is an outcome, not an input), so the test is on what beam
theory says whatever E is: at two spans on the same specimens, slope ~ L^-n with n = 3. Shear
deflection (about 9 % at these spans: 12 E I / (kappa G A L^2)) and the tools' indentation lower
n; the packing's few particles across make each specimen's EI vary along x. Tolerance: n within
[2.4, 3.6] for the exponent fitted to both seeds' slopes (measured: docs/journal.md).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tomatodem.simulate import ensemble, simulate

from test_bending_rig import CASE

pytestmark = pytest.mark.solver

SPANS_M = (8e-3, 12e-3)
SEEDS = (1, 2)
BEAM = CASE.with_values({"fidelity.speedup": 2000.0, "bonds.uniform_uniform.kn_N_m3": 8.4e9,
                         "bonds.uniform_uniform.ks_N_m3": 5.6e9})


@pytest.fixture(scope="module")
def slopes(tmp_path_factory):
    store = tmp_path_factory.mktemp("store")
    cases = [c.with_values({"bending.span_m": span}) for span in SPANS_M for c in ensemble(BEAM, SEEDS)]
    outcomes = simulate(cases, "liggghts", store=store, test="three_point_bending", jobs=1, progress=False)
    return np.array([o.features["initial_slope_N_m"] for o in outcomes]).reshape(len(SPANS_M), len(SEEDS)), outcomes


def test_slope_follows_the_beam_span_law(slopes):
    values, _ = slopes
    assert np.all(values > 0)
    logs = np.log(values)
    n = -float(np.polyfit(np.repeat(np.log(SPANS_M), len(SEEDS)), logs.ravel(), 1)[0])
    assert 2.4 <= n <= 3.6, (n, values)


def test_the_curve_is_read_as_a_measured_one(slopes):
    _, outcomes = slopes
    for o in outcomes:
        table = o.history.table
        f = o.features
        # The nose meets the beam after its gap; the load then rises to the end of the stroke
        # (elastic: no bond breaks in 0.3 mm).
        assert CASE.bending.initial_gap_m * 0.5 < f["contact_deflection_m"] < 0.2e-3
        assert f["max_load_N"] == pytest.approx(table["force_N"].max())
        assert f["work_to_max_J"] > 0 and math.isfinite(f["deflection_at_max_m"])
