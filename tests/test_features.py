"""Features against curves whose answers are known in closed form."""

import numpy as np
import pandas as pd
import pytest

from tomatodem.features import features, find_force_peaks, initial_slope, moving_average


def two_peak_curve(noise=0.0, seed=0, n=2001):
    """A rise to a first peak of 20 N at 4 mm and a second of 29 N at 7 mm (Gaussian bumps)."""
    x = np.linspace(0.0, 10e-3, n)
    f = 20.0 * np.exp(-0.5 * ((x - 4e-3) / 0.6e-3) ** 2) + 29.0 * np.exp(-0.5 * ((x - 7e-3) / 0.6e-3) ** 2)
    f += np.random.default_rng(seed).normal(0.0, noise, n)
    return pd.DataFrame({"time_s": x / 2e-3, "displacement_m": x, "force_N": f,
                         "bonds_intact": np.linspace(1000, 700, n).astype(int)})


def test_moving_average_matches_direct_mean():
    v = np.random.default_rng(1).normal(size=50)
    got = moving_average(v, 5)
    want = [v[max(0, i - 2): i + 3].mean() for i in range(50)]
    np.testing.assert_allclose(got, want, rtol=1e-12)


def test_two_peaks_found_at_their_positions():
    feats = features(two_peak_curve())
    assert feats["n_peaks"] == 2
    assert feats["first_peak_displacement_m"] == pytest.approx(4e-3, abs=0.02e-3)
    assert feats["max_force_displacement_m"] == pytest.approx(7e-3, abs=0.02e-3)
    assert feats["first_peak_time_s"] == pytest.approx(2.0, abs=0.01)
    # Smoothing over 0.1 mm of a bump of sigma 0.6 mm lowers the top by < 0.2 %.
    assert feats["max_force_N"] == pytest.approx(29.0 + 20.0 * np.exp(-0.5 * 25), rel=3e-3)
    assert feats["bonds_broken"] == 300


def test_noise_makes_no_extra_peaks_and_little_bias():
    clean = features(two_peak_curve())
    noisy = features(two_peak_curve(noise=0.5, seed=3))
    assert noisy["n_peaks"] == 2
    assert noisy["max_force_N"] == pytest.approx(clean["max_force_N"], abs=0.3)
    assert noisy["first_peak_displacement_m"] == pytest.approx(4e-3, abs=0.1e-3)


def test_initial_slope_of_a_ramp():
    x = np.linspace(0, 1e-3, 101)
    f = 5e3 * x
    assert initial_slope(x, f, 100) == pytest.approx(5e3, rel=1e-9)


def test_work_is_the_area_under_the_curve():
    x = np.linspace(0, 2e-3, 1001)
    table = pd.DataFrame({"time_s": x, "displacement_m": x, "force_N": np.full_like(x, 10.0),
                          "bonds_intact": np.zeros_like(x, int)})
    assert features(table)["work_J"] == pytest.approx(10.0 * 2e-3, rel=1e-12)


def test_monotone_rise_peaks_at_the_end():
    x = np.linspace(0, 1e-3, 200)
    idx, _ = find_force_peaks(x, x * 1e4)
    assert list(idx) == [199]


def test_flat_zero_force_has_no_peaks():
    x = np.linspace(0, 1e-3, 50)
    table = pd.DataFrame({"time_s": x, "displacement_m": x, "force_N": np.zeros(50), "bonds_intact": np.ones(50, int)})
    feats = features(table)
    assert feats["n_peaks"] == 0 and np.isnan(feats["max_force_N"])
