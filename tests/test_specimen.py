"""The specimen contract, checked directly on built specimens (10 mm segments unless stated)."""

import math
import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial import cKDTree

from tomatodem.case import load_case
from tomatodem.errors import CaseError
from tomatodem.specimen import (
    build_packing, build_specimen, packing_key, specimen_from_packing, specimen_length_m,
)

# 10 mm segments, whatever the built-in quick preset is: below about 7 mm the one-particle
# epidermis cannot reach the 0.55 solid fraction (docs/specimen.md).
SEGMENT = {"fidelity.segment_length_m": 10e-3}
ENHANCED = load_case("paper-enhanced").with_values(SEGMENT)
TRADITIONAL = load_case("paper-traditional").with_values(SEGMENT)


@pytest.fixture(scope="module")
def enhanced():
    return build_specimen(ENHANCED)


@pytest.fixture(scope="module")
def traditional():
    return build_specimen(TRADITIONAL)


def brute_force_pairs(positions, reach):
    """Every pair (i < j) with centre distance < reach[i, j], by direct all-pairs distances."""
    found = []
    for start in range(0, len(positions), 400):
        block = positions[start:start + 400]
        d = np.linalg.norm(block[:, None, :] - positions[None, :, :], axis=2)
        i, j = np.nonzero(d < reach(slice(start, start + 400)))
        i = i + start
        keep = i < j
        found.append(np.column_stack([i[keep], j[keep]]))
    return np.concatenate(found)


def test_default_length_is_the_segment_at_quick_and_the_stem_at_paper_fidelity(enhanced):
    assert enhanced.length_m == ENHANCED.fidelity.segment_length_m == 10e-3
    assert specimen_length_m(ENHANCED.with_values({"fidelity.preset": "paper"})) == ENHANCED.stem.length_m


@pytest.mark.parametrize("which", ["enhanced", "traditional"])
def test_every_particle_lies_inside_its_layer_annulus_and_the_stem_length(which, request):
    s = request.getfixturevalue(which)
    case = ENHANCED if which == "enhanced" else TRADITIONAL
    rho = np.hypot(s.positions[:, 1], s.positions[:, 2] - case.stem.diameter_m / 2)
    eps = 1e-12
    for k, name in enumerate(case.layer_names):
        mine = s.layer == k
        r = case.layers[name].particle_diameter_m / 2
        assert mine.sum() > 0
        np.testing.assert_array_equal(s.radii[mine], r)
        assert rho[mine].max() <= case.layers[name].outer_radius_m - r + eps
        if case.layers[name].inner_radius_m > 0:
            assert rho[mine].min() >= case.layers[name].inner_radius_m + r - eps
    assert np.all(np.abs(s.positions[:, 0]) <= s.length_m / 2 - s.radii + eps)


@pytest.mark.parametrize("which", ["enhanced", "traditional"])
def test_solid_fraction_of_every_layer_is_at_least_055(which, request):
    s = request.getfixturevalue(which)
    case = ENHANCED if which == "enhanced" else TRADITIONAL
    for k, name in enumerate(case.layer_names):
        layer = case.layers[name]
        solid = np.sum(4 / 3 * math.pi * s.radii[s.layer == k] ** 3)
        annulus = math.pi * (layer.outer_radius_m**2 - layer.inner_radius_m**2) * s.length_m
        assert solid / annulus >= 0.55, name
        assert s.solid_fractions()[name] == pytest.approx(solid / annulus)


def test_no_two_particles_overlap_by_more_than_2_percent_of_the_smaller_radius(enhanced):
    s = enhanced
    r = s.radii
    # all pairs, across layers too, by direct distances
    worst = 0.0
    for start in range(0, len(r), 400):
        block = slice(start, start + 400)
        d = np.linalg.norm(s.positions[block, None, :] - s.positions[None, :, :], axis=2)
        overlap = r[block, None] + r[None, :] - d
        overlap[np.arange(overlap.shape[0]), np.arange(start, start + overlap.shape[0])] = -np.inf
        worst = max(worst, float((overlap / np.minimum(r[block, None], r[None, :])).max()))
    assert 0 < worst <= 0.02
    assert s.largest_overlap()[1] == pytest.approx(worst)


def test_the_packing_is_random_not_a_lattice(enhanced):
    s = enhanced
    pith = s.bond_type_names.index("pith_pith")
    b = s.bonds[s.bond_type == pith]
    v = s.positions[b[:, 1]] - s.positions[b[:, 0]]
    d = np.linalg.norm(v, axis=1)
    # A lattice has a few discrete neighbour distances; a random packing fills the whole
    # bonding range from contact to 1.25 x contact.
    counts, _ = np.histogram(d / (2 * 0.25e-3), bins=10, range=(0.99, 1.25))
    assert counts.min() > 0.01 * len(d)
    # and its bond directions are isotropic: <cos^2> to any axis is 1/3
    cos2 = (v / d[:, None]) ** 2
    np.testing.assert_allclose(cos2.mean(axis=0), 1 / 3, atol=0.03)


