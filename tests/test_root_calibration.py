"""`tomatodem roots`: the calibration's numerics against hand computations, the tissue kept when a
root's particles are refined, bad input (exit 2 naming the field or column and line, nothing
written), and a tiny calibration and validation through the real LIGGGHTS."""

from __future__ import annotations

import csv
import json
import math
import shutil

import numpy as np
import pytest

from cli_inprocess import tomatodem
from tomatodem import REPO_ROOT
from tomatodem import root_calibration as rc
from tomatodem.brace_roots import MeasuredRoot, Root, find_root, measured_roots, read_table, root_case
from tomatodem.case import load_case

DATA = REPO_ROOT / "reference" / "measured" / "maize-brace-root"
TINY = REPO_ROOT / "reference" / "measured" / "tiny-bending-root.toml"
TRAIN_ROOT = "1282-P1-W1-1-MWR"                           # a training plant of the reference subset
HELD_ROOTS = ("1282-P8-W2-1-BWR", "1267-P1-W1-2-BWR")    # held-out plants


def test_tissue_values_scale_every_bond_and_keep_the_ratios():
    case = load_case("maize-brace-root")
    v = rc.tissue_values(case, 10.0, 0.5)
    b = case.bonds["uniform_uniform"]
    assert v["bonds.uniform_uniform.kn_N_m3"] == pytest.approx(10 * b.kn_N_m3)
    assert v["bonds.uniform_uniform.ks_N_m3"] / v["bonds.uniform_uniform.kn_N_m3"] == pytest.approx(b.ks_N_m3 / b.kn_N_m3)
    assert v["bonds.uniform_uniform.sigma_max_Pa"] == pytest.approx(0.5 * b.sigma_max_Pa)
    assert v["bonds.uniform_uniform.tau_max_Pa"] == pytest.approx(0.5 * b.tau_max_Pa)


def test_star_design():
    assert rc.star_design((100.0, 2.0), 2.0, 3, 1) == [(100.0, 2.0, (1, 2, 3)), (200.0, 2.0, (1,)), (100.0, 4.0, (1,))]
    with pytest.raises(ValueError):
        rc.star_design((100.0, 2.0), 1.0, 2, 1)
    with pytest.raises(ValueError):
        rc.star_design((100.0, 2.0), 2.0, 2, 3)


def _plane_rows():
    """Two roots on a star at (k, s) = (2, 1), step 2: slope ~ k^1 s^0, max ~ k^-0.1 s^1."""
    rows = []
    for root, a_slope, a_max in (("A", 100.0, 10.0), ("B", 300.0, 5.0)):
        for k, s in ((2.0, 1.0), (4.0, 1.0), (2.0, 2.0)):
            rows.append({"root": root, "stiffness": k, "strength": s, "seed": 1,
                         "initial_slope_N_m": a_slope * (k / 2) ** 1.0 * s**0.0,
                         "max_load_N": a_max * (k / 2) ** -0.1 * s**1.0})
    return rows


def test_fit_plane_recovers_the_exponents_by_hand():
    rows = _plane_rows()
    slope, load = rc.fit_plane(rows, "initial_slope_N_m"), rc.fit_plane(rows, "max_load_N")
    # By hand from root A's arms: log(y_arm / y_centre) / log 2.
    assert slope.exponents == pytest.approx([math.log(200 / 100) / math.log(2), 0.0], abs=1e-12)
    assert load.exponents == pytest.approx([math.log(10 * 2**-0.1 / 10) / math.log(2), 1.0], abs=1e-12)
    # Offsets: log y at k = s = 1, i.e. log(100) - 1 * log 2 for root A's slope.
    assert slope.offsets["A"] == pytest.approx(math.log(100) - math.log(2))
    assert slope.residual_sd == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError):   # centre points only: the factors are not separated
        rc.fit_plane([r for r in rows if r["stiffness"] == 2 and r["strength"] == 1], "max_load_N")


def test_solve_meets_one_root_exactly_by_hand():
    rows = _plane_rows()
    fits = {r: rc.fit_plane(rows, r) for r in rc.RESPONSES}
    target = {"A": {"initial_slope_N_m": 150.0, "max_load_N": 30.0}}
    sigma = {"A": {"initial_slope_N_m": 0.1, "max_load_N": 0.1}}
    got = rc.solve(fits, target, sigma)
    # slope = 100 (k/2) -> k = 3; max = 10 (k/2)^-0.1 s -> s = 3 (1.5)^0.1
    assert got["stiffness"] == pytest.approx(3.0)
    assert got["strength"] == pytest.approx(3.0 * 1.5**0.1)
    assert got["J"] == pytest.approx(0.0, abs=1e-18)


