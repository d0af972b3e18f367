import numpy as np
import pandas as pd
import pytest

from tomatodem.checks import (RULE, compare_settings, curve_change, ensemble_stats, failure_end_m, judge,
                              loading_changes, overall, paired_difference)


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


def test_ensemble_stats_is_mean_sd_n_without_the_runs_that_lack_the_feature():
    e = ensemble_stats([30.0, 32.0, None, 34.0, float("nan")])
    assert e["n"] == 3 and e["mean"] == pytest.approx(32.0) and e["sd"] == pytest.approx(2.0)
    one = ensemble_stats([5.0])
    assert one["n"] == 1 and one["mean"] == 5.0 and np.isnan(one["sd"])


# By hand: differences 0.6, 0.0, 1.0 N; mean 0.5333, sd sqrt(0.50667 / 2) = 0.50332, on a mean of 32 N.
REF, OTHER = [30.0, 32.0, 34.0], [30.6, 32.0, 35.0]
T2, T3, T6, T7 = 4.302653, 3.182446, 2.446912, 2.364624   # Student's t, 0.975, at 2, 3, 6, 7 df (tables)


def test_the_paired_difference_is_taken_within_each_packing():
    d = paired_difference(REF, OTHER)
    assert d["n"] == 3 and d["mean"] == pytest.approx(1.6 / 3) and d["sd"] == pytest.approx(0.503322, rel=1e-5)
    assert d["se"] == pytest.approx(0.503322 / np.sqrt(3), rel=1e-5)
    assert d["mean_pct"] == pytest.approx(100 * (1.6 / 3) / 32) and d["sd_pct"] == pytest.approx(1.572882, rel=1e-5)
    assert d["rms"] == pytest.approx(np.sqrt((0.36 + 1.0) / 3))
    assert d["values_pct"] == pytest.approx([1.875, 0.0, 3.125])
    # Unpaired, the packings' own scatter (sd 2 N) would swamp a 0.5 N effect; paired it does not.
    assert d["se"] < 0.2 * np.sqrt(2 * 4.0 / 3)
    # A packing where one run lacks the feature leaves the pair out, scale included.
    gap = paired_difference([30.0, None, 34.0], [30.6, 32.0, 35.0])
    assert gap["n"] == 2 and gap["mean_pct"] == pytest.approx(100 * 0.8 / 32)
    with pytest.raises(ValueError):
        paired_difference([1.0, 2.0], [1.0])


def test_judge_follows_the_rule_by_hand():
    d = paired_difference(REF, OTHER)
    j = judge(d["mean_pct"], d["sd_pct"], d["n"], 3.0)
    assert j["uncertainty_pct"] == pytest.approx(1.572882 / np.sqrt(3), rel=1e-5)
    assert j["half_width_pct"] == pytest.approx(T2 * 1.572882 / np.sqrt(3), rel=1e-5)
    # 1.667 + 3.907 > 3 > 1.667 - 3.907: unresolved; t(k-1) 1.5729 / sqrt(k) < 3 - 1.667 first at k = 8.
    assert j["verdict"] == "unresolved"
    assert T6 * 1.572882 / np.sqrt(7) > 3 - 5 / 3 > T7 * 1.572882 / np.sqrt(8) and j["packings_needed"] == 8
    assert judge(0.2, 0.5, 4, 3.0)["verdict"] == "within"                       # 0.2 + T3 * 0.25 = 1.0
    # The chaos floor bounds the uncertainty from below: 0.2 + T3 * 2 / 2 = 3.38 > 3.
    floored = judge(0.2, 0.5, 4, 3.0, floor_pct=2.0)
    assert floored["verdict"] == "unresolved" and floored["half_width_pct"] == pytest.approx(T3, rel=1e-6)
    assert judge(-10.0, 1.0, 3, 5.0)["verdict"] == "outside"                    # 10 - T2 / sqrt(3) = 7.5 > 5
    assert judge(-10.0, 1.0, 3, 5.0)["packings_needed"] is None
    one = judge(1.0, float("nan"), 1, 5.0)
    assert one["verdict"] == "unresolved" and one["packings_needed"] is None and np.isnan(one["half_width_pct"])
    assert "t*u" in RULE and "round-off floor" in RULE


