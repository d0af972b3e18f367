"""The common bond-stiffness factor and its search (campaign re-centring, diagnosis
recalibration) against analytic responses."""

import math

import pytest

from tomatodem import stiffness
from tomatodem.case import load_case

BOUNDS = (1e-2, 1e4)


def test_scaling_multiplies_every_kn_and_ks_and_nothing_else():
    case = load_case("paper-enhanced")
    values = stiffness.scaled_values(case, 40.0)
    assert len(values) == 2 * len(case.bond_type_names)
    scaled = stiffness.scaled(case, 40.0)
    for name in case.bond_type_names:
        assert scaled.bonds[name].kn_N_m3 == pytest.approx(40 * case.bonds[name].kn_N_m3, rel=1e-15)
        assert scaled.bonds[name].ks_N_m3 == pytest.approx(40 * case.bonds[name].ks_N_m3, rel=1e-15)
        assert scaled.bonds[name].sigma_max_Pa == case.bonds[name].sigma_max_Pa
    assert scaled.get("bonds.radius_m") == case.get("bonds.radius_m")


def test_a_power_law_is_met_in_one_secant_step():
    # F = 0.4 s^1.07, the measured bonded regime: the log secant through two points is exact.
    law = lambda s: 0.4 * s**1.07
    scale, why = stiffness.next_scale([(30.0, law(30.0)), (100.0, law(100.0))], 28.9, 0.01, BOUNDS)
    assert why == "" and law(scale) == pytest.approx(28.9, rel=1e-12)


def test_untrusted_points_give_no_slope():
    # From Table 1 the force is the contacts' (1.8 N, barely feels the factor): a secant through
    # it and a bonded point would overshoot, so the step assumes proportionality instead.
    history = [(1.0, 1.8), (16.0, 9.0)]
    scale, _ = stiffness.next_scale(history, 28.9, 0.1, BOUNDS, trusted_fraction=0.25)
    assert scale == pytest.approx(16.0 * 28.9 / 9.0)
    secant, _ = stiffness.next_scale(history, 28.9, 0.1, BOUNDS)
    slope = math.log(9.0 / 1.8) / math.log(16.0)
    assert secant == pytest.approx(16.0 * (28.9 / 9.0) ** (1 / slope))


def test_a_bracket_is_kept_by_false_position():
    # The campaign's own re-centring history: 30.1x gave 12.36 N, 70.4x gave 33.8 N.
    history = [(1.0, 0.959), (30.1, 12.36), (70.4, 33.8)]
    scale, _ = stiffness.next_scale(history, 28.9, 0.1, BOUNDS, trusted_fraction=0.25)
    slope = math.log(33.8 / 12.36) / math.log(70.4 / 30.1)
    assert 30.1 < scale < 70.4
    assert scale == pytest.approx(70.4 * (28.9 / 33.8) ** (1 / slope))


def test_the_search_stops_within_tolerance_and_at_its_bounds():
    assert stiffness.next_scale([(5.0, 29.0)], 28.9, 0.01, BOUNDS) == (None, "within 1% of the target")
    scale, why = stiffness.next_scale([(1.0, 1e-5)], 28.9, 0.01, BOUNDS)
    assert scale == pytest.approx(BOUNDS[1])
    scale, why = stiffness.next_scale([(1.0, 1e-5), (BOUNDS[1], 2e-5)], 28.9, 0.01, BOUNDS)
    assert scale is None and "beyond the allowed factors" in why


def test_with_nothing_trusted_the_search_steps_on_from_the_furthest_factor():
    # Measured at 12 mm: the contacts' force fell from 6.6 N at x1 to 3.4 N at x4.35. Stepping
    # from the closest point (x1) would propose x4.35 again and stall.
    history = [(1.0, 6.641), (4.35, 3.435)]
    scale, why = stiffness.next_scale(history, 28.9, 0.1, BOUNDS, trusted_fraction=0.25)
    assert why == "" and scale == pytest.approx(4.35 * 28.9 / 3.435)
