import numpy as np
import pandas as pd
import pytest

from tomatodem.checks import curve_change, failure_end_m, segment_verdict, speedup_verdict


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


def test_failure_end_is_the_largest_force():
    assert failure_end_m(curve(shift=1e-3)) == pytest.approx(5e-3, abs=8e-3 / 2000)


def test_speedup_verdict_judges_the_loading_and_reports_the_rest_beside_the_roundoff_floor():
    slow = curve()
    # Identical up to failure (the peak at 4 mm), a scatter of fragments after it.
    fast = curve()
    after = fast["displacement_m"] > 4.5e-3
    fast.loc[after, "force_N"] += 3.0 * np.sin(fast.loc[after, "displacement_m"] * 4e3)
    twin = fast.copy()
    twin.loc[after, "force_N"] -= 6.0 * np.sin(twin.loc[after, "displacement_m"] * 4e3)
    verdict = speedup_verdict(slow, fast, twin, 3.0)
    assert verdict["to_failure"]["end_m"] == pytest.approx(4e-3, abs=8e-3 / 2000)
    assert verdict["to_failure"]["rms_change_pct"] == pytest.approx(0.0, abs=1e-9)
    assert verdict["whole"]["rms_change_pct"] > 3.0
    assert verdict["roundoff_floor"]["rms_change_pct"] > verdict["whole"]["rms_change_pct"]
    assert verdict["within_tolerance"]
    # A loading curve 5 % off fails, whatever happens after failure.
    assert not speedup_verdict(slow, curve(1.05), twin, 3.0)["within_tolerance"]
    # So does one that reaches the same peak later (a rate effect on the loading).
    assert not speedup_verdict(slow, curve(shift=0.3e-3), twin, 3.0)["within_tolerance"]


def plateau(peak_at):
    """Ramp to 19 N at 3 mm, a plateau, a 1 N peak 0.3 mm wide at ``peak_at``, then failure."""
    x = np.linspace(0, 8e-3, 4001)
    f = 19 * np.minimum(x / 3e-3, 1.0) + np.maximum(0.0, 1 - np.abs(x - peak_at) / 0.3e-3)
    f[x > peak_at + 0.3e-3] = 5.0
    return pd.DataFrame({"displacement_m": x, "force_N": f})


def test_a_peak_reached_a_little_later_is_the_same_peak_not_a_lower_one():
    # Cut at the slow run's failure, the later peak would count as the plateau, 5 % low.
    late = speedup_verdict(plateau(4e-3), plateau(4.4e-3), plateau(4.4e-3), 3.0)
    assert late["to_failure"]["peak_change_pct"] < -3.0
    assert late["whole"]["peak_change_pct"] == pytest.approx(0.0, abs=0.1)
    assert late["to_failure"]["rms_change_pct"] < 3.0 and late["within_tolerance"]


def test_segment_verdict_compares_means_and_reports_their_standard_error():
    v = segment_verdict([28.0, 35.0, 34.0], [32.0, 33.0, 30.0], 5.0)
    assert v["peak_change_pct"] == pytest.approx(100 * (97 / 3 - 95 / 3) / (95 / 3))
    se = np.sqrt(np.var([28.0, 35.0, 34.0], ddof=1) / 3 + np.var([32.0, 33.0, 30.0], ddof=1) / 3)
    assert v["standard_error_pct"] == pytest.approx(100 * se / (95 / 3))
    assert v["within_tolerance"]
    assert not segment_verdict([28.0], [32.0], 5.0)["within_tolerance"]          # one run each: -12.5 %
    assert np.isnan(segment_verdict([28.0], [32.0], 5.0)["standard_error_pct"])