def test_bonds_are_exactly_the_pairs_within_the_contact_radius(enhanced):
    s = enhanced
    f = ENHANCED.bonds.contact_radius_factor
    expected = brute_force_pairs(s.positions, lambda rows: f * (s.radii[rows, None] + s.radii[None, :]))
    expected = expected[np.lexsort((expected[:, 1], expected[:, 0]))]
    assert s.bonds.dtype == np.int32 and s.bonds.shape[1] == 2
    np.testing.assert_array_equal(s.bonds, expected)


@pytest.mark.parametrize("which", ["enhanced", "traditional"])
def test_every_particle_is_bonded_to_the_rest(which, request):
    # a particle without a bond would be loose debris in the bonded stem
    s = request.getfixturevalue(which)
    assert np.bincount(s.bonds.ravel(), minlength=len(s.radii)).min() >= 1


def test_bond_types_are_the_layer_pairs_and_non_adjacent_layers_never_bond(enhanced):
    s = enhanced
    names = s.bond_type_names
    assert names == ENHANCED.bond_type_names
    la, lb = s.layer[s.bonds[:, 0]], s.layer[s.bonds[:, 1]]
    for t, name in enumerate(names):
        mine = s.bond_type == t
        assert mine.sum() > 0, name
        got = {f"{s.layer_names[a]}_{s.layer_names[b]}" for a, b in zip(np.minimum(la, lb)[mine], np.maximum(la, lb)[mine])}
        assert got == {name}
    pith, epidermis = s.layer == 0, s.layer == 2
    gap = cKDTree(s.positions[pith]).query(s.positions[epidermis])[0].min()
    assert gap > ENHANCED.bonds.contact_radius_factor * (0.25e-3 + 0.5e-3)


def test_per_bond_parameters_come_from_the_bond_type(enhanced):
    s = enhanced
    for t, name in enumerate(s.bond_type_names):
        mine = s.bond_type == t
        params = ENHANCED.bonds[name]
        np.testing.assert_array_equal(s.bond_kn[mine], params.kn_N_m3)
        np.testing.assert_array_equal(s.bond_ks[mine], params.ks_N_m3)
        np.testing.assert_array_equal(s.bond_sigma[mine], params.sigma_max_Pa)
        np.testing.assert_array_equal(s.bond_tau[mine], params.tau_max_Pa)
    np.testing.assert_array_equal(s.bond_radius, ENHANCED.bonds.radius_m)


def test_counts_list_every_layer_and_type_and_sum_to_the_totals(enhanced):
    c = enhanced.counts()
    assert list(c["particles"]) == list(ENHANCED.layer_names)
    assert list(c["bonds"]) == list(ENHANCED.bond_type_names)
    assert sum(c["particles"].values()) == len(enhanced.radii)
    assert sum(c["bonds"].values()) == len(enhanced.bonds)


def test_same_seed_gives_identical_arrays(enhanced):
    again = build_specimen(ENHANCED)
    assert again.digest() == enhanced.digest()
    for name in ("positions", "radii", "layer", "bonds", "bond_type", "bond_kn"):
        assert getattr(again, name).tobytes() == getattr(enhanced, name).tobytes()


_DIGEST_IN_A_FRESH_PROCESS = """
from tomatodem.case import load_case
from tomatodem.specimen import build_specimen
print(build_specimen(load_case("paper-enhanced"), 4e-3).digest())
"""


def test_the_packing_does_not_depend_on_the_process_or_the_thread_count():
    expected = build_specimen(ENHANCED, 4e-3).digest()
    for threads in ("1", "2"):
        env = {**os.environ, "OMP_NUM_THREADS": threads, "OPENBLAS_NUM_THREADS": threads, "MKL_NUM_THREADS": threads}
        out = subprocess.run([sys.executable, "-c", _DIGEST_IN_A_FRESH_PROCESS], env=env, capture_output=True,
                             text=True, check=True).stdout.strip()
        assert out == expected, threads


def test_another_seed_gives_another_packing_with_counts_within_2_percent(enhanced):
    other = build_specimen(ENHANCED.with_values({"meta.seed": 2}))
    assert other.digest() != enhanced.digest()
    assert not np.array_equal(other.positions[:100], enhanced.positions[:100])
    for kind in ("particles", "bonds"):
        for name, n in enhanced.counts()[kind].items():
            assert other.counts()[kind][name] == pytest.approx(n, rel=0.02 if n > 1000 else 0.05), name
        assert sum(other.counts()[kind].values()) == pytest.approx(sum(enhanced.counts()[kind].values()), rel=0.02)


