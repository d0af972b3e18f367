"""A run whose solver build changed after its id was computed is refused, not run."""

import shutil

import pytest

from tomatodem.case import load_case
from tomatodem.errors import SolverError
from tomatodem.runner.core import run_all
from tomatodem.runner.request import RunRequest
from tomatodem.runner.store import RunStore
from tomatodem.simulate import PackingCache
from tomatodem.solvers.liggghts import TEMPLATE
from tomatodem.solvers.liggghts.profile import EXECUTABLE, LiggghtsProfile

pytestmark = pytest.mark.solver


def test_a_rebuilt_solver_stops_the_batch_before_anything_runs(tmp_path):
    exe = tmp_path / "liggghts-tomatodem"
    shutil.copy2(EXECUTABLE, exe)
    profile = LiggghtsProfile(executable=exe)
    case = load_case("paper-enhanced").with_values({"fidelity.segment_length_m": 2e-3, "fidelity.speedup": 2000.0})
    deck = tmp_path / "deck"
    names = TEMPLATE.write(case, PackingCache(tmp_path / "store").specimen(case), deck)
    request = RunRequest.from_directory(deck, names, TEMPLATE, profile)
    with open(exe, "ab") as fh:  # "rebuild": the binary the id was computed for is gone
        fh.write(b"\0")
    with pytest.raises(SolverError, match="build changed.*executable_sha256"):
        run_all(tmp_path / "store", [request], jobs=1, progress=False)
    assert all(row["status"] != "done" for row in RunStore(tmp_path / "store").rows())
