"""The bond network: which particle pairs are bonded, their type, and their parameters.

A pair is bonded when its centre distance is below contact_radius_factor x (r_a + r_b)
(the paper: bonds form between particles within a contact radius 20-30 % above the particle
radius). Bond types are the layer pairs, inner layer first, in the order of
``case.bond_type_names``: for layers L0, L1, L2 that is L0_L0, L0_L1, L1_L1, L1_L2, L2_L2,
so a pair of layers (a <= b, b - a <= 1) has type a + b.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..errors import CaseError

BOND_PARAMETER_FIELDS = ("kn_N_m3", "ks_N_m3", "sigma_max_Pa", "tau_max_Pa")


def check_layers_bond_only_to_neighbours(thickness_m: list[float], particle_radius_m: list[float], factor: float) -> None:
    """Refuse a factor that would bond layers that are not adjacent.

    A particle of layer k and one of layer k + 2 are at least the thickness of layer k + 1
    plus both radii apart (each lies inside its own annulus), so they cannot bond when
    thickness_{k+1} >= (factor - 1)(r_k + r_{k+2}).
    """
    for k in range(len(thickness_m) - 2):
        reach = (factor - 1.0) * (particle_radius_m[k] + particle_radius_m[k + 2])
        if thickness_m[k + 1] < reach:
            raise CaseError("bonds.contact_radius_factor",
                            f"expected a value that bonds only adjacent layers: layer {k + 1} is "
                            f"{thickness_m[k + 1]:g} m thick, so the factor must be at most "
                            f"{1.0 + thickness_m[k + 1] / (particle_radius_m[k] + particle_radius_m[k + 2]):g}, got {factor:g}")


def _sorted_rows(pairs: np.ndarray) -> np.ndarray:
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    return pairs[order]


def find_bonds(positions: np.ndarray, radii: np.ndarray, layer: np.ndarray, n_layers: int,
               factor: float) -> tuple[np.ndarray, np.ndarray]:
    """Bonded pairs (M,2) int32 with i < j, rows sorted, and their type (M,) int8.

    Each layer is searched against itself and against the next layer out, with the search
    radius of that layer pair, so the small xylem particles are never searched with the
    epidermis' large radius.
    """
    index = [np.flatnonzero(layer == k) for k in range(n_layers)]
    trees = [cKDTree(positions[ix]) for ix in index]
    found = []
    for a in range(n_layers):
        for b in (a, a + 1):
            if b >= n_layers or len(index[a]) == 0 or len(index[b]) == 0:
                continue
            reach = factor * (radii[index[a][0]] + radii[index[b][0]])
            if a == b:
                local = trees[a].query_pairs(reach, output_type="ndarray")
            else:
                local = trees[a].sparse_distance_matrix(trees[b], reach, output_type="ndarray")
                local = np.column_stack([local["i"], local["j"]])
            if len(local) == 0:
                continue
            pairs = np.column_stack([index[a][local[:, 0]], index[b][local[:, 1]]])
            # query radius is inclusive; the bond rule is strict
            d = np.linalg.norm(positions[pairs[:, 1]] - positions[pairs[:, 0]], axis=1)
            found.append(pairs[d < factor * (radii[pairs[:, 0]] + radii[pairs[:, 1]])])
    if not found:
        return np.zeros((0, 2), np.int32), np.zeros(0, np.int8)
    pairs = np.sort(np.concatenate(found), axis=1).astype(np.int32)
    pairs = _sorted_rows(pairs)
    return pairs, (layer[pairs[:, 0]] + layer[pairs[:, 1]]).astype(np.int8)


def bond_parameters(bond_type: np.ndarray, case) -> dict[str, np.ndarray]:
    """Per-bond kn, ks, sigma_max, tau_max from the case's bond types, and the bond radius."""
    names = case.bond_type_names
    out = {}
    for field in BOND_PARAMETER_FIELDS:
        table = np.array([case.bonds[name][field] for name in names], dtype=np.float64)
        out[field] = table[bond_type]
    out["radius_m"] = np.full(len(bond_type), float(case.bonds.radius_m))
    return out


def separation_factors(case) -> np.ndarray:
    """Per bond type (``case.bond_type_names`` order), the factor f of the separation rule: a
    bond breaks once its centre distance exceeds f (r_a + r_b). ``bonds.contact_radius_factor``
    plus the type's ``extra_separation_factor`` (0 if it has none); all 0 (never) with
    ``break_on_separation`` off."""
    if not case.bonds.break_on_separation:
        return np.zeros(len(case.bond_type_names))
    factor = float(case.bonds.contact_radius_factor)
    return np.array([factor + float(case.bonds[t].to_dict().get("extra_separation_factor", 0.0))
                     for t in case.bond_type_names])
