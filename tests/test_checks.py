import numpy as np
import pandas as pd
import pytest

from tomatodem.checks import curve_change


def curve(scale=1.0, shift=0.0):
    x = np.linspace(0, 8e-3, 4001)
    f = scale * 20 * np.exp(-0.5 * ((x - 4e-3 - shift) / 1e-3) ** 2)
    return pd.DataFrame({"displacement_m": x, "force_N": f})


def test_identical_curves_do_not_change():
    c = curve_change(curve(), curve())
    assert c["rms_change_pct"] == pytest.approx(0.0, abs=1e-12) and c["peak_change_pct"] == pytest.approx(0.0, abs=1e-9)


def test_a_scaled_curve_changes_by_its_scale():
    c = curve_change(curve(), curve(1.05))
    assert c["peak_change_pct"] == pytest.approx(5.0, rel=1e-3)
    # RMS of 0.05 f relative to max f: 5 % times the RMS of the unit bump over the window.
    x = np.linspace(0, 8e-3, 2000)
    bump = np.exp(-0.5 * ((x - 4e-3) / 1e-3) ** 2)
    assert c["rms_change_pct"] == pytest.approx(5.0 * np.sqrt(np.mean(bump**2)), rel=2e-3)


def test_the_change_can_stop_at_a_travel():
    early = curve()
    late = curve()
    late.loc[late["displacement_m"] > 6e-3, "force_N"] += 50.0
    assert curve_change(early, late, end_m=5.5e-3)["rms_change_pct"] == pytest.approx(0.0, abs=1e-9)
    assert curve_change(early, late)["rms_change_pct"] > 10
