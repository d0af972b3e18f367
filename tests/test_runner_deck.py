"""A tiny real LIGGGHTS backend for the runner's tests, and the request/id rules.

The deck drops a small cubic block of granular spheres onto a floor under gravity
(Debian's stock LIGGGHTS, no project code). Its reader builds the project's History from what
LIGGGHTS really printed: time, the drop of the centre of mass as displacement, the net vertical
force on the particles as force, the atom count as a stand-in for bonds, and the kinetic energy.

Other runner tests (and the subprocess scripts and Dask workers they start) import this module.
"""

from __future__ import annotations

import math
import shlex
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd
import pytest

from tomatodem.errors import CaseError
from tomatodem.runner import RunRequest
from tomatodem.history import History
from tomatodem.solvers.base import file_sha256

LIGGGHTS = "/usr/bin/liggghts"
SPACING_M = 0.0042     # lattice spacing: 0.2 mm gaps between the 4 mm spheres, no initial overlap
DIAMETER_M = 0.004
DENSITY = 1000.0
G = 9.81

needs_liggghts = pytest.mark.skipif(not Path(LIGGGHTS).exists(), reason="Debian LIGGGHTS not installed")

_DECK = """\
atom_style granular
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
region box block -0.05 0.05 -0.05 0.05 0.0 0.2 units box
create_box 1 box
neighbor 0.001 bin
neigh_modify delay 0
fix m1 all property/global youngsModulus peratomtype @E@
fix m2 all property/global poissonsRatio peratomtype 0.45
fix m3 all property/global coefficientRestitution peratomtypepair 1 0.3
fix m4 all property/global coefficientFriction peratomtypepair 1 0.5
pair_style gran model hertz tangential history
pair_coeff * *
timestep @DT@
fix gravi all gravity 9.81 vector 0.0 0.0 -1.0
fix floor all wall/gran model hertz tangential history primitive type 1 zplane 0.0
lattice sc @SPACING@
region blob block @X0@ @X1@ @X0@ @X1@ @Z0@ @Z1@ units box
create_atoms 1 region blob
set group all diameter @D@ density @RHO@
fix integr all nve/sphere
compute ke all ke
compute fzs all reduce sum fz
variable t equal time
variable z equal xcm(all,z)
variable fz equal c_fzs
variable k equal c_ke
variable n equal atoms
fix out all print @EVERY@ "${t} ${z} ${fz} ${k} ${n}" file hist.txt screen no title "time z fz ke n"
@EXTRA@
run @STEPS@
"""


def settle_deck(n_side: int = 3, steps: int = 2000, dt: float = 1e-5, height_m: float = 0.01,
                every: int = 100, youngs_pa: float = 5e6, extra: str = "") -> dict[str, bytes]:
    """Deck files of an ``n_side``^3 block of spheres whose bottom starts ``height_m`` above the floor."""
    half = n_side * SPACING_M / 2
    values = {
        "E": f"{youngs_pa:.6g}", "DT": f"{dt:.6g}", "SPACING": f"{SPACING_M}", "D": f"{DIAMETER_M}",
        "RHO": f"{DENSITY}", "EVERY": str(every), "STEPS": str(steps), "EXTRA": extra,
        # The region is offset by a quarter spacing so lattice points never sit on its faces.
        "X0": f"{-half + SPACING_M / 4:.6g}", "X1": f"{half + SPACING_M / 4:.6g}",
        "Z0": f"{height_m:.6g}", "Z1": f"{height_m + n_side * SPACING_M:.6g}",
    }
    text = _DECK
    for key, value in values.items():
        text = text.replace(f"@{key}@", value)
    return {"deck.lmp": text.encode()}


def potential_energy_J(n_side: int, height_m: float) -> float:
    """The block's potential energy above the floor: the only energy a settling deck has."""
    mass = DENSITY * math.pi / 6 * DIAMETER_M**3
    z_centre = height_m + SPACING_M * (n_side - 1) / 2 + SPACING_M / 4
    return n_side**3 * mass * G * z_centre


class SettleTemplate:
    """The reading half of a template (the runner never writes decks; ``settle_deck`` does)."""

    solver = "liggghts"

    def read(self, directory: Path) -> History:
        raw = pd.read_csv(Path(directory) / "hist.txt", sep=r"\s+")
        table = pd.DataFrame({
            "time_s": raw["time"],
            "displacement_m": raw["z"].iloc[0] - raw["z"],
            "force_N": raw["fz"],
            "bonds_intact": raw["n"],
            "kinetic_energy_J": raw["ke"],
        })
        return History(table, {"solver": "liggghts"})


