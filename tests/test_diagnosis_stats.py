"""The diagnosis numerics against independent computations."""

import math

import numpy as np
import pandas as pd
import pytest

from tomatodem.diagnosis import recalibrate, stats
from tomatodem.diagnosis.measured import curve_from_table, peaks_from_table
from tomatodem.diagnosis.targets import PeaksTarget, curve_features
from tomatodem.effects import compliance_times
from tomatodem.features import smoothing_window
from tomatodem.errors import CaseError


def ar1(n, rho, seed=0):
    rng = np.random.default_rng(seed)
    e = rng.normal(size=n)
    x = np.empty(n)
    x[0] = e[0]
    for i in range(1, n):
        x[i] = rho * x[i - 1] + math.sqrt(1 - rho**2) * e[i]
    return x


def test_lag1_autocorrelation_matches_corrcoef_and_ar1():
    x = ar1(20000, 0.8)
    assert stats.lag1_autocorrelation(x) == pytest.approx(np.corrcoef(x[1:], x[:-1])[0, 1], abs=1e-3)
    assert stats.lag1_autocorrelation(x) == pytest.approx(0.8, abs=0.02)


def test_effective_n_is_the_variance_ratio_of_the_mean():
    # For AR(1), var(mean) ~ sigma^2 / n_eff: check on many independent series.
    n, rho = 400, 0.7
    means = np.array([ar1(n, rho, seed=s).mean() for s in range(400)])
    expected = n * (1 - rho) / (1 + rho)
    assert 1.0 / means.var() == pytest.approx(expected, rel=0.2)
    assert stats.effective_n(ar1(n, rho)) == pytest.approx(expected, rel=0.25)
    assert stats.effective_n(-ar1(n, 0.0)) <= n


def test_bic_difference_penalises_a_useless_parameter():
    assert stats.delta_bic_curve(1.0, 1.0, 100.0, 1) == pytest.approx(math.log(100.0))
    assert stats.delta_bic_curve(0.5, 1.0, 100.0, 1) == pytest.approx(100 * math.log(0.5) + math.log(100.0))
    assert stats.delta_bic_known(2.0, 10.0, 4, 1) == pytest.approx(-8.0 + math.log(4))


def test_noise_sd_ignores_a_smooth_signal():
    t = np.linspace(0, 3, 1500)
    rng = np.random.default_rng(1)
    y = 5 * np.sin(2 * t) + 3 * t + rng.normal(0, 0.05, t.size)
    assert stats.noise_sd(y) == pytest.approx(0.05, rel=0.08)


def test_interleaved_blocks_partition_contiguously():
    mask = stats.interleaved_blocks(100, 10)
    assert mask.sum() == 50
    assert mask[:10].all() and not mask[10:20].any() and mask[90:].sum() == 0
    assert np.count_nonzero(np.diff(mask.astype(int))) == 9


def test_quadratic_vertex_of_a_parabola_and_at_the_ends():
    x = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    assert stats.quadratic_vertex(x, (x - 2.3) ** 2) == pytest.approx(2.3)
    assert stats.quadratic_vertex(x, (x - 0.4) ** 2 + 1) == pytest.approx(0.4)
    # minimum beyond the grid: stays inside the bracket
    assert stats.quadratic_vertex(x, (x - 9.0) ** 2) == pytest.approx(4.0)
    # parabola opening downwards: the lowest point
    assert stats.quadratic_vertex(x, -((x - 2.0) ** 2)) in (0.0, 4.0)


def test_grid_then_refine_finds_a_narrow_minimum_among_shallow_ones():
    def loss(v):
        return 1.0 - math.exp(-((v - 0.337) / 0.01) ** 2) + 0.05 * math.sin(40 * v) ** 2
    assert stats.grid_then_refine(loss, -2.0, 2.0, log=False) == pytest.approx(0.337, abs=2e-3)
    assert stats.grid_then_refine(lambda v: (math.log(v) - math.log(3e4)) ** 2, 1e2, 1e8, log=True) == pytest.approx(3e4, rel=1e-4)


