"""The integration time step both solvers use, from the case and the specimen.

Two limits, the smaller wins, times the case's safety factor:
- Rayleigh: the surface (Rayleigh) wave crossing the smallest particle,
  dt_R = pi r sqrt(rho / G) / (0.1631 nu + 0.8766)  (standard DEM practice);
- bond springs: for every bond, sqrt(m / k) for its axial and shear springs and
  sqrt(I / k_rot) for its twisting and bending springs, with the lighter particle's mass m
  and moment of inertia I = 0.4 m r^2, times the damping factor below when bonds are damped;
- with contact.law = "linear", the contact springs too: sqrt(m / k_n) for every pair of particle
  types and for each type on steel (``contact_law.contact_spring_step``); the Rayleigh step is
  Hertz's own limit.

Bond damping shortens the stable step. Explicit velocity Verlet with the damping force taken at
the half-step velocity (what the LIGGGHTS fix does) is stable for a mode of angular frequency w and
damping ratio z while (w dt)^2 + 4 z w dt < 4, i.e. dt < (2/w)(sqrt(1+z^2) - z). The bond
damping ratio is set per bond and per spring against the pair's own frequency, but a particle
held by several bonds, and turned as well as pushed by them, has modes several times faster than
one bond's, and their damping ratio is higher in the same proportion (each dashpot follows its
spring). So the factor comes from the whole bond network: with its mass-normalised stiffness and
damping matrices K and C, the damped step is where lambda_max(dt^2 K + 2 dt C) reaches 4 (the
condition above for every mode they share), over the undamped 2 / sqrt(lambda_max(K)).
Undamped runs skip this and keep their step.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sparse
from scipy.sparse.linalg import eigsh

from .contact_law import contact_spring_step


def rayleigh_step(radius_m: float, density_kg_m3: float, shear_modulus_Pa: float, poisson_ratio: float) -> float:
    return float(np.pi * radius_m * np.sqrt(density_kg_m3 / shear_modulus_Pa) / (0.1631 * poisson_ratio + 0.8766))


def bond_spring_step(radii_a, radii_b, kn, ks, bond_radius, density_kg_m3: float) -> float:
    """Smallest sqrt(inertia / stiffness) over all bonds and their four springs (s)."""
    r = np.minimum(np.asarray(radii_a, float), np.asarray(radii_b, float))
    if r.size == 0:
        return float("inf")
    m = density_kg_m3 * 4.0 / 3.0 * np.pi * r**3
    inertia = 0.4 * m * r**2
    area = np.pi * np.asarray(bond_radius, float) ** 2
    polar = 0.5 * np.pi * np.asarray(bond_radius, float) ** 4
    kn = np.asarray(kn, float)
    ks = np.asarray(ks, float)
    limits = (
        np.sqrt(m / (kn * area)),
        np.sqrt(m / (ks * area)),
        np.sqrt(inertia / (ks * polar)),
        np.sqrt(inertia / (kn * polar / 2.0)),
    )
    return float(min(lim.min() for lim in limits))


def _cross_matrices(r: np.ndarray) -> np.ndarray:
    """(M,3,3) matrices [r]x with [r]x v = r x v."""
    out = np.zeros(r.shape[:1] + (3, 3))
    out[:, 0, 1], out[:, 0, 2], out[:, 1, 2] = -r[:, 2], r[:, 1], -r[:, 0]
    return out - out.transpose(0, 2, 1)


def _network_matrix(bonds, arm_a, arm_b, n, along_f, across_f, along_m, across_m, dof_mass, n_particles):
    """Mass-normalised 6N x 6N matrix of bond springs (or dashpots) of the fix's law: force
    coefficients along and across n acting on the relative motion at the contact point, moment
    coefficients on the relative rotation."""
    m = len(bonds)
    eye = np.broadcast_to(np.eye(3), (m, 3, 3))
    nn = n[:, :, None] * n[:, None, :]
    # Relative displacement at the contact point: u_b + theta_b x arm_b - u_a - theta_a x arm_a.
    slip = np.concatenate([-eye, _cross_matrices(arm_a), eye, -_cross_matrices(arm_b)], axis=2)
    turn = np.concatenate([np.zeros((m, 3, 3)), -eye, np.zeros((m, 3, 3)), eye], axis=2)
    kf = along_f[:, None, None] * nn + across_f[:, None, None] * (eye - nn)
    km = along_m[:, None, None] * nn + across_m[:, None, None] * (eye - nn)
    block = (np.einsum("mji,mjk,mkl->mil", slip, kf, slip) + np.einsum("mji,mjk,mkl->mil", turn, km, turn))
    dofs = np.concatenate([6 * bonds[:, :1] + np.arange(6), 6 * bonds[:, 1:] + np.arange(6)], axis=1)
    rows = np.broadcast_to(dofs[:, :, None], block.shape).ravel()
    cols = np.broadcast_to(dofs[:, None, :], block.shape).ravel()
    scale = 1.0 / np.sqrt(dof_mass)
    values = block.ravel() * scale[rows] * scale[cols]
    return sparse.csr_matrix((values, (rows, cols)), shape=(6 * n_particles, 6 * n_particles))


def _largest_eigenpair(matrix, start: np.ndarray) -> tuple[float, np.ndarray]:
    value, vector = eigsh(matrix, k=1, which="LA", v0=start, tol=1e-5)
    return float(value[0]), vector[:, 0]


def stable_network_steps(stiffness, damping) -> tuple[float, float]:
    """The largest dt without damping, 2 / sqrt(lambda_max(K)), and with it, where
    lambda_max(dt^2 K + 2 dt C) = 4 (mass-normalised K, C; module docstring).

    The damped one is exact when damping and stiffness share their modes. Newton on dt from the
    undamped step, a bound from above, with the eigenvector's derivative of the eigenvalue.
    """
    # A fixed start vector: the same specimen gives the same step every time.
    lam_k, start = _largest_eigenpair(stiffness, np.ones(stiffness.shape[0]))
    undamped = dt = 2.0 / np.sqrt(lam_k)
    for _ in range(50):
        lam, x = _largest_eigenpair(dt * dt * stiffness + 2.0 * dt * damping, start)
        slope = x @ ((2.0 * dt) * (stiffness @ x) + 2.0 * (damping @ x))
        step = (lam - 4.0) / slope
        dt, start = dt - step, x
        if abs(step) < 1e-5 * dt:
            return float(undamped), float(dt)
    raise RuntimeError("the damped time step did not converge")


def bond_network_matrices(positions, radii, bonds, kn, ks, bond_radius, density_kg_m3: float,
                          damping_ratio: float):
    """Mass-normalised stiffness and damping matrices (6N x 6N, sparse) of the fix's bonds."""
    positions, radii = np.asarray(positions, float), np.asarray(radii, float)
    bonds = np.asarray(bonds, np.int64).reshape(-1, 2)
    i, j = bonds[:, 0], bonds[:, 1]
    mass = density_kg_m3 * 4.0 / 3.0 * np.pi * radii**3
    inertia = 0.4 * mass * radii**2
    dof_mass = np.repeat(np.stack([mass, inertia], axis=1), 3, axis=1).ravel()
    d = positions[j] - positions[i]
    length = np.linalg.norm(d, axis=1)
    n = d / length[:, None]
    # The fix's contact point splits the centre line by radius.
    arm_a = (radii[i] / (radii[i] + radii[j]) * length)[:, None] * n
    arm_b = arm_a - d
    rb = np.asarray(bond_radius, float)
    area, polar = np.pi * rb**2, 0.5 * np.pi * rb**4
    kn_a, ks_a = np.asarray(kn, float) * area, np.asarray(ks, float) * area
    ks_j, kn_j2 = np.asarray(ks, float) * polar, np.asarray(kn, float) * polar / 2.0
    meff = mass[i] * mass[j] / (mass[i] + mass[j])
    ieff = inertia[i] * inertia[j] / (inertia[i] + inertia[j])
    c = 2.0 * damping_ratio
    geometry = (bonds, arm_a, arm_b, n)
    stiffness = _network_matrix(*geometry, kn_a, ks_a, ks_j, kn_j2, dof_mass, len(radii))
    damping = _network_matrix(*geometry, c * np.sqrt(meff * kn_a), c * np.sqrt(meff * ks_a),
                              c * np.sqrt(ieff * ks_j), c * np.sqrt(ieff * kn_j2), dof_mass, len(radii))
    return stiffness, damping


