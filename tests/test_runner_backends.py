"""The project's real LIGGGHTS and YADE backends through the runner: a tiny blade shear case,
one run of each solver in one batch, then answered from the store."""

from __future__ import annotations

import pytest

from tomatodem.errors import SolverError
from tomatodem.runner import RunStore, run_all
from tomatodem.solvers import SOLVERS, backend
from tomatodem.solvers.base import HISTORY_COLUMNS


def requests_for_tiny_case(store_path):
    shear = pytest.importorskip("tomatodem.shear")
    from tomatodem.case import load_case

    # 2 mm of stem (~700 particles) and a 0.4 mm blade stroke: about a second of solver time.
    case = load_case("paper-enhanced").with_values(
        {"fidelity.segment_length_m": 2e-3, "test.stroke_m": 0.4e-3, "fidelity.speedup": 1000.0})
    specimen = shear.PackingCache(store_path).specimen(case)
    try:
        return [shear.shear_request(case, s, specimen, label={"solver": s}, timeout_s=120) for s in SOLVERS]
    except SolverError as exc:  # e.g. the LIGGGHTS launcher not built on this machine
        pytest.skip(str(exc))


def test_both_solvers_run_in_one_batch_and_are_found_again(tmp_path):
    path = tmp_path / "store"
    reqs = requests_for_tiny_case(path)
    shear = pytest.importorskip("tomatodem.shear")
    results = run_all(path, reqs, jobs=2, features=shear.shear_features, progress=False)
    assert [r.status for r in results] == ["done", "done"], [r.reason for r in results]
    with RunStore(path) as store:
        for solver, req, res in zip(SOLVERS, reqs, results):
            template, _ = backend(solver)
            table = template.read(res.folder).table
            assert list(table.columns[:len(HISTORY_COLUMNS)]) == list(HISTORY_COLUMNS) and len(table) > 2
            row = store.get(res.run_id)
            assert row["solver"] == solver and row["identity"] == dict(req.identity)
            assert row["features"] == res.features and "bonds_broken" in res.features
    assert results[0].run_id != results[1].run_id
    again = run_all(path, reqs, jobs=2, features=shear.shear_features, progress=False)
    assert all(r.from_store for r in again) and [r.features for r in again] == [r.features for r in results]
