"""The force history both backends produce, and the run metadata that maps it back to
the physical test.

A solver counts steps at the accelerated (quasi-static) blade speed; the history reports
blade travel and the time the *physical* test would have taken to get there, so curves from
any speed-up, either solver and the measured test share one axis.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from .errors import SolverError
from .solvers.base import HISTORY_COLUMNS, History

META_FILE = "run.json"


def run_meta(case, specimen, timestep: dict, rig) -> dict:
    """What a reader needs to turn solver steps into test time, written beside every deck.

    Only what decides the result belongs here: the file is part of the run's content address,
    so a case's name or description must not make two identical runs look different (the
    run store's label says which case asked for a run)."""
    return {
        "specimen_digest": specimen.digest(),
        "particles": int(len(specimen.radii)),
        "bonds": int(len(specimen.bonds)),
        "dt_s": timestep["dt_s"],
        "timestep": timestep,
        "n_steps": rig.n_steps,
        "output_every": rig.output_every,
        "blade_velocity_m_s": rig.blade_velocity_m_s,
        "test_speed_m_s": case.test.speed_m_s,
        "speedup": case.fidelity.speedup,
        "initial_gap_m": case.test.initial_gap_m,
    }


def write_meta(directory: Path, meta: dict) -> str:
    (Path(directory) / META_FILE).write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
    return META_FILE


def read_meta(directory: Path) -> dict:
    return json.loads((Path(directory) / META_FILE).read_text())


def from_steps(meta: dict, step, force_N, bonds_intact, kinetic_energy_J) -> History:
    """A History from per-sample solver output, with the physical time axis."""
    step = np.asarray(step, dtype=np.int64)
    displacement = step * meta["dt_s"] * meta["blade_velocity_m_s"]
    table = pd.DataFrame({
        "time_s": displacement / meta["test_speed_m_s"],
        "displacement_m": displacement,
        "force_N": np.asarray(force_N, float),
        "bonds_intact": np.asarray(bonds_intact, dtype=np.int64),
        "kinetic_energy_J": np.asarray(kinetic_energy_J, float),
    }, columns=list(HISTORY_COLUMNS))
    return History(table=table, meta=meta)


def check_sane(history: History, max_force_N: float = 1e4) -> None:
    """Refuse a history that cannot be a shear test: empty, non-finite or exploding."""
    t = history.table
    if t.empty:
        raise SolverError("the run wrote no history samples")
    for col in ("force_N", "kinetic_energy_J"):
        values = t[col].to_numpy(float)
        if not np.all(np.isfinite(values)):
            first = int(np.argmax(~np.isfinite(values)))
            raise SolverError(f"blow-up: {col} is not finite from sample {first} (t = {t['time_s'].iloc[first]:.4g} s)")
    peak = float(np.abs(t["force_N"]).max())
    if peak > max_force_N or not math.isfinite(peak):
        raise SolverError(f"blow-up: |force_N| reaches {peak:.4g} N (> {max_force_N:g} N)")


def save_csv(history: History, path: Path) -> None:
    history.table.to_csv(path, index=False, float_format="%.10g")