def bond_damping_factor(positions, radii, bonds, kn, ks, bond_radius, density_kg_m3: float,
                        damping_ratio: float) -> float:
    """By how much bond damping shortens the bond network's stable step (module docstring)."""
    if damping_ratio <= 0.0 or len(bonds) == 0:
        return 1.0
    undamped, damped = stable_network_steps(*bond_network_matrices(
        positions, radii, bonds, kn, ks, bond_radius, density_kg_m3, damping_ratio))
    return damped / undamped


def time_step(case, specimen) -> dict:
    """The step (s) and the limits it came from, for the deck and the run's metadata."""
    mat = case.material
    r_min = float(specimen.radii.min())
    dt_r = rayleigh_step(r_min, mat.density_kg_m3, mat.shear_modulus_Pa, mat.poisson_ratio)
    i, j = specimen.bonds[:, 0], specimen.bonds[:, 1]
    dt_b = bond_spring_step(specimen.radii[i], specimen.radii[j], specimen.bond_kn, specimen.bond_ks,
                            specimen.bond_radius, mat.density_kg_m3)
    safety = case.fidelity.timestep_safety
    factor = 1.0
    if case.bonds.damping_ratio > 0.0:
        factor = bond_damping_factor(specimen.positions, specimen.radii, specimen.bonds, specimen.bond_kn,
                                     specimen.bond_ks, specimen.bond_radius, mat.density_kg_m3,
                                     case.bonds.damping_ratio)
        # Rounded down to three figures: the eigensolver's last bits must not reach the deck.
        unit = 10.0 ** (math.floor(math.log10(factor)) - 2)
        factor = math.floor(factor / unit) * unit
        dt_b *= factor
    limits = {"rayleigh": dt_r, "bond_spring": dt_b}
    if case.contact.law == "linear":
        limits["contact_spring"] = contact_spring_step(case, specimen)
    step = {"dt_s": safety * min(limits.values()), **{f"{name}_s": value for name, value in limits.items()},
            "safety": safety, "limited_by": min(limits, key=limits.get)}
    if factor != 1.0:   # undamped runs keep their metadata as it was
        step["bond_damping_factor"] = factor
    return step
