"""Bad case files are refused by the real command: exit code 2, a message naming the field
and what is allowed, and nothing written."""

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from tomatodem.case import BUILTIN_DIR, Case, dump_toml, load_case
from tomatodem.case.factors import FACTORS, case_at, to_coded, to_natural
from tomatodem.errors import CaseError

TOMATODEM = Path(sys.executable).with_name("tomatodem")
BASE = tomllib.loads((BUILTIN_DIR / "paper-enhanced.toml").read_text())


def mutate(path, value):
    """The enhanced case with ``path`` set to ``value`` (or deleted when value is DELETE)."""
    doc = tomllib.loads((BUILTIN_DIR / "paper-enhanced.toml").read_text())
    node = doc
    *parents, last = path.split(".")
    for part in parents:
        node = node[part]
    if value is DELETE:
        del node[last]
    else:
        node[last] = value
    return doc


DELETE = object()

# (id, dotted path, value, field the message must name, words the message must contain)
BAD = [
    ("missing-field", "bonds.xylem_xylem.kn_N_m3", DELETE, "bonds.xylem_xylem.kn_N_m3", "missing"),
    ("missing-section", "blade", DELETE, "blade", "missing"),
    ("wrong-type-table", "stem", 3.0, "stem", "table"),
    ("string-for-number", "stem.diameter_m", "7.5e-3", "stem.diameter_m", "a number in"),
    ("bool-for-number", "material.density_kg_m3", True, "material.density_kg_m3", "a number in"),
    ("nan", "bonds.xylem_xylem.ks_N_m3", float("nan"), "bonds.xylem_xylem.ks_N_m3", "not finite"),
    ("inf", "test.speed_m_s", float("inf"), "test.speed_m_s", "not finite"),
    ("negative-stiffness", "bonds.pith_pith.kn_N_m3", -3.4e7, "bonds.pith_pith.kn_N_m3", "(0, 1e+16]"),
    ("zero-stiffness", "bonds.pith_xylem.ks_N_m3", 0.0, "bonds.pith_xylem.ks_N_m3", "(0, 1e+16]"),
    ("zero-strength", "bonds.epidermis_epidermis.tau_max_Pa", 0.0, "bonds.epidermis_epidermis.tau_max_Pa", "(0, 1e+13]"),
    ("poisson-out-of-range", "material.poisson_ratio", 0.5, "material.poisson_ratio", "[0, 0.5)"),
    ("particle-larger-than-layer", "layers.xylem.particle_diameter_m", 0.8e-3, "layers.xylem.particle_diameter_m", "layer thickness"),
    ("unordered-layer-radii", "layers.xylem.outer_radius_m", 2.0e-3, "layers.xylem.outer_radius_m", "ordered outwards"),
    ("outer-layer-not-at-surface", "layers.epidermis.outer_radius_m", 3.9e-3, "layers.epidermis.outer_radius_m", "stem radius"),
    ("unknown-layer", "layers.cambium", {"outer_radius_m": 3e-3, "particle_diameter_m": 1e-4}, "layers.cambium", "unknown layer"),
    ("unknown-model", "stem.model", "hollow", "stem.model", "one of 'enhanced', 'traditional'"),
    ("unknown-criterion", "bonds.criterion", "energy", "bonds.criterion", "one of 'stress', 'force'"),
    ("unknown-field", "bonds.xylem_xylem.kn", 2e8, "bonds.xylem_xylem.kn", "unknown field"),
    ("unknown-section", "solver", {"name": "liggghts"}, "solver", "unknown section"),
    ("unknown-bond-type", "bonds.pith_epidermis", {"kn_N_m3": 1.0}, "bonds.pith_epidermis", "unknown bond type"),
    ("unknown-rolling-model", "contact.rolling_model", "epsd", "contact.rolling_model", "one of 'epsd2', 'cdt'"),
    ("unknown-contact-law", "contact.law", "hooke", "contact.law", "one of 'hertz_mindlin', 'linear'"),
    ("newline-in-contact-law", "contact.law", "linear\nshell touch pwned", "contact.law", "one of"),
    # The paper's restitution 0.41: the linear law has no dashpot in either solver.
    ("linear-law-with-damping", "contact.law", "linear", "contact.stem_stem.restitution", "expected 1 with contact.law = 'linear'"),
    ("newline-in-choice", "bonds.criterion", "stress\nshell rm -rf /", "bonds.criterion", "one of"),
    ("deck-command-in-name", "meta.name", "x\nshell touch pwned", "meta.name", "text matching"),
    ("python-in-description", "meta.description", "x\n__import__('os').system('id')", "meta.description", "single-line"),
    ("stem-shorter-than-particle", "stem.length_m", 0.5e-3, "stem.length_m", "largest particle"),
    ("segment-longer-than-stem", "fidelity.segment_length_m", 60e-3, "fidelity.segment_length_m", "at most stem.length_m"),
    ("seed-not-integer", "meta.seed", 1.5, "meta.seed", "an integer"),
    ("contact-factor-below-one", "bonds.contact_radius_factor", 0.9, "bonds.contact_radius_factor", "[1, 2]"),
    ("edge-radius-too-large", "blade.edge_radius_m", 0.8e-3, "blade.edge_radius_m", "half the blade thickness"),
    ("edge-radius-too-fine", "blade.edge_radius_m", 2e-5, "blade.edge_radius_m", "0 (sharp) or at least 5e-05 m"),
    ("unknown-effect", "effects.magic", {"size": 1.0}, "effects.magic", "unknown effect"),
    ("speedup-below-one", "fidelity.speedup", 0.5, "fidelity.speedup", "[1, 100000]"),
    ("yade-check-interval-zero", "fidelity.yade_check_interval", 0, "fidelity.yade_check_interval", "[1, 1000] steps"),
    ("yade-check-interval-fraction", "fidelity.yade_check_interval", 2.5, "fidelity.yade_check_interval", "an integer"),
]


