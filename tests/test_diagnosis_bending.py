"""The diagnosis of a three-point bending curve (docs/diagnosis.md, "Bending curves"): a tiny root
through the real LIGGGHTS, data in the brace-root files' format (time_s, extension_mm, load_N)
made from another packing with a known preload, and bad input refused before any run.

The root is reference/measured/tiny-bending-beam.toml at the section of a one-row table
(`--specimen-table`, a 2.8 mm root with a 0.8 mm core), 0.5 mm stroke. The model is its ensemble of
PACKINGS packings (meta.seed 1 ..); the data are packing 101's curve, read as the machine
records it, with measurement noise. Two ways a machine shows a preload, each with its value
computed here independently of the diagnosis:

- a load offset: the load cell reads F0 more on every sample (``zero_offset`` = F0, within 20 %);
- a test started at the preload P0: the file begins at the sample where packing 101's own load
  first reaches P0, its extension zeroed there (``deflection_offset`` = that sample's
  deflection from the nose's contact, read off the model curve, within the packings' scatter of
  the contact point).
"""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tomatodem.case import load_case
from tomatodem.diagnosis.core import Simulator, packings

from cli_inprocess import tomatodem, tomatodem_json
from test_runner_deck import needs_liggghts

ROOT = Path(__file__).resolve().parent.parent / "reference" / "measured"
BEAM = ROOT / "tiny-bending-beam.toml"
REAL = ROOT / "maize-brace-root"
REAL_CURVE = REAL / "curves" / "2019_55Geno_Oh43_A632_subset__1267__017.csv"
TEST = "three_point_bending"
PACKINGS = 4
DATA_SEED = 101
TABLE = ("Row,Plant,WR_number,Root,WR,ao,bo,ai2,bi2,UL\n"
         "1,1,1,1,MWR,1.4,1.4,0.4,0.4,1.0\n")
ROOT_ID = "1-P1-W1-1-MWR"
NOISE_FRACTION = 0.01      # of the curve's maximum load
# The preload, of the data curve's maximum load: the brace-root files start at 3-10 % of theirs.
# (At 25 % a packing's curve, started there, can leave no samples in the slope band above it.)
PRELOAD_FRACTION = 0.1
# A packing's contact point differs from another's by up to 0.08 mm on this root (the seating of
# its particles; measured on packings 1-4): the ensemble's offset is known to about half that.
CONTACT_SCATTER_M = 0.05e-3


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    root = tmp_path_factory.mktemp("bending")
    case = root / "tiny-root.toml"
    # 0.02 s a sample (1.2 um of travel): the beam's own 2 ms would make the fits ten times slower
    case.write_text(load_case(BEAM).with_values({"bending.stroke_m": 0.5e-3, "fidelity.output_interval_s": 0.02}).to_toml())
    table = root / "roots.csv"
    table.write_text(TABLE)
    return {"root": root, "store": root / "store", "case": case, "table": table}


def root_case(bench):
    from tomatodem.cli.bend import bending_case

    return bending_case(str(bench["case"]), bench["table"], ROOT_ID)


def data_curve(bench):
    """Packing DATA_SEED's curve on the recorded axis (time from the nose's contact), with noise."""
    case = root_case(bench).with_values({"meta.seed": DATA_SEED})
    (curve,) = Simulator(bench["store"], jobs=1, test=TEST).curves([case])
    t, f = curve
    keep = t >= 0   # the machine records from the contact on
    t, f = t[keep], f[keep]
    noise = np.random.default_rng(DATA_SEED).normal(0.0, NOISE_FRACTION * f.max(), f.size)
    return t, f, f + noise, case.bending.speed_m_s


def write_source_csv(path, t, load, speed):
    pd.DataFrame({"time_s": t - t[0], "extension_mm": (t - t[0]) * speed * 1e3, "load_N": load}).to_csv(
        path, index=False, float_format="%.7g")
    return path


def diagnose(bench, measured, name):
    return tomatodem_json("diagnose", "--test", TEST, "--case", bench["case"], "--specimen-table", bench["table"],
                          "--specimen", ROOT_ID, "--measured", measured, "--out", bench["root"] / f"out-{name}",
                          "--store", bench["store"], "--packings", PACKINGS, "--jobs", 1, "--no-progress", "--json")


@pytest.mark.solver
@needs_liggghts
def test_a_load_offset_added_to_a_model_curve_is_found_with_its_value(bench):
    t, clean, noisy, speed = data_curve(bench)
    preload = PRELOAD_FRACTION * float(clean.max())
    s = diagnose(bench, write_source_csv(bench["root"] / "load-offset.csv", t, noisy + preload, speed), "load")
    assert s["winner"]["effect"] == "zero_offset", s["verdict"]
    assert s["effects"]["zero_offset"]["force_N"] == pytest.approx(preload, rel=0.2)
    assert s["consistency_before"]["rms_sd"] > 2 * s["consistency_after"]["rms_sd"]
    assert s["headline_error_after"] < 0.5 * s["headline_error_before"]
    names = [r["feature"] for r in s["features"]]
    assert names[:3] == ["initial_slope_N_m", "contact_deflection_m", "max_load_N"]
    assert not s["skipped"] and s["cut_pictures"] is None   # no blade, no cut to draw


