"""Multirate identification, order selection, validation and PEM refinement."""

from dataclasses import replace

import numpy as np
import pytest

import workbench as wb
from workbench.multirate import identify_multirate, resample_model, suggest_order, validate_model
from workbench.pem import refine_pem

HOLD = 100


@pytest.fixture(scope="module")
def noisy(plant):
    # 5 % sensor noise, 300 s, excitation held for 100 samples (NOTES §3).
    fit = wb.simulate_experiment(plant, duration=300.0, seed=3, hold=HOLD, noise_std=0.05)
    val = wb.simulate_experiment(plant, duration=60.0, seed=99, hold=HOLD, noise_std=0.05)
    return fit, val


@pytest.fixture(scope="module")
def multirate_model(plant, noisy):
    fit, _ = noisy
    return identify_multirate(fit.u, fit.y_acc, plant.ts, 4, hold=HOLD, block_rows=40)


def test_resampling_the_true_plant_is_exact(plant, multirate_model):
    # ZOH at 0.1 s, then back to 1 ms through logm: the control-rate matrices return to
    # round-off (logm and expm lose ~1e-13 relative).
    slow = wb.two_mass_plant(ts=0.1)
    model = replace(multirate_model, A=slow.A, B=slow.B, C_acc=slow.C_acc, D_acc=slow.D_acc,
                    ts=slow.ts)
    fast = resample_model(model, plant.ts)
    assert np.abs(fast.A - plant.A).max() < 1e-11
    assert np.abs(fast.B - plant.B).max() < 1e-11 * np.abs(plant.B).max()


def test_multirate_meets_the_noisy_targets(plant, multirate_model):
    # Measured: pole error 1.2e-3 rad/s, bias error 2e-3; targets 2e-3 rad/s (issue 4).
    assert wb.pole_error(multirate_model.A, plant.A_ct, plant.ts) < 2e-3
    assert np.abs(multirate_model.v - [5.0, 3.0]).max() < 1e-2
    assert multirate_model.ts == plant.ts and multirate_model.settings["hold"] == HOLD


def test_suggested_order_is_four(multirate_model):
    assert suggest_order(multirate_model.settings["slow_model"].singular_values) == 4


def test_validation_metrics(plant, noisy, multirate_model):
    _, val = noisy
    truth = replace(multirate_model, A=plant.A, B=plant.B, C_acc=plant.C_acc, D_acc=plant.D_acc)
    vt = validate_model(truth, val.u, val.y_acc)
    vm = validate_model(multirate_model, val.u, val.y_acc)
    # With 5 % white noise the true model's fit is 95 % and its residual white.
    assert np.all(np.abs(vt.fit_percent - 95.0) < 0.5)
    assert np.all(vt.whiteness > 0.9)
    assert np.all(vm.residual_rms >= vt.residual_rms * (1 - 1e-3))
    assert np.abs(vt.v - [5.0, 3.0]).max() < 1e-2
    assert "ValidationResult" in repr(vm)


def test_pem_lowers_validation_error_to_the_noise_floor(plant, noisy, multirate_model):
    fit, val = noisy
    slow = multirate_model.settings["slow_model"]
    refined = resample_model(refine_pem(slow, fit.u[::HOLD], fit.y_acc[::HOLD]), plant.ts)
    truth = replace(multirate_model, A=plant.A, B=plant.B, C_acc=plant.C_acc, D_acc=plant.D_acc)
    floor = validate_model(truth, val.u, val.y_acc).residual_rms
    before = validate_model(multirate_model, val.u, val.y_acc).residual_rms
    after = validate_model(refined, val.u, val.y_acc).residual_rms
    # Measured: subspace 0.7 % / 1.2 % above the floor, PEM 0.13 % / 0.13 %.
    assert np.all(after < before)
    assert np.all(after <= 1.05 * floor)
    assert wb.pole_error(refined.A, plant.A_ct, plant.ts) < wb.pole_error(
        multirate_model.A, plant.A_ct, plant.ts)


@pytest.mark.parametrize("kwargs, match", [
    (dict(hold=7), "not held constant over blocks of 7"),
    (dict(hold=0), "hold"),
    (dict(hold=2.5), "hold"),
    (dict(hold=10, ts=-1e-3), "ts"),
    (dict(hold=10, order=0), "order"),
])
def test_multirate_bad_input(plant, noisy, kwargs, match):
    fit, _ = noisy
    kwargs = {"ts": plant.ts, "order": 4, **kwargs}
    with pytest.raises(wb.InputError, match=match):
        identify_multirate(fit.u, fit.y_acc, kwargs.pop("ts"), kwargs.pop("order"), **kwargs)