@pytest.mark.parametrize("key,path,value,field,words", BAD, ids=[b[0] for b in BAD])
def test_bad_case_refused_by_cli(tmp_path, key, path, value, field, words):
    bad = tmp_path / "bad.toml"
    bad.write_text(dump_toml(mutate(path, value)))
    before = sorted(p.name for p in tmp_path.iterdir())
    proc = subprocess.run([str(TOMATODEM), "case", "validate", str(bad)], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith(f"error: {field}:"), proc.stderr
    assert words in proc.stderr, proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_builtin_cases_validate_and_round_trip():
    for name in ("paper-enhanced", "paper-traditional"):
        case = load_case(name)
        again = Case(tomllib.loads(case.to_toml()))
        assert again.digest == case.digest


def test_traditional_has_one_layer_and_one_bond_type():
    case = load_case("paper-traditional")
    assert case.layer_names == ("uniform",)
    assert case.bond_type_names == ("uniform_uniform",)


def test_factor_codes_map_to_table1():
    case = load_case("paper-enhanced")
    assert FACTORS["x3"].field == "bonds.xylem_xylem.kn_N_m3" and case.get(FACTORS["x3"].field) == 2e8
    assert FACTORS["x8"].field == "bonds.xylem_xylem.ks_N_m3" and case.get(FACTORS["x8"].field) == 1.3e8
    assert FACTORS["x13"].field == "bonds.xylem_xylem.sigma_max_Pa"
    assert FACTORS["x20"].field == "bonds.epidermis_epidermis.tau_max_Pa"
    assert case.get(FACTORS["x21"].field) == 3.25e-4


def test_coded_natural_round_trip():
    assert to_natural(2e8, 1.0) == pytest.approx(2.4e8)
    assert to_natural(2e8, -1.0) == pytest.approx(1.6e8)
    assert to_coded(2e8, to_natural(2e8, 0.37)) == pytest.approx(0.37)
    high = case_at(load_case("paper-enhanced"), {"x3": 1.0, "x21": -1.0})
    assert high.bonds.xylem_xylem.kn_N_m3 == pytest.approx(2.4e8)
    assert high.bonds.radius_m == pytest.approx(2.6e-4)


def test_with_values_refuses_unknown_paths_and_bad_values():
    case = load_case("paper-enhanced")
    with pytest.raises(ValueError, match="bonds.xylem_xylem.kn"):
        case.with_values({"bonds.xylem_xylem.kn": 1.0})
    with pytest.raises(ValueError, match="bonds.xylem_xylem.kn_N_m3"):
        case.with_values({"bonds.xylem_xylem.kn_N_m3": -1.0})


def test_the_linear_law_refuses_rolling_friction_it_would_not_apply():
    undamped = {"contact.law": "linear", "contact.stem_stem.restitution": 1.0, "contact.stem_steel.restitution": 1.0}
    with pytest.raises(ValueError, match="contact.stem_stem.rolling_friction: expected 0 with contact.law = 'linear'"):
        load_case("paper-enhanced").with_values(undamped)
    case = load_case("paper-enhanced").with_values({**undamped, "contact.stem_stem.rolling_friction": 0.0,
                                                    "contact.stem_steel.rolling_friction": 0.0})
    assert case.contact.law == "linear"


def test_a_fillet_too_short_an_arc_for_liggghts_is_refused_with_the_least_radius():
    # A 175 degree edge turns by 5 degrees: at 50 um the arc is 4.4 um, under the 10 um LIGGGHTS needs.
    with pytest.raises(CaseError) as err:
        load_case("paper-enhanced").with_values({"blade.edge_angle_deg": 175.0, "blade.edge_radius_m": 5e-5})
    assert err.value.field == "blade.edge_radius_m"
    assert "at least 0.000115 m for a 175 degree edge" in err.value.message
    load_case("paper-enhanced").with_values({"blade.edge_angle_deg": 175.0, "blade.edge_radius_m": 1.2e-4})