@dataclass
class LiggghtsProfile:
    """Runs the stock LIGGGHTS; with ``counter``, every launch first appends a line to that file
    (with the thread settings it got), so a test can count solver starts independently of the
    runner's own records."""

    counter: str | None = None
    _identity: dict = field(default=None, repr=False, compare=False)

    solver = "liggghts"

    def argv(self, directory: Path) -> list[str]:
        cmd = [LIGGGHTS, "-in", "deck.lmp", "-log", "log.lammps", "-screen", "none"]
        if self.counter is None:
            return cmd
        line = "launched OMP_NUM_THREADS=$OMP_NUM_THREADS OPENBLAS_NUM_THREADS=$OPENBLAS_NUM_THREADS"
        return ["/bin/sh", "-c", f'echo "{line}" >> {shlex.quote(self.counter)} && exec {shlex.join(cmd)}']

    def env(self, threads: int = 1) -> dict[str, str]:
        return {}

    def identity(self) -> dict[str, str]:
        if self._identity is None:
            self._identity = {"solver": "liggghts", "version": "LIGGGHTS-PUBLIC 3.8.0 (Debian)",
                              "executable_sha256": file_sha256(Path(LIGGGHTS)),
                              "library_sha256": file_sha256(Path("/lib/x86_64-linux-gnu/libliggghts.so.3"))}
        return self._identity


class WorkerKiller(LiggghtsProfile):
    """Kills the process that launched it (a Dask worker): a worker lost mid-run."""

    def argv(self, directory: Path) -> list[str]:
        return ["/bin/sh", "-c", "kill -9 $PPID"]


def settle_request(counter: str | None = None, label: dict | None = None, timeout_s: float = 60.0,
                   limits: dict | None = None, **deck) -> RunRequest:
    return RunRequest(settle_deck(**deck), SettleTemplate(), LiggghtsProfile(counter),
                      label=label or {}, timeout_s=timeout_s, limits=limits or {})


def settle_features(history: History) -> dict:
    t = history.table
    return {"drop_m": float(t["displacement_m"].iloc[-1]), "peak_ke_J": float(t["kinetic_energy_J"].max()),
            "samples": len(t)}


# ---- the request and its id -------------------------------------------------------------------


def test_run_id_depends_on_files_and_build_but_not_on_label_or_timeout():
    a = settle_request(label={"run": 1}, timeout_s=10)
    b = settle_request(label={"run": 2, "note": "other"}, timeout_s=99)
    assert a.run_id == b.run_id
    assert settle_request(steps=2001).run_id != a.run_id
    other_build = RunRequest(a.files, SettleTemplate(), LiggghtsProfile(),
                             identity=dict(a.identity, version="3.8.1"))
    assert other_build.run_id != a.run_id
    two_threads = RunRequest(a.files, SettleTemplate(), LiggghtsProfile(), threads=2)
    assert two_threads.run_id != a.run_id
    # Names and contents are length-framed: moving bytes between them changes the id.
    x = RunRequest({"ab": b"c"}, SettleTemplate(), LiggghtsProfile())
    y = RunRequest({"a": b"bc"}, SettleTemplate(), LiggghtsProfile())
    assert x.run_id != y.run_id
    assert len(a.run_id) == 64 and int(a.run_id, 16) >= 0


@pytest.mark.parametrize("kwargs, field_name", [
    ({"timeout_s": 0}, "timeout_s"),
    ({"timeout_s": float("nan")}, "timeout_s"),
    ({"threads": 0}, "threads"),
    ({"limits": {"speed": 1.0}}, "limits.speed"),
    ({"limits": {"force_N": -1.0}}, "limits.force_N"),
    ({"label": {"x": object()}}, "label"),
])
def test_bad_request_fields_are_named(kwargs, field_name):
    with pytest.raises(CaseError) as err:
        RunRequest(settle_deck(), SettleTemplate(), LiggghtsProfile(), **kwargs)
    assert err.value.field == field_name


@pytest.mark.parametrize("name", ["/etc/passwd", "../up.lmp", "a/../../b", "", "tomatodem-run.json", "solver.out"])
def test_deck_names_must_stay_inside_the_folder(name):
    with pytest.raises(CaseError, match="files"):
        RunRequest({name: b"x"}, SettleTemplate(), LiggghtsProfile())


@needs_liggghts
def test_the_test_deck_runs_and_reads_real_output(tmp_path):
    from tomatodem.runner.local import run_deck

    req = settle_request(steps=3000)
    marker = run_deck(req.files, req.profile, tmp_path, timeout_s=30)
    assert marker["exit_code"] == 0 and marker["ended"] == "exited" and marker["attempts"] == 1
    t = SettleTemplate().read(tmp_path).table
    assert len(t) == 30                      # a sample every 100 steps, from step 100
    assert (t["bonds_intact"] == 27).all()   # nothing left the box
    # 30 ms of free fall (the block starts 10 mm up and falls 4.4 mm): the drop since the first
    # sample is 1/2 g (t^2 - t0^2), and the net force is the block's weight.
    t0, t1 = t["time_s"].iloc[0], t["time_s"].iloc[-1]
    assert t["displacement_m"].iloc[-1] == pytest.approx(0.5 * G * (t1**2 - t0**2), rel=1e-3)
    weight = 27 * DENSITY * math.pi / 6 * DIAMETER_M**3 * G
    assert t["force_N"].to_numpy() == pytest.approx(-weight, rel=1e-6)
    assert t["kinetic_energy_J"].max() <= potential_energy_J(3, 0.01)
