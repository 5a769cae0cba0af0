"""The paper study end to end, written into a temporary folder (about 15 s)."""

import json
import re

import pytest

from studies import paper_two_mass


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper_two_mass")
    assert paper_two_mass.main(["--out", str(out)]) == 0
    return out


def test_study_writes_every_figure_it_references(study):
    report = (study / "report.md").read_text()
    referenced = set(re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report))
    written = {p.name for p in study.glob("*.png")}
    assert referenced == written
    for name in [f"fig{k:02d}" for k in range(5, 13)]:
        assert any(w.startswith(name) for w in written), name


def test_study_summary_meets_the_reproduction_targets(study):
    s = json.loads((study / "summary.json").read_text())
    con = s["variants"]["consistent"]
    assert s["identification"]["markov_rel_error"] <= 1e-8
    assert s["compliance"]["zoh"]["impulse_rel_error"] <= 2e-4
    assert con["G_sens_v_dc_max_abs"] <= 1e-10
    assert con["closed_loop_rho"] < 1
    assert max(con["steady_rms_relative"]) <= 0.03
    assert "packages" in s["environment"] and s["scenario"]["id_seed"] == 1
