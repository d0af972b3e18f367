"""Dense random packing of equal spheres in concentric annular layers of a cylinder.

Each layer is packed on its own: particles are inserted at random inside the region their
centres may occupy (the annulus shrunk by one particle radius on each side, and the length
shrunk by one radius at each end), then the overlaps are relaxed away by minimising the
soft-sphere energy sum(overlap^2)/2 with FIRE (Bitzek et al. 2006, PRL 97, 170201) while the
centres are held inside their region. Because every particle stays inside its own annulus,
particles of different layers can touch but never overlap, so the layers are independent
problems.

Work is done in units of the layer's particle radius (contact distance 2), which makes one
set of integrator constants fit every layer. Only numpy reductions (pairwise summation,
sequential bincount) and a KD-tree are used, so the result does not depend on BLAS or the
number of threads: same inputs, same bytes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

# Solid fraction the particles are inserted at. Random jamming of equal spheres between
# walls 2 diameters apart (the default xylem) sets in near 0.575; inserting below it keeps
# the relaxation short and still clears the required 0.55.
TARGET_SOLID_FRACTION = 0.565
# Relaxation stops when no overlap exceeds this fraction of the particle radius: half of the
# 2 % the specimen must satisfy, so that rounding and later re-checks have room.
OVERLAP_TOLERANCE = 0.01
# Part of the algorithm: a change to any of these gives a different packing for the same case.
PACKING_VERSION = 1

_SKIN = 0.4            # Verlet skin of the candidate pair list, in particle radii
_DT_START = 0.05       # FIRE time steps in units where mass = stiffness = radius = 1;
_DT_MAX = 0.4          # the stability limit is about 2 / sqrt(2 * coordination) ~ 0.6
_MAX_STEPS = 20000     # per relaxation round; the stall test normally ends a round first
# A layer is taken as jammed when its overlap energy has fallen by less than this ratio
# over the last 2 x _STALL_STEPS steps.
_STALL_STEPS = 500
_STALL_RATIO = 0.9


@dataclass(frozen=True)
class Annulus:
    """One layer's region: inner_radius_m = 0 makes it the central disc."""

    inner_radius_m: float
    outer_radius_m: float
    particle_radius_m: float


def in_elliptic_annulus(yz: np.ndarray, radii: np.ndarray, outer: tuple[float, float],
                        inner: tuple[float, float]) -> np.ndarray:
    """Which particles (centres ``yz`` about the axis, z first semi-axis ``a``, y ``b``) lie wholly
    in the elliptical annulus: the centre inside the outer ellipse with both semi-axes shrunk by
    the particle's radius, and outside the inner one with both grown by it (exact at the
    ellipses' vertices, close between: an ellipse's offset curve is not an ellipse). A tube
    carved this way from a dense packing of its enclosing circle keeps the packing's density
    inside and a surface as rough as any packed surface; the annulus packer's circles could only
    be stretched into ellipses by distorting the particles' spacing (overlaps along one axis,
    gaps along the other)."""
    y, z = yz[:, 0], yz[:, 1]
    (ao, bo), (ai, bi) = outer, inner

    def inside(a, b):
        return (z / a) ** 2 + (y / b) ** 2 < 1.0

    keep = inside(ao - radii, bo - radii)
    if ai > 0:
        keep &= ~inside(ai + radii, bi + radii)
    return keep


def annulus_volume_m3(inner_radius_m: float, outer_radius_m: float, length_m: float) -> float:
    return math.pi * (outer_radius_m**2 - inner_radius_m**2) * length_m


def sphere_volume_m3(radius_m: float) -> float:
    return 4.0 / 3.0 * math.pi * radius_m**3


def target_count(annulus: Annulus, length_m: float, solid_fraction: float = TARGET_SOLID_FRACTION) -> int:
    return int(round(solid_fraction * annulus_volume_m3(annulus.inner_radius_m, annulus.outer_radius_m, length_m) / sphere_volume_m3(annulus.particle_radius_m)))


def centre_bounds(annulus: Annulus, length_m: float) -> tuple[float, float, float]:
    """(rho_min, rho_max, half_length) of the particle centres, in metres.

    The central disc has no inner wall: its centres may reach the axis.
    """
    r = annulus.particle_radius_m
    rho_min = annulus.inner_radius_m + r if annulus.inner_radius_m > 0 else 0.0
    return rho_min, annulus.outer_radius_m - r, length_m / 2 - r


