"""One blade shear test as a run request, and the specimens it needs.

This is the seam between the model (case, specimen, rig) and the runner: ``shear_request``
renders the deck of one solver for one case into bytes, so the runner can hash, store, run
and find it again. Specimens are cached on disk by ``packing_key``: a calibration varies bond
parameters only, so it packs each geometry and seed once.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .effects import apply_physical
from .features import features as history_features
from .runner.request import RunRequest
from .solvers import backend
from .specimen import Specimen, build_specimen, packing_key, specimen_length_m

# Generous: a quick run takes a minute, a paper-fidelity run about an hour on one core.
DEFAULT_TIMEOUT_S = 6 * 3600.0


def default_store() -> Path:
    return Path(os.environ.get("TOMATODEM_STORE", "runs"))


class PackingCache:
    """Specimens kept in the specimen file format (docs/specimen.md) under
    ``<store>/specimens/<packing_key>.npz``; every case with the same geometry and seed takes
    its bond parameters from the stored specimen instead of packing again."""

    def __init__(self, store: Path):
        self.folder = Path(store) / "specimens"

    def specimen(self, case, length_m: float | None = None) -> Specimen:
        path = self.folder / f"{packing_key(case, length_m)}.npz"
        if path.exists():
            return Specimen.load(path).with_bond_parameters(case)
        specimen = build_specimen(case, length_m)
        self.folder.mkdir(parents=True, exist_ok=True)
        # Written aside and renamed: a reader in another process never sees half a file.
        tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.npz")
        specimen.save(tmp)
        os.replace(tmp, path)
        return specimen


def blowup_limits(case) -> dict[str, float]:
    """Caps beyond which a history is a numerical explosion, not a stem: a force 100 times a
    generous strength of the whole section, and the kinetic energy of the whole specimen
    moving at 100 times the blade speed."""
    import math

    area = math.pi * (case.stem.diameter_m / 2) ** 2
    strongest = max(case.bonds[t].sigma_max_Pa for t in case.bond_type_names)
    mass = case.material.density_kg_m3 * area * case.stem.length_m
    speed = 100 * case.test.speed_m_s * case.fidelity.speedup
    return {"force_N": 100 * strongest * area, "kinetic_energy_J": 0.5 * mass * speed**2}


def shear_request(case, solver: str, specimen, label: dict | None = None, bonded: bool = True,
                  timeout_s: float = DEFAULT_TIMEOUT_S) -> RunRequest:
    # Physical effects ([effects.*]) change the case and specimen here, before either solver's
    # deck is written, so both solvers get them; measurement effects never reach a deck.
    case, specimen = apply_physical(case, specimen)
    template, profile = backend(solver)
    with tempfile.TemporaryDirectory(prefix="tomatodem-deck-") as tmp:
        names = template.write(case, specimen, Path(tmp), bonded=bonded)
        return RunRequest.from_directory(Path(tmp), names, template, profile, label=dict(label or {}),
                                         timeout_s=timeout_s, limits=blowup_limits(case))


def shear_features(history) -> dict:
    return history_features(history.table)


__all__ = ["PackingCache", "shear_request", "shear_features", "default_store", "specimen_length_m"]
