"""Particle frames written by the solver during a run (case field ``output.frames``), read back
in one solver-neutral form.

Both decks write the same columns every ``frame_every`` steps from step 0 on: LIGGGHTS a
``dump custom`` (frame.<step>.dump), YADE a Python pass in its script (frame.<step>.csv), ids
1-based as in the specimen's atom numbering. The deck folder also holds ``frames.npz`` (the
blade and anvil triangles at t = 0, the particles' radii and layers, the bonds in specimen
order) and run.json ``frame_every``, so a stored run folder is all it takes to draw any frame
again: nothing is re-simulated, no specimen is looked up.

Which bonds are intact at a frame comes from the run's break log: a bond is broken at a frame
from the step it was logged at on.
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

    def intact(self, frame: int) -> np.ndarray:
        """Mask of the specimen's bonds intact at ``frame``."""
        return (self.broken_at < 0) | (self.broken_at > self.steps[frame])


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


def broken_at_steps(bonds: np.ndarray, breaks) -> np.ndarray:
    """The step each bond (rows of specimen indices) broke at, -1 if never, from a break log of
    either solver: LIGGGHTS names the atoms (id1, id2: 1-based), YADE the bodies (a, b: 0-based)."""
    index = {(int(min(a, b)), int(max(a, b))): k for k, (a, b) in enumerate(np.asarray(bonds, np.int64))}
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
    return RunFrames(steps=steps, time_s=displacement / meta["test_speed_m_s"], positions=data[:, :, 1:4],
                     velocities=data[:, :, 4:7], forces=data[:, :, 7:10], blade=blade, anvil=fixed["anvil"],
                     broken_at=broken_at_steps(fixed["bonds"], read_breaks(folder, BREAKS_FILE)),
                     radii=fixed["radii"], layer=fixed["layer"], layer_names=tuple(fixed["layer_names"].tolist()),
                     bonds=fixed["bonds"], bond_type=fixed["bond_type"])
