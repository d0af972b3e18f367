"""The one path from a case to its results (``tomatodem.simulate``), on the real solvers."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from tomatodem.case import load_case
from tomatodem.cli import cli
from tomatodem.effects import with_effects
from tomatodem.experiments import experiment
from tomatodem.runner import RunStore
from tomatodem.simulate import PackingCache, ensemble, full_length, simulate

# 2 mm of stem and a 0.4 mm stroke: seconds of solver time.
TINY = {"fidelity.segment_length_m": 2e-3, "test.stroke_m": 0.4e-3, "fidelity.speedup": 1000.0}


@pytest.fixture(scope="module")
def physical(tmp_path_factory):
    """A case with two physical effects: one on the specimen, one on a case field."""
    case = with_effects(load_case("paper-enhanced").with_values(TINY),
                        {"void_pith": {"void_radius_m": 0.8e-3}, "blade_friction": {"static_friction": 0.9}})
    path = tmp_path_factory.mktemp("case") / "physical.toml"
    path.write_text(case.to_toml())
    return case, path


@pytest.mark.parametrize("solver", ["liggghts", "yade"])
def test_deck_writes_the_bytes_that_shear_runs_with_physical_effects(physical, tmp_path, solver):
    _, path = physical
    store = tmp_path / "store"
    deck = CliRunner().invoke(cli, ["deck", "--solver", solver, "--case", str(path), "--out", str(tmp_path / "deck"),
                                    "--store", str(store), "--json"])
    assert deck.exit_code == 0, deck.output
    shear = CliRunner().invoke(cli, ["shear", "--solver", solver, "--case", str(path), "--out", str(tmp_path / "out"),
                                     "--store", str(store), "--no-progress", "--json"])
    assert shear.exit_code == 0, shear.output
    written = json.loads(deck.output)["files"]
    run_folder = json.loads(shear.output)["run_folder"]
    assert written
    for name in written:
        assert (tmp_path / "deck" / name).read_bytes() == (Path(run_folder) / name).read_bytes(), name
    # The effects did reach the deck: fewer particles than the packing without the void, and
    # `shear` reports the particles it ran.
    meta = json.loads((tmp_path / "deck" / "run.json").read_text())
    assert meta["particles"] < len(PackingCache(store).specimen(load_case(path)).radii)
    assert json.loads(shear.output)["particles"] == meta["particles"]


def test_simulate_answers_each_case_and_reads_history_and_breaks(tmp_path):
    # 1 mm of stroke: the blade is 0.8 mm into the stem, a force to read.
    case = load_case("paper-enhanced").with_values({**TINY, "test.stroke_m": 1.0e-3})
    cases = ensemble(case, [1, 2])
    assert [c.meta.seed for c in cases] == [1, 2]
    first = simulate(cases, "liggghts", store=tmp_path, jobs=2, progress=False)
    assert all(o.ok and not o.from_store for o in first)
    assert first[0].run_id != first[1].run_id          # another packing, another run
    for o in first:
        force = o.history.table["force_N"]
        assert len(force) > 2 and force.max() > 0
        # the store's features are the test kind's, read off this run's own history
        assert o.features == experiment("blade_shear").features(o.history)
        assert 0 < o.features["max_force_N"] <= force.max()   # the peak finder smooths
        assert set(o.breaks.columns) == {"step", "type", "criterion"}
    again = simulate(cases, "liggghts", store=tmp_path, progress=False)
    assert [o.run_id for o in again] == [o.run_id for o in first] and all(o.from_store for o in again)
    with RunStore(tmp_path) as store:
        assert {r["status"] for r in store.rows()} == {"done"} and len(store.rows()) == 2


def test_a_case_the_rules_refuse_is_a_failed_outcome_and_runs_nothing(tmp_path):
    # YADE has no viscous bond damping: its deck is refused before any solver starts.
    damped = load_case("paper-enhanced").with_values({**TINY, "bonds.damping_ratio": 0.3})
    (outcome,) = simulate([damped], "yade", store=tmp_path, progress=False, allow_failed=True)
    assert not outcome.ok and outcome.run is None and outcome.reason.startswith("refused:")
    assert "damping" in outcome.reason
    with RunStore(tmp_path) as store:
        assert store.rows() == []


def test_full_length_is_the_paper_preset():
    case = load_case("paper-enhanced")
    assert full_length(case).fidelity.preset == "paper"
    assert full_length(case).with_values({"fidelity.preset": case.fidelity.preset}).digest == case.digest


def test_the_case_to_results_chain_lives_in_one_module():
    """Running solvers, applying physical effects and reading run folders happen in
    tomatodem/simulate.py alone (the runner itself aside); commands and studies call simulate."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    calls = re.compile(r"\b(run_all|apply_physical)\(|template\.read\(|\.read_breaks\(")
    found = {}
    for path in sorted([*(root / "tomatodem").rglob("*.py"), *(root / "studies").rglob("*.py")]):
        rel = path.relative_to(root).as_posix()
        if rel.startswith("tomatodem/runner/") or rel == "tomatodem/simulate.py":
            continue
        lines = [n for n, line in enumerate(path.read_text().splitlines(), 1)
                 if calls.search(line) and not line.lstrip().startswith(("#", "def "))]
        if lines:
            found[rel] = lines
    # The effects catalog defines apply_physical; the templates define their own readers.
    allowed = {"tomatodem/effects/__init__.py", "tomatodem/solvers/liggghts/template.py",
               "tomatodem/solvers/yade/template.py"}
    assert set(found) <= allowed, found
    text = (root / "tomatodem" / "simulate.py").read_text()
    assert "run_all(" in text and "apply_physical(" in text
