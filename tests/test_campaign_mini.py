"""A miniature calibration campaign end to end on the real LIGGGHTS: a 2 mm stem segment,
four factors in an 8-run screen, a 3-point path, a 3^2 or Box-Behnken surface, validation
and the report."""

import json

import pandas as pd
import pytest

from tomatodem.campaign.run import Campaign, CampaignConfig

pytestmark = pytest.mark.solver


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    root = tmp_path_factory.mktemp("campaign")
    cfg = CampaignConfig(factors=["x3", "x8", "x13", "x21"], screen_runs=8, ascent_points=3, centre_points=2,
                         threshold=0.2, max_factors=2, jobs=2,
                         overrides={"fidelity.segment_length_m": 2e-3, "fidelity.speedup": 2000.0})
    camp = Campaign(cfg, store=root / "store", folder=root / "campaign", progress=False)
    return camp, camp.run()


def test_every_step_lands_as_csv(campaign):
    camp, summary = campaign
    for name in ("screen.csv", "screen_anova.csv", "ascent.csv", "surface.csv", "surface_anova.csv",
                 "validation.csv", "campaign.json", "report.md", "screen_half_normal.png",
                 "validation_curves.png"):
        assert (camp.folder / name).is_file(), name
    screen = pd.read_csv(camp.folder / "screen.csv")
    assert len(screen) == 8 and screen["F_N"].notna().all() and (screen["F_N"] > 0).all()
    assert len(pd.read_csv(camp.folder / "ascent.csv")) == 3


def test_carried_factors_are_the_smallest_p_values(campaign):
    camp, summary = campaign
    anova = pd.read_csv(camp.folder / "screen_anova.csv").sort_values("p")
    assert summary["screen"]["carried"] == anova["term"].tolist()[:2]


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
    assert list(table["model"]) == ["optimised", "pre_optimised", "traditional"]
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
