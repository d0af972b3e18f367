"""Closing the loop on the real LIGGGHTS (docs/diagnosis.md): data made by `synth` with one effect on,
handed to `diagnose` with the effect undeclared, must come back named, sized and explained;
data without an effect must come back with none.

One 3 mm specimen at 2000x speed-up and a 6 mm stroke (reference/measured/tiny-case.toml, the
case of the docs' examples); every test shares one run store, so a
physical candidate's grid runs once for the whole session and each data set adds only its
vertex runs. Two physical candidates beside the two measurement ones, and one mis-calibrated
case for the recalibration, keep the session near two minutes on two cores; the CLI's default
tries all seven.
"""

from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner

from tomatodem.case import load_case
from tomatodem.cli import cli
from tomatodem.stiffness import scaled as stiffness_scaled
from tomatodem.diagnosis.targets import curve_features
from tomatodem.errors import CaseError

from cli_inprocess import tomatodem_json
from test_runner_deck import needs_liggghts

pytestmark = [pytest.mark.solver, needs_liggghts]

CANDIDATES = ("compliance", "trigger_offset", "bond_damping", "anisotropy")
NOISE_N = 0.02
TINY_CASE = Path(__file__).resolve().parent.parent / "reference" / "measured" / "tiny-case.toml"


@pytest.fixture(scope="session")
def bench(tmp_path_factory):
    root = tmp_path_factory.mktemp("diagnosis")
    return {"root": root, "case": TINY_CASE, "store": root / "store"}


def synth(bench, name, effects, seed):
    out = bench["root"] / f"{name}.csv"
    args = ["synth", "--case", bench["case"], "--noise", NOISE_N, "--seed", seed, "--out", out,
            "--store", bench["store"], "--no-progress", "--json"]
    for e in effects:
        args += ["--effect", e]
    tomatodem_json(*args)
    return out


def diagnose(bench, measured, name, candidates=CANDIDATES, case=None, extra=()):
    # one packing and one effect: the data are the model's own packing here, the single-realisation
    # regression of the fits (tests/test_diagnosis_ensemble.py is the proof on other packings)
    args = ["diagnose", "--case", case or bench["case"], "--measured", measured, "--out", bench["root"] / f"out-{name}",
            "--store", bench["store"], "--no-progress", "--json", "--packings", 1, "--max-effects", 1, *extra]
    for c in candidates:
        args += ["--candidate", c]
    return tomatodem_json(*args)


@pytest.mark.parametrize("effect,value", [("compliance", 8000.0), ("trigger_offset", 0.25), ("bond_damping", 0.75)])
def test_an_undeclared_effect_is_named_sized_and_removed(bench, effect, value):
    data = synth(bench, effect, [f"{effect}={value}"], seed=11)
    s = diagnose(bench, data, effect)
    assert s["winner"] is not None and s["winner"]["effect"] == effect, s["verdict"]
    assert s["winner"]["value_all_data"] == pytest.approx(value, rel=0.25)
    # the headline measure, the same for every effect, before and after: the cumulative work's RMSE
    assert s["headline_error_after"] <= 0.5 * s["headline_error_before"]
    if s["winner"]["kind"] == "measurement":
        # the same simulated curve, transformed: pointwise, nothing but the noise is left
        assert s["error_after"] == pytest.approx(NOISE_N, rel=0.2)
    else:
        # a new run is a new realisation of the DEM's bond-by-bond scatter, which the pointwise
        # error keeps (docs/diagnosis.md); it still falls
        assert s["error_after"] < 0.8 * s["error_before"]
    diagnosed = load_case(s["files"]["diagnosed_case"])
    assert diagnosed.effects[effect].to_dict() == {s["winner"]["parameter"]: s["winner"]["value_all_data"]}
    r = s["recalibration"]
    if s["winner"]["kind"] == "measurement":
        assert r is None  # times move, forces do not: the calibrated response still holds
    else:
        # the stiffness search keeps the run closest to the calibrated response (the largest
        # peak), the effect alone among them, so it never ends further away; on this chaotic
        # specimen it may find none closer (with the Hilbert-ordered decks: 2.50 N at factor 1,
        # then 1.89 and 1.68 N). It is kept only if it moved and the curve as a whole is fitted no worse
        assert len(r["runs"]) >= 2 and r["abs_error_after"] <= r["abs_error_before"]
        assert r["adopted"] == (r["stiffness_factor"] != 1.0
                                and r["headline_error_after"] <= r["headline_error_before"])
        factor = r["stiffness_factor"] if r["adopted"] else 1.0
        assert diagnosed.bonds.xylem_xylem.kn_N_m3 == pytest.approx(factor * load_case(TINY_CASE).bonds.xylem_xylem.kn_N_m3)
    report = Path(s["files"]["report"]).read_text()
    assert effect in report and "Error before and after" in report
    for png in ("curves_png", "residual_png", "signatures_png"):
        assert Path(s["files"][png]).stat().st_size > 1000
    ranked = [r["effect"] for r in s["ranking"]]
    assert ranked[0] == effect and sorted(ranked) == sorted(CANDIDATES)


