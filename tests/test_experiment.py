import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import workbench as wb


def test_same_seed_same_record(plant):
    a = wb.simulate_experiment(plant, duration=1.0, seed=7)
    b = wb.simulate_experiment(plant, duration=1.0, seed=7)
    c = wb.simulate_experiment(plant, duration=1.0, seed=8)
    assert_array_equal(a.u, b.u)
    assert_array_equal(a.y_acc, b.y_acc)
    assert not np.array_equal(a.u, c.u)


def test_measurement_is_acceleration_plus_bias(plant):
    d = wb.simulate_experiment(plant, duration=0.5, seed=3, bias=(5.0, 3.0))
    # Independent forward recursion of (5.10)-(5.11).
    x = np.zeros(4)
    acc = np.empty_like(d.y_acc)
    for k in range(d.n_samples):
        acc[k] = plant.C_acc @ x + plant.D_acc @ d.u[k]
        x = plant.A @ x + plant.B @ d.u[k]
    # Same arithmetic in another order: agreement to round-off of |y| ~ 10.
    assert_allclose(d.y_acc - d.bias, acc, rtol=0, atol=1e-12)
    assert_allclose(d.bias, np.tile([5.0, 3.0], (d.n_samples, 1)), rtol=0, atol=0)
    assert d.u.shape == (d.n_samples, 2) and d.y_acc.shape == (d.n_samples, 2)


def test_held_force_is_piecewise_constant(plant):
    d = wb.simulate_experiment(plant, duration=1.0, seed=0, hold=50)
    blocks = d.u.reshape(-1, 50, 2)
    assert np.all(blocks == blocks[:, :1, :])


def test_drifting_bias_and_relative_noise(plant):
    d = wb.simulate_experiment(plant, duration=10.0, seed=0, bias=(1.0, 2.0),
                               bias_ramp=(0.1, -0.2), noise_std=0.05)
    assert_allclose(d.bias[-1], [1.0 + 0.1 * (d.t[-1]), 2.0 - 0.2 * d.t[-1]], rtol=1e-12)
    clean = wb.simulate_experiment(plant, duration=10.0, seed=0, bias=(1.0, 2.0),
                                   bias_ramp=(0.1, -0.2))
    noise = d.y_acc - clean.y_acc
    acc_rms = np.sqrt(np.mean((clean.y_acc - clean.bias) ** 2, axis=0))
    # 10^4 samples: the sample std of white noise is within ±3 % of its value (≈ 4 σ).
    assert_allclose(noise.std(axis=0) / acc_rms, 0.05, rtol=0.03)


def test_random_walk_needs_its_generator():
    with pytest.raises(wb.InputError, match="random-walk"):
        wb.bias_signal(10, 1e-3, [0.0], walk_std=1.0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(duration=0.0), "duration should be finite and > 0"),
    (dict(hold=0), "hold should be >= 1"),
    (dict(noise_std=-0.1), "noise_std should be finite and >= 0"),
    (dict(duration=0.001, hold=5), "need at least"),
])
def test_experiment_rejects_bad_settings(plant, kwargs, match):
    with pytest.raises(wb.InputError, match=match):
        wb.simulate_experiment(plant, **kwargs)
