"""Specimen files (.npz) and VTK output, read back independently."""

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tomatodem.case import load_case
from tomatodem.errors import CaseError
from tomatodem.specimen import Specimen, build_specimen
from tomatodem.specimen.io import FORMAT_VERSION, to_arrays
from tomatodem.specimen.vtk import bonds_vtk, particles_vtk, write_vtk


@pytest.fixture(scope="module")
def specimen():
    return build_specimen(load_case("paper-enhanced"), 4e-3)


def test_save_then_load_gives_the_same_specimen_byte_for_byte(specimen, tmp_path):
    path = tmp_path / "s.npz"
    specimen.save(path)
    back = Specimen.load(path)
    assert back.digest() == specimen.digest()
    for name in ("positions", "radii", "layer", "bonds", "bond_type", "bond_kn", "bond_ks", "bond_sigma",
                 "bond_tau", "bond_radius"):
        a, b = getattr(back, name), getattr(specimen, name)
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), name
    assert back.metadata() == specimen.metadata()
    assert back.counts() == specimen.counts()


def test_saving_creates_missing_folders(specimen, tmp_path):
    path = tmp_path / "a" / "b" / "s.npz"
    specimen.save(path)
    assert Specimen.load(path).digest() == specimen.digest()


def test_the_file_holds_the_documented_keys_with_units_and_no_pickles(specimen, tmp_path):
    path = tmp_path / "s.npz"
    specimen.save(path)
    with np.load(path, allow_pickle=False) as data:
        assert int(data["format_version"]) == FORMAT_VERSION
        assert str(data["format"]) == "tomatodem-specimen"
        assert data["positions_m"].shape == (len(specimen.radii), 3)
        assert list(data["layer_names"]) == list(specimen.layer_names)
        np.testing.assert_array_equal(data["bond_kn_N_m3"], specimen.bond_kn)
        assert str(data["digest"]) == specimen.digest()


def _resave(specimen, path, **changes):
    arrays = to_arrays(specimen)
    arrays.update(changes)
    np.savez(path, **arrays)


def test_an_edited_file_is_refused_because_its_digest_no_longer_matches(specimen, tmp_path):
    path = tmp_path / "edited.npz"
    kn = specimen.bond_kn.copy()
    kn[0] *= 2
    _resave(specimen, path, bond_kn_N_m3=kn)
    with pytest.raises(CaseError, match="digest") as err:
        Specimen.load(path)
    assert err.value.field == "specimen"


@pytest.mark.parametrize("changes, message", [
    ({"format_version": np.array(FORMAT_VERSION + 1)}, "format version 2"),
    ({"format": np.array("something-else")}, "not a tomatodem-specimen file"),
    ({"layer": np.zeros(3, dtype=np.int8)}, "layer has shape"),
    ({"bonds": np.zeros((1, 2), dtype=np.int64)}, "bonds has dtype int64"),
])
def test_a_file_of_another_format_version_or_shape_is_refused_by_name(specimen, tmp_path, changes, message):
    path = tmp_path / "bad.npz"
    _resave(specimen, path, **changes)
    with pytest.raises(CaseError, match=message):
        Specimen.load(path)


def test_missing_and_non_npz_files_are_refused(tmp_path):
    with pytest.raises(CaseError, match="no such file"):
        Specimen.load(tmp_path / "absent.npz")
    junk = tmp_path / "junk.npz"
    junk.write_text("not a zip")
    with pytest.raises(CaseError, match="not a readable .npz"):
        Specimen.load(junk)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(b"PK\x03\x04" + b"\0" * 40)  # a zip's magic, then nothing
    with pytest.raises(CaseError, match="not a readable .npz"):
        Specimen.load(truncated)


def test_saving_under_a_name_without_npz_is_refused(specimen, tmp_path):
    with pytest.raises(CaseError) as err:
        specimen.save(tmp_path / "s.dat")
    assert err.value.field == "out"
    assert not (tmp_path / "s.dat").exists()


