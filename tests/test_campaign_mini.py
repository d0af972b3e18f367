"""A miniature calibration campaign end to end on the real LIGGGHTS: a 2 mm stem segment,
re-centring, four factors in an 8-run screen, a 3-point path, a 3^2 or Box-Behnken surface,
validation on two packings and the report."""

import json

import numpy as np
import pandas as pd
import pytest

from tomatodem.campaign.run import Campaign, CampaignConfig
from tomatodem.case import load_case
from tomatodem.case.factors import factor

pytestmark = pytest.mark.solver


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    root = tmp_path_factory.mktemp("campaign")
    cfg = CampaignConfig(factors=["x3", "x8", "x13", "x21"], screen_runs=8, ascent_points=3, centre_points=2,
                         threshold=0.2, max_factors=2, jobs=2, recentre_runs=3, validation_seeds=2,
                         overrides={"fidelity.segment_length_m": 2e-3, "fidelity.speedup": 2000.0})
    camp = Campaign(cfg, store=root / "store", folder=root / "campaign", progress=False)
    return camp, camp.run()


def test_every_step_lands_as_csv(campaign):
    camp, summary = campaign
    for name in ("recentre.csv", "centre.toml", "confirmation.csv", "optimised.toml", "validation_seeds.csv", "screen.csv", "screen_anova.csv", "ascent.csv", "surface.csv", "surface_anova.csv",
                 "validation.csv", "campaign.json", "report.md", "screen_half_normal.png",
                 "validation_curves.png"):
        assert (camp.folder / name).is_file(), name
    screen = pd.read_csv(camp.folder / "screen.csv")
    assert len(screen) == 8 and screen["F_N"].notna().all() and (screen["F_N"] > 0).all()
    assert len(pd.read_csv(camp.folder / "ascent.csv")) == 3


def test_carried_factors_are_the_smallest_p_values(campaign):
    camp, summary = campaign
    anova = pd.read_csv(camp.folder / "screen_anova.csv").sort_values("p")
    significant = anova.loc[anova["p"] < camp.config.threshold, "term"].tolist()
    # The significant ones in order of p, or when there are none the smallest p-values; at most max_factors.
    expected = (significant or anova["term"].tolist())[: camp.config.max_factors]
    assert summary["screen"]["carried"] == expected and len(expected) >= 1


def test_optimum_lies_in_the_surface_region_and_the_report_names_it(campaign):
    camp, summary = campaign
    for name, value in summary["surface"]["optimum"].items():
        lo, hi = summary["surface"]["bounds"][name]
        assert lo - 1e-12 <= value <= hi + 1e-12
    report = (camp.folder / "report.md").read_text()
    assert "## 5. Validation" in report and summary["surface"]["equation"].split("=")[1].strip()[:8] in report


def test_validation_compares_three_models_with_the_measured_peaks(campaign):
    camp, summary = campaign
    table = pd.read_csv(camp.folder / "validation.csv")
    assert list(table["model"]) == ["optimised", "pre_optimised", "traditional", "table1"]
    assert table["second_force_N"].gt(0).all()
    stored = json.loads((camp.folder / "campaign.json").read_text())
    assert stored["validation"]["measured"]["second_force_N"] == 28.9


def test_a_second_run_is_served_from_the_store(campaign):
    camp, first = campaign
    again = Campaign(camp.config, store=camp.store, folder=camp.folder, progress=False)
    second = again.run()
    assert first["ran"] > 0 and second["ran"] == 0
    assert second["runs"] == first["runs"]
    assert second["surface"]["optimum"] == first["surface"]["optimum"]


def test_recentring_moves_the_centre_towards_the_target_and_the_screen_runs_there(campaign):
    camp, summary = campaign
    rec = pd.read_csv(camp.folder / "recentre.csv")
    assert rec["stiffness_scale"].iloc[0] == 1.0 and len(rec) <= 3
    # Every run at a new multiplier, and the centre the one closest to the target. (Whether the search
    # gets closer than Table 1's values is the stem's physics: on this 2 mm toy at Table 1 the force is
    # the contacts' pinch, and it falls from 14.0 to 9.6 N at x2.06.)
    assert rec["stiffness_scale"].is_unique
    errors = np.abs(np.log(rec["F_N"] / camp.config.target_N))
    scale = summary["recentre"]["scale"]
    assert scale == rec["stiffness_scale"].iloc[int(errors.idxmin())]
    published = load_case("paper-enhanced")
    for name in published.bond_type_names:
        assert camp.centre.bonds[name].kn_N_m3 == pytest.approx(scale * published.bonds[name].kn_N_m3)
    assert load_case(camp.folder / "centre.toml").digest == camp.centre.digest
    seeds = pd.read_csv(camp.folder / "validation_seeds.csv")
    assert seeds["packing_seed"].tolist() == [1, 2] and seeds["F_N"].gt(0).all()
    assert "## 0. Re-centring" in (camp.folder / "report.md").read_text()


def test_confirmation_starts_at_the_surface_optimum_and_validation_uses_its_choice(campaign):
    camp, summary = campaign
    conf = pd.read_csv(camp.folder / "confirmation.csv")
    factors = summary["surface"]["factors"]
    assert conf.loc[0, factors].tolist() == pytest.approx(summary["surface"]["optimum_coded"])
    assert 1 <= len(conf) <= camp.config.confirmation_steps + 1
    chosen = conf.iloc[summary["confirmation"]["chosen"]]
    assert summary["validation"]["optimised_force_N"] == pytest.approx(chosen["F_N"])
    optimised = load_case(camp.folder / "optimised.toml")
    for n, v in summary["confirmation"]["optimum"].items():
        assert optimised.get(factor(n.lower()).field) == pytest.approx(v)
