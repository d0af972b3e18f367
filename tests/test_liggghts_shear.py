"""The LIGGGHTS shear test end to end: a small bonded stem (2,150 particles) cut by the blade,
through the same pipeline a calibration uses (case -> specimen -> deck -> run store -> history)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tomatodem.case import dump_toml, load_case
from tomatodem.errors import CaseError
from tomatodem.features import find_force_peaks
from tomatodem.rig import build_rig
from tomatodem.runner.core import run_all
from tomatodem.experiments import experiment
from tomatodem.simulate import PackingCache, deck_request
from tomatodem.solvers.liggghts import TEMPLATE
from tomatodem.specimen import build_specimen
from tomatodem.timestep import time_step

pytestmark = pytest.mark.solver

TOMATODEM = Path(sys.executable).with_name("tomatodem")
CASE = load_case("paper-enhanced").with_values({"fidelity.segment_length_m": 6e-3, "fidelity.speedup": 1000.0})


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    store = tmp_path_factory.mktemp("store")
    specimen = PackingCache(store).specimen(CASE)
    (result,) = run_all(store, [deck_request(CASE, "liggghts", specimen)], jobs=1, features=experiment("blade_shear").features,
                        progress=False)
    assert result.ok, result.reason
    return specimen, result, TEMPLATE.read(result.folder).table, TEMPLATE.read_breaks(result.folder)


def test_force_rises_to_a_peak_and_falls_as_bonds_break(run):
    specimen, result, history, breaks = run
    x = history["displacement_m"].to_numpy()
    idx, smooth = find_force_peaks(x, history["force_N"])
    assert idx.size >= 1
    first = int(idx[0])
    assert smooth[first] > 0.1
    # The cut itself: after its first peak the force falls to under half of it before the blade
    # edge reaches the anvil (past that, pinched debris makes the end of the curve chaotic).
    anvil = CASE.stem.diameter_m + CASE.test.initial_gap_m
    cutting = (np.arange(x.size) > first) & (x < anvil)
    assert smooth[cutting].min() < 0.5 * smooth[first]
    intact = history["bonds_intact"].to_numpy()
    assert intact[0] == len(specimen.bonds) and intact[-1] < intact[0]
    assert np.all(np.diff(intact) <= 0)                    # broken bonds stay broken
    assert result.features["bonds_broken"] == len(breaks)


def test_bonds_break_in_the_cut_zone(run):
    specimen, _, _, breaks = run
    broken = {tuple(sorted(p)) for p in zip(breaks["id1"] - 1, breaks["id2"] - 1)}
    is_broken = np.array([tuple(b) in broken for b in specimen.bonds])
    x = np.abs(specimen.positions[specimen.bonds].mean(axis=1)[:, 0])
    near, far = is_broken[x < 0.5e-3].mean(), is_broken[x > 2e-3].mean()
    # Measured: 0.67 of the bonds within 0.5 mm of the cut plane break, 0.27 beyond 2 mm.
    assert near > 2 * far


def test_break_events_name_their_criterion_and_lie_in_the_stem(run):
    specimen, _, _, breaks = run
    assert set(breaks["criterion"]) <= {"sigma", "tau", "sigma+tau", "separation"}
    # Within the deck's box (pieces may be pushed past the stem's ends, never out of the rig).
    rig = build_rig(CASE, specimen, time_step(CASE, specimen)["dt_s"])
    xyz = breaks[["x_m", "y_m", "z_m"]].to_numpy()
    assert (xyz >= np.array(rig.box_lo)).all() and (xyz <= np.array(rig.box_hi)).all()
    # Most of them where the stem was.
    assert (np.abs(breaks["x_m"]) <= specimen.length_m / 2).mean() > 0.9


@pytest.mark.parametrize("field,value", [
    ("bonds.xylem_xylem.kn_N_m3", "2e8\nshell touch pwned"),
    ("bonds.criterion", "stress shell touch pwned"),
    ("contact.rolling_model", "epsd2\nshell touch pwned"),
    ("blade.thickness_m", float("nan")),
])
def test_hostile_case_values_are_refused_before_any_deck_is_written(tmp_path, field, value):
    doc = CASE.to_dict()
    node = doc
    *parents, last = field.split(".")
    for part in parents:
        node = node[part]
    node[last] = value
    for layer in doc["layers"].values():
        layer.pop("inner_radius_m")
    bad = tmp_path / "bad.toml"
    bad.write_text(dump_toml(doc))
    out = tmp_path / "deck"
    proc = subprocess.run([str(TOMATODEM), "deck", "--solver", "liggghts", "--case", str(bad), "--out", str(out),
                           "--store", str(tmp_path / "store")], capture_output=True, text=True)
    assert proc.returncode == 2 and field in proc.stderr
    assert not out.exists() and not (tmp_path / "pwned").exists()


def test_a_deck_holds_only_numbers_and_fixed_words(tmp_path):
    out = tmp_path / "deck"
    subprocess.run([str(TOMATODEM), "deck", "--solver", "liggghts", "--case", "paper-enhanced", "--out", str(out),
                    "--store", str(tmp_path / "store")], check=True, capture_output=True)
    deck = (out / "deck.lmp").read_text()
    assert "shell" not in deck and "python" not in deck
    assert "paper-enhanced" not in deck  # not even the case's own name reaches the deck


@pytest.mark.parametrize("model", ["epsd2", "cdt"])
def test_the_rolling_model_reaches_both_liggghts_contact_laws_and_yade_takes_epsd2_only(model):
    case = CASE.with_values({"contact.rolling_model": model, "fidelity.segment_length_m": 2e-3})
    specimen = build_specimen(case)
    deck = deck_request(case, "liggghts", specimen).files["deck.lmp"].decode()
    laws = [line for line in deck.splitlines() if line.startswith(("pair_style", "fix walls"))]
    assert len(laws) == 2 and all(f"rolling_friction {model} " in line + " " for line in laws)
    if model == "epsd2":
        assert "script.py" in deck_request(case, "yade", specimen).files
    else:
        with pytest.raises(CaseError) as err:
            deck_request(case, "yade", specimen)
        assert err.value.field == "contact.rolling_model" and "epsd2" in str(err.value)


def test_same_case_and_seed_give_the_same_decks_and_the_same_result(tmp_path):
    """Two independent stores, two packings, two solver runs: byte-identical decks and outputs."""
    small = CASE.with_values({"fidelity.segment_length_m": 2e-3, "fidelity.speedup": 2000.0})
    folders = []
    for name in ("a", "b"):
        store = tmp_path / name
        request = deck_request(small, "liggghts", PackingCache(store).specimen(small))
        (result,) = run_all(store, [request], jobs=1, progress=False)
        assert result.ok, result.reason
        folders.append(result.folder)
    for name in ("deck.lmp", "particles.data", "bonds.txt", "blade.stl", "anvil.stl", "run.json",
                 "history.txt", "breaks.csv"):
        assert (folders[0] / name).read_bytes() == (folders[1] / name).read_bytes(), name


@pytest.mark.parametrize("angle_deg", [120.0, 150.0])
def test_a_blunt_blade_with_a_short_fillet_runs(tmp_path, angle_deg):
    # At 50 um these fillets were cut into 8 segments of 6.5 and 3.3 um, and Debian's LIGGGHTS aborted,
    # without a message, while setting the mesh up; now 5 and 2 segments of 10.5 and 13 um.
    case = load_case("paper-enhanced").with_values({"fidelity.segment_length_m": 2e-3, "test.stroke_m": 2e-4,
                                                    "blade.edge_angle_deg": angle_deg, "blade.edge_radius_m": 5e-5})
    (result,) = run_all(tmp_path, [deck_request(case, "liggghts", PackingCache(tmp_path).specimen(case))], jobs=1,
                        features=experiment("blade_shear").features, progress=False)
    assert result.ok, result.reason
    assert len(TEMPLATE.read(result.folder).table) > 10


def test_a_contact_modulus_below_liggghts_soft_limit_runs(tmp_path):
    # G = 1.5 MPa, nu = 0.34: E = 4.0 MPa, below the 5e6 Pa Debian's LIGGGHTS refuses in SI units unless
    # the deck says `soft_particles yes` (the log-scaled x22's steepest path went there, issue 19). Above
    # the limit the deck is unchanged (tests/test_decks.py).
    case = load_case("paper-enhanced").with_values({"fidelity.segment_length_m": 2e-3, "test.stroke_m": 2e-4,
                                                    "material.shear_modulus_Pa": 1.5e6})
    request = deck_request(case, "liggghts", PackingCache(tmp_path).specimen(case))
    assert "\nsoft_particles  yes\n" in request.files["deck.lmp"].decode()
    assert "soft_particles" not in deck_request(CASE, "liggghts", PackingCache(tmp_path).specimen(CASE)).files[
        "deck.lmp"].decode()
    (result,) = run_all(tmp_path, [request], jobs=1, features=experiment("blade_shear").features, progress=False)
    assert result.ok, result.reason
    assert len(TEMPLATE.read(result.folder).table) > 10