def random_centres(rng: np.random.Generator, rho_min: float, rho_max: float, half_length: float, n: int) -> np.ndarray:
    """n points uniform in the volume of the annular cylinder, axis along x."""
    rho = np.sqrt(rng.uniform(rho_min**2, rho_max**2, n))
    theta = rng.uniform(0.0, 2.0 * math.pi, n)
    x = rng.uniform(-half_length, half_length, n)
    return np.column_stack([x, rho * np.cos(theta), rho * np.sin(theta)])


def hold_inside(q: np.ndarray, v: np.ndarray, rho_min: float, rho_max: float, half_length: float) -> None:
    """Put centres back inside their region and stop their motion through the wall (in place).

    q, v: (3, n) coordinates and velocities, one row per axis (x, y, z).
    """
    ends = np.abs(q[0]) > half_length
    np.clip(q[0], -half_length, half_length, out=q[0])
    v[0, ends] = 0.0
    # Whole-array arithmetic rather than gathers of the outside points: in a thin layer many
    # centres sit on a wall, and masked gathers cost more than doing every point.
    rho = np.hypot(q[1], q[2])
    held = np.clip(rho, rho_min, rho_max)
    out = held != rho
    safe = np.where(rho > 0, rho, 1.0)
    # A centre exactly on the axis has no radial direction; any direction is as good as another.
    uy = np.where(rho > 0, q[1] / safe, 1.0)
    uz = q[2] / safe
    q[1] = np.where(out, uy * held, q[1])
    q[2] = np.where(out, uz * held, q[2])
    v_radial = np.where(out, v[1] * uy + v[2] * uz, 0.0)
    v[1] -= v_radial * uy
    v[2] -= v_radial * uz


