"""The effects catalog: case sections, the measurement transforms, the specimen edits."""

import math

import numpy as np
import pytest

from tomatodem.case import load_case
from tomatodem.effects import (EFFECTS, EFFECTS_CATALOG, MEASUREMENT, PHYSICAL, anisotropic, apply_physical,
                               axial_factor, compliance_times, hollow, low_pass, measured_curve, offset_times, physical_only,
                               sample, with_effects)
from tomatodem.errors import CaseError
from tomatodem.specimen import build_specimen

SMALL = {"fidelity.segment_length_m": 2e-3}


@pytest.fixture(scope="module")
def small():
    case = load_case("paper-enhanced").with_values(SMALL)
    return case, build_specimen(case)


def test_catalog_has_both_kinds_and_every_effect_is_a_case_section():
    kinds = {e.kind for e in EFFECTS_CATALOG.values()}
    assert kinds == {MEASUREMENT, PHYSICAL} and len(EFFECTS_CATALOG) >= 6
    case = load_case("paper-enhanced")
    for name, effect in EFFECTS_CATALOG.items():
        assert effect.fit in effect.parameters and effect.signature
        lo, hi = effect.search
        value = math.sqrt(lo * hi) if effect.log_search else (lo + hi) / 2
        declared = with_effects(case, {name: {effect.fit: value}})
        assert declared.effects[name][effect.fit] == pytest.approx(value)
        assert EFFECTS[name] is effect.parameters


@pytest.mark.parametrize("name,params,field", [
    ("compliance", {"stiffness_N_m": -5.0}, "effects.compliance.stiffness_N_m"),
    ("bond_damping", {"damping_ratio": 1.5}, "effects.bond_damping.damping_ratio"),
    ("void_pith", {}, "effects.void_pith.void_radius_m"),
    ("anisotropy", {"axial_ratio": 2.0, "extra": 1.0}, "effects.anisotropy.extra"),
    ("wobble", {"x": 1.0}, "effects.wobble"),
])
def test_bad_effect_sections_name_the_field(name, params, field):
    with pytest.raises(CaseError) as err:
        with_effects(load_case("paper-enhanced"), {name: params})
    assert err.value.field == field


def test_compliance_delays_each_sample_by_force_over_k_v():
    t = np.linspace(0.0, 2.0, 201)
    f = 10.0 * np.sin(np.pi * t / 2.0) ** 2          # rises, then falls slowly enough: no snap-back
    k, v = 5e4, 2e-3                                 # k v = 100 N/s > the fastest fall, 15.7 N/s
    shifted = compliance_times(t, f, k, v)
    assert shifted == pytest.approx(t + f / (k * v))
    # the peak (t = 1 s, 10 N) is late by exactly F/(k v) = 0.1 s
    assert shifted[100] - t[100] == pytest.approx(10.0 / (k * v))


def test_compliance_snap_back_keeps_the_crosshead_still():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    f = np.array([0.0, 10.0, 0.0, 0.0])               # sudden failure after the peak
    shifted = compliance_times(t, f, 1.0, 1.0)        # t + F
    assert shifted.tolist() == [0.0, 11.0, 11.0, 11.0]  # crosshead at 11 until the blade catches up
    # read at a standing time, the force after the drop is the one recorded
    assert sample(shifted, f, [11.0]) == pytest.approx([0.0])


def test_offset_shifts_every_time_and_measured_curve_orders_compliance_first():
    t = np.array([0.0, 1.0, 2.0])
    f = np.array([0.0, 4.0, 2.0])
    assert offset_times(t, 0.5).tolist() == [0.5, 1.5, 2.5]
    both = {"compliance": {"stiffness_N_m": 2.0}, "trigger_offset": {"offset_s": 0.5}}
    got, _ = measured_curve(t, f, both, speed_m_s=1.0)
    assert got.tolist() == [0.5, 3.5, 3.5]             # t + F/2 (running max), then + 0.5


def test_sample_holds_the_first_force_before_the_curve_and_the_last_after():
    # a simulated curve starts at zero force (the blade's gap); through a load cell's zero offset
    # the recorder reads the offset before contact too
    t = np.array([1.0, 2.0, 3.0])
    assert sample(t, [0.0, 4.0, 5.0], [0.0, 1.5, 9.0]).tolist() == [0.0, 2.0, 5.0]
    assert sample(t, [0.7, 4.7, 5.7], [0.0, 1.5, 9.0]).tolist() == [0.7, 2.7, 5.7]


def test_the_low_pass_step_response_is_one_minus_exp():
    # an RC filter at rest, a unit input from just after t = 0: y(t) = 1 - exp(-t / tau) exactly,
    # on an uneven axis too
    t = np.concatenate([[0.0], np.sort(np.random.default_rng(4).uniform(0.0, 1.0, 300))])
    x = np.where(t > 0, 1.0, 0.0)
    tau = 0.07
    assert low_pass(t, x, tau) == pytest.approx(1.0 - np.exp(-t / tau), abs=1e-12)


def test_the_low_pass_on_an_even_axis_matches_scipy_lfilter():
    from scipy.signal import lfilter

    dt, tau = 2e-3, 0.03
    t = np.arange(0.0, 2.0, dt)
    x = np.sin(7 * t) + (t > 0.8) * 2.0
    a = math.exp(-dt / tau)
    ref, _ = lfilter([1 - a], [1, -a], x[1:], zi=[a * x[0]])
    assert low_pass(t, x, tau)[1:] == pytest.approx(ref, abs=1e-12)
    assert low_pass(t, x, 0.0).tolist() == x.tolist()
    # a standing time passes the force on unchanged
    assert low_pass([0.0, 1.0, 1.0], [0.0, 4.0, 1.0], 1.0)[2] == pytest.approx(low_pass([0.0, 1.0], [0.0, 4.0], 1.0)[1])


