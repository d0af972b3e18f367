"""The force history both backends produce, and the run metadata that maps it back to
the physical test.

A solver counts steps at the accelerated (quasi-static) blade speed; the history reports
blade travel and the time the *physical* test would have taken to get there, so curves from
any speed-up, either solver and the measured test share one axis.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .errors import SolverError

META_FILE = "run.json"

# The history table both solvers produce, one row per output sample.
HISTORY_COLUMNS = (
    "time_s",             # physical test time: blade travel / real test speed (speed-up undone)
    "displacement_m",     # blade travel since t = 0
    "force_N",            # blade force along its motion, positive when the stem resists
    "bonds_intact",       # count of unbroken bonds
    "kinetic_energy_J",   # total kinetic energy of the particles
)


@dataclass
class History:
    """A force history plus what produced it."""

    table: pd.DataFrame
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        missing = [c for c in HISTORY_COLUMNS if c not in self.table.columns]
        if missing:
            raise ValueError(f"history lacks columns {missing}")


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
        "test_speed_m_s": rig.test_speed_m_s,
        "speedup": case.fidelity.speedup,
        "initial_gap_m": rig.initial_gap_m,
    }


def write_meta(directory: Path, meta: dict) -> str:
    (Path(directory) / META_FILE).write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
    return META_FILE


def read_meta(directory: Path) -> dict:
    return json.loads((Path(directory) / META_FILE).read_text())


def from_steps(meta: dict, step, force_N, bonds_intact, kinetic_energy_J) -> History:
    """A History from per-sample solver output, with the physical time axis."""
    step = np.asarray(step, dtype=np.int64)
    # Both solvers sample every output_every steps from 0, so the last sample is the last such
    # multiple: a history that ends before it is a run that stopped early (a solver that exited 0
    # after an error, a full disk), not a shorter test.
    last = (int(meta["n_steps"]) // int(meta["output_every"])) * int(meta["output_every"])
    if step.size == 0 or step[-1] < last:
        end = int(step[-1]) if step.size else None
        raise SolverError(f"the history stops at step {end} of the run's {meta['n_steps']} (last sample due at "
                          f"step {last}): the run ended early")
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


def break_events(raw: pd.DataFrame, types) -> pd.DataFrame:
    """A solver's break log as (step, bond type 0-based, criterion): the one table every solver's
    template gives, whatever its own log's columns (``types`` in the log's row order)."""
    if not len(raw):
        return pd.DataFrame({"step": np.zeros(0, np.int64), "type": np.zeros(0, int), "criterion": []})
    return pd.DataFrame({"step": raw["step"].to_numpy(np.int64), "type": np.asarray(types, int),
                         "criterion": raw["criterion"].astype(str).to_numpy()})


def save_csv(history: History, path: Path) -> None:
    history.table.to_csv(path, index=False, float_format="%.10g")
