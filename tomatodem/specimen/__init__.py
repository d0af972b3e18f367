"""The solver-neutral specimen: a packed, bonded stem as plain arrays (see docs/specimen.md).

Building has two parts with very different costs. The packing (positions, radii, layers)
depends only on the geometry and the seed and takes seconds; the bond parameters depend only
on the bond fields and take milliseconds. A calibration varies bond parameters, so it packs
once (``build_packing``, cached by ``packing_key``) and derives each run's specimen with
``Specimen.with_bond_parameters`` or ``specimen_from_packing``.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, fields, replace

import numpy as np

from ..errors import CaseError
from .bonds import bond_parameters, check_layers_bond_only_to_neighbours, find_bonds
from .packing import (PACKING_VERSION, TARGET_SOLID_FRACTION, Annulus, in_elliptic_annulus, largest_overlap,
                      pack_layers, solid_fractions)


def specimen_length_m(case) -> float:
    """The full stem at paper fidelity, a segment around the cut otherwise."""
    return float(case.stem.length_m if case.fidelity.preset == "paper" else case.fidelity.segment_length_m)


def _layer_radii_m(case) -> tuple[tuple[float, float], ...]:
    return tuple((float(case.layers[n].inner_radius_m), float(case.layers[n].outer_radius_m)) for n in case.layer_names)


def annuli(case) -> list[Annulus]:
    return [Annulus(case.layers[n].inner_radius_m, case.layers[n].outer_radius_m, case.layers[n].particle_diameter_m / 2)
            for n in case.layer_names]


def _checked_length_m(case, length_m: float | None) -> float:
    length = specimen_length_m(case) if length_m is None else length_m
    largest = max(case.layers[n].particle_diameter_m for n in case.layer_names)
    if isinstance(length, bool) or not isinstance(length, (int, float)) or not np.isfinite(length) \
            or not largest <= length <= case.stem.length_m:
        raise CaseError("length_m", f"expected a number in [{largest:g}, {case.stem.length_m:g}] m "
                                    f"(the largest particle diameter to stem.length_m), got {length!r}")
    return float(length)


def _geometry(case, length_m: float) -> dict:
    return {
        "version": PACKING_VERSION,
        "target_solid_fraction": TARGET_SOLID_FRACTION,
        "length_m": length_m,
        "seed": case.meta.seed,
        "layers": [[n, case.layers[n].inner_radius_m, case.layers[n].outer_radius_m, case.layers[n].particle_diameter_m]
                   for n in case.layer_names],
        # Only a tube's case has the key, so every other case keeps its packing key.
        **({"tube": case.tube.to_dict()} if "tube" in case else {}),
    }


def packing_key(case, length_m: float | None = None) -> str:
    """Hash of exactly what the packing depends on: layer geometry, length, seed, algorithm."""
    text = json.dumps(_geometry(case, _checked_length_m(case, length_m)), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _freeze(obj, names) -> None:
    # Packings are cached and shared between specimens: an in-place edit would silently
    # change every specimen built from it, so the arrays are read-only.
    for name in names:
        getattr(obj, name).setflags(write=False)


@dataclass(frozen=True, eq=False)
class Packing:
    """Geometry only: where the particles are. Axis along x, cross-section centred at y = 0, z = R."""

    positions: np.ndarray
    radii: np.ndarray
    layer: np.ndarray
    layer_names: tuple[str, ...]
    layer_radii_m: tuple[tuple[float, float], ...]  # (inner, outer) per layer
    length_m: float
    diameter_m: float
    seed: int
    key: str

    def __post_init__(self):
        _freeze(self, ("positions", "radii", "layer"))


def build_packing(case, length_m: float | None = None) -> Packing:
    length = _checked_length_m(case, length_m)
    positions, radii, layer = pack_layers(annuli(case), length, case.meta.seed)
    if "tube" in case:
        t = case.tube
        keep = in_elliptic_annulus(positions[:, 1:], radii, (t.outer_a_m, t.outer_b_m), (t.inner_a_m, t.inner_b_m))
        positions, radii, layer = positions[keep], radii[keep], layer[keep]
        # The tube rests on the plane z = 0.
        positions[:, 2] += t.outer_a_m
    else:
        # The stem rests on the plane z = 0.
        positions[:, 2] += case.stem.diameter_m / 2
    return Packing(positions, radii, layer, case.layer_names, _layer_radii_m(case), length,
                   float(case.stem.diameter_m), int(case.meta.seed), packing_key(case, length))


def _check_same_geometry(key: str, case, length_m: float) -> None:
    if packing_key(case, length_m) != key:
        raise CaseError("layers", "this case's geometry or meta.seed differs from the one the specimen was "
                                  "packed for; pack it again with build_specimen")


def _check_bonding_factor(case) -> None:
    a = annuli(case)
    check_layers_bond_only_to_neighbours([x.outer_radius_m - x.inner_radius_m for x in a],
                                         [x.particle_radius_m for x in a], case.bonds.contact_radius_factor)


def _bond_network(positions, radii, layer, case):
    _check_bonding_factor(case)
    return find_bonds(positions, radii, layer, len(case.layer_names), case.bonds.contact_radius_factor)


def specimen_from_packing(packing: Packing, case) -> "Specimen":
    _check_same_geometry(packing.key, case, packing.length_m)
    bonds, bond_type = _bond_network(packing.positions, packing.radii, packing.layer, case)
    p = bond_parameters(bond_type, case)
    return Specimen(
        positions=packing.positions, radii=packing.radii, layer=packing.layer, layer_names=packing.layer_names,
        layer_radii_m=packing.layer_radii_m,
        bonds=bonds, bond_type=bond_type, bond_type_names=case.bond_type_names,
        bond_kn=p["kn_N_m3"], bond_ks=p["ks_N_m3"], bond_sigma=p["sigma_max_Pa"], bond_tau=p["tau_max_Pa"],
        bond_radius=p["radius_m"], length_m=packing.length_m, diameter_m=packing.diameter_m, seed=packing.seed,
        packing_key=packing.key, contact_radius_factor=float(case.bonds.contact_radius_factor),
    )


def build_specimen(case, length_m: float | None = None) -> "Specimen":
    """Pack and bond a specimen of ``length_m`` (default: ``specimen_length_m(case)``)."""
    length = _checked_length_m(case, length_m)
    _check_bonding_factor(case)  # before spending seconds on the packing
    return specimen_from_packing(build_packing(case, length), case)


ARRAY_FIELDS = ("positions", "radii", "layer", "bonds", "bond_type", "bond_kn", "bond_ks", "bond_sigma",
                "bond_tau", "bond_radius")


@dataclass(frozen=True, eq=False)
class Specimen:
    """A packed, bonded specimen (arrays read-only); the contract the deck writers code against."""

    positions: np.ndarray      # (N,3) float64 m; axis along x, x in [-L/2, L/2], section centred at y = 0, z = R
    radii: np.ndarray          # (N,) float64 m
    layer: np.ndarray          # (N,) int8, index into layer_names
    layer_names: tuple[str, ...]
    layer_radii_m: tuple[tuple[float, float], ...]  # (inner, outer) radius of each layer's annulus
    bonds: np.ndarray          # (M,2) int32, i < j, rows sorted
    bond_type: np.ndarray      # (M,) int8, index into bond_type_names
    bond_type_names: tuple[str, ...]
    bond_kn: np.ndarray        # (M,) N/m3
    bond_ks: np.ndarray        # (M,) N/m3
    bond_sigma: np.ndarray     # (M,) Pa
    bond_tau: np.ndarray       # (M,) Pa
    bond_radius: np.ndarray    # (M,) m
    length_m: float
    diameter_m: float
    seed: int
    packing_key: str           # packing_key(case, length_m) of the case it was packed for
    contact_radius_factor: float

    def __post_init__(self):
        _freeze(self, ARRAY_FIELDS)

    def metadata(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ARRAY_FIELDS}

    def digest(self) -> str:
        """sha256 over every array's dtype, shape and bytes, then the metadata as canonical JSON."""
        h = hashlib.sha256()
        for name in ARRAY_FIELDS:
            a = np.ascontiguousarray(getattr(self, name))
            h.update(f"{name}:{a.dtype.str}:{a.shape};".encode())
            h.update(a.tobytes())
        h.update(json.dumps(self.metadata(), sort_keys=True, separators=(",", ":")).encode())
        return h.hexdigest()

    def counts(self) -> dict:
        """{"particles": {layer: n}, "bonds": {type: m}}, every layer and type listed."""
        n = np.bincount(self.layer, minlength=len(self.layer_names))
        m = np.bincount(self.bond_type, minlength=len(self.bond_type_names))
        return {"particles": {k: int(v) for k, v in zip(self.layer_names, n)},
                "bonds": {k: int(v) for k, v in zip(self.bond_type_names, m)}}

    def with_bond_parameters(self, case) -> "Specimen":
        """The same packing with per-bond values taken from ``case`` (its geometry and seed must match).

        A different contact_radius_factor changes which pairs are bonded, so the network is
        found again from the positions (cheap); the packing is never redone.
        """
        _check_same_geometry(self.packing_key, case, self.length_m)
        if case.bonds.contact_radius_factor == self.contact_radius_factor and case.bond_type_names == self.bond_type_names:
            bonds, bond_type = self.bonds, self.bond_type
        else:
            bonds, bond_type = _bond_network(self.positions, self.radii, self.layer, case)
        p = bond_parameters(bond_type, case)
        return replace(self, bonds=bonds, bond_type=bond_type, bond_kn=p["kn_N_m3"], bond_ks=p["ks_N_m3"],
                       bond_sigma=p["sigma_max_Pa"], bond_tau=p["tau_max_Pa"], bond_radius=p["radius_m"],
                       contact_radius_factor=float(case.bonds.contact_radius_factor))

    def solid_fractions(self) -> dict[str, float]:
        """Solid volume of each layer's particles over the volume of its annulus."""
        values = solid_fractions(self.radii, self.layer, self.layer_radii_m, self.length_m)
        return dict(zip(self.layer_names, values.tolist()))

    def largest_overlap(self) -> tuple[float, float]:
        """(m, fraction of the smaller radius of the pair), over every pair of particles."""
        return largest_overlap(self.positions, self.radii)

    def save(self, path) -> None:
        from .io import save
        save(self, path)

    @classmethod
    def load(cls, path) -> "Specimen":
        from .io import load
        return load(path)


__all__ = ["Packing", "Specimen", "annuli", "build_packing", "build_specimen", "packing_key",
           "specimen_from_packing", "specimen_length_m"]
