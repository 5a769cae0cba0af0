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


# --- the fast routes of issue 12 (Gram/Cholesky factor, separated output least squares) -------

def _noisy_chain_record(masses, forces, noise, seed, n_samples=3000):
    """A record of a chain that is not the paper's, with measurement noise (full-rank Hankel)."""
    k = [2.0 + i for i in range(len(masses))]
    c = [0.1 * (i + 1) for i in range(len(masses))]
    plant = wb.chain_plant(masses, k, c, forces, ts=0.02)
    data = wb.simulate_experiment(plant, duration=n_samples * 0.02, seed=seed, noise_std=noise)
    return plant, data


@pytest.mark.parametrize("small", [True, False], ids=["first row by one product",
                                                     "first row lag by lag"])
def test_gram_factor_is_the_qr_factor(monkeypatch, small):
    from workbench import identification as ident

    _, data = _noisy_chain_record([1.0, 2.0, 0.5], [[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]],
                                  0.05, seed=3)
    if not small:  # the route of large records, forced on this small one
        monkeypatch.setattr(ident, "SMALL_HANKEL", 0)
    R_gram = ident._gram_factor(data.u, data.y_acc, 12)
    R_qr = ident._qr_factor(data.u, data.y_acc, 12)
    assert R_gram is not None
    # Rows of a triangular factor are fixed up to sign; measured 1e-14 relative.
    signs = np.sign(np.diag(R_gram)) * np.sign(np.diag(R_qr))
    assert_allclose(R_gram * signs[:, None], R_qr, rtol=0, atol=1e-11 * np.abs(R_qr).max())


@pytest.mark.parametrize("n_samples, c, rows", [(300, 1, 2), (700, 2, 40), (400, 5, 14)])
@pytest.mark.parametrize("small", [True, False], ids=["first row by one product",
                                                     "first row lag by lag"])
@pytest.mark.parametrize("small_gram", [True, False], ids=["diagonal sums at once",
                                                           "block row by block row"])
