"""`tomatodem check speedup` and `check segment` on ensembles of packings, end to end on LIGGGHTS
with tiny specimens (reference/measured/tiny-case.toml on a 3 mm stroke; the tiny bending beam on
a 0.15 mm one): the JSON's statistics against the same runs read back from the store and
computed by hand, and the bad inputs refused with exit 2 before anything is written."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cli_inprocess import tomatodem, tomatodem_json
from tomatodem import REPO_ROOT
from tomatodem.case import load_case
from tomatodem.checks import ROUNDOFF_TIMESTEP
from tomatodem.simulate import ensemble, full_length, simulate

pytestmark = pytest.mark.solver

MEASURED = REPO_ROOT / "reference" / "measured"
T1 = 12.706205   # Student's t, 0.975, 1 degree of freedom (tables)
SHEAR = load_case(MEASURED / "tiny-case.toml").with_values({"test.stroke_m": 0.003})
# The segment check needs a stem longer than the segment: a 6 mm one around the 3 mm segment.
SHORT_STEM = SHEAR.with_values({"stem.length_m": 0.006})
BEAM = load_case(MEASURED / "tiny-bending-beam.toml").with_values({"bending.stroke_m": 0.15e-3})


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return tmp_path_factory.mktemp("store")


def _file(tmp_path, case, name="case.toml"):
    path = tmp_path / name
    path.write_text(case.to_toml())
    return path


def _check(kind, path, store, *extra):
    return tomatodem_json("check", kind, "--case", path, "--packings", 2, "--jobs", 1, "--store", store,
                          "--no-progress", "--json", *extra)


def _features(cases, store, test="blade_shear"):
    outcomes = simulate(cases, "liggghts", store=store, test=test, jobs=1, progress=False)
    assert all(o.from_store for o in outcomes)       # the check's own runs, not new ones
    return [o.features for o in outcomes]


def _by_hand(entry, ref, other, name, ref_key, other_key):
    """n = 2: sd = |d1 - d2| / sqrt 2, se = |d1 - d2| / 2, both in % of the reference's mean."""
    a = np.array([r[name] for r in ref])
    b = np.array([o[name] for o in other])
    d, scale = b - a, a.mean() / 100
    assert entry[ref_key]["mean"] == pytest.approx(a.mean()) and entry[ref_key]["n"] == 2
    assert entry[other_key]["sd"] == pytest.approx(abs(b[0] - b[1]) / math.sqrt(2))
    diff = entry["difference"]
    assert diff["values_pct"] == pytest.approx(list(d / scale))
    assert diff["mean_pct"] == pytest.approx(d.mean() / scale)
    assert diff["se_pct"] == pytest.approx(abs(d[0] - d[1]) / 2 / scale)
    return diff


def _consistent(judgement, diff, tolerance, floor_pct=0.0):
    half = T1 * max(diff["sd_pct"], floor_pct) / math.sqrt(2)
    assert judgement["half_width_pct"] == pytest.approx(half, rel=1e-5)
    m = abs(diff["mean_pct"])
    expected = "within" if m + half <= tolerance else "outside" if m - half > tolerance else "unresolved"
    assert judgement["verdict"] == expected


def test_speedup_on_two_packings(tmp_path, store):
    doc = _check("speedup", _file(tmp_path, SHEAR), store)
    assert doc["seeds"] == [1, 2] and doc["half_speedup"] == SHEAR.fidelity.speedup / 2
    seeded = ensemble(SHEAR, [1, 2])
    fast = _features(seeded, store)
    slow = _features([c.with_values({"fidelity.speedup": c.fidelity.speedup / 2}) for c in seeded], store)
    twin = _features([c.with_values({"fidelity.timestep_safety": c.fidelity.timestep_safety * (1 + ROUNDOFF_TIMESTEP)})
                      for c in seeded], store)
    verdicts = []
    for name in doc["judged"]:
        entry = doc["features"][name]
        diff = _by_hand(entry, slow, fast, name, "half_speedup", "speedup")
        floor = [100 * (t[name] - f[name]) / np.mean([f[name] for f in fast]) for f, t in zip(fast, twin)]
        assert entry["roundoff_floor"]["rms_pct"] == pytest.approx(math.sqrt(np.mean(np.square(floor))))
        _consistent(entry["judgement"], diff, doc["tolerance_pct"], entry["roundoff_floor"]["rms_pct"])
        verdicts.append(entry["judgement"]["verdict"])
    curves = doc["curves"]
    assert curves["loading_rms_pct"]["n"] == 2 and len(curves["per_packing"]) == 2
    verdicts.append(curves["judgement"]["verdict"])
    assert doc["verdict"] == ("outside" if "outside" in verdicts else
                              "within" if set(verdicts) == {"within"} else "unresolved")
    assert doc["within_tolerance"] == (doc["verdict"] == "within")


def test_segment_on_two_packings(tmp_path, store):
    doc = _check("segment", _file(tmp_path, SHORT_STEM), store)
    assert doc["seeds"] == [1, 2] and doc["full_length_m"] == 0.006 and doc["segment_length_m"] == 0.003
    cases = ensemble(SHORT_STEM, [1, 2])
    segment, full = _features(cases, store), _features([full_length(c) for c in cases], store)
    assert set(doc["judged"]) == {"first_peak_force_N", "first_peak_time_s", "max_force_N", "max_force_time_s"}
    for name in doc["judged"]:
        entry = doc["features"][name]
        _consistent(entry["judgement"], _by_hand(entry, full, segment, name, "full", "segment"), doc["tolerance_pct"])
        assert "roundoff_floor" not in entry


def test_bending_speedup_on_two_packings(tmp_path, store):
    doc = _check("speedup", _file(tmp_path, BEAM), store, "--test", "three_point_bending")
    assert doc["test"] == "three_point_bending" and doc["judged"] == ["initial_slope_N_m", "max_load_N"]
    seeded = ensemble(BEAM, [1, 2])
    fast = _features(seeded, store, "three_point_bending")
    slow = _features([c.with_values({"fidelity.speedup": c.fidelity.speedup / 2}) for c in seeded], store,
                     "three_point_bending")
    for name in doc["judged"]:
        entry = doc["features"][name]
        diff = _by_hand(entry, slow, fast, name, "half_speedup", "speedup")
        _consistent(entry["judgement"], diff, doc["tolerance_pct"], entry["roundoff_floor"]["rms_pct"])


@pytest.mark.parametrize("args, field", [
    (["speedup", "--packings", "0"], "--packings"),
    (["segment", "--packings", "101"], "--packings"),
    (["speedup", "--test", "bending"], "--test"),
    (["segment", "--test", "three_point_bending", "--case", MEASURED / "tiny-bending-beam.toml"],
     "fidelity.segment_length_m"),
])
def test_bad_input_is_refused_with_exit_2_and_nothing_written(tmp_path, args, field):
    out = tmp_path / "store"
    case = [] if "--case" in args else ["--case", MEASURED / "tiny-case.toml"]
    code, stdout, stderr = tomatodem("check", *args, *case, "--store", out, "--jobs", 1, "--no-progress")
    assert code == 2 and field in stderr and "Traceback" not in stderr
    assert not out.exists()
