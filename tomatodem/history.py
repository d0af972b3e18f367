"""The force history both backends produce, and the run metadata that maps it back to
the physical test.

A solver counts steps at the accelerated (quasi-static) blade speed; the history reports
blade travel and the time the *physical* test would have taken to get there, so curves from
any speed-up, either solver and the measured test share one axis.
"""

from __future__ import annotations

import json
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


def read_samples(directory: Path, name: str, delimiter: str | None = None) -> tuple[dict, np.ndarray]:
    """The run's metadata and its sample table (first line: column titles), refusing a run
    that wrote none. Blow-ups are judged by the runner (``runner.core.check_history``)."""
    directory = Path(directory)
    path = directory / name
    if not path.exists():
        raise SolverError(f"{path} is missing: the run did not write its history")
    data = np.loadtxt(path, delimiter=delimiter, skiprows=1, ndmin=2)
    if data.size == 0:
        raise SolverError(f"{path} holds no samples")
    return read_meta(directory), data


def read_breaks(directory: Path, name: str) -> pd.DataFrame:
    """Bond break events (CSV), empty when the run wrote none."""
    path = Path(directory) / name
    return pd.read_csv(path) if path.exists() else pd.DataFrame()


def save_csv(history: History, path: Path) -> None:
    history.table.to_csv(path, index=False, float_format="%.10g")