def test_solve_two_roots_meets_the_mean_log_residual():
    rows = _plane_rows()
    fits = {r: rc.fit_plane(rows, r) for r in rc.RESPONSES}
    target = {"A": {"initial_slope_N_m": 200.0, "max_load_N": 10.0}, "B": {"initial_slope_N_m": 300.0, "max_load_N": 10.0}}
    sigma = {r: {"initial_slope_N_m": 0.1, "max_load_N": 0.2} for r in target}
    got = rc.solve(fits, target, sigma)
    # Slope: log k - log 2 = mean(log 200/100, log 300/300) -> k = 2 sqrt(2).
    k = 2 * math.sqrt(2.0)
    assert got["stiffness"] == pytest.approx(k)
    # Max: -0.1 log(k/2) + log s = mean(log 10/10, log 10/5).
    assert math.log(got["strength"]) == pytest.approx(0.1 * math.log(k / 2) + 0.5 * math.log(2.0))
    # Each root's z by hand: A's slope misses by log(100 k/2 / 200) / 0.1.
    assert got["z"]["A"]["initial_slope_N_m"] == pytest.approx(math.log(100 * k / 2 / 200) / 0.1)
    assert got["J"] == pytest.approx(sum(v**2 for d in got["z"].values() for v in d.values()))


def _root(plant, number, ao, bo, ai, bi):
    return MeasuredRoot(Root((1000, plant, 1, number), "MWR", (ao, bo, ai, bi), 1.0, number + 1), DATA, {})


def test_pick_per_plant_cheapest_of_each_plant_then_spread_over_I():
    roots = [_root(1, 1, 1.0, 2.0, 0.5, 1.0), _root(1, 2, 2.0, 2.5, 1.0, 1.5),
             _root(2, 1, 1.5, 2.0, 0.2, 0.4), _root(3, 1, 2.5, 3.0, 1.0, 1.0), _root(4, 1, 1.2, 1.3, 0.1, 0.1)]
    cost = {r.root.name: c for r, c in zip(roots, (2.0, 1.0, 3.0, 1.5, 0.5))}.__getitem__
    per_plant = rc.pick_per_plant(roots, lambda m: cost(m.root.name))
    # Plant 1's cheaper root is its second; then ordered by I = pi/4 (ao^3 bo - ai^3 bi).
    assert [m.root.name for m in per_plant] == ["1000-P4-W1-1-MWR", "1000-P2-W1-1-MWR", "1000-P1-W1-2-MWR",
                                                "1000-P3-W1-1-MWR"]
    # Two groups by I: {P4, P2} -> P4 (0.5), {P1-2, P3} -> P1-2 (1.0).
    two = rc.pick_per_plant(roots, lambda m: cost(m.root.name), 2)
    assert [m.root.name for m in two] == ["1000-P4-W1-1-MWR", "1000-P1-W1-2-MWR"]


def test_root_case_keeps_the_tissue_when_it_refines_the_particles():
    base = load_case("maize-brace-root")
    roots = read_table(DATA / "specimens.csv")
    thin = root_case(base, find_root(roots, "1282-P6-W1-2-BWR", "t"))     # wall 0.47 mm: 0.235 mm particles
    q = thin.layers["uniform"].particle_diameter_m / base.layers["uniform"].particle_diameter_m
    assert q == pytest.approx(0.47 / 2 / 0.45, rel=1e-2)
    bb, tb = base.bonds["uniform_uniform"], thin.bonds["uniform_uniform"]
    assert thin.bonds.radius_m == pytest.approx(q * base.bonds.radius_m)
    assert tb.kn_N_m3 == pytest.approx(bb.kn_N_m3 / q) and tb.ks_N_m3 == pytest.approx(bb.ks_N_m3 / q)
    # The network's modulus scale k_n R_b^2 / d and the strengths are the base's.
    modulus = lambda c: c.bonds["uniform_uniform"].kn_N_m3 * c.bonds.radius_m**2 / c.layers["uniform"].particle_diameter_m  # noqa: E731
    assert modulus(thin) == pytest.approx(modulus(base))
    assert tb.sigma_max_Pa == bb.sigma_max_Pa
    thick = root_case(base, find_root(roots, "1267-P2-W1-1-BWR", "t"))    # wall 1.12 mm: the case's particles
    assert thick.bonds.radius_m == base.bonds.radius_m and thick.bonds["uniform_uniform"].kn_N_m3 == bb.kn_N_m3


