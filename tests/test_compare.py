"""The comparison's arithmetic and the matched mode's reach into both decks (no solver runs)."""

import math
import re

import numpy as np
import pandas as pd
import pytest

from tomatodem import compare as cmp
from tomatodem.case import load_case
from tomatodem.errors import CaseError
from tomatodem.contact_law import pair_stiffness
from tomatodem.solvers import backend
from tomatodem.specimen import build_specimen


def curve(scale=1.0, centre=4e-3, speed=2e-3):
    x = np.linspace(0, 8e-3, 4001)
    f = scale * 20 * np.exp(-0.5 * ((x - centre) / 1e-3) ** 2)
    return pd.DataFrame({"time_s": x / speed, "displacement_m": x, "force_N": f,
                         "bonds_intact": np.linspace(100, 40, x.size).astype(int)})


def test_feature_differences_are_other_minus_reference_relative_to_reference():
    rows = cmp.feature_differences({"max_force_N": 10.0, "work_J": 0.0}, {"max_force_N": 9.0, "work_J": 1.0},
                                   names=("max_force_N", "work_J"))
    assert rows[0]["difference"] == pytest.approx(-1.0) and rows[0]["relative_pct"] == pytest.approx(-10.0)
    assert rows[0]["unit"] == "N" and rows[0]["liggghts"] == 10.0 and rows[0]["yade"] == 9.0
    assert math.isnan(rows[1]["relative_pct"])  # no relative difference from a zero reference


def test_curve_rmse_is_zero_for_one_curve_and_scales_with_the_difference():
    assert cmp.curve_rmse(curve(), curve())["rmse_N"] == pytest.approx(0.0, abs=1e-12)
    r = cmp.curve_rmse(curve(), curve(1.1))
    x = np.linspace(0, 8e-3, 2000)
    expected = 0.1 * 20 * np.sqrt(np.mean(np.exp(-((x - 4e-3) / 1e-3) ** 2)))
    assert r["rmse_N"] == pytest.approx(expected, rel=2e-3)
    assert r["rmse_pct_of_reference_peak"] == pytest.approx(100 * expected / 20, rel=2e-3)


def test_the_cut_peak_ignores_a_pinch_spike_after_the_cut_phase():
    t = curve(centre=3e-3)
    late = t["displacement_m"] > 7.2e-3
    t.loc[late, "force_N"] += 500.0 * np.exp(-((t.loc[late, "displacement_m"] - 7.5e-3) / 1e-4) ** 2)
    peak = cmp.cut_peak(t, end_m=6.7e-3)
    assert peak["cut_peak_force_N"] == pytest.approx(20.0, rel=1e-3)
    assert peak["cut_peak_displacement_m"] == pytest.approx(3e-3, abs=1e-5)
    assert peak["cut_peak_time_s"] == pytest.approx(1.5, abs=1e-2)


def test_cut_phase_ends_one_largest_particle_above_the_anvil():
    case = load_case("paper-enhanced")
    assert cmp.cut_phase_end_m(case) == pytest.approx(0.2e-3 + 7.5e-3 - 1.0e-3)


def test_breaks_over_time_counts_per_type_on_the_physical_time_axis():
    meta = {"dt_s": 1e-6, "blade_velocity_m_s": 0.5, "test_speed_m_s": 2e-3}   # 1 step = 0.25 ms of test time
    events = pd.DataFrame({"step": [4, 8, 8, 40], "type": [0, 1, 1, 0], "criterion": ["separation"] * 4})
    table = cmp.breaks_over_time(events, meta, ("a", "b"), [0.0, 1e-3, 2e-3, 1e-2])
    assert table["a"].tolist() == [0, 1, 1, 2]
    assert table["b"].tolist() == [0, 0, 2, 2]
    assert table["total"].tolist() == [0, 1, 3, 4]


def test_cost_is_seconds_per_particle_step():
    c = cmp.cost({"wall_s": 20.0, "cpu_s": 10.0}, {"particles": 1000, "n_steps": 10000})
    assert c["wall_us_per_particle_step"] == pytest.approx(2.0) and c["cpu_us_per_particle_step"] == pytest.approx(1.0)


def test_break_events_of_both_solvers_share_one_type_index(tmp_path):
    (tmp_path / "l").mkdir()
    (tmp_path / "l" / "breaks.csv").write_text("step,time_s,type,id1,id2,x_m,y_m,z_m,criterion,sigma_Pa,tau_Pa\n"
                                               "17,1e-5,3,9,10,0,0,0,separation,1,1\n")
    (tmp_path / "y").mkdir()
    (tmp_path / "y" / "breaks.csv").write_text("step,bond,a,b,criterion\n1300,1,8,9,separation\n")
    np.save(tmp_path / "y" / "bonds.npy", np.array([(0,), (2,)], dtype=[("bond_type", "<i8")]))
    assert backend("liggghts")[0].break_events(tmp_path / "l")["type"].tolist() == [2]
    assert backend("yade")[0].break_events(tmp_path / "y")["type"].tolist() == [2]


def test_modes_and_a_bad_mode():
    case = load_case("paper-enhanced")
    assert cmp.mode_case(case, "native") == (case, [])
    with pytest.raises(CaseError, match="mode"):
        cmp.mode_case(case, "exact")