def test_measured_curve_from_displacement_and_refusals():
    df = pd.DataFrame({"displacement_m": np.linspace(0, 2e-3, 20), "force_N": np.ones(20)})
    m = curve_from_table(df, speed_m_s=2e-3)
    assert m.kind == "curve" and m.time_s[-1] == pytest.approx(1.0)
    with pytest.raises(CaseError):
        curve_from_table(df.drop(columns="force_N"), 2e-3)
    with pytest.raises(CaseError):
        curve_from_table(df.iloc[::-1], 2e-3)


def test_peaks_file_maps_first_and_second_peak():
    df = pd.DataFrame({"peak": ["first", "second"], "force_N": [20.8, 28.9], "time_s": [2.63, 3.93]})
    m = peaks_from_table(df)
    assert m.peaks == {"first_peak_force_N": 20.8, "first_peak_time_s": 2.63,
                       "max_force_N": 28.9, "max_force_time_s": 3.93}
    with pytest.raises(CaseError):
        peaks_from_table(df.iloc[:1])


def _search(response, target, start=1.0, steps=10):
    """Run next_scale on an analytic response until it stops: the history and the reason."""
    history = [(start, response(start))]
    for _ in range(steps):
        scale, why = recalibrate.next_scale(history, target)
        if scale is None:
            return history, why
        history.append((scale, response(scale)))
    raise AssertionError(f"no stop after {steps} steps: {history}")


def test_the_stiffness_search_meets_a_power_law_within_tolerance_in_a_few_runs():
    history, why = _search(lambda s: 2.0 * s**0.5, 1.2)
    assert "within" in why and len(history) - 1 <= recalibrate.MAX_RUNS
    assert history[-1][1] == pytest.approx(1.2, rel=recalibrate.REL_TOL)
    assert history[-1][0] == pytest.approx(0.6**2, rel=0.03)


def test_the_stiffness_search_stops_when_the_response_falls_with_stiffness():
    history, why = _search(lambda s: 2.0 / s, 1.0)
    assert "does not rise" in why and len(history) == 2


def test_the_stiffness_search_stops_at_the_allowed_factors():
    history, why = _search(lambda s: 2.0 * s**0.01, 1.0)
    assert "beyond the allowed factors" in why
    assert history[-1][0] == pytest.approx(recalibrate.SCALE_BOUNDS[0])


def test_a_snap_back_through_a_compliant_machine_keeps_the_peak_force():
    # A model curve sampled every 2 ms at 2 mm/s: a rise to 29 N, a drop to 5 N within 20 ms,
    # a tail. Through a 4,500 N/m machine the drop outruns the crosshead, so the drop's and most
    # of the tail's samples stand at one recorded time (a snap-back); the peak must keep the
    # model's own force and move by F / (k v), the times alone changing.
    speed, k = 2e-3, 4500.0
    t = np.arange(0.0, 4.0, 2e-3)
    f = np.where(t < 1.6, 29.0 * t / 1.6, np.where(t < 1.62, 29.0 - 24.0 * (t - 1.6) / 0.02, 5.0))
    recorded = compliance_times(t, f, k, speed)
    assert np.mean(np.diff(recorded) == 0) > 0.5   # most samples stand still
    model = curve_features(t, f, speed)
    target = PeaksTarget(peaks_from_table(pd.DataFrame({"peak": ["first", "second"], "force_N": [20.0, 29.0],
                                                        "time_s": [2.0, 4.0]})), speed, 1.0, 0.1,
                         model_window=smoothing_window(t * speed))
    seen = target.predict(recorded, f)
    assert seen["max_force_N"] == pytest.approx(model["max_force_N"], rel=1e-12)
    assert seen["max_force_time_s"] == pytest.approx(model["max_force_time_s"] + model["max_force_N"] / (k * speed),
                                                     abs=2e-3 + 1e-9)
    # Smoothed over the recorded travel instead, the window follows the standing samples'
    # spacing (here none at all) and the peak is no longer the model's.
    assert abs(curve_features(recorded, f, speed)["max_force_N"] / model["max_force_N"] - 1.0) > 0.01