def _bad_table(tmp_path):
    data = tmp_path / "data"
    shutil.copytree(DATA, data)
    lines = (data / "specimens.csv").read_text().splitlines()
    header = lines[0].split(",")
    row = lines[2].split(",")
    row[header.index("Row")] = "12x7"
    lines[2] = ",".join(row)
    (data / "specimens.csv").write_text("\n".join(lines) + "\n")
    return data


@pytest.mark.parametrize("command, args, field", [
    ("calibrate", ["--centre", "1,x"], "--centre"),
    ("calibrate", ["--centre", "1,0"], "--centre"),
    ("calibrate", ["--step", "1"], "--step"),
    ("calibrate", ["--train", "0"], "--train"),
    ("calibrate", ["--arm-packings", "3", "--packings", "2"], "--arm-packings"),
    ("calibrate", ["--speedup", "0"], "--speedup"),
    ("calibrate", ["--root", "9999-P1-W1-1-MWR"], "--root"),
    ("calibrate", ["--root", HELD_ROOTS[0]], "--root"),          # a held-out root is not for training
    ("calibrate", ["--case", "paper-traditional"], "--case"),   # a shear case: no [bending]
    ("validate", ["--root", TRAIN_ROOT], "--root"),              # a training root is not held out
    ("validate", ["--speedup", "1e9"], "--speedup"),
])
def test_bad_input_exits_2_naming_the_option_and_writes_nothing(tmp_path, command, args, field):
    out, store = tmp_path / "out", tmp_path / "store"
    if command == "validate":
        args = ["--case", str(TINY), *args]
    elif "--case" not in args:
        args = ["--case", str(TINY), *args]
    code, _, err = tomatodem("roots", command, "--data", DATA, "--out", out, "--store", store, *args)
    assert code == 2, err
    assert err.startswith(f"error: {field}:") and "Traceback" not in err
    assert not out.exists() and not store.exists()


def test_a_bad_table_row_is_named_by_column_and_line(tmp_path):
    data = _bad_table(tmp_path)
    code, _, err = tomatodem("roots", "calibrate", "--data", data, "--case", TINY, "--out", tmp_path / "out",
                             "--store", tmp_path / "store")
    assert code == 2 and err.startswith("error: Row:") and "line 3" in err
    assert not (tmp_path / "out").exists()
    (data / "curves_index.csv").unlink()
    code, _, err = tomatodem("roots", "validate", "--data", data, "--case", TINY, "--out", tmp_path / "out",
                             "--store", tmp_path / "store")
    assert code == 2 and err.startswith("error: --data:")