def test_a_physical_effect_is_recalibrated_towards_the_true_stiffness(bench, tmp_path):
    # A case calibrated without the damping the stem has: its bonds 0.7 times too soft. The
    # diagnosis adds damping (over-sized, it makes up for the soft bonds), then the stiffness
    # search restores the first peak and moves the bonds back towards the truth's 1 / 0.7.
    truth = load_case(TINY_CASE)
    soft = tmp_path / "soft.toml"
    soft.write_text(stiffness_scaled(truth, 0.7).to_toml())
    data = synth(bench, "bond_damping", ["bond_damping=0.75"], seed=11)
    s = diagnose(bench, data, "soft", candidates=("compliance", "trigger_offset", "bond_damping"),
                 case=soft, extra=("--recalibrate-on", "first_peak_force_N"))
    assert s["winner"]["effect"] == "bond_damping"
    r = s["recalibration"]
    assert r["response"] == "first_peak_force_N"
    assert r["target"] == pytest.approx(s["features"][0]["measured"]) and s["features"][0]["feature"] == r["response"]
    assert 1.0 < r["stiffness_factor"] <= 1.0 / 0.7 * 1.1
    assert r["abs_error_after"] < 0.5 * r["abs_error_before"]
    # ... and the curve as a whole is fitted better, so the recalibrated model is the one written
    assert r["adopted"] and r["headline_error_after"] < r["headline_error_before"]
    diagnosed = load_case(s["files"]["diagnosed_case"])
    for pair in truth.bond_type_names:
        for key in ("kn_N_m3", "ks_N_m3"):
            assert getattr(diagnosed.bonds[pair], key) == pytest.approx(0.7 * r["stiffness_factor"] * getattr(truth.bonds[pair], key))
    assert diagnosed.effects["bond_damping"].to_dict() == {"damping_ratio": s["winner"]["value_all_data"]}
    assert "adopted" in Path(s["files"]["report"]).read_text()


def test_data_without_an_effect_gets_none(bench):
    data = synth(bench, "clean", [], seed=12)
    s = diagnose(bench, data, "clean")
    assert s["verdict"] == "no effect needed" and s["winner"] is None
    assert "diagnosed_case" not in s["files"]
    assert s["error_after"] == s["error_before"] == pytest.approx(NOISE_N, rel=0.2)
    assert not any(r["accepted"] for r in s["ranking"])
    assert "no effect needed" in Path(s["files"]["report"]).read_text()


def test_peaks_alone_tell_an_offset_from_compliance(bench):
    # The paper publishes peaks only. Fitted on the first peak, judged on the second: an offset
    # moves both peaks alike, compliance moves the larger one more.
    curve = pd.read_csv(synth(bench, "offset-for-peaks", ["trigger_offset=0.4"], seed=13))
    f = curve_features(curve["time_s"], curve["force_N"], speed_m_s=2e-3)
    peaks = bench["root"] / "peaks.csv"
    pd.DataFrame({"peak": ["first", "second"], "force_N": [f["first_peak_force_N"], f["max_force_N"]],
                  "time_s": [f["first_peak_time_s"], f["max_force_time_s"]]}).to_csv(peaks, index=False)
    s = diagnose(bench, peaks, "peaks", candidates=("compliance", "trigger_offset"))
    assert s["measured_kind"] == "peaks"
    assert s["winner"]["effect"] == "trigger_offset"
    assert s["winner"]["value_all_data"] == pytest.approx(0.4, rel=0.25)
    assert s["error_after"] <= 0.5 * s["error_before"]


def test_synth_is_seeded_and_refuses_unknown_effects(bench):
    a = pd.read_csv(synth(bench, "again-a", ["trigger_offset=0.25"], seed=5))
    b = pd.read_csv(synth(bench, "again-b", ["trigger_offset=0.25"], seed=5))
    c = pd.read_csv(synth(bench, "again-c", ["trigger_offset=0.25"], seed=6))
    assert a.equals(b) and not a.equals(c)
    with pytest.raises(CaseError) as err:
        CliRunner().invoke(cli, ["synth", "--case", str(bench["case"]), "--effect", "wobble=1",
                                 "--out", str(bench["root"] / "x.csv"), "--store", str(bench["store"])],
                           catch_exceptions=False)
    assert err.value.field == "effect"


def test_a_candidate_whose_grid_cannot_all_run_is_left_out_with_the_reason(bench, tmp_path):
    # On a nearly flat (175 degree) blade the rounded edge is a short arc: at blade_edge's 50 um it
    # would be 4.4 um long, which Debian's LIGGGHTS aborts on (tomatodem/rig.py), so the case rules
    # refuse that grid point and blade_edge's grid of 3 loses its first run.
    blunt = tmp_path / "blunt.toml"
    blunt.write_text(load_case(TINY_CASE).with_values({"blade.edge_angle_deg": 175.0}).to_toml())
    # peaks inside the tiny case's 3 s stroke (the paper's second peak, 3.93 s, lies beyond it)
    peaks = tmp_path / "peaks.csv"
    peaks.write_text("peak,force_N,time_s\nfirst,1.0,1.0\nsecond,2.0,2.0\n")
    s = diagnose(bench, peaks, "failing", candidates=("blade_edge",), case=blunt, extra=("--grid-points", 3))
    assert "blade_edge" in s["skipped"]
    why = s["skipped"]["blade_edge"]
    assert "1 of its 3 runs failed or were refused" in why and "edge_radius_m = 5e-05" in why
    assert "blade.edge_radius_m" in why and "175 degree edge" in why
    assert s["winner"] is None and not s["ranking"]
