"""The diagnosis against data that is not the model's own packing, on the calibrated regime, on
the real LIGGGHTS (issue 20's "Must show").

Case: reference/measured/tiny-calibrated-case.toml, the tests' 3 mm stem with every bond's kn, ks
x28.8 (the campaign's re-centred regime, where bonds carry the load; checked below). The model is
an ensemble of its packings (meta.seed 1 .. PACKINGS); every data set is made by `synth` from
another packing (seed 101 and up) with measurement noise. The ensemble's runs are shared by the
whole session through one run store, so each test adds one data run and the fits.
"""

from pathlib import Path

import pandas as pd
import pytest

from tomatodem.case import load_case
from tomatodem.diagnosis.core import PACKINGS, Simulator, packings

from cli_inprocess import tomatodem_json
from test_runner_deck import needs_liggghts

pytestmark = [pytest.mark.solver, needs_liggghts]

ROOT = Path(__file__).resolve().parent.parent / "reference" / "measured"
CASE = ROOT / "tiny-calibrated-case.toml"
TABLE1 = ROOT / "tiny-case.toml"
CANDIDATES = ("compliance", "trigger_offset", "zero_offset", "load_cell_filter")
NOISE_N = 0.05


@pytest.fixture(scope="session")
def bench(tmp_path_factory):
    root = tmp_path_factory.mktemp("ensemble")
    return {"root": root, "store": root / "store"}


def synth(bench, name, effects, packing_seed):
    out = bench["root"] / f"{name}.csv"
    args = ["synth", "--case", CASE, "--noise", NOISE_N, "--seed", packing_seed, "--packing-seed", packing_seed,
            "--out", out, "--store", bench["store"], "--no-progress", "--json"]
    for e in effects:
        args += ["--effect", e]
    tomatodem_json(*args)
    return out


def diagnose(bench, measured, name):
    args = ["diagnose", "--case", CASE, "--measured", measured, "--out", bench["root"] / f"out-{name}",
            "--store", bench["store"], "--packings", PACKINGS, "--jobs", 1, "--no-progress", "--json"]
    for c in CANDIDATES:
        args += ["--candidate", c]
    return tomatodem_json(*args)


def test_the_small_calibrated_case_is_bond_dominated(bench):
    # the same two packings at Table 1's bonds and at x28.8: the force follows the bonds
    sim = Simulator(bench["store"], jobs=1)
    calibrated, table1 = load_case(CASE), load_case(TABLE1)
    assert calibrated.meta.seed != 101
    curves = sim.curves(packings(calibrated, 2) + packings(table1, 2))
    peaks = [float(f.max()) for _, f in curves]
    assert min(peaks[:2]) > 5.0 * max(peaks[2:]), peaks


@pytest.mark.parametrize("effect,value,seed", [
    ("zero_offset", 0.5, 101),            # a preload as in real testing-machine files
    ("trigger_offset", 0.3, 102),
    ("compliance", 2.0e4, 103),           # a soft fixture: flagged as implausible for a machine
    ("load_cell_filter", 0.1, 104),       # a 1.6 Hz conditioner: flagged (0.05 s is not found, docs)
])
def test_an_effect_in_data_from_another_packing_is_named_and_sized(bench, effect, value, seed):
    s = diagnose(bench, synth(bench, effect, [f"{effect}={value}"], seed), effect)
    assert s["verdict_kind"] == "effects", s["verdict"]
    assert list(s["effects"]) == [effect], s["verdict"]
    (fitted,) = s["effects"][effect].values()
    assert fitted == pytest.approx(value, rel=0.25)
    # the data lie within the model with it (a small filter may lie within without it too: its
    # evidence is the held-out gain, not the global misfit)
    assert s["consistency_after"]["consistent"]
    flagged = {"compliance": "far softer than a testing machine", "load_cell_filter": "smoother than a load cell"}
    if effect in flagged:
        assert flagged[effect] in s["verdict"] and effect in s["plausibility"]
    else:
        assert effect not in s["plausibility"]


def test_clean_data_from_another_packing_needs_no_effect(bench):
    s = diagnose(bench, synth(bench, "clean", [], 105), "clean")
    assert s["verdict"] == "no effect needed" and s["effects"] == {}
    assert s["consistency_before"]["consistent"]
    assert "diagnosed_case" not in s["files"]


def test_an_effect_outside_the_catalog_is_unexplained(bench):
    # the load cell reads 30 % high (a calibration factor): no catalog effect scales the force
    clean = pd.read_csv(synth(bench, "for-scale", [], 106))
    scaled = bench["root"] / "scaled.csv"
    clean.assign(force_N=1.3 * clean["force_N"]).to_csv(scaled, index=False)
    s = diagnose(bench, scaled, "scaled")
    assert s["verdict_kind"] == "unexplained", s["verdict"]
    c = s["consistency_after"]
    assert not c["consistent"] and c["rms_sd"] > 1.0
    assert s["verdict"].startswith("unexplained: the residual is") and "its shape: a" in s["verdict"]


def test_two_effects_at_once_are_both_named(bench):
    # a preload and a soft fixture: a level before contact and a delay in proportion to the force
    s = diagnose(bench, synth(bench, "two", ["zero_offset=0.5", "compliance=2e4"], 107), "two")
    assert s["verdict_kind"] == "effects", s["verdict"]
    assert set(s["effects"]) == {"zero_offset", "compliance"}
    assert s["effects"]["zero_offset"]["force_N"] == pytest.approx(0.5, rel=0.25)
    assert s["effects"]["compliance"]["stiffness_N_m"] == pytest.approx(2e4, rel=0.25)
    assert len(s["steps"]) >= 2 and s["consistency_after"]["consistent"]
