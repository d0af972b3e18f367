"""``tomatodem specimen``: reports, files, and refusals of bad geometry (exit 2, field named, nothing written)."""

import json

import pytest
from click.testing import CliRunner

from tomatodem.case import dump_toml, load_case
from tomatodem.cli import cli
from tomatodem.specimen import Specimen


def run(*args):
    return CliRunner().invoke(cli, ["specimen", *args])


def test_build_reports_counts_fractions_overlap_and_time_and_writes_the_files(tmp_path):
    out, vtk = tmp_path / "s.npz", tmp_path / "vtk"
    result = run("build", "--case", "paper-traditional", "--out", str(out), "--vtk", str(vtk), "--json")
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    saved = Specimen.load(out)
    assert report["digest"] == saved.digest()
    assert report["particles"] == saved.counts()["particles"]
    assert report["bonds"] == saved.counts()["bonds"]
    assert report["particles_total"] == len(saved.radii) and report["bonds_total"] == len(saved.bonds)
    assert report["solid_fraction"]["uniform"] == pytest.approx(saved.solid_fractions()["uniform"])
    assert report["largest_overlap_relative"] == pytest.approx(saved.largest_overlap()[1])
    assert 0 < report["largest_overlap_relative"] <= 0.02
    assert report["largest_overlap_m"] == pytest.approx(report["largest_overlap_relative"] * 0.375e-3)
    assert report["build_time_s"] > 0
    assert report["length_m"] == load_case("paper-traditional").fidelity.segment_length_m
    assert sorted(p.name for p in vtk.iterdir()) == ["bonds.vtk", "particles.vtk"]


def test_build_text_report_names_every_layer_and_bond_type():
    result = run("build", "--case", "paper-enhanced")
    assert result.exit_code == 0, result.output
    for word in ("pith", "xylem", "epidermis", "pith_xylem", "xylem_epidermis", "solid fraction",
                 "largest overlap", "build time"):
        assert word in result.stdout


def test_full_length_builds_the_whole_stem():
    result = run("build", "--case", "paper-traditional", "--full-length", "--json")
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["length_m"] == 50e-3
    assert report["solid_fraction"]["uniform"] >= 0.55


def test_show_reports_a_saved_file(tmp_path):
    out = tmp_path / "s.npz"
    assert run("build", "--case", "paper-traditional", "--out", str(out)).exit_code == 0
    result = run("show", str(out), "--json")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["digest"] == Specimen.load(out).digest()


def _case_file(tmp_path, changes):
    doc = load_case("paper-enhanced").to_dict()
    for layer in doc["layers"].values():
        layer.pop("inner_radius_m")  # derived by the validator, not part of the file
    for field, value in changes.items():
        node = doc
        *parents, last = field.split(".")
        for part in parents:
            node = node[part]
        node[last] = value
    path = tmp_path / "bad.toml"
    path.write_text(dump_toml(doc))
    return path


@pytest.mark.parametrize("changes, field", [
    # a layer thinner than its particle
    ({"layers.xylem.outer_radius_m": 2.2e-3}, "layers.xylem.particle_diameter_m"),
    # radii out of order
    ({"layers.pith.outer_radius_m": 3.0e-3}, "layers.xylem.outer_radius_m"),
    # the stem shorter than a particle
    ({"stem.length_m": 0.8e-3, "fidelity.segment_length_m": 0.8e-3}, "stem.length_m"),
    # a contact radius reaching across a layer
    ({"layers.pith.outer_radius_m": 2.3e-3, "bonds.contact_radius_factor": 1.7}, "bonds.contact_radius_factor"),
])
def test_bad_geometry_exits_2_naming_the_field_and_writes_nothing(tmp_path, changes, field):
    out, vtk = tmp_path / "s.npz", tmp_path / "vtk"
    result = run("build", "--case", str(_case_file(tmp_path, changes)), "--out", str(out), "--vtk", str(vtk))
    assert result.exit_code == 2
    assert f"error: {field}:" in result.stderr
    assert "expected" in result.stderr
    assert not out.exists() and not vtk.exists()


def test_an_out_file_without_npz_is_refused_before_building(tmp_path):
    result = run("build", "--case", "paper-enhanced", "--out", str(tmp_path / "s.dat"))
    assert result.exit_code == 2
    assert "--out" in result.stderr
    assert not any(tmp_path.iterdir())


def test_show_of_a_missing_file_exits_2(tmp_path):
    result = run("show", str(tmp_path / "absent.npz"))
    assert result.exit_code == 2
    assert "no such file" in result.stderr
