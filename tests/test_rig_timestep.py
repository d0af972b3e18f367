"""Rig geometry and time step against hand computations."""

import math

import numpy as np
import pytest

from tomatodem.rig import (MIN_ARC_SEGMENT_M, anvil_triangles, blade_profile, blade_triangles, fillet,
                           quad_triangles, write_stl)
from tomatodem.timestep import bond_spring_step, rayleigh_step


def test_rayleigh_step_of_the_xylem_particle():
    # docs/architecture.md: about 3.4 microseconds for 0.375 mm particles with the paper's tissue.
    dt = rayleigh_step(0.375e-3 / 2, 960.5, 3.4e7, 0.34)
    assert dt == pytest.approx(math.pi * 0.1875e-3 * math.sqrt(960.5 / 3.4e7) / (0.1631 * 0.34 + 0.8766))
    assert 3.3e-6 < dt < 3.5e-6


def test_bond_spring_step_is_the_stiffest_spring():
    r, rb, kn, ks, rho = 1e-4, 1e-4, 2e8, 1e8, 1000.0
    m = rho * 4 / 3 * math.pi * r**3
    inertia = 0.4 * m * r**2
    area, polar = math.pi * rb**2, math.pi * rb**4 / 2
    want = min(math.sqrt(m / (kn * area)), math.sqrt(m / (ks * area)),
               math.sqrt(inertia / (ks * polar)), math.sqrt(inertia / (kn * polar / 2)))
    assert bond_spring_step([r], [2 * r], [kn], [ks], [rb], rho) == pytest.approx(want, rel=1e-12)


def test_sharp_blade_profile_has_the_edge_angle():
    p = blade_profile(1e-3, 30.0, 0.0, 10e-3)
    tip = p[np.argmin(p[:, 1])]
    left = p[1] - tip
    right = p[3] - tip
    angle = math.degrees(math.acos(left @ right / np.linalg.norm(left) / np.linalg.norm(right)))
    assert angle == pytest.approx(30.0)
    assert p[:, 0].min() == pytest.approx(-0.5e-3) and p[:, 0].max() == pytest.approx(0.5e-3)


def test_fillet_arc_is_tangent_and_at_the_radius():
    corner = np.array([[-1.0, 1.0], [0.0, 0.0], [1.0, 1.0]])
    rounded = fillet(corner, 1, 0.2, segments=16)
    arc = rounded[1:-1]
    # Centre on the bisector at radius / sin(45 deg) above the corner.
    centre = np.array([0.0, 0.2 / math.sin(math.pi / 4)])
    np.testing.assert_allclose(np.linalg.norm(arc - centre, axis=1), 0.2, rtol=1e-12)
    # First arc point lies on the incoming segment (tangency): on the line y = -x.
    assert arc[0][1] == pytest.approx(-arc[0][0])


def test_rounded_blade_is_lowest_at_zero_and_blunter():
    sharp = blade_profile(1e-3, 30.0, 0.0, 10e-3)
    blunt = blade_profile(1e-3, 30.0, 0.1e-3, 10e-3)
    assert blunt[:, 1].min() == pytest.approx(0.0)
    assert len(blunt) > len(sharp)


@pytest.mark.parametrize("angle_deg,radius_m,segments", [(30.0, 5e-5, 8), (120.0, 5e-5, 5), (150.0, 5e-5, 2),
                                                        (170.0, 1e-4, 1), (180.0, 5e-5, 7)])
def test_a_fillet_arc_is_cut_into_segments_no_shorter_than_liggghts_runs(angle_deg, radius_m, segments):
    # The arc turns by 180 - angle degrees (90 at each corner of a flat blade) and is cut into at most 8
    # pieces, fewer where 8 would be shorter than MIN_ARC_SEGMENT_M (120 degrees at 50 um: 52 um of arc).
    profile = blade_profile(1e-3, angle_deg, radius_m, 10e-3)
    lengths = np.linalg.norm(np.diff(profile, axis=0), axis=1)
    assert lengths.min() >= MIN_ARC_SEGMENT_M
    corners = 2 if angle_deg == 180.0 else 1
    assert len(profile) == len(blade_profile(1e-3, angle_deg, 0.0, 10e-3)) + corners * segments


def test_quad_triangles_cover_the_area():
    tris = quad_triangles((0, 0, 0), (5e-3, 0, 0), (0, 3e-3, 0), max_edge=1e-3)
    area = 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1).sum()
    assert area == pytest.approx(15e-6)
    assert len(tris) == 2 * 5 * 3


def test_anvil_tops_at_zero_with_the_slot_open_below():
    tris = anvil_triangles(slot=1.3e-3, half_length=6e-3, width=12e-3, depth=3e-3)
    verts = tris.reshape(-1, 3)
    assert verts[:, 2].max() == pytest.approx(0.0) and verts[:, 2].min() == pytest.approx(-3e-3)
    top = tris[np.all(np.isclose(tris[:, :, 2], 0.0), axis=1)]
    centroid_x = np.abs(top[:, :, 0].mean(axis=1))
    assert centroid_x.min() > 0.65e-3  # no top face inside the slot
    bottom = tris[np.all(np.isclose(tris[:, :, 2], -3e-3), axis=1)]
    assert len(bottom) == 0  # and no floor under it


def test_stl_lists_every_triangle(tmp_path):
    tris = blade_triangles(blade_profile(1e-3, 30.0, 0.0, 5e-3), 12e-3, 8e-3)
    write_stl(tmp_path / "blade.stl", tris, "blade")
    text = (tmp_path / "blade.stl").read_text()
    assert text.count("facet normal") == len(tris)
    assert text.startswith("solid blade") and text.rstrip().endswith("endsolid blade")
