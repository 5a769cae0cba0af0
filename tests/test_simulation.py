import numpy as np
import pytest
from numpy.testing import assert_allclose

import workbench as wb


@pytest.fixture(scope="module")
def run(plant, paper_loop):
    return wb.simulate_tracking(plant, paper_loop, duration=40.0, bias=wb.PAPER_BIAS)


def test_tracking_meets_the_3_percent_target(run):
    # Issue target: steady-state RMS error over the last 10 s of 40 s at most 3 % of each
    # amplitude, with both biases and the controller designed on the identified model.
    assert np.all(run.steady_rms_relative <= 0.03)
    assert run.steady_window_s == 10.0


def test_run_signals(run, plant):
    assert run.y_pos.shape == (40_000, 2) and run.u.shape == (40_000, 2)
    assert_allclose(run.bias, np.tile(wb.PAPER_BIAS, (40_000, 1)), rtol=0, atol=0)
    assert_allclose(run.r[:, 0], 0.5 * np.sin(2 * np.pi * 0.25 * run.t), rtol=0, atol=1e-15)
    # y_acc is the true acceleration plus the bias: check against the plant from y_pos's states
    # via the recorded force (independent recursion over the first second). The force is
    # u = C_c x_c with |C_c| ~ 4e5 and |x_c| ~ 8e2, so each sample of u carries ~eps * 3e8
    # ~ 1e-7 N of cancellation round-off (measured: 9e-8 m/s^2 after 1000 samples). 1e-6 m/s^2
    # is 1e-6 of the accelerations and still catches any wrong matrix or a missing bias.
    x = np.zeros(4)
    acc = np.empty((1000, 2))
    for k in range(1000):
        acc[k] = plant.C_acc @ x + plant.D_acc @ run.u[k]
        x = plant.A @ x + plant.B @ run.u[k]
    assert_allclose(run.y_acc[:1000], acc + np.array(wb.PAPER_BIAS), rtol=0, atol=1e-6)
    assert "TrackingRun" in repr(run)


def test_bias_does_not_move_the_paper_design(plant, paper_loop):
    # The paper's LQG does not feed back the accelerometers: the runs with and without the bias
    # coincide up to the double-precision round-off of the controller's accelerometer gain
    # (~7e-7 in double, ~1e-18 in 40-digit arithmetic) acting on the bias transient that leaves
    # G_bp. Measured 6e-9 m over 5 s; the 1e-7 m bound is 1e-7 of the 1 m command.
    a = wb.simulate_tracking(plant, paper_loop, duration=5.0, bias=(5.0, 3.0),
                             steady_window_s=1.0)
    b = wb.simulate_tracking(plant, paper_loop, duration=5.0, bias=(0.0, 0.0),
                             steady_window_s=1.0)
    assert np.abs(a.y_pos - b.y_pos).max() < 1e-7


def test_double_integration_drifts_quadratically():
    # The ZOH double integrator of a constant v gives exactly v ts² k² / 2.
    ts, v = 1e-3, np.array([5.0, 3.0])
    k = np.arange(2000)
    pos = wb.double_integration_estimate(np.tile(v, (2000, 1)), ts)
    assert_allclose(pos, 0.5 * v * (ts * k[:, None]) ** 2, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("kwargs, match", [
    (dict(commands=(wb.Sinusoid(1.0, 0.1),)), "one Sinusoid per position output"),
    (dict(steady_window_s=50.0), "longer than the run"),
    (dict(bias=np.zeros((10, 2))), "bias should be a finite array of shape"),
    (dict(duration=-1.0), "duration should be finite and > 0"),
])
def test_simulation_rejects_bad_input(plant, paper_loop, kwargs, match):
    with pytest.raises(wb.InputError, match=match):
        wb.simulate_tracking(plant, paper_loop, **kwargs)