def contact_forces(q: np.ndarray, pairs: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Forces -dE/dq of E = sum(max(0, 2 - d)^2)/2 over candidate pairs, E, and the largest overlap.

    q: (3, n) coordinates in radius units; the forces have the same layout. One row per axis
    makes every gather and bincount run over contiguous memory (twice as fast as (n, 3)).
    """
    n = q.shape[1]
    if len(pairs) == 0:
        return np.zeros_like(q), 0.0, 0.0
    i, j = pairs[:, 0], pairs[:, 1]
    dx, dy, dz = (q[k, j] - q[k, i] for k in range(3))
    d = np.sqrt(dx * dx + dy * dy + dz * dz)
    overlap = np.maximum(2.0 - d, 0.0)
    c = overlap / d
    forces = np.empty_like(q)
    for k, dk in enumerate((dx, dy, dz)):
        fk = c * dk
        forces[k] = np.bincount(j, fk, n) - np.bincount(i, fk, n)
    return forces, 0.5 * float((overlap * overlap).sum()), float(overlap.max())


def overlaps(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Touching pairs (K,2) and their overlaps (K,), radius units."""
    pairs = cKDTree(p).query_pairs(2.0, output_type="ndarray")
    if len(pairs) == 0:
        return pairs.reshape(0, 2), np.zeros(0)
    o = 2.0 - np.linalg.norm(p[pairs[:, 1]] - p[pairs[:, 0]], axis=1)
    return pairs, o


def overlap_per_particle(p: np.ndarray) -> np.ndarray:
    """Sum of each particle's overlaps (radius units): how much it is in the way."""
    pairs, o = overlaps(p)
    return np.bincount(pairs[:, 0], o, len(p)) + np.bincount(pairs[:, 1], o, len(p))


def excess_fraction(p: np.ndarray) -> float:
    """Fraction of particles to remove so that a jammed layer can relax.

    If all of a dense packing's ~3 contacts per particle (coordination 6) overlapped by o
    (radius units, contact distance 2), lengths would have to grow by about 1 + o/2, volumes
    by 1 + 1.5 o: that much solid is too much. Summing the actual overlaps over those 3n
    contacts also covers a packing jammed only in places, where few pairs overlap.
    """
    _, o = overlaps(p)
    return 1.5 * float(o.sum()) / (3.0 * len(p)) if len(p) else 0.0


def relax(p: np.ndarray, rho_min: float, rho_max: float, half_length: float,
          tolerance: float = OVERLAP_TOLERANCE, max_steps: int = _MAX_STEPS) -> tuple[np.ndarray, bool]:
    """FIRE minimisation of the overlap energy (radius units). Returns (positions, converged).

    Gives up early (not converged) once the energy has stopped falling, which is what a
    jammed layer does: its energy settles at a positive minimum.
    """
    q = np.ascontiguousarray(p.T)
    v = np.zeros_like(q)
    dt, alpha, n_positive = _DT_START, 0.1, 0
    reference = None
    history = []
    for step in range(max_steps):
        # Rebuild the candidate list only when some centre has moved half a skin: until then
        # every pair that can touch is already in it.
        if reference is None or np.max(((q - reference) ** 2).sum(axis=0)) > (_SKIN / 2) ** 2:
            pairs = cKDTree(q.T).query_pairs(2.0 + _SKIN, output_type="ndarray")
            reference = q.copy()
        forces, energy, worst = contact_forces(q, pairs)
        if worst <= tolerance:
            return np.ascontiguousarray(q.T), True
        if step % _STALL_STEPS == 0:
            history.append(energy)
            if len(history) > 2 and energy > _STALL_RATIO * history[-3]:
                return np.ascontiguousarray(q.T), False
        power = (forces * v).sum()
        if power > 0:
            f_norm = math.sqrt((forces * forces).sum())
            v_norm = math.sqrt((v * v).sum())
            v = (1 - alpha) * v + alpha * forces * (v_norm / f_norm)
            n_positive += 1
            if n_positive > 5:
                dt, alpha = min(dt * 1.1, _DT_MAX), alpha * 0.99
        else:
            v[:] = 0.0
            dt, alpha, n_positive = dt * 0.5, 0.1, 0
        v += forces * dt
        q += v * dt
        hold_inside(q, v, rho_min, rho_max, half_length)
    return np.ascontiguousarray(q.T), False


def pack_annulus(annulus: Annulus, length_m: float, rng: np.random.Generator,
                 solid_fraction: float = TARGET_SOLID_FRACTION) -> np.ndarray:
    """Centres (n,3) in metres, axis along x through y = z = 0, x centred on 0.

    If the layer jams before its target (a geometry too thin or short for the target), the
    most crowded particles are removed, as many as the residual overlaps say are too many,
    and the rest relaxed again; so the result always meets the overlap tolerance and is about
    as dense as the layer allows.
    """
    scale = annulus.particle_radius_m
    bounds = tuple(b / scale for b in centre_bounds(annulus, length_m))
    p = random_centres(rng, *bounds, target_count(annulus, length_m, solid_fraction))
    # Numbered along the axis, neighbours are near each other in memory: faster gathers.
    p = p[np.argsort(p[:, 0], kind="stable")]
    while True:
        p, converged = relax(p, *bounds)
        if converged:
            return p * scale
        drop = max(1, math.ceil(excess_fraction(p) * len(p)))
        crowding = overlap_per_particle(p)
        keep = np.sort(np.argsort(-crowding, kind="stable")[drop:])
        p = p[keep]


def layer_rngs(seed: int, n_layers: int) -> list[np.random.Generator]:
    """One independent stream per layer, so a change to one layer leaves the others alone."""
    return [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(n_layers)]


def pack_layers(annuli: list[Annulus], length_m: float, seed: int,
                solid_fraction: float = TARGET_SOLID_FRACTION) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions (N,3) m about the axis y = z = 0, radii (N,) m and layer index (N,) int8, inside-out."""
    parts = [pack_annulus(a, length_m, rng, solid_fraction) for a, rng in zip(annuli, layer_rngs(seed, len(annuli)))]
    positions = np.concatenate(parts)
    radii = np.concatenate([np.full(len(p), a.particle_radius_m) for p, a in zip(parts, annuli)])
    layer = np.concatenate([np.full(len(p), k, dtype=np.int8) for k, p in enumerate(parts)])
    return positions, radii, layer


def largest_overlap(positions: np.ndarray, radii: np.ndarray) -> tuple[float, float]:
    """(largest overlap in m, largest overlap / smaller radius of its pair) over all pairs."""
    tree = cKDTree(positions)
    pairs = tree.query_pairs(2.0 * float(radii.max()), output_type="ndarray")
    if len(pairs) == 0:
        return 0.0, 0.0
    i, j = pairs[:, 0], pairs[:, 1]
    overlap = radii[i] + radii[j] - np.linalg.norm(positions[j] - positions[i], axis=1)
    relative = overlap / np.minimum(radii[i], radii[j])
    return max(0.0, float(overlap.max())), max(0.0, float(relative.max()))


def solid_fractions(radii: np.ndarray, layer: np.ndarray, layer_radii_m, length_m: float) -> np.ndarray:
    """Solid volume of each layer's particles over its annulus volume; layer_radii_m: (inner, outer) per layer."""
    solid = np.bincount(layer, 4.0 / 3.0 * np.pi * radii**3, len(layer_radii_m))
    return solid / np.array([annulus_volume_m3(lo, hi, length_m) for lo, hi in layer_radii_m])
