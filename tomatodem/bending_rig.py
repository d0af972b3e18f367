"""The three-point bending rig, solver-neutral: two cylindrical supports and a cylindrical
loading nose as triangles (LIGGGHTS draws them as STL meshes, YADE as the convex solids they
bound, exactly as the shear rig's blade and anvil: ``tomatodem.rig``), and the nose's kinematics.

Frame (the specimen's): specimen axis along x centred on x = 0, resting on the supports' tops
at z = 0. The supports are cylinders along y with their axes at x = +-span/2, z = -r_s; each is
drawn as its upper half (the half a specimen can touch), closed by its flat base. The nose is a
cylinder along y above x = 0: its lower half, continued by vertical flanks up past the stroke,
so the whole U stays above the specimen whatever it pushes down. All three are convex.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import CaseError
from .rig import BOX_MARGIN_M, MIN_ARC_SEGMENT_M, Rig, blade_triangles, quad_triangles

# Facets per half circle: a 1 mm radius gives 0.2 mm chords, under the 0.1-0.3 mm particles'
# diameter, so a particle sees a round tool, not a polygon.
HALF_CIRCLE_SEGMENTS = 16
# Room (m) between the specimen's side and the tools' ends along y.
WIDTH_MARGIN_M = 1.0e-3


def half_circle(radius: float, upper: bool, segments: int = HALF_CIRCLE_SEGMENTS) -> np.ndarray:
    """(x, z) points of a half circle about the origin from x = -r to x = +r: the upper or the
    lower half. Raises ValueError for facets shorter than LIGGGHTS accepts (tomatodem.rig)."""
    if radius * math.pi / segments < MIN_ARC_SEGMENT_M:
        raise ValueError(f"a {radius:g} m radius gives facets under {MIN_ARC_SEGMENT_M:g} m")
    angles = np.linspace(math.pi, 0.0, segments + 1) * (1 if upper else -1)
    return np.column_stack([radius * np.cos(angles), radius * np.sin(angles)])


def nose_profile(radius: float, height: float) -> np.ndarray:
    """The nose's cross-section (x, z): a lower half circle with its lowest point at z = 0 and
    vertical flanks up to ``height``, as an open polyline from top-left to top-right."""
    arc = half_circle(radius, upper=False) + [0.0, radius]
    return np.vstack([[[-radius, height]], arc, [[radius, height]]])


def support_triangles(radius: float, x_axis: float, width: float) -> np.ndarray:
    """One support: its upper half circle (top at z = 0) extruded along y over ``width``, and the
    flat base through its axis."""
    profile = half_circle(radius, upper=True) + [x_axis, -radius]
    shell = blade_triangles(profile, width, 0.0)
    base = quad_triangles((x_axis + radius, -width / 2, -radius), (x_axis - radius, -width / 2, -radius),
                          (x_axis + radius, width / 2, -radius))
    return np.concatenate([shell, base])


def specimen_height_m(specimen) -> float:
    """How high the specimen stands on the supports (its extent in z)."""
    z = np.asarray(specimen.positions, float)[:, 2]
    r = np.asarray(specimen.radii, float)
    return float((z + r).max() - min(0.0, float((z - r).min())))


def build_bending_rig(case, specimen, dt_s: float) -> Rig:
    if "bending" not in case:
        raise CaseError("bending", "missing section: the three_point_bending test needs its supports, nose and "
                                   "crosshead (docs/case.md)")
    bend, fid = case.bending, case.fidelity
    top = specimen_height_m(specimen)
    half_length = specimen.length_m / 2
    if half_length < bend.span_m / 2 + bend.support_radius_m:
        raise CaseError("bending.span_m", f"expected the specimen ({specimen.length_m:g} m long) to reach past both "
                                          f"supports: span + 2 x support radius at most {specimen.length_m:g} m, got "
                                          f"{bend.span_m + 2 * bend.support_radius_m:g} m")
    width = float(np.ptp(np.asarray(specimen.positions)[:, 1]) + 2 * specimen.radii.max()) + 2 * WIDTH_MARGIN_M
    tip_z0 = top + bend.initial_gap_m
    height = max(bend.stroke_m, bend.nose_radius_m) + bend.nose_radius_m
    velocity = bend.speed_m_s * fid.speedup
    output_every = max(1, round(fid.output_interval_s / fid.speedup / dt_s))
    n_steps = math.ceil(bend.stroke_m / velocity / dt_s / output_every) * output_every
    supports = np.concatenate([support_triangles(bend.support_radius_m, s * bend.span_m / 2, width) for s in (-1, 1)])
    x_hi = max(half_length, bend.span_m / 2 + bend.support_radius_m)
    m = BOX_MARGIN_M
    return Rig(
        blade=blade_triangles(nose_profile(bend.nose_radius_m, height), width, tip_z0),
        anvil=supports,
        blade_velocity_m_s=velocity,
        tip_z0_m=tip_z0,
        dt_s=dt_s,
        n_steps=n_steps,
        output_every=output_every,
        box_lo=(-x_hi - m, -width / 2 - m, -bend.support_radius_m - m),
        box_hi=(x_hi + m, width / 2 + m, tip_z0 + height + m),
        test_speed_m_s=bend.speed_m_s,
        initial_gap_m=bend.initial_gap_m,
    )


__all__ = ["HALF_CIRCLE_SEGMENTS", "build_bending_rig", "half_circle", "nose_profile", "specimen_height_m",
           "support_triangles"]
