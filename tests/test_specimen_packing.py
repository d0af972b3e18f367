"""The packing's pure pieces, each against an independent computation."""

import math

import numpy as np
import pytest

from tomatodem.specimen.packing import (
    Annulus, annulus_volume_m3, centre_bounds, contact_forces, excess_fraction, hold_inside, layer_rngs,
    largest_overlap, overlap_per_particle, pack_annulus, random_centres, relax, solid_fractions, target_count,
)


def test_target_count_is_solid_fraction_times_annulus_over_sphere_volume():
    a = Annulus(1e-3, 2e-3, 0.1e-3)
    expected = 0.6 * math.pi * (4e-6 - 1e-6) * 5e-3 / (4 / 3 * math.pi * 1e-12)
    assert target_count(a, 5e-3, 0.6) == round(expected)


def test_centre_bounds_shrink_by_one_radius_but_the_disc_reaches_the_axis():
    assert centre_bounds(Annulus(1e-3, 2e-3, 0.1e-3), 4e-3) == pytest.approx((1.1e-3, 1.9e-3, 1.9e-3))
    assert centre_bounds(Annulus(0.0, 2e-3, 0.1e-3), 4e-3)[0] == 0.0


def test_random_centres_fill_the_annulus_uniformly_by_volume():
    rng = np.random.default_rng(3)
    p = random_centres(rng, 1.0, 2.0, 5.0, 200_000)
    rho = np.hypot(p[:, 1], p[:, 2])
    assert rho.min() >= 1.0 and rho.max() <= 2.0 and np.abs(p[:, 0]).max() <= 5.0
    # uniform by area: rho^2 is uniform on [1, 4], mean 2.5; uniform in rho would give 2.33
    assert np.mean(rho**2) == pytest.approx(2.5, abs=0.01)
    assert np.mean(np.arctan2(p[:, 2], p[:, 1])) == pytest.approx(0.0, abs=0.02)


