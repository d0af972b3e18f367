"""The diagnosis report's pictures of the cut, before and after the effects added, on the real
LIGGGHTS: drawn from stored framed runs, so a rerun gives the same bytes without a solver."""

from __future__ import annotations

from pathlib import Path

from tomatodem.case import load_case
from tomatodem.diagnosis.pictures import before_after
from tomatodem.diagnosis.report import _cut_lines
from tomatodem.effects import with_effects
from tomatodem.runner import RunStore

TINY = Path(__file__).resolve().parents[1] / "reference" / "measured" / "tiny-case.toml"


def test_before_and_after_pictures_come_from_stored_framed_runs(tmp_path):
    case = load_case(str(TINY))
    physical = with_effects(case, {"blade_friction": {"static_friction": 0.9}})
    measurement = with_effects(case, {"compliance": {"stiffness_N_m": 2e4}})
    store = tmp_path / "store"
    first = before_after(case, physical, store, "liggghts", tmp_path / "a")
    assert first["before"]["run_id"] != first["after"]["run_id"]      # a physical effect is another stem
    for name in ("before", "after"):
        png = tmp_path / "a" / first[name]["path"]
        assert png.stat().st_size > 10_000 and len(first[name]["pictures"]) == 2
        assert all(p["particles"] > 0 for p in first[name]["pictures"])
    with RunStore(store) as s:
        runs = len(s.rows())
    again = before_after(case, physical, store, "liggghts", tmp_path / "b")
    with RunStore(store) as s:
        assert len(s.rows()) == runs                                  # nothing ran again
    for name in ("before", "after"):
        assert (tmp_path / "a" / first[name]["path"]).read_bytes() == (tmp_path / "b" / again[name]["path"]).read_bytes()
    # A measurement effect never reaches the solver: the same stem, and the report says so.
    same = before_after(case, measurement, store, "liggghts", tmp_path / "c")
    assert same["after"].get("same_stem") and same["after"]["run_id"] == first["before"]["run_id"]
    text = "\n".join(_cut_lines(same))
    assert "![cut before](cut_before.png)" in text and "measurement effects" in text
