"""Specimen files: one NumPy .npz archive, format "tomatodem-specimen" version 1.

Keys (shapes with N particles, M bonds, L layers, T bond types; SI units in the names):

    format                  str    "tomatodem-specimen"
    format_version          int    1
    positions_m             (N,3) float64   stem axis along x, x in [-L/2, L/2], section centred at y = 0, z = R
    radii_m                 (N,)  float64
    layer                   (N,)  int8      index into layer_names
    layer_names             (L,)  str       inside-out
    layer_radii_m           (L,2) float64   inner and outer radius of each layer's annulus
    bonds                   (M,2) int32     0-based particle indices, i < j, rows sorted
    bond_type               (M,)  int8      index into bond_type_names
    bond_type_names         (T,)  str
    bond_kn_N_m3, bond_ks_N_m3, bond_sigma_max_Pa, bond_tau_max_Pa, bond_radius_m   (M,) float64
    length_m, diameter_m, contact_radius_factor   float64
    seed                    int64
    packing_key             str     sha256 of what the packing depends on (see packing_key)
    digest                  str     Specimen.digest() when saved; checked on load

The archive holds no pickled objects and is read with allow_pickle=False.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import CaseError

if TYPE_CHECKING:  # the package imports this module lazily, so no import cycle at run time
    from . import Specimen

FORMAT = "tomatodem-specimen"
FORMAT_VERSION = 1

# Specimen attribute -> archive key (the archive names carry their units).
_ARRAYS = {
    "positions": "positions_m", "radii": "radii_m", "layer": "layer", "bonds": "bonds", "bond_type": "bond_type",
    "bond_kn": "bond_kn_N_m3", "bond_ks": "bond_ks_N_m3", "bond_sigma": "bond_sigma_max_Pa",
    "bond_tau": "bond_tau_max_Pa", "bond_radius": "bond_radius_m",
}
_DTYPES = {"positions": np.float64, "radii": np.float64, "layer": np.int8, "bonds": np.int32, "bond_type": np.int8,
           "bond_kn": np.float64, "bond_ks": np.float64, "bond_sigma": np.float64, "bond_tau": np.float64,
           "bond_radius": np.float64}
_FLOATS = ("length_m", "diameter_m", "contact_radius_factor")


def to_arrays(specimen) -> dict[str, np.ndarray]:
    out = {"format": np.array(FORMAT), "format_version": np.array(FORMAT_VERSION, dtype=np.int64)}
    out.update({key: getattr(specimen, attr) for attr, key in _ARRAYS.items()})
    out["layer_names"] = np.array(specimen.layer_names)
    out["layer_radii_m"] = np.array(specimen.layer_radii_m, dtype=np.float64).reshape(-1, 2)
    out["bond_type_names"] = np.array(specimen.bond_type_names)
    out.update({name: np.array(getattr(specimen, name), dtype=np.float64) for name in _FLOATS})
    out["seed"] = np.array(specimen.seed, dtype=np.int64)
    out["packing_key"] = np.array(specimen.packing_key)
    out["digest"] = np.array(specimen.digest())
    return out


def save(specimen, path) -> None:
    path = Path(path)
    # np.savez appends .npz to a name without it; say so by refusing rather than surprising.
    if path.suffix != ".npz":
        raise CaseError("out", f"expected a file name ending in .npz, got {str(path)!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as fh:
        np.savez_compressed(fh, **to_arrays(specimen))


def _bad(path, message):
    return CaseError("specimen", f"{path}: {message}")


def from_arrays(data, path="specimen") -> "Specimen":
    from . import Specimen

    missing = [k for k in ("format", "format_version", *_ARRAYS.values(), "layer_names", "layer_radii_m",
                           "bond_type_names", *_FLOATS, "seed", "packing_key", "digest") if k not in data]
    if "format" in data and str(data["format"]) != FORMAT:
        raise _bad(path, f"not a {FORMAT} file (format {str(data['format'])!r})")
    if missing:
        raise _bad(path, f"not a {FORMAT} file, missing {', '.join(missing)}")
    version = int(data["format_version"])
    if version != FORMAT_VERSION:
        raise _bad(path, f"format version {version}; this tomatodem reads version {FORMAT_VERSION}")
    arrays = {}
    for attr, key in _ARRAYS.items():
        a = data[key]
        if a.dtype != _DTYPES[attr]:
            raise _bad(path, f"{key} has dtype {a.dtype}, expected {np.dtype(_DTYPES[attr])}")
        arrays[attr] = a
    n, m = len(arrays["radii"]), len(arrays["bond_type"])
    shapes = {"positions": (n, 3), "layer": (n,), "bonds": (m, 2),
              **{a: (m,) for a in ("bond_kn", "bond_ks", "bond_sigma", "bond_tau", "bond_radius")}}
    for attr, shape in shapes.items():
        if arrays[attr].shape != shape:
            raise _bad(path, f"{_ARRAYS[attr]} has shape {arrays[attr].shape}, expected {shape}")
    specimen = Specimen(
        **arrays,
        layer_names=tuple(str(x) for x in data["layer_names"]),
        layer_radii_m=tuple((float(lo), float(hi)) for lo, hi in data["layer_radii_m"]),
        bond_type_names=tuple(str(x) for x in data["bond_type_names"]),
        **{name: float(data[name]) for name in _FLOATS},
        seed=int(data["seed"]),
        packing_key=str(data["packing_key"]),
    )
    if specimen.digest() != str(data["digest"]):
        raise _bad(path, "contents do not match the digest stored with them (file damaged or edited)")
    return specimen


def load(path) -> "Specimen":
    path = Path(path)
    if not path.is_file():
        raise CaseError("specimen", f"no such file {str(path)!r}")
    try:
        with np.load(path, allow_pickle=False) as data:
            return from_arrays({k: data[k] for k in data.files}, path)
    except (ValueError, OSError, zipfile.BadZipFile) as exc:
        if isinstance(exc, CaseError):
            raise
        raise _bad(path, f"not a readable .npz archive ({exc})") from None