def mode_decks(folder, mode, table):
    """The paper case in ``mode`` on a 2 mm stem, both decks written; checks the overrides took."""
    matched, overrides = cmp.mode_case(load_case("paper-enhanced"), mode)
    assert [f for f, _, _ in overrides] == [f for f, _, _ in table]
    for field, value, _ in overrides:
        assert matched.get(field) == value
    specimen = build_specimen(matched, 2e-3)
    decks = {}
    for solver, name in (("liggghts", "deck.lmp"), ("yade", "script.py")):
        template, _ = backend(solver)
        template.write(matched, specimen, folder / solver)   # YADE refuses what it cannot run
        decks[solver] = (folder / solver / name).read_text()
    return matched, specimen, decks


def test_the_matched_overrides_reach_both_decks(tmp_path):
    _, _, decks = mode_decks(tmp_path, "matched", cmp.MATCHED)
    lmp = decks["liggghts"]
    rolling = re.search(r"coefficientRollingFriction peratomtypepair 4 (.*)", lmp).group(1).split()
    restitution = re.search(r"coefficientRestitution peratomtypepair 4 (.*)", lmp).group(1).split()
    assert {float(v) for v in rolling} == {cmp.ROLLING_OFF} and {float(v) for v in restitution} == {1.0}
    assert "criterion force" in lmp and "damping 0" in lmp and " point middle " in lmp
    py = decks["yade"]
    assert float(re.search(r"eta=([-+.e0-9]+)", py).group(1)) == cmp.ROLLING_OFF
    assert "STRESS_CRITERION = bool(0)" in py
    assert "en=MatchMaker(matches=((stem, stem, 1), (stem, steel, 1)))" in py
    # Rolling "off" is not 0: YADE's Mindlin law leaves the rolling spring uncapped at eta = 0.
    assert cmp.ROLLING_OFF > 0


def test_matched_linear_gives_both_decks_the_linear_law(tmp_path):
    matched, specimen, decks = mode_decks(tmp_path, "matched-linear", cmp.MATCHED_LINEAR)
    lmp = decks["liggghts"]
    assert "criterion force" in lmp and "damping 0" in lmp and " point middle " in lmp
    # LIGGGHTS's springs are YADE's rule per type pair, undamped, with no rolling model; the container
    # walls (which YADE lacks) stay Hertz.
    laws = [line for line in lmp.splitlines() if line.startswith(("pair_style", "fix walls"))]
    assert len(laws) == 2 and all("model hooke/stiffness tangential history" in line for line in laws)
    assert "rolling_friction" not in lmp and "coefficientRollingFriction" not in lmp
    kn, kt = pair_stiffness(matched, specimen)
    for key, matrix in (("kn", kn), ("kt", kt)):
        values = re.search(rf"property/global {key} peratomtypepair 4 (.*)", lmp).group(1).split()
        assert np.allclose([float(v) for v in values], matrix.ravel(), rtol=1e-15)
    for key in ("gamman", "gammat"):
        assert set(re.search(rf"property/global {key} peratomtypepair 4 (.*)", lmp).group(1).split()) == {"0"}
    py = decks["yade"]
    assert "STRESS_CRITERION = bool(0)" in py
    assert "contact = Ip2_FrictMat_FrictMat_FrictPhys(" in py and "contact_law = Law2_ScGeom_FrictPhys_CundallStrack()" in py
    assert "MindlinPhys" not in py


def test_linear_stiffness_is_yades_frictphys_rule_on_every_type_pair():
    case, _ = cmp.mode_case(load_case("paper-enhanced"), "matched-linear")
    specimen = build_specimen(case, 2e-3)
    kn, ks = pair_stiffness(case, specimen)
    e = 2.0 * case.material.shear_modulus_Pa * (1.0 + case.material.poisson_ratio)
    e_steel = 2.0 * case.steel.shear_modulus_Pa * (1.0 + case.steel.poisson_ratio)
    r = [case.get(f"layers.{n}.particle_diameter_m") / 2 for n in case.layer_names]
    nu, nu_steel = case.material.poisson_ratio, case.steel.poisson_ratio
    assert kn[0, 1] == pytest.approx(2 * e * r[0] * e * r[1] / (e * r[0] + e * r[1]), rel=1e-14)
    assert ks[0, 1] == pytest.approx(nu * kn[0, 1], rel=1e-14)   # one poisson ratio on both sides
    # On steel YADE's facet stands in as a sphere of 2 r (hertzian=False, the case's default).
    assert not case.fidelity.yade_facet_hertzian
    a, b = e * r[2], e_steel * 2 * r[2]
    assert kn[2, 3] == kn[3, 2] == pytest.approx(2 * a * b / (a + b), rel=1e-14)
    assert ks[2, 3] == pytest.approx(2 * nu * a * nu_steel * b / (nu * a + nu_steel * b), rel=1e-14)
    assert np.all(kn == kn.T) and kn[3, 3] == 0.0


def test_every_difference_names_both_solvers_and_whether_matched_mode_removes_it():
    aspects = [d["aspect"] for d in cmp.MODEL_DIFFERENCES]
    assert len(set(aspects)) == len(aspects)
    for d in cmp.MODEL_DIFFERENCES:
        assert d["liggghts"] and d["yade"] and isinstance(d["matched"], bool)
    assert any(not d["matched"] for d in cmp.MODEL_DIFFERENCES)
