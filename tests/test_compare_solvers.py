"""`tomatodem compare --mode matched` on a small stem: both real solvers, one specimen.

One command run (module fixture) serves every test. The comparison target is the *cut peak*
(docs/compare.md): the largest force while the blade cuts, before its edge pinches the last particles
against the anvil, which is stochastic.

The stem is the paper's, made brittle so that the cut peak is one clear peak: matched mode breaks
bonds by their force limits only, and at Table 1's values those need 0.1-0.5 m of stretch. With
strengths x 1e-2 alone the bonds (11-66 N/m each) are 20-100 times softer than the Hertz contact of two
touching particles, the specimen compacts like a granular bed and the force rises or wanders without
a peak (measured at strengths x 3e-4 to x 1e-2); with the stiffnesses x 100 as well the bond network
carries the load and breaks at a stretch of ~20 um: one peak near 1 mm of travel, then a drop. The
stroke ends at 3 mm, past the drop, to save steps.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tomatodem import compare as cmp
from tomatodem.case import dump_toml, load_case

pytestmark = pytest.mark.solver

TOMATODEM = Path(sys.executable).with_name("tomatodem")
PAPER = load_case("paper-enhanced")
BRITTLE = {f"bonds.{t}.{name}": PAPER.get(f"bonds.{t}.{name}") * scale
           for t in PAPER.bond_type_names
           for name, scale in (("kn_N_m3", 1e2), ("ks_N_m3", 1e2), ("sigma_max_Pa", 1e-2), ("tau_max_Pa", 1e-2))}
SMALL = PAPER.with_values({"fidelity.segment_length_m": 3e-3, "fidelity.speedup": 1000.0, "test.stroke_m": 3e-3,
                           **BRITTLE})
TOLERANCE_PCT = 5.0


def case_file(folder: Path, case) -> Path:
    doc = case.to_dict()
    for layer in doc["layers"].values():
        layer.pop("inner_radius_m")   # derived; a case file must not carry it
    path = folder / "small.toml"
    path.write_text(dump_toml(doc))
    return path


@pytest.fixture(scope="module")
def matched(tmp_path_factory):
    folder = tmp_path_factory.mktemp("compare")
    out = folder / "report"
    proc = subprocess.run([str(TOMATODEM), "compare", "--case", str(case_file(folder, SMALL)), "--mode", "matched",
                           "--store", str(folder / "store"), "--out", str(out), "--jobs", "1", "--json", "--no-progress"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout), out


def relative(result, feature):
    (row,) = [d for d in result["differences"] if d["feature"] == feature]
    return row["relative_pct"]


def test_matched_peak_force_and_displacement_agree_within_5_percent(matched):
    # Measured (seeds 1, 2, 3; docs/compare.md): YADE - LIGGGHTS cut-peak force +0.39, -3.95, -2.76 % and
    # displacement 0.0, -4.55, -2.88 %, once matched mode also gave LIGGGHTS's bonds YADE's contact point (the
    # middle of the overlap or gap) and YADE's shear breaks LIGGGHTS's breaking step (no bond force). Before the
    # contact point: -7.59/-1.93/+0.32 % and -5.18/-5.62/-1.26 %; before the breaking step as well:
    # -5.36/+2.83/+2.43 % and -0.4/-1.1/+1.3 %.
    result, _ = matched
    assert abs(relative(result, "cut_peak_force_N")) <= TOLERANCE_PCT
    assert abs(relative(result, "cut_peak_displacement_m")) <= TOLERANCE_PCT


def test_both_solvers_integrate_the_same_bonds_and_break_them_by_force_limits_only(matched):
    result, _ = matched
    breaks = result["breaks"]
    for solver in cmp.SOLVERS:
        # The event log and the bonds_intact history agree (the history samples the last step), and
        # only the force limits break bonds (matched mode turns separation breakage off).
        assert breaks[solver]["logged"] == breaks[solver]["from_bonds_intact"] > 0
        assert set(breaks[solver]["by_criterion"]) <= {"sigma", "tau", "sigma+tau"}
    # Measured: 1,790 against 1,523 broken of 4,613 (seed 1: -14.9 %); 2,124/2,195 and 1,827/1,675 (seeds 2, 3).
    a, b = (breaks[s]["logged"] for s in cmp.SOLVERS)
    assert abs(b - a) <= 0.15 * a


def test_the_report_names_every_override_and_holds_no_machine_path(matched):
    result, out = matched
    assert [o["field"] for o in result["overrides"]] == [f for f, _, _ in cmp.MATCHED]
    report = (out / "report.md").read_text()
    for field, _, _ in cmp.MATCHED:
        assert f"`{field}`" in report
    assert str(out) not in report and "/tmp" not in report
    for name in ("features.csv", "bonds_broken.csv", "force.png", "bonds.png",
                 *(f"{s}-history.csv" for s in cmp.SOLVERS)):
        assert (out / name).stat().st_size > 0 and f"{name}" in report
    cost = result["cost"]
    assert all(cost[s]["cpu_us_per_particle_step"] > 0 for s in cmp.SOLVERS)
    assert cost["liggghts"]["particle_steps"] == cost["yade"]["particle_steps"]


@pytest.mark.parametrize("args,field", [
    (["--case", "no-such-case"], "case"),
    (["--case", "paper-enhanced", "--mode", "exact"], "--mode"),
])
def test_bad_input_exits_2_naming_the_field(tmp_path, args, field):
    proc = subprocess.run([str(TOMATODEM), "compare", *args, "--store", str(tmp_path / "store"),
                           "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert proc.returncode == 2 and field in proc.stderr
    assert not (tmp_path / "out").exists()
