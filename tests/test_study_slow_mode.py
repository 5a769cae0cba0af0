"""The slow-mode study: the pole formula and a design with a time constant of seconds."""

import json

import pytest

from studies import slow_mode


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    out = tmp_path_factory.mktemp("slow_mode")
    assert slow_mode.main(["--out", str(out)]) == 0
    return json.loads((out / "summary.json").read_text())


def test_slow_pole_follows_eps_times_wr_factor(summary):
    # 1 − ρ = ε (1 − a)(1 − b): measured to 4 digits over three decades of ε.
    for row in summary["origin"]:
        assert row["one_minus_rho"] == pytest.approx(row["predicted"], rel=1e-3)


def test_a_design_with_a_time_constant_of_seconds_keeps_the_bias_out(summary):
    best = summary["best"]
    assert best is not None
    assert best["time_constant_s"] < 10.0
    assert best["G_sens_v_dc"] <= 1e-10
    assert max(best["steady_rms_relative"]) <= 0.03
