"""The effects catalog: case sections, the measurement transforms, the specimen edits."""

import math

import numpy as np
import pytest

from tomatodem.case import load_case
from tomatodem.effects import (EFFECTS, EFFECTS_CATALOG, MEASUREMENT, PHYSICAL, anisotropic, apply_physical,
                               axial_factor, compliance_times, hollow, measured_curve, offset_times, physical_only,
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


def test_sample_is_zero_before_the_curve_and_holds_its_end():
    t = np.array([1.0, 2.0])
    f = np.array([3.0, 5.0])
    assert sample(t, f, [0.0, 1.5, 9.0]).tolist() == [0.0, 4.0, 5.0]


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