def test_pem_rejects_mismatched_record(multirate_model, noisy):
    fit, _ = noisy
    with pytest.raises(wb.InputError, match="same number of samples"):
        refine_pem(multirate_model.settings["slow_model"], fit.u[::HOLD], fit.y_acc[:10])


@pytest.fixture(scope="module")
def control_rate_noisy(plant):
    # White-noise excitation at the control rate (no hold), 1 % sensor noise, 60 s: the
    # benchmark's case 2, where PO-MOESP at 1 kHz misses the poles by ~3e3 rad/s.
    return wb.simulate_experiment(plant, duration=60.0, seed=2, noise_std=0.01)


def test_decimated_identification_recovers_a_noisy_control_rate_record(plant,
                                                                       control_rate_noisy):
    d = control_rate_noisy
    model = wb.identify_decimated(d.u, d.y_acc, plant.ts, 4, factor=50, block_rows=40)
    # Measured: pole error 5.5e-4 rad/s, Markov error 2.9e-4, bias error 2.8e-5.  Bounds 4×
    # above, still seven orders below the direct PO-MOESP fit of the same record.
    assert wb.pole_error(model.A, plant.A_ct, plant.ts) < 2e-3
    assert wb.relative_markov_error(model, plant, 10_000) < 1e-3
    assert np.abs(model.v - [5.0, 3.0]).max() < 1e-4
    assert model.ts == plant.ts and model.settings["decimation"] == 50
    assert model.settings["slow_model"].ts == pytest.approx(50 * plant.ts)
    # The refitted B, D, v leave the control-rate residual at the 1 % noise (fit ≈ 99 %).
    assert np.all(np.abs(model.fit_percent - 99.0) < 0.1)


def test_decimated_identification_noise_free(plant, id_data):
    model = wb.identify_decimated(id_data.u, id_data.y_acc, plant.ts, 4, factor=20, block_rows=40)
    # The decimated record is not exactly a finite-order slow system (the filtered input is
    # not piecewise constant), which limits this to measured 3.3e-4 rad/s, bias error 1.6e-5
    # (20 s): for noise-free data the direct fit (2e-11) is the one to use.
    assert wb.pole_error(model.A, plant.A_ct, plant.ts) < 1e-3
    assert np.abs(model.v - [5.0, 3.0]).max() < 1e-3


@pytest.mark.parametrize("factor, n_samples, match", [
    (17, 60_000, "prime divisor above 13"),
    (1, 60_000, "factor should be >= 2"),
    (50, 1000, "too few to decimate"),
    (2.5, 60_000, "factor should be an integer"),
])
def test_decimated_bad_input(plant, control_rate_noisy, factor, n_samples, match):
    d = control_rate_noisy
    with pytest.raises(wb.InputError, match=match):
        wb.identify_decimated(d.u[:n_samples], d.y_acc[:n_samples], plant.ts, 4,
                              factor=factor)


def test_regressor_matches_a_recursion_on_a_long_mimo_record():
    # FFT convolution + doubling against the plain recursion (3 inputs, 2 outputs, 6 states,
    # an odd length, poles up to 0.9995).  Measured column-relative difference ~1e-13.
    rng = np.random.default_rng(5)
    n, m, p, N = 6, 3, 2, 4001
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    A = Q @ np.diag([0.9995, 0.999, 0.99, 0.9, -0.5, 0.2]) @ Q.T
    C = rng.standard_normal((p, n))
    u = rng.standard_normal((N, m))
    Phi = wb.identification.output_regressors(A, C, u)
    ref = np.zeros((N, p, n + n * m))
    S = np.zeros((m, n, n))  # S[j] = Σ_{t<k} A^(k-1-t) u_j(t)
    A_k = np.eye(n)
    for k in range(N):
        ref[k, :, :n] = C @ A_k
        for j in range(m):
            ref[k, :, n + j * n:n + (j + 1) * n] = C @ S[j]
            S[j] = A @ S[j] + np.eye(n) * u[k, j]
        A_k = A_k @ A
    ref = ref.reshape(N * p, -1)
    got = Phi[:, :n + n * m]
    err = np.linalg.norm(got - ref, axis=0) / np.linalg.norm(ref, axis=0)
    assert err.max() < 1e-11  # round-off of ~log2(N) products and an FFT of length 2N