def _parse_legacy_vtk(text):
    """A minimal reader for the legacy POLYDATA subset: points, cells, FIELD arrays."""
    tokens = text.split("\n")
    assert tokens[0] == "# vtk DataFile Version 3.0" and tokens[2] == "ASCII" and tokens[3] == "DATASET POLYDATA"
    out, k = {"title": tokens[1]}, 4
    while k < len(tokens) and tokens[k]:
        head = tokens[k].split()
        if head[0] == "POINTS":
            n = int(head[1])
            out["points"] = np.array([[float(v) for v in line.split()] for line in tokens[k + 1:k + 1 + n]])
            k += 1 + n
        elif head[0] in ("VERTICES", "LINES"):
            n = int(head[1])
            cells = np.array([[int(v) for v in line.split()] for line in tokens[k + 1:k + 1 + n]])
            assert cells.size == int(head[2])
            out[head[0]] = cells
            k += 1 + n
        elif head[0] in ("POINT_DATA", "CELL_DATA"):
            out[head[0]] = int(head[1])
            k += 1
        elif head[0] == "FIELD":
            k += 1
            for _ in range(int(head[2])):
                name, comps, n, kind = tokens[k].split()
                cast = float if kind == "double" else int
                out[name] = np.array([cast(v) for v in tokens[k + 1:k + 1 + int(n)]])
                k += 1 + int(n)
        else:
            raise AssertionError(f"unexpected line {tokens[k]!r}")
    return out


def test_particle_vtk_has_every_particle_with_exact_coordinates_radius_and_layer(specimen):
    v = _parse_legacy_vtk(particles_vtk(specimen))
    np.testing.assert_array_equal(v["points"], specimen.positions)
    np.testing.assert_array_equal(v["VERTICES"], np.column_stack([np.ones(len(specimen.radii)), np.arange(len(specimen.radii))]))
    assert v["POINT_DATA"] == len(specimen.radii)
    np.testing.assert_array_equal(v["radius_m"], specimen.radii)
    np.testing.assert_array_equal(v["layer"], specimen.layer)
    assert "0=pith 1=xylem 2=epidermis" in v["title"]


def test_bond_vtk_has_one_line_per_bond_with_its_type(specimen):
    v = _parse_legacy_vtk(bonds_vtk(specimen))
    np.testing.assert_array_equal(v["LINES"][:, 1:], specimen.bonds)
    assert np.all(v["LINES"][:, 0] == 2)
    assert v["CELL_DATA"] == len(specimen.bonds)
    np.testing.assert_array_equal(v["bond_type"], specimen.bond_type)
    np.testing.assert_array_equal(v["bond_radius_m"], specimen.bond_radius)
    assert "4=epidermis_epidermis" in v["title"]


DEBIAN_PYTHON = Path("/usr/bin/python3.11")
_READ_WITH_VTK = """
import json, sys, vtk
out = {}
for name in ("particles", "bonds"):
    r = vtk.vtkPolyDataReader(); r.SetFileName(sys.argv[1] + "/" + name + ".vtk"); r.Update(); o = r.GetOutput()
    pd, cd = o.GetPointData(), o.GetCellData()
    out[name] = {"points": o.GetNumberOfPoints(), "verts": o.GetNumberOfVerts(), "lines": o.GetNumberOfLines(),
                 "point_arrays": [pd.GetArrayName(i) for i in range(pd.GetNumberOfArrays())],
                 "cell_arrays": [cd.GetArrayName(i) for i in range(cd.GetNumberOfArrays())],
                 "last_point": o.GetPoint(o.GetNumberOfPoints() - 1)}
print(json.dumps(out))
"""


# Debian's python3-vtk9 (the VTK that ParaView uses) is installed by `make setup`.
def test_the_vtk_library_reads_both_files(specimen, tmp_path):
    paths = write_vtk(specimen, tmp_path / "vtk")
    assert [p.name for p in paths] == ["particles.vtk", "bonds.vtk"]
    got = json.loads(subprocess.run([DEBIAN_PYTHON, "-c", _READ_WITH_VTK, str(tmp_path / "vtk")],
                                    capture_output=True, text=True, check=True).stdout)
    n, m = len(specimen.radii), len(specimen.bonds)
    assert got["particles"]["points"] == n and got["particles"]["verts"] == n
    assert got["particles"]["point_arrays"] == ["radius_m", "layer"]
    assert got["bonds"]["lines"] == m and got["bonds"]["cell_arrays"] == ["bond_type", "bond_radius_m"]
    np.testing.assert_array_equal(got["particles"]["last_point"], specimen.positions[-1])
