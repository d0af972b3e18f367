"""The YADE shear test end to end: a small bonded stem cut through by the blade.

One real YADE run (module fixture, about 10 s) serves the physics checks and the check that
the run never listens on a socket (the `yade` launcher would open a TCP prompt and an
XMLRPC server; the deck's script imports YADE as a library instead).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np
import pytest

from tomatodem.case import load_case
from tomatodem.compare import cut_peak
from tomatodem.errors import CaseError
from tomatodem.solvers import backend
from tomatodem.solvers.yade import PROFILE, TEMPLATE
from tomatodem.specimen import build_specimen

pytestmark = pytest.mark.solver

BOND_TYPES = ("pith_pith", "pith_xylem", "xylem_xylem", "xylem_epidermis", "epidermis_epidermis")


def weak_case():
    """The paper's case with bonds weak enough to fail within the stroke (the paper's own
    bonds stretch 0.2 m before they break) and a fast blade, so the cut takes ~3,000 steps;
    the stroke ends 1.5 mm into the anvil's slot."""
    values = {"fidelity.speedup": 2000.0, "fidelity.output_interval_s": 4e-2, "test.stroke_m": 9.2e-3,
              "fidelity.segment_length_m": 4e-3}   # pinned: the quick preset's segment may grow
    for name in BOND_TYPES:
        values[f"bonds.{name}.sigma_max_Pa"] = 2e4
        values[f"bonds.{name}.tau_max_Pa"] = 2e4
    return load_case("paper-enhanced").with_values(values)


def listening_inodes() -> set[str]:
    inodes = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as fh:
            next(fh)
            for line in fh:
                fields = line.split()
                if fields[3] == "0A":  # TCP_LISTEN
                    inodes.add(fields[9])
    return inodes


def sockets_listening(pid: int) -> set[str]:
    """Inodes of the process's sockets that are listening on TCP."""
    owned = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except FileNotFoundError:
            continue
        if target.startswith("socket:["):
            owned.add(target[8:-1])
    return owned & listening_inodes()


def run_polling(argv, cwd, env) -> tuple[int, int, set[str]]:
    """Run to completion, polling the process's listening sockets; (exit code, polls, found)."""
    proc = subprocess.Popen(argv, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    polls, found = 0, set()
    while proc.poll() is None:
        try:
            found |= sockets_listening(proc.pid)
            polls += 1
        except (FileNotFoundError, ProcessLookupError):
            break
        time.sleep(0.05)
    return proc.wait(), polls, found


@pytest.fixture(scope="module")
def cut(tmp_path_factory):
    case = weak_case()
    specimen = build_specimen(case, 2e-3)
    folder = tmp_path_factory.mktemp("yade-shear")
    # The blade runs 8 times faster than the quick preset's, so the bond check runs 5 times
    # more often than by default: the blade moves about as far between checks.
    TEMPLATE.write(case.with_values({"fidelity.yade_check_interval": 10}), specimen, folder)
    code, polls, listening = run_polling(PROFILE.argv(folder), folder, {**os.environ, **PROFILE.env(1)})
    assert code == 0, (folder / "yade.log").read_text() if (folder / "yade.log").exists() else code
    return {"case": case, "specimen": specimen, "folder": folder, "polls": polls, "listening": listening}


def test_small_stem_shears_to_failure(cut):
    specimen = cut["specimen"]
    assert len(specimen.radii) <= 2000
    history = TEMPLATE.read(cut["folder"])
    t = history.table
    force, intact = t["force_N"].to_numpy(), t["bonds_intact"].to_numpy()
    # YADE integrates exactly the specimen's bonds, and they only ever break.
    assert intact[0] == len(specimen.bonds)
    assert np.all(np.diff(intact) <= 0)
    assert intact[-1] < 0.75 * intact[0]
    breaks = TEMPLATE.read_breaks(cut["folder"])
    last = history.meta["output_every"] * (len(t) - 1)  # the step of the last sample
    # A sample counts the breaks YADE made by that step, the stress check's from before it.
    assert (breaks["step"] < last).sum() <= intact[0] - intact[-1] <= (breaks["step"] <= last).sum()
    assert set(breaks["criterion"]) <= {"sigma", "tau", "sigma+tau", "separation"}
    # The cut: up to the blade edge passing the anvil's top (0.5 mm of slack for the last
    # particles) the force rises to a peak and falls as the stem parts. Past that, particles
    # wedged between the bevel and the slot wall make the end of the stroke what it is (as in
    # tests/test_liggghts_shear.py), so the cut is judged on its own (compare.cut_peak).
    end = cut["case"].test.initial_gap_m + specimen.diameter_m + 0.5e-3
    peak = cut_peak(t, end)
    assert peak["cut_peak_force_N"] > 1.0
    x = t["displacement_m"].to_numpy()
    after = (x > peak["cut_peak_displacement_m"]) & (x <= end)
    assert after.any() and force[after].min() < 0.75 * peak["cut_peak_force_N"]
    # Physical test time: blade travel over the real test speed.
    speed = cut["case"].test.speed_m_s
    np.testing.assert_allclose(t["time_s"], t["displacement_m"] / speed)
    assert t["displacement_m"].iloc[-1] == pytest.approx(cut["case"].test.stroke_m, rel=0.01)


def test_yade_run_listens_on_no_socket(cut):
    assert cut["polls"] >= 10, "the run ended before its sockets could be inspected"
    assert cut["listening"] == set()


def test_socket_probe_sees_a_listener(tmp_path):
    # The probe above must be able to fail: a process that listens is caught.
    code = ("import socket, time; s = socket.socket(); s.bind(('127.0.0.1', 0)); s.listen(); time.sleep(1.0)")
    exit_code, polls, found = run_polling([sys.executable, "-c", code], tmp_path, dict(os.environ))
    assert exit_code == 0 and polls > 0 and found


def test_shear_deck_is_byte_identical_and_free_of_case_text(tmp_path):
    case = load_case("paper-enhanced")
    specimen = build_specimen(case, 2e-3)
    names = TEMPLATE.write(case, specimen, tmp_path / "a")
    assert TEMPLATE.write(case, specimen, tmp_path / "b") == names
    for name in names:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    script = (tmp_path / "a" / "script.py").read_text()
    assert case.meta.name not in script and case.meta.description not in script


def test_backend_registry_and_identity():
    template, profile = backend("yade")
    assert template is TEMPLATE and profile is PROFILE
    ident = PROFILE.identity()
    assert ident["solver"] == "yade" and ident["version"] == "2023.02a"
    assert all(len(ident[k]) == 64 for k in ident if k.endswith("_sha256"))
    assert PROFILE.env(2) == {"OMP_NUM_THREADS": "2"}


def test_bond_damping_is_refused_for_shear(tmp_path):
    case = load_case("paper-enhanced").with_values({"bonds.damping_ratio": 0.05})
    with pytest.raises(CaseError, match="damping"):
        TEMPLATE.write(case, build_specimen(case, 2e-3), tmp_path)
