"""The DARE-vs-SDP study's per-case measurement on one small case (the full study takes minutes)."""

import numpy as np

from studies import dare_vs_sdp


def test_run_case_measures_every_method():
    from scipy.linalg.tests.test_solvers import TestSolveDiscreteAre

    a, b, q, r, _ = TestSolveDiscreteAre.cases[16]  # DAREX #13, n = 3
    case = dict(name="DAREX #13", group="badly scaled", A=np.asarray(a, float),
                B=np.asarray(b, float), Q=np.asarray(q, float), R=np.asarray(r, float),
                S=np.zeros((3, 3)))
    row = dare_vs_sdp.run_case(case, dare_vs_sdp.Scenario())
    for key, _ in dare_vs_sdp.METHODS:
        assert key in row and "time_s" in row[key]
    # Measured: workbench residual 3e-17 and P error 8e-16 against the 40-digit reference.
    assert row["workbench"]["relative_residual"] <= 1e-12
    assert row["workbench"]["P_error"] <= 1e-10
    assert row["sdp_clarabel"]["P_error"] <= 1e-7
    assert row["certificate"]["certified"]