def test_packing_key_depends_on_geometry_and_seed_only():
    key = packing_key(ENHANCED)
    assert packing_key(ENHANCED.with_values({"bonds.xylem_xylem.kn_N_m3": 1e8, "bonds.radius_m": 3e-4})) == key
    assert packing_key(ENHANCED.with_values({"bonds.contact_radius_factor": 1.2})) == key
    assert packing_key(ENHANCED.with_values({"meta.seed": 2})) != key
    assert packing_key(ENHANCED.with_values({"layers.pith.outer_radius_m": 1.9e-3})) != key
    assert packing_key(ENHANCED, 20e-3) != key


def test_with_bond_parameters_keeps_the_packing_and_retakes_every_bond_value(enhanced):
    changed = ENHANCED.with_values({"bonds.xylem_xylem.kn_N_m3": 1.5e8, "bonds.radius_m": 3.0e-4})
    s = enhanced.with_bond_parameters(changed)
    assert s.positions is enhanced.positions
    np.testing.assert_array_equal(s.bonds, enhanced.bonds)
    xx = s.bond_type == s.bond_type_names.index("xylem_xylem")
    np.testing.assert_array_equal(s.bond_kn[xx], 1.5e8)
    np.testing.assert_array_equal(s.bond_kn[~xx], enhanced.bond_kn[~xx])
    np.testing.assert_array_equal(s.bond_radius, 3.0e-4)
    assert s.digest() != enhanced.digest()
    # and back again is the original, byte for byte
    assert s.with_bond_parameters(ENHANCED).digest() == enhanced.digest()


def test_with_bond_parameters_refinds_the_network_for_another_contact_radius(enhanced):
    s = enhanced.with_bond_parameters(ENHANCED.with_values({"bonds.contact_radius_factor": 1.2}))
    assert 0 < len(s.bonds) < len(enhanced.bonds)
    d = np.linalg.norm(s.positions[s.bonds[:, 1]] - s.positions[s.bonds[:, 0]], axis=1)
    assert np.all(d < 1.2 * (s.radii[s.bonds[:, 0]] + s.radii[s.bonds[:, 1]]))


def test_with_bond_parameters_refuses_a_case_with_other_geometry(enhanced):
    with pytest.raises(CaseError) as err:
        enhanced.with_bond_parameters(ENHANCED.with_values({"meta.seed": 5}))
    assert err.value.field == "layers"


def test_arrays_are_read_only_so_a_cached_packing_cannot_be_changed_through_a_specimen(enhanced):
    with pytest.raises(ValueError, match="read-only"):
        enhanced.positions[0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        enhanced.bond_kn[0] = 1.0


def test_a_cached_packing_gives_the_same_specimen_as_a_fresh_build(enhanced):
    packing = build_packing(ENHANCED)
    assert packing.key == packing_key(ENHANCED)
    assert specimen_from_packing(packing, ENHANCED).digest() == enhanced.digest()


def test_the_stem_rests_on_the_plane_z_0_centred_on_x_0(enhanced):
    s = enhanced
    bottom = (s.positions[:, 2] - s.radii).min()
    assert 0 <= bottom < 0.05e-3
    assert abs(s.positions[:, 0].mean()) < 0.2e-3
    assert abs(s.positions[:, 1].mean()) < 0.1e-3


@pytest.mark.parametrize("length", [0.9e-3, 60e-3, float("nan")])
def test_a_length_outside_one_particle_to_the_stem_is_refused(length):
    with pytest.raises(CaseError) as err:
        build_specimen(ENHANCED, length)
    assert err.value.field == "length_m"
    assert "0.001" in err.value.message and "0.05" in err.value.message


def test_a_contact_radius_that_would_bond_non_adjacent_layers_is_refused():
    thin = ENHANCED.with_values({"layers.pith.outer_radius_m": 2.3e-3, "bonds.contact_radius_factor": 1.7})
    with pytest.raises(CaseError) as err:
        build_specimen(thin)
    assert err.value.field == "bonds.contact_radius_factor"
    assert "at most 1.6" in err.value.message


def test_the_traditional_model_has_one_layer_and_one_bond_type(traditional):
    assert traditional.layer_names == ("uniform",)
    assert traditional.bond_type_names == ("uniform_uniform",)
    assert set(np.unique(traditional.bond_type)) == {0}
    assert len(traditional.bonds) > 3 * len(traditional.radii)


def test_the_full_50_mm_specimen_matches_the_paper_counts():
    """The one full-length build (about 15 s here): 18,018 particles and 79,286 bonds in the paper."""
    s = build_specimen(ENHANCED.with_values({"fidelity.preset": "paper"}))
    assert s.length_m == 50e-3
    assert len(s.radii) == pytest.approx(18018, rel=0.05)
    assert len(s.bonds) == pytest.approx(79286, rel=0.10)
    assert min(s.solid_fractions().values()) >= 0.55
    # overlaps by an independent KD-tree search over all pairs
    pairs = cKDTree(s.positions).query_pairs(2 * s.radii.max(), output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    overlap = s.radii[i] + s.radii[j] - np.linalg.norm(s.positions[i] - s.positions[j], axis=1)
    assert (overlap / np.minimum(s.radii[i], s.radii[j])).max() <= 0.02
