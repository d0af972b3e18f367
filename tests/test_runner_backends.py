"""The project's real LIGGGHTS and YADE backends through the runner: a tiny blade shear case,
run, read back with the backend's own reader, then answered from the store."""

from __future__ import annotations

import pytest

from tomatodem.experiments import experiment
from tomatodem.history import HISTORY_COLUMNS
from tomatodem.runner import RunStore, run_all
from tomatodem.simulate import PackingCache, deck_request
from tomatodem.solvers import SOLVERS, backend

FEATURES = experiment("blade_shear").features


@pytest.mark.parametrize("solver", SOLVERS)
def test_real_backend_run_lands_in_the_store_and_is_found_again(solver, tmp_path):
    from tomatodem.case import load_case

    path = tmp_path / "store"
    # 2 mm of stem (~700 particles) and a 0.4 mm blade stroke: seconds of solver time.
    case = load_case("paper-enhanced").with_values(
        {"fidelity.segment_length_m": 2e-3, "test.stroke_m": 0.4e-3, "fidelity.speedup": 1000.0})
    specimen = PackingCache(path).specimen(case)
    # `make setup` builds the LIGGGHTS launcher: a missing one is a failure here, not a skip.
    req = deck_request(case, solver, specimen, label={"solver": solver}, timeout_s=120)
    [res] = run_all(path, [req], jobs=1, features=FEATURES, progress=False)
    assert res.ok, res.reason
    template, _ = backend(solver)
    table = template.read(res.folder).table
    assert list(table.columns[:len(HISTORY_COLUMNS)]) == list(HISTORY_COLUMNS) and len(table) > 2
    with RunStore(path) as store:
        row = store.get(res.run_id)
    assert row["solver"] == solver and row["identity"] == dict(req.identity)
    assert row["features"] == res.features and "bonds_broken" in res.features
    [again] = run_all(path, [req], jobs=1, features=FEATURES, progress=False)
    assert again.from_store and again.features == res.features
