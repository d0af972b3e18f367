"""The per-bond table a YADE script reads (``bonds.npy``): the EDEM bond's springs and
strengths (docs/bond-model.md) expressed in the quantities YADE's CohFrictPhys holds, and the
contact stiffness the script adds while bonded particles touch.

Springs: normal k_n A, shear k_s A, twist k_s J, bending k_n J/2, with A = pi R_b^2 and
J = pi R_b^4 / 2. Force limits for YADE's own breakage: sigma_max A, tau_max A. The stress
criterion's inputs (A, J, R_b, sigma_max, tau_max) travel along. ``np.save`` of a
structured array is byte-stable, unlike ``np.savez`` (zip entries carry a timestamp).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import CaseError

DTYPE = np.dtype([
    ("a", "<i8"), ("b", "<i8"), ("bond_type", "<i8"),
    ("kn_N_m", "<f8"), ("ks_N_m", "<f8"), ("ktw_N_m_rad", "<f8"), ("kr_N_m_rad", "<f8"),
    ("fn_max_N", "<f8"), ("fs_max_N", "<f8"),
    ("area_m2", "<f8"), ("polar_m4", "<f8"), ("radius_m", "<f8"),
    ("sigma_max_Pa", "<f8"), ("tau_max_Pa", "<f8"), ("contact_kn_N_m", "<f8"), ("parting_distance_m", "<f8"), ("radii_sum_m", "<f8"),
])


def bond_table(pairs, radii_sum_m, bond_type, kn_N_m3, ks_N_m3, sigma_max_Pa, tau_max_Pa, radius_m,
               contact_kn_N_m=0.0, parting_distance_m=0.0) -> np.ndarray:
    """One row per bond; ``pairs`` (M, 2) are 0-based body ids, ``radii_sum_m`` the sum of
    their particle radii (centre distance = radii sum - YADE's penetrationDepth). ``contact_kn_N_m``: the
    normal stiffness added while the bonded particles overlap; ``parting_distance_m``: the
    centre distance beyond which the bond breaks (its contact spheres part), 0 = never."""
    pairs = np.asarray(pairs)
    if pairs.ndim != 2 or pairs.shape[1] != 2 or not np.issubdtype(pairs.dtype, np.integer):
        raise CaseError("bonds", "expected an (M, 2) integer array of particle indices")
    if np.any(pairs < 0) or np.any(pairs[:, 0] == pairs[:, 1]):
        raise CaseError("bonds", "particle indices must be >= 0 and differ within a bond")
    reals = {}
    for name, values in (("kn_N_m3", kn_N_m3), ("ks_N_m3", ks_N_m3), ("sigma_max_Pa", sigma_max_Pa),
                         ("tau_max_Pa", tau_max_Pa), ("radius_m", radius_m)):
        a = np.broadcast_to(np.asarray(values, dtype=float), (len(pairs),))
        if not np.all(np.isfinite(a)) or not np.all(a > 0):
            raise CaseError(f"bonds.{name}", "expected finite values > 0")
        reals[name] = a
    area = np.pi * reals["radius_m"] ** 2
    polar = 0.5 * np.pi * reals["radius_m"] ** 4
    table = np.zeros(len(pairs), dtype=DTYPE)
    table["a"], table["b"] = pairs[:, 0], pairs[:, 1]
    table["bond_type"] = np.broadcast_to(np.asarray(bond_type, dtype=np.int64), (len(pairs),))
    table["kn_N_m"] = reals["kn_N_m3"] * area
    table["ks_N_m"] = reals["ks_N_m3"] * area
    table["ktw_N_m_rad"] = reals["ks_N_m3"] * polar
    table["kr_N_m_rad"] = reals["kn_N_m3"] * polar / 2.0
    table["fn_max_N"] = reals["sigma_max_Pa"] * area
    table["fs_max_N"] = reals["tau_max_Pa"] * area
    table["area_m2"], table["polar_m4"], table["radius_m"] = area, polar, reals["radius_m"]
    table["sigma_max_Pa"], table["tau_max_Pa"] = reals["sigma_max_Pa"], reals["tau_max_Pa"]
    contact = np.broadcast_to(np.asarray(contact_kn_N_m, dtype=float), (len(pairs),))
    if not np.all(np.isfinite(contact)) or np.any(contact < 0):
        raise CaseError("bonds.contact_kn_N_m", "expected finite stiffnesses >= 0")
    table["contact_kn_N_m"] = contact
    parting = np.broadcast_to(np.asarray(parting_distance_m, dtype=float), (len(pairs),))
    if not np.all(np.isfinite(parting)) or np.any(parting < 0):
        raise CaseError("bonds.parting_distance_m", "expected finite distances >= 0")
    table["parting_distance_m"] = parting
    table["radii_sum_m"] = np.broadcast_to(np.asarray(radii_sum_m, dtype=float), (len(pairs),))
    return table


def write_bond_table(path: Path, table: np.ndarray) -> None:
    np.save(path, table, allow_pickle=False)
