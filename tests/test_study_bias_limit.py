"""The bias-limit study on its quick scenario: it runs, checks its answers and says what it
measured."""

import json

import numpy as np

from studies import bias_limit


def test_quick_study_writes_a_checked_frontier(tmp_path):
    assert bias_limit.main(["--quick", "--out", str(tmp_path)]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert all(r["residual"] < 1e-7 for r in s["identity"])
    row = s["frontiers"][0]
    assert row["status"][0] in ("optimal", "optimal_inaccurate")
    # the program's ratio is what the state-space check measures, and it is a real reduction
    np.testing.assert_allclose(row["ratio"], row["program_ratio"], rtol=2e-3)
    assert 0 < row["ratio"][0] < 1 and row["step_after_m"][0] <= 1.001e-3
    # the open loop's budget: m2's 10x budget fills just above 0.02 Hz (14.3 of 14.5 mm)
    assert 0.02 < s["budget"]["fill_hz"][1] < 0.025
    # the proved bound: below the controller found at the same settling time, and above the
    # 0.1 of issue 13's 10× on m1 even with the quick scenario's coarse grid and short horizon
    lb = s["lower_bound"]
    assert lb["settle_s"] == row["settle_s"] == [30.0]
    assert lb["worse_lower"][0] <= row["ratio"][0]
    assert lb["ratio_lower"][0][0] > 0.1 > lb["ratio_lower"][0][1] > 0
    assert max(lb["radius"][0]) < 1e-15
    report = (tmp_path / "report.md").read_text()
    assert "10× with 30 s of settling is impossible on this plant" in report
    assert "issue 13 asks 10×" in report and (tmp_path / "fig_limit.png").stat().st_size > 0


def test_the_crossing_brackets_the_settling_time_where_the_bound_meets_the_target():
    """The bisection keeps a time whose proved bound still exceeds the target and one whose
    bound does not, closer than the tolerance (on a coarse plant, in seconds)."""
    from dataclasses import replace

    import workbench as wb
    from workbench.limit_bound import bias_disturbance_lower_bound

    plant = wb.two_mass_plant(ts=0.05)
    sc = replace(bias_limit.Scenario(), horizon_s=40.0, bound_grid_s=1.0, crossing_tol_s=1.0)
    lb = bias_disturbance_lower_bound(plant, [5.0, 25.0], bias=sc.bias, horizon_s=40.0,
                                      grid_s=1.0)
    target = 0.5 * (lb.worse_lower[0] + lb.worse_lower[1])
    cr = bias_limit.crossing(plant, replace(sc, target_ratio=target), lb)
    assert 5.0 <= cr["excluded_up_to_s"] < cr["not_excluded_from_s"] <= 25.0
    assert cr["not_excluded_from_s"] - cr["excluded_up_to_s"] <= 1.0
    assert cr["ratio_there"] > target >= cr["ratio_from"]
    assert len(cr["steps"]) == 5  # 20 s halved to 0.625 s
    # no pair brackets a target below both: nothing to bisect
    assert bias_limit.crossing(plant, replace(sc, target_ratio=0.0), lb) is None
