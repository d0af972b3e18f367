"""Shared by the LIGGGHTS specimen benchmarks: real shear decks, costed in CPU seconds per step.

The machine is shared, so wall time mostly measures the other users; a run's own CPU time
(user + system, from the kernel's accounting of the child) is far steadier. The cost of a
step is the CPU time of a deck of ``steps`` steps minus that of the same deck with one
step, over ``steps - 1``: start-up (reading the particles and bonds, the first neighbour
build) cancels. Each figure is the best of ``repeat``, the decks interleaved so a burst of
load hits all of them alike. Not a module of the package and not a bench_*.py script, so
``make bench`` does not run it.
"""

from __future__ import annotations

import json
import os
import re
import resource
import tempfile
from dataclasses import dataclass
from pathlib import Path

from tomatodem.case import load_case
from tomatodem.case.factors import FACTORS
from tomatodem.simulate import PackingCache
from tomatodem.solvers.liggghts import PROFILE, TEMPLATE
from tomatodem.solvers.liggghts.profile import LOG, LiggghtsProfile, build
from tomatodem.timestep import time_step

# Packings are deterministic and take up to a minute at 50 mm: kept between benchmark runs.
STORE = Path(os.environ.get("TOMATODEM_BENCH_STORE", Path(tempfile.gettempdir()) / "tomatodem-bench-store"))


def segment_case(length_m: float, name: str = "paper-enhanced"):
    """The case with a stem segment of ``length_m`` around the cut (quick fidelity)."""
    return load_case(name).with_values({"fidelity.preset": "quick", "fidelity.segment_length_m": length_m})


def limp_case(case):
    """The case with every bond at k_n = k_s = 1e-30 N/m3 and no separation breakage.

    The bond fix then does all of its work on every bond every step, but its forces are
    nothing, so the stem moves as the plain one does: run beside the plain deck, it shows what
    the fix itself costs, without the Hertz contacts that real bonds hold together. The
    packing is the case's, and so is the time step wherever the Rayleigh limit sets it (as in
    the paper's cases), since the bonds' spring limit is what the stiffness changes.
    """
    stiffness = {f.field: 1e-30 for f in FACTORS.values() if f.field.endswith(("kn_N_m3", "ks_N_m3"))}
    return case.with_values({**stiffness, "bonds.break_on_separation": False})


def specimen_of(case):
    return PackingCache(STORE).specimen(case)


def with_steps(case, specimen, steps: int):
    """The case with the blade stroke cut to about ``steps`` steps (the rig rounds up)."""
    dt = time_step(case, specimen)["dt_s"]
    velocity = case.test.speed_m_s * case.fidelity.speedup
    return case.with_values({"test.stroke_m": steps * dt * velocity})


def cpu_seconds(directory: Path, profile: LiggghtsProfile = PROFILE) -> float:
    """CPU time of one run of the deck folder (this process runs nothing else meanwhile)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    profile.run(directory, timeout_s=3600)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


# LIGGGHTS' split of the time loop in its log, in this order (wall seconds; "Other" is the
# fixes - the bond fix, walls, integration - and everything else not timed separately).
TIMERS = ("Pair", "Neigh", "Comm", "Outpt", "Other")


def loop_timers(directory: Path) -> dict[str, float]:
    """LIGGGHTS' own account of a finished run's time loop, wall seconds: "loop" and one entry per timer."""
    text = (directory / LOG).read_text(errors="replace")
    found = {"loop": re.search(r"^Loop time of (\S+) on", text, re.M)}
    found.update({name.lower(): re.search(rf"^{name}\s+time \(%\) = (\S+)", text, re.M) for name in TIMERS})
    missing = [k for k, m in found.items() if m is None]
    if missing:
        raise ValueError(f"{directory / LOG}: no timer line for {', '.join(missing)}")
    return {k: float(m.group(1)) for k, m in found.items()}


@dataclass
class Deck:
    """A long and a one-step copy of one shear deck, and what was measured on them."""

    label: str
    long: Path
    short: Path
    extra_steps: int  # steps of the long deck beyond the short one
    particles: int
    bonds: int
    profile: LiggghtsProfile = PROFILE

    def __post_init__(self):
        self.long_s: list[float] = []
        self.short_s: list[float] = []
        self.long_timers: list[dict[str, float]] = []

    def measure(self) -> None:
        self.long_s.append(cpu_seconds(self.long, self.profile))
        self.long_timers.append(loop_timers(self.long))
        self.short_s.append(cpu_seconds(self.short, self.profile))

    @property
    def timers(self) -> dict[str, float]:
        """LIGGGHTS' timers of the long run with the least CPU time (the one step_s uses)."""
        return self.long_timers[self.long_s.index(min(self.long_s))]

    @property
    def step_s(self) -> float:
        """CPU seconds per step, best of the repeats."""
        return (min(self.long_s) - min(self.short_s)) / self.extra_steps

    @property
    def particle_steps_per_s(self) -> float:
        return self.particles / self.step_s


def write_deck(folder: Path, label: str, case, specimen, steps: int, bonded: bool = True,
               profile: LiggghtsProfile = PROFILE) -> Deck:
    paths, n_steps = {}, {}
    for kind, k in (("long", steps), ("short", 1)):
        paths[kind] = folder / f"{label}-{kind}"
        TEMPLATE.write(with_steps(case, specimen, k), specimen, paths[kind], bonded=bonded)
        n_steps[kind] = json.loads((paths[kind] / "run.json").read_text())["n_steps"]
    return Deck(label, paths["long"], paths["short"], n_steps["long"] - n_steps["short"], len(specimen.radii),
                len(specimen.bonds) if bonded else 0, profile)


def measure_all(decks: list[Deck], repeat: int) -> None:
    build()
    for _ in range(repeat):
        for d in decks:
            d.measure()


def load_line() -> str:
    return "load average %.2f %.2f %.2f on %d cores" % (*os.getloadavg(), os.cpu_count() or 1)