def test_hold_inside_moves_outside_points_to_the_nearest_wall_and_stops_their_outward_motion():
    p = np.array([[7.0, 3.0, 0.0], [0.0, 0.0, 0.5], [0.0, 1.5, 0.0], [-9.0, 0.0, 0.0]])
    v = np.array([[1.0, 2.0, 1.0], [0.0, 0.0, -1.0], [1.0, 1.0, 1.0], [-1.0, 0.0, 0.0]])
    q, w = np.ascontiguousarray(p.T), np.ascontiguousarray(v.T)
    hold_inside(q, w, 1.0, 2.0, 5.0)
    p, v = q.T, w.T
    np.testing.assert_allclose(p, [[5.0, 2.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.5, 0.0], [-5.0, 1.0, 0.0]])
    # radial velocity removed, tangential kept; the point inside is untouched
    np.testing.assert_allclose(v, [[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [0.0, 0.0, 0.0]])


def _energy(p, pairs):
    d = np.linalg.norm(p[pairs[:, 1]] - p[pairs[:, 0]], axis=1)
    return 0.5 * np.sum(np.clip(2.0 - d, 0, None) ** 2)


def test_contact_forces_are_minus_the_numerical_gradient_of_the_overlap_energy():
    rng = np.random.default_rng(0)
    p = rng.uniform(0, 3, (12, 3))
    pairs = np.array([(i, j) for i in range(12) for j in range(i + 1, 12)])
    forces, energy, worst = contact_forces(np.ascontiguousarray(p.T), pairs)
    forces = forces.T
    h = 1e-6
    numeric = np.zeros_like(p)
    for k in range(12):
        for c in range(3):
            up, down = p.copy(), p.copy()
            up[k, c] += h
            down[k, c] -= h
            numeric[k, c] = -(_energy(up, pairs) - _energy(down, pairs)) / (2 * h)
    np.testing.assert_allclose(forces, numeric, atol=1e-6)
    d = np.linalg.norm(p[pairs[:, 1]] - p[pairs[:, 0]], axis=1)
    assert worst == pytest.approx(max(0.0, (2 - d).max()))
    assert energy == pytest.approx(_energy(p, pairs))


def test_overlap_per_particle_sums_each_particles_overlaps():
    p = np.array([[0.0, 0, 0], [1.5, 0, 0], [3.0, 0, 0], [10.0, 0, 0]])
    np.testing.assert_allclose(overlap_per_particle(p), [0.5, 1.0, 0.5, 0.0])


def test_excess_fraction_is_one_and_a_half_times_the_overlaps_spread_over_three_contacts_each():
    p = np.array([[0.0, 0, 0], [1.5, 0, 0], [3.0, 0, 0], [10.0, 0, 0]])
    assert excess_fraction(p) == pytest.approx(1.5 * (0.5 + 0.5) / (3 * 4))


def test_relax_separates_what_fits_and_gives_up_early_on_what_cannot():
    # two spheres side by side along the axis of a long tube: they separate
    p, converged = relax(np.array([[0.0, 0, 0], [0.5, 0, 0]]), 0.0, 0.0, 5.0)
    assert converged and np.linalg.norm(p[1] - p[0]) >= 2.0 - 0.01
    # two spheres held on the axis within |x| <= 0.5 can never be 2 apart: jammed
    p, converged = relax(np.array([[-0.1, 0, 0], [0.1, 0, 0]]), 0.0, 0.0, 0.5, max_steps=100_000)
    assert not converged
    assert np.abs(p[:, 0]).max() <= 0.5


def test_largest_overlap_reports_metres_and_fraction_of_the_smaller_radius():
    positions = np.array([[0.0, 0, 0], [1.49e-3, 0, 0], [5e-3, 0, 0]])
    radii = np.array([1e-3, 0.5e-3, 1e-3])
    absolute, relative = largest_overlap(positions, radii)
    assert absolute == pytest.approx(0.01e-3)
    assert relative == pytest.approx(0.02)


def test_solid_fractions_divide_sphere_volume_by_annulus_volume():
    radii = np.array([1.0, 1.0, 0.5])
    layer = np.array([0, 0, 1], dtype=np.int8)
    got = solid_fractions(radii, layer, [(0.0, 2.0), (2.0, 3.0)], 4.0)
    expected = [2 * 4 / 3 * math.pi / (math.pi * 4 * 4), 4 / 3 * math.pi * 0.125 / (math.pi * 5 * 4)]
    np.testing.assert_allclose(got, expected)
    assert annulus_volume_m3(2.0, 3.0, 4.0) == pytest.approx(20 * math.pi)


def _check_layer(p, a, length, tolerance):
    r = a.particle_radius_m
    rho = np.hypot(p[:, 1], p[:, 2])
    eps = 1e-12
    assert rho.max() <= a.outer_radius_m - r + eps
    if a.inner_radius_m > 0:
        assert rho.min() >= a.inner_radius_m + r - eps
    assert np.abs(p[:, 0]).max() <= length / 2 - r + eps
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)
    d[np.diag_indices(len(p))] = np.inf
    assert (2 * r - d.min()) / r <= tolerance


def test_a_layer_packed_below_jamming_keeps_every_particle_and_meets_the_overlap_tolerance():
    a = Annulus(1.0e-3, 2.0e-3, 0.2e-3)
    p = pack_annulus(a, 3e-3, np.random.default_rng(5), 0.45)
    assert len(p) == target_count(a, 3e-3, 0.45)
    _check_layer(p, a, 3e-3, 0.01)


def test_a_layer_asked_for_an_impossible_solid_fraction_drops_particles_until_it_fits():
    # 0.70 is above random close packing: the layer must jam and shed particles.
    a = Annulus(0.0, 1.5e-3, 0.25e-3)
    p = pack_annulus(a, 3e-3, np.random.default_rng(5), 0.70)
    assert len(p) < target_count(a, 3e-3, 0.70)
    assert len(p) * 4 / 3 * math.pi * 0.25e-3**3 / annulus_volume_m3(0.0, 1.5e-3, 3e-3) > 0.5
    _check_layer(p, a, 3e-3, 0.01)


def test_layer_streams_are_fixed_by_the_seed_and_differ_between_layers():
    first = [g.random(3) for g in layer_rngs(7, 3)]
    again = [g.random(3) for g in layer_rngs(7, 3)]
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first[0], first[1])