def test_lagged_gram_is_the_centered_hankel_product(monkeypatch, n_samples, c, rows, small,
                                                    small_gram):
    from workbench import identification as ident

    if not small:
        monkeypatch.setattr(ident, "SMALL_HANKEL", 0)
    if not small_gram:
        monkeypatch.setattr(ident, "SMALL_GRAM", 0)
    z = np.random.default_rng(c).standard_normal((n_samples, c)) + 3.0  # off-centre windows
    cols = n_samples - rows + 1
    H = np.vstack([z[i:i + cols].T for i in range(rows)])  # block row i: z(i .. i + cols - 1)ᵀ
    H = H - H.mean(axis=1, keepdims=True)
    # measured 4e-16 to 1.4e-15 relative (N up to 20000, c up to 30)
    assert_allclose(ident._lagged_gram(z, rows, cols), H @ H.T, rtol=0,
                    atol=1e-13 * np.abs(H @ H.T).max())
    if c > 1:  # rows in the Hankel order [U_f; U_p; Y_p; Y_f], the first c // 2 channels forces
        order = ident._hankel_order(c // 2, c - c // 2, rows // 2)
        assert sorted(order) == list(range(rows * c)) and order[0] == (rows // 2) * c
        assert_allclose(ident._lagged_gram(z, rows, cols, inputs=c // 2),
                        (H @ H.T)[np.ix_(order, order)], rtol=0,
                        atol=1e-13 * np.abs(H @ H.T).max())



@pytest.mark.parametrize("shape, k", [((700, 10), 1), ((19, 4), 4), ((5, 5), 2)])
def test_qr_solve_is_the_least_squares_solution_where_well_conditioned(shape, k):
    from workbench import identification as ident

    rng = np.random.default_rng(shape[0])
    M, b = rng.standard_normal(shape), rng.standard_normal((shape[0], k))
    x = ident._qr_solve(M, b)
    # against numpy's SVD-based lstsq (measured 3e-16 to 2e-15 relative)
    ref = np.linalg.lstsq(M, b, rcond=None)[0]
    assert_allclose(x, ref, rtol=0, atol=1e-13 * np.abs(ref).max())
    # the normal equations hold for the residual
    assert_allclose(M.T @ (b - M @ x), 0.0, atol=1e-12 * np.abs(M).max() * np.abs(b).max())


def test_qr_solve_declines_what_only_the_svd_can_rank():
    from workbench import identification as ident

    rng = np.random.default_rng(1)
    M = rng.standard_normal((50, 4))
    M[:, 3] = M[:, 0] + M[:, 1]  # rank 3
    b = rng.standard_normal((50, 1))
    assert ident._qr_solve(M, b) is None
    assert ident._qr_solve(M[:3], b[:3]) is None  # wide
    near = M.copy()
    near[:, 3] += 1e-12 * rng.standard_normal(50)  # cond ~1e12: above QR_RCOND's reach
    assert ident._qr_solve(near, b) is None
    # _scaled_lstsq then gives lstsq's rank and minimum-norm solution (columns scaled)
    x, rank = ident._scaled_lstsq(M, b[:, 0])
    assert rank == 3
    assert_allclose(M @ x, M @ np.linalg.lstsq(M, b[:, 0], rcond=None)[0], atol=1e-12)
    x, rank = ident._scaled_lstsq(M[:, :3], b[:, 0])
    assert rank == 3
    assert_allclose(x, np.linalg.lstsq(M[:, :3], b[:, 0], rcond=None)[0], rtol=1e-13)


def test_left_singular_and_spectral_radius_against_numpy():
    from workbench import identification as ident

    L = np.random.default_rng(2).standard_normal((20, 40))
    U, sv = ident._left_singular(L)
    U_np, sv_np, _ = np.linalg.svd(L, full_matrices=False)
    assert_allclose(sv, sv_np, rtol=1e-14)
    assert_allclose(np.abs(U.T @ U_np), np.eye(20), atol=1e-12)  # the same vectors, up to sign
    # and the singular pairs: ‖Lᵀ u_i‖ = σ_i
    assert_allclose(np.linalg.norm(L.T @ U, axis=0), sv, rtol=1e-13)
    theta = 0.3
    A = 0.9 * np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    A = np.block([[A, np.ones((2, 1))], [np.zeros((1, 2)), np.full((1, 1), 0.5)]])
    assert ident._spectral_radius(A) == pytest.approx(0.9, rel=1e-15)
    A[0, 0] = np.nan
    assert ident._spectral_radius(A) == np.inf


def _long_double_forced(A, C, u):
    """Σ_{t<k} C A^(k-1-t) e_i u_j(t) by the state recursion in long double, (N, q, m, n)."""
    N, m = u.shape
    q, n = C.shape
    Al, Cl = A.astype(np.longdouble), C.astype(np.longdouble)
    X = np.zeros((n, m * n), dtype=np.longdouble)
    out = np.zeros((N, q, m, n), dtype=np.longdouble)
    eye = np.eye(n, dtype=np.longdouble)
    for k in range(1, N):
        X = Al @ X + np.hstack([eye * np.longdouble(u[k - 1, j]) for j in range(m)])
        out[k] = (Cl @ X).reshape(q, m, n)
    return out.astype(float)


@pytest.mark.parametrize("radius, modal, tol", [(0.97, True, 1e-13), (0.99999, False, 1e-12)])
def test_forced_regressors_by_modes_and_by_fft_against_long_double(monkeypatch, radius, modal,
                                                                   tol):
    from workbench import identification as ident

    rng = np.random.default_rng(5)
    n, m, q, N = 4, 2, 3, 6000
    T = np.linalg.qr(rng.standard_normal((n, n)))[0] @ np.diag([1.0, 1.5, 2.0, 3.0])
    blocks = np.zeros((n, n))
    for i, w in enumerate((0.2, 0.9)):
        blocks[2 * i:2 * i + 2, 2 * i:2 * i + 2] = radius * np.array(
            [[np.cos(w), -np.sin(w)], [np.sin(w), np.cos(w)]])
    A = T @ blocks @ np.linalg.inv(T)
    C, u = rng.standard_normal((q, n)), rng.standard_normal((N, m))
    ref = _long_double_forced(A, C, u)
    scale = np.abs(ref).max()
    out = np.zeros((N - 1, q, m, n))
    # taken only where its a-priori error is within MODAL_ERROR (a slow mode: the FFT)
    assert ident._modal_forced(A, C, u, out) is modal
    if modal:  # measured 6.5e-15 of the largest against long double (a-priori bound 1.1e-14)
        assert np.abs(out - ref[1:]).max() < 1e-13 * scale
    else:
        assert not out.any()  # nothing written
    for samples in (N, 10 ** 12):  # the modal route (where it is taken), the FFT
        monkeypatch.setattr(ident, "MODAL_SAMPLES", samples)
        reg = ident._shared_regressors(A, C, u)[:, :, n:].reshape(N, q, m, n)
        # measured: FFT 6.9e-16 (ρ = 0.97) and 5.6e-14 (ρ = 1 - 1e-5) of the largest
        assert np.abs(reg - ref).max() < tol * scale


def test_modal_route_declines_a_nearly_defective_state_matrix():
    from workbench import identification as ident

    A = np.array([[0.9, 1.0], [1e-12, 0.9]])  # two eigenvalues 1e-6 apart: V nearly singular
    out = np.zeros((99, 1, 1, 2))
    assert not ident._modal_forced(A, np.ones((1, 2)), np.ones((100, 1)), out)

def test_gram_route_is_refused_on_noise_free_records(id_data):
    from workbench import identification as ident

    # Rank-deficient Hankel matrix: the Cholesky factor fails or is too ill-conditioned, and
    # the QR gives the round-off-level model of the tests above.
    assert ident._gram_factor(id_data.u, id_data.y_acc, 20) is None


@pytest.mark.parametrize("forces, n_out", [([[1.0], [0.0]], 2), ([[1.0]], 1),
                                           ([[1.0, 0.0], [0.0, 1.0], [0.5, 0.5]], 3)],
                         ids=["p=2", "p=1 (direct)", "p=3, m=2"])
def test_separated_output_fit_equals_the_whole_least_squares(monkeypatch, forces, n_out):
    from workbench import identification as ident

    monkeypatch.setattr(ident, "WHOLE_LS_ENTRIES", 0)  # the route of large records
    masses = [1.0, 0.7, 1.3][:n_out]
    plant, data = _noisy_chain_record(masses, forces, 0.002, seed=5, n_samples=1500)
    model = wb.identify_inertance(data.u, data.y_acc, plant.ts, plant.n_states, block_rows=15)
    assert np.abs(np.linalg.eigvals(model.A)).max() < 1.0  # a sound model, well conditioned Φ
    # The whole problem vec(y) = Φ θ, solved as it stands (no separation, no scaling tricks).
    Phi = ident.output_regressors(model.A, model.C_acc, data.u)
    theta = np.linalg.lstsq(Phi, data.y_acc.ravel(), rcond=None)[0]
    n, m, p = plant.n_states, plant.n_inputs, plant.n_outputs
    ref = np.concatenate([model.x0, model.B.ravel(order="F"), model.D_acc.ravel(order="F"),
                          model.v])
    assert ref.shape == theta.shape == (n + n * m + p * m + p,)
    assert_allclose(ref, theta, rtol=1e-8, atol=1e-10 * np.abs(theta).max())


@pytest.mark.parametrize("normal", [False, True], ids=["lstsq", "normal equations"])
def test_more_outputs_than_states_uses_the_factor_of_C(monkeypatch, normal):
    from workbench import identification as ident

    monkeypatch.setattr(ident, "WHOLE_LS_ENTRIES", 0)
    if normal:  # the route of large, well-conditioned problems, forced on this small one
        monkeypatch.setattr(ident, "NORMAL_ENTRIES", 0)
    # p = 4 accelerometers, n = 2 states identified: Q_c R_c route; the answer is the whole
    # least squares' answer.
    plant, data = _noisy_chain_record([1.0, 2.0], [[1.0], [0.0]], 0.01, seed=8, n_samples=1500)
    y = np.hstack([data.y_acc, data.y_acc @ np.array([[1.0, 0.5], [-0.3, 2.0]])])
    model = wb.identify_inertance(data.u, y, plant.ts, 2, block_rows=10)
    Phi = ident.output_regressors(model.A, model.C_acc, data.u)
    theta = np.linalg.lstsq(Phi, y.ravel(), rcond=None)[0]
    ref = np.concatenate([model.x0, model.B.ravel(order="F"), model.D_acc.ravel(order="F"),
                          model.v])
    assert_allclose(ref, theta, rtol=1e-8, atol=1e-10 * np.abs(theta).max())
    fit = ident.fit_statistics(y, ident.simulate_output(model.A, model.B, model.C_acc,
                                                        model.D_acc, model.v, model.x0, data.u))
    assert_allclose(fit["fit_percent"], model.fit_percent, rtol=0, atol=1e-9)


@pytest.mark.parametrize("duration, block_rows", [(2.0, 20), (30.0, 8)],
                         ids=["Gram matrix dominates", "regressors dominate"])
def test_memory_estimate_is_the_real_peak_within_a_small_factor(monkeypatch, duration,
                                                                block_rows):
    # identify_inertance refuses, before allocating, what would not fit in memory: its
    # estimate must be near the real peak (traced by tracemalloc, numpy's allocations):
    # measured 1.13x (Gram) and 1.84x (regressors) of it.
    import tracemalloc

    from workbench import identification as ident

    plant = wb.chain_plant([1.0, 2.0, 0.5], [2.0, 3.0, 4.0], [0.1, 0.2, 0.3],
                           [[1.0], [0.0], [0.0]], ts=0.01)
    data = wb.simulate_experiment(plant, duration=duration, seed=1, noise_std=0.05)
    estimate = {}
    monkeypatch.setattr(ident, "check_memory",
                        lambda nbytes, what, advice: estimate.setdefault("bytes", nbytes))
    tracemalloc.start()
    try:
        wb.identify_inertance(data.u, data.y_acc, plant.ts, 6, block_rows=block_rows)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert 0.8 * peak <= estimate["bytes"] <= 3.0 * peak


def test_identification_times_itself(plant, id_data):
    # elapsed_s is the wall time of the call: positive and within the time measured around it
    import time

    t0 = time.perf_counter()
    m = wb.identify_inertance(id_data.u, id_data.y_acc, plant.ts, 4)
    wall = time.perf_counter() - t0
    assert 0 < m.elapsed_s <= wall


@pytest.mark.parametrize("noise_std, route", [(0.0, "QR"), (0.01, "Gram")])
def test_the_memory_guard_covers_what_identification_allocates(plant, monkeypatch, noise_std,
                                                               route):
    # The estimates that refuse a record before any allocation (check_memory), against the
    # peak tracemalloc measures over the whole identification (numpy reports its arrays to
    # it): above the peak, with a margin, and not so far above that records which fit are
    # refused. Measured (20 000 samples): noise-free, the QR route, 2240 against 1314
    # B/sample (1.70×); noisy, the Gram route and the output least squares, 1920 against 1097
    # (1.75×).
    import tracemalloc

    from workbench import identification as idm

    data = wb.simulate_experiment(plant, duration=20.0, seed=1, noise_std=noise_std)
    estimates = []
    real = idm.check_memory

    def spy(nbytes, what, advice):
        estimates.append(nbytes)
        return real(nbytes, what, advice)

    monkeypatch.setattr(idm, "check_memory", spy)
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        wb.identify_inertance(data.u, data.y_acc, plant.ts, 4)
        peak = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    assert len(estimates) == (2 if route == "QR" else 1)
    assert 1.5 * peak <= max(estimates) <= 3.0 * peak


def test_shift_invariance_falls_back_to_the_svd_and_names_a_rank_deficiency(
        plant, id_data, model, monkeypatch):
    # When the QR of Γ's upper rows is ill-conditioned (_qr_solve gives None), the
    # rank-revealing lstsq solves the shift invariance: on this well-conditioned record both give
    # A to round-off.  When that SVD finds fewer than `order` independent directions, the error
    # names the rank.
    from workbench import identification

    monkeypatch.setattr(identification, "_qr_solve", lambda M, b: None)
    again = wb.identify_inertance(id_data.u, id_data.y_acc, plant.ts, 4, block_rows=20)
    np.testing.assert_allclose(again.A, model.A, rtol=0, atol=1e-9)
    np.testing.assert_allclose(again.C_acc, model.C_acc, rtol=0, atol=1e-9)
    real = np.linalg.lstsq

    def one_rank_short(M, b, rcond=None):
        x, res, rank, sv = real(M, b, rcond=rcond)
        return x, res, (rank - 1 if np.ndim(b) == 2 else rank), sv  # Γ's shift: b is a matrix

    monkeypatch.setattr(np.linalg, "lstsq", one_rank_short)
    with pytest.raises(wb.NumericalError,
                       match=r"^shift-invariance step is rank-deficient \(rank 3 < 4\)\.$"):
        wb.identify_inertance(id_data.u, id_data.y_acc, plant.ts, 4, block_rows=20)


def test_an_svd_that_does_not_converge_is_a_numerical_error(plant, id_data, monkeypatch):
    import scipy.linalg

    real = scipy.linalg.lapack.dgesdd

    def not_converged(*args, **kwargs):
        u, sv, vt, _ = real(*args, **kwargs)
        return u, sv, vt, 7

    monkeypatch.setattr(scipy.linalg.lapack, "dgesdd", not_converged)
    with pytest.raises(wb.NumericalError, match=r"^the SVD of the projected Hankel factor did "
                                                r"not converge \(LAPACK dgesdd info 7\); the "
                                                r"record may contain extreme values\.$"):
        wb.identify_inertance(id_data.u, id_data.y_acc, plant.ts, 4, block_rows=20)
