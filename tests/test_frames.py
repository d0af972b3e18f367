"""Frames written by each solver during a run (output.frames), turned into a ParaView time series
by `tomatodem shear --frames N --vtk DIR`, read back with VTK's own XML reader (Debian's
python3-vtk9): frame count, particle counts, bonds leaving the intact set for the broken set
at the step the solver logged their break, and the bonds' stress ratios and forces (docs/frames.md)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tomatodem.case import load_case
from tomatodem.frames import frame_every, frame_steps
from tomatodem.simulate import PackingCache, deck_request

from test_yade_shear import weak_case

pytestmark = pytest.mark.solver

ROOT = Path(__file__).resolve().parents[1]
DEBIAN_PYTHON = Path("/usr/bin/python3.11")
FRAMES = 5

_READ_WITH_VTK = """
import json, sys, xml.etree.ElementTree as ET, os, vtk
from vtk.util.numpy_support import vtk_to_numpy
pvd = sys.argv[1]
out = []
for ds in ET.parse(pvd).getroot().iter("DataSet"):
    r = vtk.vtkXMLPolyDataReader(); r.SetFileName(os.path.join(os.path.dirname(pvd), ds.get("file"))); r.Update()
    o = r.GetOutput()
    arrays = {}
    for data in (o.GetPointData(), o.GetCellData()):
        for i in range(data.GetNumberOfArrays()):
            arrays[data.GetArrayName(i)] = vtk_to_numpy(data.GetArray(i)).tolist()
    out.append({"time": float(ds.get("timestep")), "part": ds.get("name"), "points": o.GetNumberOfPoints(),
                "verts": o.GetNumberOfVerts(), "lines": o.GetNumberOfLines(), "polys": o.GetNumberOfPolys(),
                "first_point": list(o.GetPoint(0)), "arrays": arrays})
