"""The shear-test rig, solver-neutral: blade and anvil surfaces as triangles, and the
blade's kinematics. Both backends draw the same triangles (LIGGGHTS as STL meshes, YADE as the
convex solids they bound: ``convex_pieces``), so the two solvers cut the same stem with the same tools.

Frame (the specimen's): stem axis along x centred on x = 0, resting on the plane z = 0.
The anvil is two steel blocks with their top faces at z = 0 and an open slot |x| < s/2
between them (s = blade thickness + clearance). The blade is a plate normal to x, centred on x = 0,
its edge down, descending through the slot (double shear at the two slot edges).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

# Margins (m): room around the stem so no particle meets an open edge of a surface.
ANVIL_END_MARGIN_M = 1.0e-3
SLOT_BELOW_STROKE_M = 2.0e-3
BOX_MARGIN_M = 2.0e-3
MAX_TRIANGLE_EDGE_M = 2.0e-3
ARC_SEGMENTS = 8
# Debian's LIGGGHTS 3.8.0 aborts without a message while setting up a blade whose fillet has
# segments of 8.5 um or less (measured on a 120 degree edge: 7.2, 7.85 and 8.5 um abort, 9.16 um
# runs; a flat blade's 9.8 um and a 30 degree edge's 16 um run), so an arc gets fewer segments
# rather than shorter ones, and one shorter than this is refused (tomatodem/case/validate.py).
MIN_ARC_SEGMENT_M = 1.0e-5


def corner_turn_rad(edge_angle_deg: float) -> float:
    """How far the blade profile turns at each filleted corner: the bevel's edge turns by
    180 degrees less the included angle; a flat blade (180) has two right-angled corners."""
    return math.pi / 2 if edge_angle_deg >= 180.0 else math.pi - math.radians(edge_angle_deg)


def arc_segments(radius: float, turn_rad: float) -> int:
    """Segments of a fillet arc: ARC_SEGMENTS, fewer where that would make them shorter than
    MIN_ARC_SEGMENT_M (0 when even one would be)."""
    return min(ARC_SEGMENTS, int(radius * turn_rad / MIN_ARC_SEGMENT_M))


def fillet(points: np.ndarray, index: int, radius: float, segments: int = ARC_SEGMENTS) -> np.ndarray:
    """Replace the corner ``points[index]`` of a 2-D polyline by a circular arc of ``radius``
    tangent to both of its segments, in ``segments`` pieces."""
    if segments < 1:
        raise ValueError("a fillet needs at least one segment")
    p, a, b = points[index], points[index - 1], points[index + 1]
    u = (a - p) / np.linalg.norm(a - p)
    v = (b - p) / np.linalg.norm(b - p)
    half = 0.5 * math.acos(float(np.clip(u @ v, -1.0, 1.0)))
    tangent_len = radius / math.tan(half)
    if tangent_len > min(np.linalg.norm(a - p), np.linalg.norm(b - p)):
        raise ValueError("fillet radius too large for the corner's segments")
    bisector = (u + v) / np.linalg.norm(u + v)
    centre = p + bisector * (radius / math.sin(half))
    start, end = p + u * tangent_len, p + v * tangent_len
    a0 = math.atan2(*(start - centre)[::-1])
    a1 = math.atan2(*(end - centre)[::-1])
    sweep = (a1 - a0 + math.pi) % (2 * math.pi) - math.pi  # the short way round
    angles = a0 + sweep * np.linspace(0.0, 1.0, segments + 1)
    arc = centre + radius * np.column_stack([np.cos(angles), np.sin(angles)])
    return np.vstack([points[:index], arc, points[index + 1:]])


def blade_profile(thickness: float, edge_angle_deg: float, edge_radius: float, height: float) -> np.ndarray:
    """The blade's cross-section (x, z) as an open polyline from top-left to top-right,
    its lowest point at z = 0. 180 degrees is a flat-bottomed blade."""
    half_t = thickness / 2
    alpha = math.radians(edge_angle_deg) / 2
    if edge_angle_deg >= 180.0:
        pts = np.array([[-half_t, height], [-half_t, 0.0], [half_t, 0.0], [half_t, height]])
        corners = [2, 1]  # later index first so earlier indices stay valid
    else:
        bevel = half_t / math.tan(alpha)
        pts = np.array([[-half_t, height], [-half_t, bevel], [0.0, 0.0], [half_t, bevel], [half_t, height]])
        corners = [2]
    if edge_radius > 0:
        segments = arc_segments(edge_radius, corner_turn_rad(edge_angle_deg))
        for index in corners:
            pts = fillet(pts, index, edge_radius, segments)
    pts[:, 1] -= pts[:, 1].min()
    return pts


def _grid(n: int) -> np.ndarray:
    return np.linspace(0.0, 1.0, n + 1)


def quad_triangles(p0, p1, p3, max_edge: float = MAX_TRIANGLE_EDGE_M) -> np.ndarray:
    """Triangles covering the parallelogram p0, p1, p0 + (p3 - p0) + (p1 - p0), p3,
    subdivided so no edge along a side is longer than ``max_edge``."""
    p0, p1, p3 = (np.asarray(p, float) for p in (p0, p1, p3))
    e1, e2 = p1 - p0, p3 - p0
    n1 = max(1, math.ceil(np.linalg.norm(e1) / max_edge))
    n2 = max(1, math.ceil(np.linalg.norm(e2) / max_edge))
    tris = []
    for s0, s1 in zip(_grid(n1)[:-1], _grid(n1)[1:]):
        for t0, t1 in zip(_grid(n2)[:-1], _grid(n2)[1:]):
            a, b = p0 + s0 * e1 + t0 * e2, p0 + s1 * e1 + t0 * e2
            c, d = p0 + s1 * e1 + t1 * e2, p0 + s0 * e1 + t1 * e2
            tris += [(a, b, c), (a, c, d)]
    return np.array(tris)


def blade_triangles(profile: np.ndarray, width: float, tip_z: float) -> np.ndarray:
    """The blade surface: the profile extruded along y over ``width``, tip at ``tip_z``."""
    tris = []
    for (x0, z0), (x1, z1) in zip(profile[:-1], profile[1:]):
        tris.append(quad_triangles((x0, -width / 2, z0 + tip_z), (x1, -width / 2, z1 + tip_z),
                                   (x0, width / 2, z0 + tip_z)))
    return np.concatenate(tris)


def anvil_triangles(slot: float, half_length: float, width: float, depth: float) -> np.ndarray:
    """Two block tops at z = 0 (|x| from slot/2 to half_length) and the slot walls down to
    z = -depth. The slot has no floor: what the blade cuts out falls through instead of
    jamming under the blade (the container of the deck catches it)."""
    s, w = slot / 2, width / 2
    faces = [
        ((s, -w, 0.0), (half_length, -w, 0.0), (s, w, 0.0)),
        ((-half_length, -w, 0.0), (-s, -w, 0.0), (-half_length, w, 0.0)),
        ((s, -w, -depth), (s, -w, 0.0), (s, w, -depth)),
        ((-s, -w, 0.0), (-s, -w, -depth), (-s, w, 0.0)),
    ]
    return np.concatenate([quad_triangles(*f) for f in faces])


def convex_pieces(triangles: np.ndarray, tolerance_m: float = 1e-9) -> list[np.ndarray]:
    """The corners of the convex solids a rig surface bounds: one (V, 3) array per connected piece
    (triangles sharing a vertex to ``tolerance_m``: the rig's arithmetic leaves one corner at
    round-off apart on two faces), only the hull's extreme points, pieces and corners in a fixed
    order. Raises ValueError for a piece that is not convex, which a solid made of its hull would
    change."""
    keys = np.round(triangles.reshape(-1, 3) / tolerance_m).astype(np.int64)
    _, vertex = np.unique(keys, axis=0, return_inverse=True)
    vertex = vertex.reshape(-1, 3)
    parent = np.arange(vertex.max() + 1)

    def root(k):
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    for a, b, c in vertex:
        parent[root(b)] = parent[root(c)] = root(a)
    piece_of = np.array([root(k) for k in vertex[:, 0]])
    pieces = []
    for piece in sorted(set(piece_of), key=lambda p: tuple(triangles[piece_of == p].reshape(-1, 3).min(axis=0))):
        tris = triangles[piece_of == piece]
        points = tris.reshape(-1, 3)
        normals = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
        normals /= np.linalg.norm(normals, axis=1)[:, None]
        side = np.einsum("tk,tpk->tp", normals, points[None, :, :] - tris[:, :1, :])
        if not np.all((side.max(axis=1) <= tolerance_m) | (side.min(axis=1) >= -tolerance_m)):
            raise ValueError("a rig piece is not convex: its solid would not be its surface")
        corners = points[ConvexHull(points).vertices]
        pieces.append(corners[np.lexsort(corners.T[::-1])])
    return pieces


@dataclass(frozen=True)
class Rig:
    blade: np.ndarray             # (T, 3, 3) triangles at t = 0, m
    anvil: np.ndarray             # (T, 3, 3) triangles, fixed
    blade_velocity_m_s: float     # simulated blade speed (test speed x speed-up), along -z
    tip_z0_m: float               # blade edge height at t = 0
    dt_s: float
    n_steps: int
    output_every: int             # steps between history samples
    box_lo: tuple[float, float, float]
    box_hi: tuple[float, float, float]
    test_speed_m_s: float         # the physical test's tool speed: history time = travel / this
    initial_gap_m: float          # tool above the specimen at t = 0

    @property
    def sim_duration_s(self) -> float:
        return self.n_steps * self.dt_s


def build_rig(case, specimen, dt_s: float) -> Rig:
    blade, test, fid = case.blade, case.test, case.fidelity
    radius = specimen.diameter_m / 2
    tip_z0 = 2 * radius + test.initial_gap_m
    height = tip_z0 + test.stroke_m  # blade sides stay above the stem for the whole stroke
    profile = blade_profile(blade.thickness_m, blade.edge_angle_deg, blade.edge_radius_m, height)
    slot = blade.thickness_m + test.slot_clearance_m
    half_length = specimen.length_m / 2 + ANVIL_END_MARGIN_M
    depth = max(test.stroke_m - tip_z0, 0.0) + SLOT_BELOW_STROKE_M
    velocity = test.speed_m_s * fid.speedup
    output_every = max(1, round(fid.output_interval_s / fid.speedup / dt_s))
    # The stroke rounded up to whole output intervals, so the history's last sample is the run's
    # last step and counts every bond that broke (both solvers sample steps 0, K, 2K, ...).
    n_steps = math.ceil(test.stroke_m / velocity / dt_s / output_every) * output_every
    m = BOX_MARGIN_M
    return Rig(
        blade=blade_triangles(profile, blade.width_m, tip_z0),
        anvil=anvil_triangles(slot, half_length, blade.width_m, depth),
        blade_velocity_m_s=velocity,
        tip_z0_m=tip_z0,
        dt_s=dt_s,
        n_steps=n_steps,
        output_every=output_every,
        box_lo=(-half_length - m, -blade.width_m / 2 - m, -depth - m),
        box_hi=(half_length + m, blade.width_m / 2 + m, tip_z0 + float(profile[:, 1].max()) + m),
        test_speed_m_s=test.speed_m_s,
        initial_gap_m=test.initial_gap_m,
    )


def write_stl(path, triangles: np.ndarray, name: str) -> None:
    """ASCII STL (what LIGGGHTS' mesh/surface reads); normals from the vertex order."""
    lines = [f"solid {name}"]
    for tri in triangles:
        n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        n = n / np.linalg.norm(n)
        lines.append(f"  facet normal {n[0]:.9e} {n[1]:.9e} {n[2]:.9e}")
        lines.append("    outer loop")
        lines += [f"      vertex {v[0]:.9e} {v[1]:.9e} {v[2]:.9e}" for v in tri]
        lines.append("    endloop")
        lines.append("  endfacet")
    lines.append(f"endsolid {name}")
    with open(path, "w", encoding="ascii") as fh:
        fh.write("\n".join(lines) + "\n")