def test_zero_offset_adds_a_constant_and_the_chain_order():
    t = np.array([0.0, 1.0, 2.0])
    f = np.array([0.0, 4.0, 2.0])
    got_t, got_f = measured_curve(t, f, {"zero_offset": {"force_N": 0.5}, "trigger_offset": {"offset_s": 1.0}}, 1.0)
    assert got_f.tolist() == [0.5, 4.5, 2.5] and got_t.tolist() == [1.0, 2.0, 3.0]
    # before the recording's first sample, the offset is read
    assert sample(got_t, got_f, [0.0]).tolist() == [0.5]
    # compliance uses the true force, not the offset one; the filter works on the recorded time
    chain = {"compliance": {"stiffness_N_m": 2.0}, "load_cell_filter": {"time_constant_s": 0.5},
             "zero_offset": {"force_N": 1.0}}
    ct, cf = measured_curve(t, f, chain, 1.0)
    assert ct.tolist() == compliance_times(t, f, 2.0, 1.0).tolist()
    assert cf == pytest.approx(low_pass(ct, f, 0.5) + 1.0)


def test_axial_factor_against_the_angle():
    rng = np.random.default_rng(3)
    v = rng.normal(size=(50, 3))
    theta = np.arccos(np.abs(v[:, 0]) / np.linalg.norm(v, axis=1))
    assert axial_factor(v, 3.0) == pytest.approx(1.0 + 2.0 * np.cos(theta) ** 2)
    assert axial_factor(np.array([[1.0, 0, 0], [0, 1.0, 0]]), 0.5).tolist() == [0.5, 1.0]


def test_anisotropic_scales_all_four_bond_values(small):
    _, spec = small
    out = anisotropic(spec, 2.5)
    i, j = spec.bonds[:, 0], spec.bonds[:, 1]
    factor = axial_factor(spec.positions[j] - spec.positions[i], 2.5)
    for name in ("bond_kn", "bond_ks", "bond_sigma", "bond_tau"):
        assert getattr(out, name) == pytest.approx(getattr(spec, name) * factor)
    assert out.bond_radius is spec.bond_radius


def test_hollow_removes_the_core_with_its_bonds(small):
    _, spec = small
    r_void = 1.0e-3
    out = hollow(spec, r_void)
    radial = np.hypot(spec.positions[:, 1], spec.positions[:, 2] - spec.diameter_m / 2)
    pith = spec.layer_names.index("pith")
    gone = (spec.layer == pith) & (radial < r_void)
    assert gone.sum() > 0 and len(out.radii) == len(spec.radii) - gone.sum()
    out_radial = np.hypot(out.positions[:, 1], out.positions[:, 2] - out.diameter_m / 2)
    assert not np.any((out.layer == pith) & (out_radial < r_void))
    # every surviving bond joins the same two particles as before (compare by position)
    kept = ~gone[spec.bonds].any(axis=1)
    assert len(out.bonds) == kept.sum()
    assert out.positions[out.bonds] == pytest.approx(spec.positions[spec.bonds[kept]])
    assert out.bond_kn == pytest.approx(spec.bond_kn[kept])


def test_hollow_refuses_a_void_wider_than_the_pith(small):
    _, spec = small
    with pytest.raises(CaseError) as err:
        hollow(spec, 2.5e-3)
    assert err.value.field == "effects.void_pith.void_radius_m"


def test_apply_physical_maps_fields_and_leaves_measurement_effects_out(small):
    case, spec = small
    declared = with_effects(case, {"bond_damping": {"damping_ratio": 0.3}, "blade_friction": {"static_friction": 0.9},
                                   "blade_edge": {"edge_radius_m": 2e-4}, "compliance": {"stiffness_N_m": 1e4}})
    applied, same = apply_physical(declared, spec)
    assert applied.bonds.damping_ratio == 0.3
    assert applied.contact.stem_steel.static_friction == 0.9
    assert applied.blade.edge_radius_m == 2e-4
    assert same is spec
    assert "compliance" not in physical_only(declared).effects
    assert "bond_damping" in physical_only(declared).effects
    assert apply_physical(case, spec) == (case, spec)


def test_every_effect_has_a_typical_range_with_its_source_and_flags_a_value_outside():
    for e in EFFECTS_CATALOG.values():
        assert e.typical is not None and e.typical.source and e.typical.lo <= e.typical.hi, e.name
        mid = math.sqrt(e.typical.lo * e.typical.hi) if e.typical.lo > 0 else (e.typical.lo + e.typical.hi) / 2
        assert e.typical.flag(e.name, mid) is None
    # the paper's peaks once gave a machine compliance of 8,567 N/m (issue 20)
    flag = EFFECTS_CATALOG["compliance"].typical.flag("compliance", 8567.0)
    assert flag.startswith("compliance 8.57 kN/m is below the typical 100 kN/m")
    assert "far softer than a testing machine" in flag and "deformation of the specimen" in flag
    assert EFFECTS_CATALOG["zero_offset"].typical.flag("zero_offset", 0.5) is None
    assert "force level the model lacks" in EFFECTS_CATALOG["zero_offset"].typical.flag("zero_offset", 4.0)
