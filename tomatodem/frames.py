"""Particle frames written by the solver during a run (case field ``output.frames``), read back
in one solver-neutral form.

Both decks write the same columns every ``frame_every`` steps from step 0 on: LIGGGHTS a
``dump custom`` (frame.<step>.dump), YADE a Python pass in its script (frame.<step>.csv), ids
1-based as in the specimen's atom numbering. The deck folder also holds ``frames.npz`` (the
blade and anvil triangles at t = 0, the particles' radii and layers, the bonds in specimen
order) and run.json ``frame_every``, so a stored run folder is all it takes to draw any frame
again: nothing is re-simulated, no specimen is looked up.

Which bonds are intact at a frame comes from the run's break log: a bond is broken at a frame
from the step it was logged at on. At each frame step the solver also writes the intact bonds'
loads (bondframe.<step>.csv, the same columns from both: BOND_COLUMNS), the bond force and the
stress ratio of docs/frames.md; the bonds it lists there must be the log's intact ones.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .history import META_FILE, read_breaks

SETUP_FILE = "frames.npz"
BREAKS_FILE = "breaks.csv"
COLUMNS = ("id", "x", "y", "z", "vx", "vy", "vz", "fx", "fy", "fz")
_FRAME_NAME = re.compile(r"frame\.([0-9]+)\.(dump|csv)")
# Per intact bond at a frame (ids 1-based): the magnitude of its elastic force, and the
# utilisation of each break rule, whose largest is the stress ratio (docs/frames.md).
BOND_COLUMNS = ("id1", "id2", "bond_force_N", "sigma_ratio", "tau_ratio", "separation_ratio", "stress_ratio")
BOND_VALUES = BOND_COLUMNS[2:]
_BOND_FRAME_NAME = re.compile(r"bondframe\.([0-9]+)\.csv")


def frame_every(n_steps: int, frames: int) -> int:
    """Steps between frames for ``frames`` frames over the run (0: no frames). Frames fall on
    steps 0, every, 2 every, ... up to n_steps: ``frame_steps`` lists them."""
    if frames <= 0:
        return 0
    return max(1, math.ceil(n_steps / frames))


def frame_steps(n_steps: int, every: int) -> list[int]:
    return list(range(0, n_steps + 1, every)) if every else []


def write_frame_setup(directory: Path, case, specimen, rig, meta: dict) -> list[str]:
    """For a case with frames: write frames.npz and put ``frame_every`` into ``meta`` (the
    caller writes run.json). Nothing changes for a case without: its decks stay as they were."""
    every = frame_every(rig.n_steps, case.output.frames)
    if not every:
        return []
    meta["frame_every"] = every
    with open(Path(directory) / SETUP_FILE, "wb") as fh:
        np.savez(fh, blade=np.asarray(rig.blade, float), anvil=np.asarray(rig.anvil, float),
                 radii=np.asarray(specimen.radii, float), layer=np.asarray(specimen.layer, np.int64),
                 layer_names=np.asarray(specimen.layer_names, str), bonds=np.asarray(specimen.bonds, np.int64),
                 bond_type=np.asarray(specimen.bond_type, np.int64))
    return [SETUP_FILE]


@dataclass(frozen=True)
class RunFrames:
    """The frames of one run: arrays indexed [frame, particle (specimen order), ...]."""

    steps: np.ndarray          # (F,) solver steps
    time_s: np.ndarray         # (F,) physical test time (as the history's time_s)
    positions: np.ndarray      # (F, n, 3) m
    velocities: np.ndarray     # (F, n, 3) m/s
    forces: np.ndarray         # (F, n, 3) N, the total force on each particle (contacts and bonds)
    blade: np.ndarray          # (F, T, 3, 3) the blade's triangles at each frame
    anvil: np.ndarray          # (T, 3, 3)
    broken_at: np.ndarray      # (bonds,) step each specimen bond broke at, -1 if never
    radii: np.ndarray          # (n,) m
    layer: np.ndarray          # (n,) index into layer_names
    layer_names: tuple[str, ...]
    bonds: np.ndarray          # (bonds, 2) particle indices, specimen order
    bond_type: np.ndarray      # (bonds,)
    # (F, bonds, len(BOND_VALUES)): each bond's values at each frame, NaN where it is broken;
    # None for a run folder written before the solvers wrote them.
    bond_values: np.ndarray | None = None

    def intact(self, frame: int) -> np.ndarray:
        """Mask of the specimen's bonds intact at ``frame``."""
        return (self.broken_at < 0) | (self.broken_at > self.steps[frame])

    def bond_value(self, name: str, frame: int) -> np.ndarray:
        """``name`` (one of BOND_VALUES) of every specimen bond at ``frame``, NaN where broken."""
        return self.bond_values[frame, :, BOND_VALUES.index(name)]


