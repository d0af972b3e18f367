"""The integration time step both solvers use, from the case and the specimen.

Two limits, the smaller wins, times the case's safety factor:
- Rayleigh: the surface (Rayleigh) wave crossing the smallest particle,
  dt_R = pi r sqrt(rho / G) / (0.1631 nu + 0.8766)  (standard DEM practice);
- bond springs: for every bond, sqrt(m / k) for its axial and shear springs and
  sqrt(I / k_rot) for its twisting and bending springs, with the lighter particle's mass m
  and moment of inertia I = 0.4 m r^2;
- with contact.law = "linear", the contact springs too: sqrt(m / k_n) for every pair of particle
  types and for each type on steel (``linear_contact.contact_spring_step``); the Rayleigh step is
  Hertz's own limit.
"""

from __future__ import annotations

import numpy as np

from .linear_contact import contact_spring_step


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


def time_step(case, specimen) -> dict:
    """The step (s) and the limits it came from, for the deck and the run's metadata."""
    mat = case.material
    r_min = float(specimen.radii.min())
    dt_r = rayleigh_step(r_min, mat.density_kg_m3, mat.shear_modulus_Pa, mat.poisson_ratio)
    i, j = specimen.bonds[:, 0], specimen.bonds[:, 1]
    dt_b = bond_spring_step(specimen.radii[i], specimen.radii[j], specimen.bond_kn, specimen.bond_ks,
                            specimen.bond_radius, mat.density_kg_m3)
    safety = case.fidelity.timestep_safety
    limits = {"rayleigh": dt_r, "bond_spring": dt_b}
    if case.contact.law == "linear":
        limits["contact_spring"] = contact_spring_step(case, specimen)
    return {"dt_s": safety * min(limits.values()), **{f"{name}_s": value for name, value in limits.items()},
            "safety": safety, "limited_by": min(limits, key=limits.get)}