@pytest.mark.solver
@needs_liggghts
def test_a_test_started_at_a_preload_is_found_as_a_deflection_offset(bench):
    t, clean, noisy, speed = data_curve(bench)
    preload = PRELOAD_FRACTION * float(clean.max())
    first = int(np.argmax(clean >= preload))      # where the machine would have started recording
    offset_m = float(t[first] * speed)            # the nose's travel past contact there
    assert offset_m > 0.02e-3                     # a real toe, several samples long
    s = diagnose(bench, write_source_csv(bench["root"] / "started.csv", t[first:], noisy[first:], speed), "started")
    assert s["winner"]["effect"] == "deflection_offset", s["verdict"]
    assert s["effects"]["deflection_offset"]["offset_m"] == pytest.approx(offset_m, abs=CONTACT_SCATTER_M)
    assert "zero_offset" not in s["effects"], s["verdict"]
    assert s["headline_error_after"] < 0.5 * s["headline_error_before"]


def _check(bench, *args):
    return tomatodem("diagnose", "--test", TEST, "--case", bench["case"], "--store", bench["store"] / "refused",
                     "--check", *args)


@pytest.mark.parametrize("body,column,row", [
    ("time_s,extension_mm,load_N\n" + "".join(f"{i / 10},{i / 600},{'x' if i == 7 else 0.1 * i}\n" for i in range(40)),
     "load_N", 9),
    ("extension_mm,load_N\n" + "".join(f"{min(i, 30) / 600},{0.1 * i}\n" for i in range(40)), "extension_mm", 33),
    ("time_s,extension_mm,load_N\n" + "".join(f"{i / 10},{i / 600},{'inf' if i == 12 else 0.1 * i}\n" for i in range(40)),
     "load_N", 14),
])
def test_a_bad_bending_curve_exits_2_naming_its_column_and_row(bench, body, column, row):
    path = bench["root"] / "bad.csv"
    path.write_text(body)
    code, _, err = _check(bench, "--measured", path)
    assert code == 2, err
    assert f"column {column}" in err and f"row {row}:" in err, err
    assert not (bench["store"] / "refused").exists()


@pytest.mark.parametrize("args,field", [
    (["--measured", ROOT / "fig9_physical_peaks.csv"], "column peak"),             # peaks are the shear's
    (["--measured", REAL_CURVE, "--specimen", "9-P9-W9-9-MWR"], "--specimen"),      # no such root
    (["--measured", REAL_CURVE, "--candidate", "trigger_offset"], "candidates"),    # the shear's clock
])
def test_bending_input_that_cannot_be_diagnosed_exits_2(bench, args, field):
    if "--specimen" in args:
        args = args + ["--specimen-table", bench["table"]]
    if "--candidate" in args:   # refused by the diagnosis itself, before its first run
        code, _, err = tomatodem("diagnose", "--test", TEST, "--case", bench["case"], "--store",
                                 bench["store"] / "refused", "--no-progress", *args)
    else:
        code, _, err = _check(bench, *args)
    assert code == 2 and field in err, err
    assert not (bench["store"] / "refused").exists()


def test_a_flat_curve_has_no_slope_to_compare_and_exits_2(bench):
    path = bench["root"] / "flat.csv"
    path.write_text("time_s,load_N\n" + "".join(f"{i / 10},0.5\n" for i in range(40)))
    code, _, err = _check(bench, "--measured", path)
    assert code == 2 and "flat.csv" in err and "slope" in err, err


def test_a_shear_table_root_is_refused(bench):
    code, _, err = tomatodem("diagnose", "--case", bench["case"], "--measured", REAL_CURVE, "--specimen-table",
                             bench["table"], "--specimen", ROOT_ID, "--check")
    assert code == 2 and "--specimen-table" in err, err


def test_a_real_brace_root_file_passes_the_check_at_its_own_section(tmp_path):
    s = tomatodem_json("diagnose", "--test", TEST, "--case", "maize-brace-root", "--measured", REAL_CURVE,
                       "--specimen-table", REAL / "specimens.csv", "--specimen", "1267-P1-W1-2-BWR", "--check",
                       "--store", tmp_path / "store", "--json")
    assert s["ok"] and s["kind"] == "curve" and s["samples"] == len(pd.read_csv(REAL_CURVE))
    assert not (tmp_path / "store").exists()


def test_the_shear_candidates_are_unchanged_and_the_bendings_are_the_machines():
    from tomatodem.effects import EFFECTS_CATALOG

    shear = [n for n, e in EFFECTS_CATALOG.items() if e.applies_to("blade_shear")]
    bending = [n for n, e in EFFECTS_CATALOG.items() if e.applies_to(TEST)]
    assert shear == ["compliance", "trigger_offset", "zero_offset", "load_cell_filter", "bond_damping",
                     "blade_friction", "blade_edge", "anisotropy", "void_pith"]
    assert bending == ["compliance", "zero_offset", "load_cell_filter", "deflection_offset"]


def test_a_deflection_offset_reads_the_curve_earlier_by_its_travel():
    from tomatodem.effects import measured_curve

    t = np.linspace(0.0, 10.0, 11)
    f = t**2
    speed = 1e-5
    rt, rf = measured_curve(t, f, {"deflection_offset": {"offset_m": 2e-5}}, speed)
    # recorded extension x - d0: the load of model time 2 s (travel 2e-5 m) is read at recorded time 0
    assert np.interp(0.0, rt, rf) == pytest.approx(4.0)
    assert np.allclose(rf, f) and np.allclose(rt, t - 2.0)