def test_overall_is_outside_if_any_is_and_within_only_if_all_are():
    assert overall(["within", "within"]) == "within"
    assert overall(["within", "unresolved"]) == "unresolved"
    assert overall(["unresolved", "outside", "within"]) == "outside"
    assert overall([]) == "unresolved"


def test_compare_settings_summarises_each_setting_and_judges_only_the_judged_features():
    ref = [{"max_force_N": r, "n_peaks": 1, "label": "x"} for r in REF]
    oth = [{"max_force_N": o, "n_peaks": 2, "label": "x"} for o in OTHER]
    twin = [{"max_force_N": o + dt, "n_peaks": 2, "label": "x"} for o, dt in zip(OTHER, [0.32, -0.32, 0.0])]
    out = compare_settings(("slow", ref), ("fast", oth), ("max_force_N",), 3.0, floor=("twin", twin))
    assert "label" not in out and set(out) == {"max_force_N", "n_peaks"}
    e = out["max_force_N"]
    assert e["slow"]["mean"] == pytest.approx(32.0) and e["fast"]["sd"] == pytest.approx(np.std(OTHER, ddof=1))
    assert e["twin"]["n"] == 3 and e["difference"]["mean_pct"] == pytest.approx(100 * (1.6 / 3) / 32)
    # Floor: 0.32, -0.32, 0 N on the fast mean 32.5333 N: RMS 0.26128 N = 0.80311 %, below the sd 1.5729 %.
    assert e["roundoff_floor"]["rms_pct"] == pytest.approx(100 * np.sqrt(2 * 0.32**2 / 3) / (97.6 / 3))
    assert e["judgement"]["half_width_pct"] == pytest.approx(T2 * 1.572882 / np.sqrt(3), rel=1e-5)
    assert "judgement" not in out["n_peaks"] and out["n_peaks"]["difference"]["mean"] == 1.0
    loud = [{"max_force_N": o + dt} for o, dt in zip(OTHER, [3.2, -3.2, 0.0])]        # a floor above the scatter
    j = compare_settings(("slow", ref), ("fast", oth), ("max_force_N",), 3.0, floor=("twin", loud))["max_force_N"]
    assert j["judgement"]["uncertainty_pct"] == pytest.approx(j["roundoff_floor"]["rms_pct"] / np.sqrt(3))


def test_loading_changes_judge_the_loading_and_report_the_rest_beside_the_roundoff_floor():
    slow = curve()
    # Identical up to failure (the peak at 4 mm), a scatter of fragments after it.
    fast = curve()
    after = fast["displacement_m"] > 4.5e-3
    fast.loc[after, "force_N"] += 3.0 * np.sin(fast.loc[after, "displacement_m"] * 4e3)
    twin = fast.copy()
    twin.loc[after, "force_N"] -= 6.0 * np.sin(twin.loc[after, "displacement_m"] * 4e3)
    c = loading_changes([slow, slow], [fast, fast], [twin, twin], 3.0)
    assert [p["end_m"] for p in c["per_packing"]] == pytest.approx([4e-3, 4e-3], abs=8e-3 / 2000)
    assert c["loading_rms_pct"]["mean"] == pytest.approx(0.0, abs=1e-9) and c["loading_rms_pct"]["n"] == 2
    assert c["whole_rms_pct"]["mean"] > 3.0 and c["whole_floor_rms_pct"]["mean"] > c["whole_rms_pct"]["mean"]
    assert c["judgement"]["verdict"] == "within"
    # A loading curve 20 % stiffer on every packing fails, whatever happens after failure (a 5 % one
    # moves the loading by 2.4 % RMS: the peak feature, judged beside it, catches that) ...
    off = loading_changes([slow, slow], [curve(1.2), curve(1.2)], [twin, twin], 3.0)
    assert off["judgement"]["verdict"] == "outside"
    # ... and so does one that reaches the same peak later (a rate effect on the loading).
    late = loading_changes([slow] * 3, [curve(shift=0.3e-3)] * 3, [twin] * 3, 3.0)
    assert late["judgement"]["verdict"] == "outside"
    # One packing off and one not: the mean is 4.7 % and the interval far wider: unresolved.
    mixed = loading_changes([slow, slow], [fast, curve(1.2)], [twin, twin], 3.0)
    assert mixed["judgement"]["verdict"] == "unresolved"