def test_a_tiny_calibration_and_validation_through_liggghts(tmp_path):
    store = tmp_path / "store"
    code, out, err = tomatodem("roots", "calibrate", "--data", DATA, "--case", TINY, "--root", TRAIN_ROOT,
                               "--centre", "1,1", "--packings", "1", "--out", tmp_path / "cal", "--store", store,
                               "--no-progress", "--json")
    assert code == 0, err
    assert err.startswith("training roots (1 of") and "estimate:" in err   # the estimate comes first
    cal = json.loads(out)
    assert cal["runs"] == 4 and cal["confirmation_runs"] == 1 and cal["failed_runs"] == 0   # star + confirmation
    fits = cal["fits"]
    # Bonded regime: the slope follows the springs, the maximum load the strengths.
    assert 0.3 < fits["initial_slope_N_m"]["exponent_stiffness"] < 1.5
    assert 0.5 < fits["max_load_N"]["exponent_strength"] < 1.5
    calibrated = load_case(cal["case_file"])
    base = load_case(TINY)
    k, s = cal["stiffness_factor"], cal["strength_factor"]
    assert calibrated.bonds["uniform_uniform"].kn_N_m3 == pytest.approx(k * base.bonds["uniform_uniform"].kn_N_m3)
    assert calibrated.bonds["uniform_uniform"].tau_max_Pa == pytest.approx(s * base.bonds["uniform_uniform"].tau_max_Pa)
    assert "calibrated on slope and max load of 1 training roots" in calibrated.meta.description
    # One root, two responses, two factors: met exactly (J ~ 0) at the planes.
    assert cal["objective_J"] == pytest.approx(0.0, abs=1e-9)
    runs = list(csv.DictReader(open(tmp_path / "cal" / "runs.csv")))
    assert all(float(r["cpu_s"]) > 0 for r in runs)
    # The confirmation ran the written case: its slope is the one the planes predicted, up to
    # the planes' own misfit (a factor of two at most on this tiny root).
    (root,) = cal["training_roots"]
    assert 0.5 < root["confirmed_initial_slope_N_m"] / root["fitted_initial_slope_N_m"] < 2.0

    code, out, err = tomatodem("roots", "validate", "--data", DATA, "--case", cal["case_file"], "--root", HELD_ROOTS[0],
                               "--root", HELD_ROOTS[1], "--packings", "2", "--bands", "1", "--out", tmp_path / "val",
                               "--store", store, "--no-progress", "--json")
    assert code == 0, err
    val = json.loads(out)
    assert val["roots"] == 2 and val["failed_runs"] == 0 and len(val["band_plots"]) == 1
    per_root = list(csv.DictReader(open(tmp_path / "val" / "validation_roots.csv")))
    model = np.array([float(p["model_initial_slope_N_m"]) for p in per_root])
    meas = np.array([float(p["measured_initial_slope_N_m"]) for p in per_root])
    err_model = val["scores"]["model_initial_slope_N_m"]
    # The statistics by hand from the per-root table.
    assert err_model["median_abs_error"] == pytest.approx(np.median(np.abs(model - meas)))
    assert err_model["bias"] == pytest.approx(np.mean(model - meas))
    assert err_model["r2"] == pytest.approx(1 - np.sum((model - meas) ** 2) / np.sum((meas - meas.mean()) ** 2))
    # The beam baseline by hand: the training roots' median modulus, each root's own I.
    measured, _ = measured_roots(DATA)
    span = base.bending.span_m
    training = {"1267-P2-W1-1-MWR", "1267-P2-W1-1-BWR", "1267-P3-W1-1-BWR", "1282-P2-W1-3-MWR", "1282-P1-W1-1-MWR",
                "1282-P6-W1-2-BWR"}   # the reference subset's roots of training plants
    moduli = [m.features["initial_slope_N_m"] * span**3 / (48 * rc.second_moment_mm4(m) * 1e-12)
              for m in measured if m.root.name in training]
    assert len(moduli) == len(training)
    assert val["baseline_moduli_Pa"]["beam_median_modulus"] == pytest.approx(np.median(moduli))
    for p in per_root:
        i = float(p["I_mm4"]) * 1e-12
        assert float(p["beam_median_modulus_initial_slope_N_m"]) == pytest.approx(48 * np.median(moduli) * i / span**3)
    assert (tmp_path / "val" / "predicted_vs_measured.png").exists()


def test_quasi_static_speedup_keeps_the_root_s_periods_over_the_stroke():
    # f1 ~ sqrt(stiffness): 4x stiffer bonds -> twice the speed-up for the same periods.
    assert rc.quasi_static_speedup(20000.0, 3500.0, 14000.0) == 40000.0
    assert rc.quasi_static_speedup(20000.0, 3500.0, 15000.0) == 41000.0   # 41,403 rounded down to two figures
    assert rc.quasi_static_speedup(20000.0, 1.0, 1e6) == 1e5                # the case rule's bound


def test_r2_of_one_root_is_nan_not_a_division_by_zero():
    from tomatodem.held_out import prediction_errors
    e = prediction_errors([3.0], [2.0])
    assert math.isnan(e["r2"]) and e["median_abs_error"] == 1.0 and e["bias"] == 1.0


def test_broken_through_cuts_the_rig_force_after_a_complete_failure():
    from tomatodem.bending_features import bending_features, broken_through
    x = np.arange(0, 3.0e-3, 10e-6)
    f = np.where(x < 1e-3, 4000 * x, 0.0)                 # a rise to 4 N, broken through at 1 mm
    f = np.where(x > 2.5e-3, 30000 * (x - 2.5e-3), f)      # the nose presses the halves on the supports
    f[5] = 0.0                                             # one sample of rattle at the start: no cut
    f[10:25] = np.where(np.arange(10, 25) == 10, 0.5, 0.0)  # a bounce at first contact (0.5 N of 9): no cut
    end = broken_through(x, f)
    assert x[end - 1] == pytest.approx(1e-3, abs=1e-9)    # the first sample of the broken stretch, kept
    feats = bending_features(x, f)
    assert feats["max_load_N"] == pytest.approx(4000 * x[99]) and feats["initial_slope_N_m"] == pytest.approx(4000)


def test_broken_through_keeps_every_measured_curve_whole_to_its_break():
    from tomatodem.bending_features import break_index, broken_through
    from tomatodem.brace_roots import read_curve, read_index
    for row in read_index(DATA):
        _, x, f = read_curve(row["path"])
        assert broken_through(x, f) > break_index(x, f)
