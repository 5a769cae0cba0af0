"""The feedback-design study runs end to end (quick mode: one LMI design, short runs) and its
numbers are consistent with what it reports."""

import json

import pytest

from studies import feedback_design


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    out = tmp_path_factory.mktemp("feedback_design")
    assert feedback_design.main(["--out", str(out), "--quick"]) == 0
    s = json.loads((out / "summary.json").read_text())
    s["report"] = (out / "report.md").read_text()
    s["files"] = sorted(p.name for p in out.iterdir())
    return s


def test_study_writes_its_report_and_figures(summary):
    for name in ("fig_bias_step.png", "fig_disturbance.png", "fig_sensitivities.png",
                 "fig_tradeoff.png", "report.md", "report.html", "summary.json"):
        assert name in summary["files"]
    assert "## Against the targets of the issue" in summary["report"]


def test_the_pole_region_bounds_the_slowest_mode_and_the_lqg_does_not(summary):
    ds = summary["designs"]
    lmi = [r for k, r in ds.items() if k.startswith("lmi")]
    assert lmi and all(r["in_region"] and r["h2"] <= r["h2_bound"] * (1 + 1e-6) for r in lmi)
    for r in lmi:  # with the true plant: the identified model is close, so the region nearly holds
        assert r["slow_modes"][0]["time_constant_s"] < 10.5
    assert ds["lqg_sd1"]["slow_modes"][0]["time_constant_s"] > 1e4  # the 1 − 2.5e-9 mode
    assert ds["paper"]["G_sens_v_dc"] == 0.0 and all(r["G_sens_v_dc"] == 0.0 for r in lmi)


def test_feedback_rejects_the_force_disturbance_better_than_the_paper_design(summary):
    ds = summary["designs"]
    paper = max(ds["paper"]["disturbance_position_rms"])
    for k, r in ds.items():
        if k.startswith("lmi"):
            assert max(r["disturbance_position_rms"]) < paper


def test_the_exact_disturbance_rms_is_the_loops_force_rows(summary):
    """The paper design does not feed back: its exact position RMS under the force is the open
    loop's H2 norm (σ = 1 N); the quick run's short simulation only estimates it (a 0.1 Hz
    mode with a 50 s time constant in a 20 s window: 34 % low on the σ_d = 0 LQG), so each
    design's simulated value is only checked to lie within 50 % of its exact one (the channel
    r or v instead of d would be off by orders of magnitude)."""
    import numpy as np

    ds = summary["designs"]
    np.testing.assert_allclose(ds["paper"]["disturbance_position_exact"],
                               [0.0946180, 0.1450773], rtol=1e-5)
    for r in ds.values():
        if r["stable"]:
            np.testing.assert_allclose(r["disturbance_position_rms"],
                                       r["disturbance_position_exact"], rtol=0.5)


def test_robustness_certifies_the_issue_spread_even_after_a_larger_one():
    """The study certifies from the largest grid-stable spread down until one is certified, and
    the issue's spread as well when the grid finds it stable (a multi-model design is certified
    at its own, larger spread first): both verdicts in the rows, each from its own run."""
    import workbench as wb

    sc = feedback_design.Scenario(spreads=(0.005, 0.01), grid_points={0.005: 2, 0.01: 2},
                                  issue_spread=0.005, hull_samples=10)
    plant = wb.two_mass_plant()
    model, comp = feedback_design.identified_model(sc, plant)
    design = wb.design_lqg(model, comp)
    rows = feedback_design.robustness(sc, plant, design)
    assert [r["spread"] for r in rows] == [0.005, 0.01]
    assert all(r["grid_stable"] and r["grid_points"] == 16 for r in rows)
    assert all(r["certified"] and r["verdict"].startswith("certified") for r in rows)
    assert rows[0]["margin"] > 0 and rows[1]["margin"] > 0
    # without the rule only the larger spread would be tried
    rows = feedback_design.robustness(
        feedback_design.Scenario(spreads=(0.005, 0.01), grid_points={0.005: 2, 0.01: 2},
                                 issue_spread=0.1, hull_samples=10), plant, design)
    assert "certified" in rows[1] and "certified" not in rows[0]
