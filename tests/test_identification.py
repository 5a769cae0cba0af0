import numpy as np
import pytest
from numpy.testing import assert_allclose

import workbench as wb


def test_noise_free_markov_parameters(plant, model):
    # Issue target: within 1e-8 (relative) over the first 10 000 samples. Noise-free data leave
    # only round-off; 1e-8 leaves four orders of margin over the 2e-12 measured here.
    assert wb.relative_markov_error(model, plant.inertance, 10_000) <= 1e-8


def test_noise_free_bias_estimate(model):
    # (3.4) with B̃'s last column fixed at zero makes v identifiable: target 1e-8.
    assert_allclose(model.v, [5.0, 3.0], rtol=0, atol=1e-8)


def test_order_is_visible_in_the_singular_values(model):
    sv = model.singular_values
    # Four states stand above round-off: σ5/σ4 is ~1e-11 on noise-free data.
    assert sv[4] / sv[3] < 1e-8
    assert sv[3] / sv[0] > 1e-5


def test_continuous_poles_recovered(plant, model):
    # Markov error 1e-12 implies poles to ~1e-9 rad/s; 1e-7 keeps a margin for conditioning.
    assert wb.pole_error(model.A, plant.A_ct, plant.ts) < 1e-7


def test_fit_diagnostic_on_noise_free_data(model):
    assert np.all(model.fit_percent > 100 - 1e-6)
    assert "InertanceModel(order=4" in repr(model)


def test_ignoring_the_bias_spoils_the_fit(plant, id_data):
    # Without the constant input of (3.3) the 5 and 3 m/s² offsets cannot be explained.
    m = wb.identify_inertance(id_data.u, id_data.y_acc, plant.ts, 4, estimate_bias=False)
    # measured: fit −175 % and −43 %, Markov error 6.1 (600 %); the model is not merely a little off
    assert np.all(m.fit_percent < 0.0)
    assert wb.relative_markov_error(m, plant.inertance, 10_000) > 1.0


def test_regressor_reproduces_a_simulation(plant, id_data):
    # output_regressors is the linear map θ -> y of the final least-squares step.
    u = id_data.u[:500]
    rng = np.random.default_rng(0)
    x0 = rng.standard_normal(4)
    v = np.array([0.3, -0.7])
    Phi = wb.identification.output_regressors(plant.A, plant.C_acc, u)
    theta = np.concatenate([x0, plant.B.ravel(order="F"), plant.D_acc.ravel(order="F"), v])
    y = (Phi @ theta).reshape(500, 2)
    x = x0.copy()
    ref = np.empty((500, 2))
    for k in range(500):
        ref[k] = plant.C_acc @ x + plant.D_acc @ u[k] + v
        x = plant.A @ x + plant.B @ u[k]
    assert_allclose(y, ref, rtol=0, atol=1e-12)  # round-off of |y| ~ 10


def test_markov_parameters_by_doubling_match_a_simulation(plant):
    import scipy.signal

    h = wb.markov_parameters(plant.inertance, 3000)
    u = np.zeros((3000, 2))
    u[0, 1] = 1.0
    _, y, _ = scipy.signal.dlsim((plant.A, plant.B, plant.C_acc, plant.D_acc, 1.0), u)
    assert_allclose(h[:, :, 1], y, rtol=0, atol=1e-14)


@pytest.mark.parametrize("u, y, kwargs, match", [
    (np.ones((100, 2)), np.ones((90, 2)), {}, "same number of samples"),
    (np.full((100, 2), np.nan), np.ones((100, 2)), {}, "NaN or Inf"),
    (np.ones((3000, 2)), np.ones((3000, 2)), {}, "constant channel"),
    (np.random.default_rng(0).standard_normal((3000, 2)), np.ones((3000, 2)),
     dict(block_rows=2, order=4), "block_rows \\* p > order"),
    (np.random.default_rng(0).standard_normal((50, 2)), np.ones((50, 2)), {}, "too few"),
    (np.ones((10, 2, 2)), np.ones((10, 2)), {}, "shape \\(N, channels\\)"),
])
def test_identification_rejects_bad_data(u, y, kwargs, match):
    opts = dict(order=4)
    opts.update(kwargs)
    order = opts.pop("order")
    with pytest.raises(wb.InputError, match=match):
        wb.identify_inertance(u, y, 1e-3, order, **opts)


def test_identification_rejects_an_order_the_data_cannot_support(plant):
    # A 2-state system (one mass) identified with order 6: the data hold only 2 states.
    one = wb.mechanical_plant([[1.0]], [[0.1]], [[1.0]], [[1.0]], 1e-3)
    d = wb.simulate_experiment(one, duration=5.0, seed=0, bias=(1.0,))
    with pytest.raises(wb.NumericalError, match="support fewer than 6 states"):
        wb.identify_inertance(d.u, d.y_acc, 1e-3, 6, block_rows=10)
