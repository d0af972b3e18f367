"""The stem's contact laws: Young's modulus from the case's G and nu (the paper's Eq. 1, as both
solvers' Hertz laws take it), and the linear law (``contact.law = "linear"``): YADE's FrictPhys
springs, reproduced for LIGGGHTS.

YADE's ``Ip2_FrictMat_FrictMat_FrictPhys`` gives each contact k_n = 2 k_a k_b / (k_a + k_b) with
k_i = E_i R_i, and k_s the same with k_i = E_i nu_i R_i, where R_1, R_2 are the contact geometry's
reference radii: the two sphere radii, or on the rig (blade, anvil) the sphere's radius and a
facet's stand-in radius (``Ig2_Facet_Sphere_ScGeom``: 2 r, or 1e8 r with ``hertzian=True``).
``Law2_ScGeom_FrictPhys_CundallStrack`` then applies F_n = k_n delta and adds -k_s du to a shear force
it turns with the contact, capped at mu F_n: no dashpot, no rolling spring. With k_s constant over a
contact that is the same force as LIGGGHTS's total form k_s s (``hooke/stiffness tangential history``,
no damping), so the two solvers integrate the same equations. LIGGGHTS takes k_n, k_t per pair of atom
types, exact here since every layer's particles have one radius (checked by ``layer_radii``).
"""

from __future__ import annotations

import numpy as np


# Ig2_Facet_Sphere_ScGeom's reference radius of the facet, in sphere radii (YADE 2023.02a, read from
# the geometry of a sphere-facet contact): hertzian=False, hertzian=True. The YADE deck's rig is made of
# polyhedra, and its RigRadius pass gives every rig contact this radius (templates/yade/rig.py.j2).
FACET_RADIUS_FACTOR = {False: 2.0, True: 1e8}


def youngs_modulus(shear_modulus_Pa: float, poisson_ratio: float) -> float:
    """The paper's Eq. 1 solved for E, as both decks take it."""
    return 2.0 * shear_modulus_Pa * (1.0 + poisson_ratio)


def harmonic(a, b):
    return 2.0 * a * b / (a + b)


def stiffness(young_a, poisson_a, radius_a, young_b, poisson_b, radius_b) -> tuple:
    """(k_n, k_s) in N/m of a contact between reference radii ``radius_a`` and ``radius_b``."""
    return (harmonic(young_a * radius_a, young_b * radius_b),
            harmonic(young_a * poisson_a * radius_a, young_b * poisson_b * radius_b))


def layer_radii(case, specimen) -> np.ndarray:
    """The particle radius of each layer (m), which every particle of the layer must have: a layer of
    mixed radii has no single k per type pair."""
    radii = np.array([case.get(f"layers.{name}.particle_diameter_m") / 2.0 for name in specimen.layer_names])
    if not np.allclose(np.asarray(specimen.radii, float), radii[specimen.layer], rtol=1e-12, atol=0.0):
        raise ValueError("the linear contact law needs every particle of a layer at the layer's radius")
    return radii


def pair_stiffness(case, specimen) -> tuple:
    """(k_n, k_s) matrices (N/m) over the atom types, stem layers first and steel last, as YADE gives
    them; steel on steel is 0 (it never meets)."""
    mat, steel = case.material, case.steel
    e_stem = youngs_modulus(mat.shear_modulus_Pa, mat.poisson_ratio)
    e_steel = youngs_modulus(steel.shear_modulus_Pa, steel.poisson_ratio)
    radii = layer_radii(case, specimen)
    facet = FACET_RADIUS_FACTOR[case.fidelity.yade_facet_hertzian]
    n = len(radii) + 1
    kn, ks = np.zeros((n, n)), np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            if i == n - 1 and j == n - 1:
                continue
            if i == n - 1 or j == n - 1:
                r = radii[min(i, j)]
                kn[i, j], ks[i, j] = stiffness(e_stem, mat.poisson_ratio, r, e_steel, steel.poisson_ratio, facet * r)
            else:
                kn[i, j], ks[i, j] = stiffness(e_stem, mat.poisson_ratio, radii[i], e_stem, mat.poisson_ratio, radii[j])
    return kn, ks


def contact_spring_step(case, specimen) -> float:
    """Smallest sqrt(m / k_n) over the type pairs, with the lighter particle's mass: the time-step
    limit of the linear contact, in the form ``timestep`` uses for the bond springs."""
    kn, _ = pair_stiffness(case, specimen)
    radii = layer_radii(case, specimen)
    mass = case.material.density_kg_m3 * 4.0 / 3.0 * np.pi * radii**3
    n = len(radii)
    limits = [np.sqrt(min(mass[i], mass[j]) / kn[i, j]) for i in range(n) for j in range(n)]
    limits += [np.sqrt(mass[i] / kn[i, n]) for i in range(n)]
    return float(min(limits))
