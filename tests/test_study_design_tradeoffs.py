"""The design trade-off study: smaller E_u tracks better for more force (8 s run)."""

import json

import pytest

from studies import design_tradeoffs as dt


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    out = tmp_path_factory.mktemp("design_tradeoffs")
    assert dt.main(["--out", str(out)]) == 0
    return json.loads((out / "summary.json").read_text())


def test_every_design_is_solved_and_rejects_the_bias(summary):
    rows = summary["rows"]
    assert all(not r.get("error") for r in rows)
    assert max(r["G_sens_v_dc"] for r in rows) <= 1e-10
    # The robust path reaches designs scipy alone cannot (measured: 4 of 40).
    assert any(not r["scipy_solves"] for r in rows)


def test_smaller_E_u_tracks_better_and_costs_force(summary):
    paper = sorted((r for r in summary["rows"] if r["eps"] == 1e-3 and r["gbp_pole"] == 0.99
                    and r["wr_poles"] == [0.995, 0.9995]), key=lambda r: -r["E_u"])
    errs = [r["worse_rms"] for r in paper]
    forces = [r["peak_force_N"] for r in paper]
    assert errs == sorted(errs, reverse=True) and forces == sorted(forces)