print(json.dumps(out))
"""


def tiny_case():
    # YADE's pass every 10 steps, not the case's 50: at 50 this weak stem shatters in YADE (its
    # kinetic energy x160 in 420 steps, 2,845 of 2,898 bonds broken by step 1,290; docs/journal.md,
    # "Frames"), a run in which the bonds that break next are not the more loaded ones.
    return weak_case().with_values({"fidelity.segment_length_m": 2e-3, "fidelity.yade_check_interval": 10})


@pytest.fixture(scope="module", params=["liggghts", "yade"])
def series(request, tmp_path_factory):
    solver = request.param
    tmp = tmp_path_factory.mktemp(f"frames-{solver}")
    (tmp / "case.toml").write_text(tiny_case().to_toml())
    report, got, folder = _run_with_series(tmp, "shear", solver, FRAMES)
    return {"solver": solver, "report": report, "parts": got, "folder": folder, "tmp": tmp}


def _run_with_series(cwd: Path, command: str, solver: str, frames: int):
    """``tomatodem COMMAND`` on ./case.toml with frames and --vtk; its report, the series read
    back with VTK's own reader, and the run folder."""
    proc = subprocess.run([str(ROOT / ".venv" / "bin" / "tomatodem"), command, "--solver", solver, "--case", "case.toml",
                           "--store", "store", "--frames", str(frames), "--vtk", "vtk", "--no-progress", "--json"],
                          cwd=cwd, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    parts = json.loads(subprocess.run([DEBIAN_PYTHON, "-c", _READ_WITH_VTK, report["pvd"]], cwd=cwd,
                                      capture_output=True, text=True, check=True).stdout)
    folder = Path(report["run_folder"]) if Path(report["run_folder"]).is_absolute() else cwd / report["run_folder"]
    return report, parts, folder


def _by_part(parts, name):
    return [p for p in parts if p["part"] == name]


def test_the_series_has_the_frames_the_solver_wrote_with_every_particle(series):
    meta = json.loads((series["folder"] / "run.json").read_text())
    assert meta["frame_every"] == frame_every(meta["n_steps"], FRAMES)
    steps = frame_steps(meta["n_steps"], meta["frame_every"])
    assert FRAMES <= len(steps) <= FRAMES + 1
    n = series["report"]["particles"]
    particles = _by_part(series["parts"], "particles")
    assert len(particles) == len(steps)
    for name in ("particles", "bonds", "broken", "blade", "anvil"):
        assert len(_by_part(series["parts"], name)) == len(steps)
    times = [p["time"] for p in particles]
    np.testing.assert_allclose(times, np.array(steps) * meta["dt_s"] * meta["blade_velocity_m_s"] / meta["test_speed_m_s"])
    for p in particles:
        assert p["points"] == n and p["verts"] == n
        assert set(p["arrays"]) == {"radius_m", "layer", "velocity_m_s", "speed_m_s", "force_N", "id",
                                    "max_stress_ratio", "bond_force_sum_N"}
        assert p["arrays"]["id"] == list(range(1, n + 1))
    for name in ("bonds", "broken"):
        assert all(p["points"] == n for p in _by_part(series["parts"], name))
    # The blade moves down with its velocity, the anvil stays.
    blade = _by_part(series["parts"], "blade")
    anvil = _by_part(series["parts"], "anvil")
    drop = blade[0]["first_point"][2] - blade[-1]["first_point"][2]
    assert drop == pytest.approx(steps[-1] * meta["dt_s"] * meta["blade_velocity_m_s"], rel=1e-9)
    assert anvil[0]["first_point"] == anvil[-1]["first_point"] and anvil[0]["polys"] > 0


def test_the_first_frame_is_the_specimen_as_packed(series):
    case = load_case(series["tmp"] / "case.toml")
    specimen = PackingCache(series["tmp"] / "store").specimen(case)
    first = _by_part(series["parts"], "particles")[0]
    np.testing.assert_allclose(first["arrays"]["radius_m"], specimen.radii)
    np.testing.assert_array_equal(first["arrays"]["layer"], specimen.layer)
    np.testing.assert_allclose(first["first_point"], specimen.positions[0], atol=1e-9)


def test_bonds_leave_the_intact_set_for_the_broken_set_at_their_logged_step(series):
    case = load_case(series["tmp"] / "case.toml")
    specimen = PackingCache(series["tmp"] / "store").specimen(case)
    bonds = np.asarray(specimen.bonds, np.int64)
    index = {(int(a), int(b)): k for k, (a, b) in enumerate(bonds)}
    # The solver's own break log, read here independently of tomatodem.frames.
    log = pd.read_csv(series["folder"] / "breaks.csv")
    pairs = log[["id1", "id2"]].to_numpy() - 1 if "id1" in log else log[["a", "b"]].to_numpy()
    logged = {index[(min(a, b), max(a, b))]: int(s) for (a, b), s in zip(pairs, log["step"])}
    assert len(logged) == len(log) > 0
    meta = json.loads((series["folder"] / "run.json").read_text())
    steps = frame_steps(meta["n_steps"], meta["frame_every"])
    intact_parts, broken_parts = _by_part(series["parts"], "bonds"), _by_part(series["parts"], "broken")
    assert intact_parts[0]["lines"] == len(bonds) and broken_parts[0]["lines"] == 0
    moved = 0
    for step, intact, broken in zip(steps, intact_parts, broken_parts):
        expect_broken = {k for k, s in logged.items() if s <= step}
        got_broken = set(broken["arrays"].get("bond", []))
        assert got_broken == expect_broken
        assert set(intact["arrays"].get("bond", [])) == set(range(len(bonds))) - expect_broken
        assert intact["lines"] + broken["lines"] == len(bonds)
        if got_broken:
            when = dict(zip(broken["arrays"]["bond"], broken["arrays"]["break_step"]))
            assert all(when[k] == logged[k] for k in got_broken)
        moved = max(moved, len(got_broken))
    assert moved > 0.1 * len(bonds)   # the weak stem does break in the stroke


def test_a_run_with_frames_is_another_run_than_one_without(series, tmp_path):
    case = load_case(series["tmp"] / "case.toml").with_values({"output.frames": FRAMES})
    specimen = PackingCache(series["tmp"] / "store").specimen(case)
    with_frames = deck_request(case, series["solver"], specimen)
    without = deck_request(case.with_values({"output.frames": 0}), series["solver"], specimen)
    assert with_frames.run_id == series["report"]["run_id"]
    assert without.run_id != with_frames.run_id
    assert "frames.npz" in with_frames.files and "frames.npz" not in without.files


def test_vtk_without_frames_is_refused_with_exit_2(tmp_path):
    (tmp_path / "case.toml").write_text(tiny_case().to_toml())
    proc = subprocess.run([str(ROOT / ".venv" / "bin" / "tomatodem"), "shear", "--solver", "liggghts", "--case",
                           "case.toml", "--store", "store", "--vtk", "vtk"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2 and "output.frames" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "vtk").exists() and not (tmp_path / "store").exists()


def _raw_frame(folder: Path, step: int) -> np.ndarray:
    """A frame file as the solver wrote it, rows sorted by id (read without tomatodem.frames)."""
    dump = folder / f"frame.{step}.dump"
    if dump.exists():
        lines = dump.read_text().splitlines()
        head = next(i for i, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS"))
        data = np.loadtxt(lines[head + 1:], ndmin=2)
    else:
        data = np.loadtxt(folder / f"frame.{step}.csv", delimiter=",", skiprows=1, ndmin=2)
    return data[np.argsort(data[:, 0])]


def test_cut_pictures_come_from_the_stored_run_and_are_the_same_from_a_copy(series, tmp_path):
    import shutil

    from tomatodem.cut_pictures import cut_pictures

    feats = series["report"]["features"]
    times = [feats["first_peak_time_s"], feats["max_force_time_s"]]
    a = cut_pictures(series["folder"], times, tmp_path / "a.png")
    copy = shutil.copytree(series["folder"], tmp_path / "copied-run")
    b = cut_pictures(copy, times, tmp_path / "b.png")
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    assert a["pictures"] == b["pictures"] and len(a["pictures"]) == 2
    meta = json.loads((series["folder"] / "run.json").read_text())
    steps = np.array(frame_steps(meta["n_steps"], meta["frame_every"]))
    t_of = steps * meta["dt_s"] * meta["blade_velocity_m_s"] / meta["test_speed_m_s"]
    with np.load(series["folder"] / "frames.npz") as setup:
        radii, half = setup["radii"], np.abs(setup["blade"][..., 0]).max()
    log = pd.read_csv(series["folder"] / "breaks.csv")
    pairs = log[["id1", "id2"]].to_numpy() - 1 if "id1" in log else log[["a", "b"]].to_numpy()
    for t, pic in zip(times, a["pictures"]):
        step = int(steps[np.argmin(np.abs(t_of - t))])
        assert pic["step"] == step
        raw = _raw_frame(series["folder"], step)
        assert pic["particles"] == int((np.abs(raw[:, 1]) <= half + radii).sum()) > 0
        # Broken by then, midpoint in the blade's slab (the count can fall as fragments move out).
        mid_x = 0.5 * (raw[pairs[:, 0], 1] + raw[pairs[:, 1], 1])[log["step"].to_numpy() <= step]
        assert pic["broken_bonds"] == int((np.abs(mid_x) <= half).sum())
    assert a["pictures"][1]["broken_bonds"] > 0


BOND_ARRAYS = {"bond", "bond_type", "bond_force_N", "sigma_ratio", "tau_ratio", "separation_ratio", "stress_ratio"}


def _frame_steps(series) -> list[int]:
    meta = json.loads((series["folder"] / "run.json").read_text())
    return frame_steps(meta["n_steps"], meta["frame_every"])


def test_bond_frames_have_one_schema_and_finite_ratios_bounded_by_the_break_rule(series):
    case = load_case(series["tmp"] / "case.toml")
    steps = _frame_steps(series)
    for step in steps:   # what the solver wrote, the same header from both
        header = (series["folder"] / f"bondframe.{step}.csv").read_text().splitlines()[0]
        assert header == "id1,id2,bond_force_N,sigma_ratio,tau_ratio,separation_ratio,stress_ratio"
    intact = _by_part(series["parts"], "bonds")
    loaded = 0
    for step, part in zip(steps, intact):
        a = {k: np.asarray(v) for k, v in part["arrays"].items()}
        if part["lines"] == 0:
            continue
        assert set(a) == BOND_ARRAYS and all(len(v) == part["lines"] for v in a.values())
        for name in BOND_ARRAYS - {"bond", "bond_type"}:
            assert np.isfinite(a[name]).all(), name
        assert (a["stress_ratio"] >= 0).all() and (a["bond_force_N"] >= 0).all() and (a["tau_ratio"] >= 0).all()
        np.testing.assert_array_equal(a["stress_ratio"], np.maximum.reduce([a["sigma_ratio"], a["tau_ratio"],
                                                                           a["separation_ratio"]]))
        if step == 0:   # bonds start unstressed
            assert not a["stress_ratio"].any() and not a["bond_force_N"].any()
        loaded += int((a["stress_ratio"] > 0.5).sum())
        if series["solver"] == "liggghts":
            # The fix tests every bond every step and writes after the step's breaks.
            assert a["stress_ratio"].max() <= 1.0
        elif step % case.fidelity.yade_check_interval == 0:
            # A frame on a step of YADE's pass, after it: no bond left past the stress criterion.
            assert max(a["sigma_ratio"].max(), a["tau_ratio"].max()) <= 1.0
    assert loaded > 0
    # The frame steps fall on YADE's pass, so that the check above runs.
    assert series["solver"] == "liggghts" or steps[1] % case.fidelity.yade_check_interval == 0


def test_the_separation_ratio_is_the_stretch_over_the_rules_allowance_from_the_frames_positions(series):
    """Recomputed from the particle frames alone: d from the frame, d_0 from frame 0."""
    case = load_case(series["tmp"] / "case.toml")
    assert case.bonds.break_on_separation
    specimen = PackingCache(series["tmp"] / "store").specimen(case)
    bonds, radii = np.asarray(specimen.bonds, np.int64), specimen.radii
    steps = _frame_steps(series)
    first = _raw_frame(series["folder"], steps[0])[:, 1:4]
    rest = np.linalg.norm(first[bonds[:, 1]] - first[bonds[:, 0]], axis=1)
    limit = case.bonds.contact_radius_factor * (radii[bonds[:, 0]] + radii[bonds[:, 1]])
    checked = 0
    for step, part in zip(steps, _by_part(series["parts"], "bonds")):
        if not part["lines"]:
            continue
        k = np.asarray(part["arrays"]["bond"])
        pos = _raw_frame(series["folder"], step)[:, 1:4]
        d = np.linalg.norm(pos[bonds[k, 1]] - pos[bonds[k, 0]], axis=1)
        np.testing.assert_allclose(part["arrays"]["separation_ratio"], (d - rest[k]) / (limit[k] - rest[k]),
                                   rtol=1e-6, atol=1e-6)
        checked += len(k)
    assert checked > len(bonds)


def test_particles_carry_the_largest_ratio_and_the_force_sum_of_their_intact_bonds(series):
    case = load_case(series["tmp"] / "case.toml")
    bonds = np.asarray(PackingCache(series["tmp"] / "store").specimen(case).bonds, np.int64)
    nonzero = 0
    for particles, intact in zip(_by_part(series["parts"], "particles"), _by_part(series["parts"], "bonds")):
        n = particles["points"]
        largest, total = [0.0] * n, [0.0] * n
        b = intact["arrays"]
        for k, ratio, force in zip(b.get("bond", []), b.get("stress_ratio", []), b.get("bond_force_N", [])):
            for end in bonds[k]:
                largest[end] = max(largest[end], ratio)
                total[end] += force
        assert particles["arrays"]["max_stress_ratio"] == largest
        np.testing.assert_allclose(particles["arrays"]["bond_force_sum_N"], total, rtol=1e-12, atol=0.0)
        nonzero += sum(1 for v in largest if v > 0)
    assert nonzero > 0


def test_bonds_that_break_before_the_next_frame_were_the_more_loaded(series):
    """Between two frames (the first excepted: every bond starts at 0), the bonds that break had
    the higher mean stress ratio in the earlier frame than those that survive the interval."""
    case = load_case(series["tmp"] / "case.toml")
    bonds = np.asarray(PackingCache(series["tmp"] / "store").specimen(case).bonds, np.int64)
    index = {(int(a), int(b)): k for k, (a, b) in enumerate(bonds)}
    log = pd.read_csv(series["folder"] / "breaks.csv")
    pairs = log[["id1", "id2"]].to_numpy() - 1 if "id1" in log else log[["a", "b"]].to_numpy()
    broke = {index[(min(a, b), max(a, b))]: int(s) for (a, b), s in zip(pairs, log["step"])}
    steps = _frame_steps(series)
    intact = _by_part(series["parts"], "bonds")
    compared = []
    for f in range(1, len(steps) - 1):
        ratio = dict(zip(intact[f]["arrays"].get("bond", []), intact[f]["arrays"].get("stress_ratio", [])))
        breaking = [r for k, r in ratio.items() if steps[f] < broke.get(k, -1) <= steps[f + 1]]
        surviving = [r for k, r in ratio.items() if not steps[f] < broke.get(k, -1) <= steps[f + 1]]
        if len(breaking) >= 10 and len(surviving) >= 10:
            compared.append((np.mean(breaking), np.mean(surviving)))
    assert len(compared) >= 2
    for breaking, surviving in compared:
        assert breaking > surviving


def test_a_bending_run_writes_the_same_series_with_the_nose_and_supports_as_its_tools(tmp_path):
    beam = load_case(ROOT / "reference" / "measured" / "tiny-bending-beam.toml").with_values({"bending.stroke_m": 0.15e-3})
    (tmp_path / "case.toml").write_text(beam.to_toml())
    report, parts, folder = _run_with_series(tmp_path, "bend", "liggghts", 3)
    meta = json.loads((folder / "run.json").read_text())
    steps = frame_steps(meta["n_steps"], meta["frame_every"])
    particles = _by_part(parts, "particles")
    assert len(particles) == len(steps) >= 3
    assert all(p["points"] == report["particles"] for p in particles)
    nose, supports = _by_part(parts, "blade"), _by_part(parts, "anvil")
    # The nose moves down by its travel; the supports stay.
    drop = nose[0]["first_point"][2] - nose[-1]["first_point"][2]
    assert drop == pytest.approx(steps[-1] * meta["dt_s"] * meta["blade_velocity_m_s"], rel=1e-9)
    assert supports[0]["first_point"] == supports[-1]["first_point"] and supports[0]["polys"] > 0


def test_vtk_without_frames_is_refused_naming_the_field(tmp_path):
    beam = load_case(ROOT / "reference" / "measured" / "tiny-bending-beam.toml")
    (tmp_path / "beam.toml").write_text(beam.to_toml())
    proc = subprocess.run([str(ROOT / ".venv" / "bin" / "tomatodem"), "bend", "--solver", "liggghts", "--case", "beam.toml",
                           "--store", "store", "--vtk", "vtk", "--no-progress"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "output.frames" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "vtk").exists() and not (tmp_path / "store").exists()