def _read_dump(path: Path) -> tuple[int, np.ndarray]:
    lines = path.read_text().splitlines()
    step = int(lines[lines.index("ITEM: TIMESTEP") + 1])
    head = next(i for i, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS"))
    if tuple(lines[head].split()[2:]) != COLUMNS:
        raise ValueError(f"{path.name}: expected the columns {' '.join(COLUMNS)}, got {lines[head]}")
    return step, np.loadtxt(lines[head + 1:], ndmin=2)


def _read_csv(path: Path) -> tuple[int, np.ndarray]:
    with open(path) as fh:
        if tuple(fh.readline().strip().split(",")) != COLUMNS:
            raise ValueError(f"{path.name}: expected the columns {','.join(COLUMNS)}")
        data = np.loadtxt(fh, delimiter=",", ndmin=2)
    return int(_FRAME_NAME.fullmatch(path.name).group(1)), data


def _bond_index(bonds) -> dict[tuple[int, int], int]:
    """(smaller, larger particle index) -> specimen bond index."""
    return {(int(min(a, b)), int(max(a, b))): k for k, (a, b) in enumerate(np.asarray(bonds, np.int64))}


def particle_bond_load(n: int, bonds: np.ndarray, stress_ratio: np.ndarray, force: np.ndarray):
    """Per particle of ``n``: the largest stress ratio of its bonds and the sum of their force
    magnitudes (N), over the bonds given (rows of particle indices); 0 for a particle without."""
    bonds = np.asarray(bonds, np.int64).reshape(-1, 2)
    largest, total = np.zeros(n), np.zeros(n)
    for end in (0, 1):
        np.maximum.at(largest, bonds[:, end], stress_ratio)
        np.add.at(total, bonds[:, end], force)
    return largest, total


def _read_bond_frame(path: Path) -> np.ndarray:
    with open(path) as fh:
        if tuple(fh.readline().strip().split(",")) != BOND_COLUMNS:
            raise ValueError(f"{path.name}: expected the columns {','.join(BOND_COLUMNS)}")
        rows = fh.read().splitlines()
    if not rows:   # every bond broken
        return np.zeros((0, len(BOND_COLUMNS)))
    return np.loadtxt(rows, delimiter=",", ndmin=2)


def _bond_values(folder: Path, steps: np.ndarray, bonds: np.ndarray, broken_at: np.ndarray) -> np.ndarray | None:
    """The bond frames of a run as (F, bonds, values), checked against the break log: each
    frame must list exactly the bonds the log has intact at its step."""
    found = sorted((int(m.group(1)), folder / m.group(0)) for p in folder.iterdir()
                   if (m := _BOND_FRAME_NAME.fullmatch(p.name)))
    if not found:
        return None
    if [s for s, _ in found] != steps.tolist():
        raise ValueError(f"{folder}: bond frames at steps {[s for s, _ in found][:5]}..., expected {steps[:5].tolist()}...")
    index = _bond_index(bonds)
    out = np.full((len(steps), len(bonds), len(BOND_VALUES)), np.nan)
    for f, (step, path) in enumerate(found):
        data = _read_bond_frame(path)
        ids = data[:, :2].astype(np.int64) - 1
        rows = np.array([index.get((min(a, b), max(a, b)), -1) for a, b in ids], np.int64)
        expected = np.flatnonzero((broken_at < 0) | (broken_at > step))
        if (rows < 0).any() or len(rows) != len(expected) or not np.array_equal(np.sort(rows), expected):
            raise ValueError(f"{path.name}: lists {len(rows)} bonds, the break log has {len(expected)} intact at step {step}")
        out[f, rows] = data[:, 2:]
    return out


def broken_at_steps(bonds: np.ndarray, breaks) -> np.ndarray:
    """The step each bond (rows of specimen indices) broke at, -1 if never, from a break log of
    either solver: LIGGGHTS names the atoms (id1, id2: 1-based), YADE the bodies (a, b: 0-based)."""
    index = _bond_index(bonds)
    out = np.full(len(index), -1, np.int64)
    if len(breaks) == 0:
        return out
    if {"id1", "id2"} <= set(breaks.columns):
        pairs = breaks[["id1", "id2"]].to_numpy(np.int64) - 1
    else:
        pairs = breaks[["a", "b"]].to_numpy(np.int64)
    for step, (a, b) in zip(breaks["step"].to_numpy(np.int64), pairs):
        k = index[(min(a, b), max(a, b))]
        if out[k] < 0 or step < out[k]:
            out[k] = step
    return out


def read_frames(folder: Path) -> RunFrames:
    """The frames of a finished run folder."""
    folder = Path(folder)
    meta = json.loads((folder / META_FILE).read_text())
    if not meta.get("frame_every"):
        raise ValueError(f"{folder} has no frames: the run's case had output.frames = 0")
    found = sorted((int(m.group(1)), folder / m.group(0)) for p in folder.iterdir()
                   if (m := _FRAME_NAME.fullmatch(p.name)))
    expected = frame_steps(meta["n_steps"], meta["frame_every"])
    if [s for s, _ in found] != expected:
        raise ValueError(f"{folder}: frames at steps {[s for s, _ in found][:5]}..., expected {expected[:5]}...")
    steps, tables = [], []
    for _, path in found:
        step, data = (_read_dump if path.suffix == ".dump" else _read_csv)(path)
        if len(data) != meta["particles"]:
            raise ValueError(f"{path.name}: {len(data)} particles, the run has {meta['particles']}")
        order = np.argsort(data[:, 0], kind="stable")
        steps.append(step)
        tables.append(data[order])
    data = np.stack(tables)
    steps = np.asarray(steps, np.int64)
    displacement = steps * meta["dt_s"] * meta["blade_velocity_m_s"]
    with np.load(folder / SETUP_FILE, allow_pickle=False) as setup:
        fixed = {k: setup[k] for k in setup.files}
    blade = fixed["blade"][None] - (displacement[:, None, None, None] * np.array([0.0, 0.0, 1.0]))
    broken_at = broken_at_steps(fixed["bonds"], read_breaks(folder, BREAKS_FILE))
    return RunFrames(steps=steps, time_s=displacement / meta["test_speed_m_s"], positions=data[:, :, 1:4],
                     velocities=data[:, :, 4:7], forces=data[:, :, 7:10], blade=blade, anvil=fixed["anvil"],
                     broken_at=broken_at, radii=fixed["radii"], layer=fixed["layer"],
                     layer_names=tuple(fixed["layer_names"].tolist()), bonds=fixed["bonds"], bond_type=fixed["bond_type"],
                     bond_values=_bond_values(folder, steps, fixed["bonds"], broken_at))
