"""Known answers for the metrics that decide many tests and the studies' numbers.

Each metric is fed an input whose answer is known in closed form, or is compared with an
independent computation written differently (in exact rational arithmetic), so a scaled,
transposed or best-instead-of-worst metric fails here.
"""

from fractions import Fraction

import numpy as np
import pytest

import workbench as wb
from workbench.riccati import dare_residual


@pytest.mark.parametrize("eps", [1e-9, 1e-6, 1e-3, 0.25])
def test_markov_parameters_scaled_by_one_plus_eps_give_eps(eps):
    plant = wb.chain_plant([1.0, 2.0, 0.5], [3.0, 1.0, 2.0], [0.3, 0.2, 0.1], ts=0.01)
    scaled = wb.InertanceModel(A=plant.A, B=plant.B * (1 + eps), C_acc=plant.C_acc,
                               D_acc=plant.D_acc * (1 + eps), v=np.zeros(3), x0=np.zeros(6),
                               ts=plant.ts, singular_values=np.zeros(0))
    # every Markov parameter (D, CB, CAB, ...) is scaled by 1 + eps
    assert wb.relative_markov_error(scaled, plant, 500) == pytest.approx(eps, rel=1e-6)


def test_markov_parameters_known_for_a_scalar_system():
    # h = D, c b, c a b, c a^2 b, ... for x(k+1) = a x + b u, y = c x + d u
    a, b, c, d = 0.5, 2.0, 3.0, 0.25
    sys = __import__("control").ss([[a]], [[b]], [[c]], [[d]], 1.0)
    h = wb.markov_parameters(sys, 6)[:, 0, 0]
    np.testing.assert_array_equal(h, [d] + [c * a**k * b for k in range(5)])


@pytest.mark.parametrize("moved, delta", [(0, 0.01), (2, 0.003), (3, 0.2)])
def test_pole_error_is_the_worst_pair_not_the_best(moved, delta):
    """Move one real pole by delta and another by delta / 10: the error is delta (the worst
    matched pair), not delta / 10 (the best) or their sum."""
    poles = np.array([-1.0, -2.0, -3.5, -5.0])
    shifted = poles.copy()
    shifted[moved] -= delta
    shifted[(moved + 1) % 4] -= delta / 10
    ts = 0.01
    A_model = np.diag(np.exp(shifted * ts))
    assert wb.pole_error(A_model, np.diag(poles), ts) == pytest.approx(delta, rel=1e-9)


def _exact_dare_residual(A, B, Q, R, X):
    """AᵀXA − X − AᵀXB (R + BᵀXB)⁻¹ BᵀXA + Q in exact rational arithmetic (S = 0)."""
    F = [[Fraction(v) for v in row] for row in A.tolist()]
    Bf = [[Fraction(v) for v in row] for row in B.tolist()]
    Qf = [[Fraction(v) for v in row] for row in Q.tolist()]
    Xf = [[Fraction(v) for v in row] for row in X.tolist()]
    r = Fraction(R[0, 0])

    def mul(P, Q_):
        return [[sum(P[i][k] * Q_[k][j] for k in range(len(Q_))) for j in range(len(Q_[0]))]
                for i in range(len(P))]

    def tr(P):
        return [list(col) for col in zip(*P, strict=True)]

    AXA = mul(mul(tr(F), Xf), F)
    XB = mul(Xf, Bf)
    H = mul(tr(F), XB)  # AᵀXB, n × 1
    g = r + mul(tr(Bf), XB)[0][0]
    n = len(F)
    return np.array([[float(AXA[i][j] - Xf[i][j] - H[i][0] * H[j][0] / g + Qf[i][j])
                      for j in range(n)] for i in range(n)])


def test_dare_residual_agrees_with_an_exact_rational_computation():
    rng = np.random.default_rng(4)
    n = 4
    A = rng.standard_normal((n, n)) * 0.4
    B = rng.standard_normal((n, 1))
    Q, R = np.eye(n), np.eye(1)
    X = wb.solve_dare(A, B, Q, R).X
    X_off = X * (1 + 1e-6)  # a residual well above round-off, known exactly
    res, rel = dare_residual(A, B, Q, R, np.zeros((n, 1)), X_off)
    exact = _exact_dare_residual(A, B, Q, R, X_off)
    AXA = A.T @ X_off @ A
    T = A.T @ X_off @ B @ np.linalg.solve(R + B.T @ X_off @ B, B.T @ X_off @ A)
    scale = sum(np.linalg.norm(M) for M in (AXA, X_off, T, Q))
    # float64 forms a difference of terms of size `scale`: its error is a few ulps of scale
    # (measured 3.6e-16 absolute here, scale about 13)
    np.testing.assert_allclose(res, (exact + exact.T) / 2, rtol=0, atol=1e-15 * scale)
    assert rel == pytest.approx(np.linalg.norm(exact) / scale, rel=1e-6)
    # and the solver's own figure is the residual of its own answer, not something else
    sol = wb.solve_dare(A, B, Q, R)
    exact0 = _exact_dare_residual(A, B, Q, R, sol.X)
    assert sol.relative_residual <= 10 * np.linalg.norm(exact0) / scale + 1e-16


# --- pole_error: every form of model and truth it accepts gives the same known answer -------

POLES = np.array([-1.0, -2.0, -3.5, -5.0])


def _moved(ts, delta=0.02):
    shifted = POLES.copy()
    shifted[1] -= delta
    return np.diag(np.exp(shifted * ts))


@pytest.mark.parametrize("ts", [0.01, 1.0])  # 1.0: a model's own ts of 1 s is not "unknown"
def test_pole_error_gives_delta_for_every_model_and_truth_form(ts):
    control = pytest.importorskip("control")
    A = _moved(ts)
    n = A.shape[0]
    inert = wb.InertanceModel(A=A, B=np.ones((n, 1)), C_acc=np.ones((1, n)),
                              D_acc=np.zeros((1, 1)), v=np.zeros(1), x0=np.zeros(n), ts=ts,
                              singular_values=np.zeros(0))
    models = {"bare array + ts": (A, ts), "InertanceModel": (inert, None),
              "InertanceModel + equal ts": (inert, ts * (1 + 1e-13)),
              "StateSpace": (control.ss(A, np.ones((n, 1)), np.ones((1, n)), 0, ts), None),
              "StateSpace dt=True + ts": (control.ss(A, np.ones((n, 1)), np.ones((1, n)), 0,
                                                     True), ts)}
    truths = {"bare A_ct": np.diag(POLES),
              "continuous StateSpace": control.ss(np.diag(POLES), np.ones((n, 1)),
                                                  np.ones((1, n)), 0),
              "object with A_ct": type("T", (), {"A_ct": np.diag(POLES)})()}
    for mname, (model, ts_arg) in models.items():
        for tname, truth in truths.items():
            got = wb.pole_error(model, truth, ts_arg)
            assert got == pytest.approx(0.02, rel=1e-9), (mname, tname, got)


def test_pole_error_refuses_what_it_cannot_compare():
    control = pytest.importorskip("control")
    A = _moved(0.01)
    with pytest.raises(wb.InputError, match=r"^pole_error needs ts for a bare model matrix\.$"):
        wb.pole_error(A, np.diag(POLES))
    model = control.ss(A, np.ones((4, 1)), np.ones((1, 4)), 0, 0.01)
    with pytest.raises(wb.InputError, match=r"^ts = 0\.02 s contradicts the model's own ts = "
                                            r"0\.01 s\.$"):
        wb.pole_error(model, np.diag(POLES), 0.02)
    with pytest.raises(wb.InputError, match="contradicts"):  # rtol 1e-12, not looser
        wb.pole_error(model, np.diag(POLES), 0.01 * (1 + 1e-9))
    with pytest.raises(wb.InputError, match=r"^truth should be continuous-time \(or a Plant\)\.$"):
        wb.pole_error(model, control.ss(np.diag(POLES), np.ones((4, 1)), np.ones((1, 4)), 0,
                                        0.01))
    with pytest.raises(wb.InputError, match=r"^model order 4 differs from the true order 3\.$"):
        wb.pole_error(model, np.diag(POLES[:3]))


def test_continuous_poles_are_the_matrix_logarithm_over_ts():
    from workbench.identification import continuous_poles

    ts = 0.01
    got = continuous_poles(np.diag(np.exp(POLES * ts)).astype(np.float32), ts)
    np.testing.assert_allclose(got, np.sort_complex(POLES.astype(complex)), rtol=1e-6)


# --- Markov parameters and the model conversions ----------------------------------------------

def test_markov_parameters_of_every_length_and_input_form():
    control = pytest.importorskip("control")
    a = np.array([[0.5, 0.1], [0.0, -0.3]])
    b = np.array([[1.0], [2.0]])
    c = np.array([[1.0, -1.0]])
    d = np.array([[0.25]])
    want = [d] + [c @ np.linalg.matrix_power(a, k) @ b for k in range(40)]
    sys = control.ss(a, b, c, d, 0.1)
    inert = wb.as_inertance_model(sys)
    for n in (1, 2, 3, 4, 5, 17, 33, 41):  # doubling: lengths that are and are not powers of 2
        for form in (sys, inert):
            h = wb.markov_parameters(form, n)
            assert h.shape == (n, 1, 1)
            np.testing.assert_allclose(h, np.array(want[:n]), rtol=1e-13, atol=1e-16)
    with pytest.raises(wb.InputError, match=r"^n should be >= 1; got 0\.$"):
        wb.markov_parameters(sys, 0)


def test_markov_memory_estimate_is_the_size_of_the_result(monkeypatch):
    """n (p, m) blocks plus the doubled (n, m) state blocks, 8 bytes each: refused just above
    the budget, accepted just below it."""
    control = pytest.importorskip("control")
    n_states, p, m, n = 3, 2, 2, 1000
    sys = control.ss(0.5 * np.eye(n_states), np.ones((n_states, m)), np.ones((p, n_states)),
                     np.zeros((p, m)), 1.0)
    need = 8.0 * n * m * (2.0 * n_states + p)
    monkeypatch.setenv("WORKBENCH_MEMORY_LIMIT", str(int(need * 1.01)))
    wb.markov_parameters(sys, n)
    monkeypatch.setenv("WORKBENCH_MEMORY_LIMIT", str(int(need * 0.99)))
    with pytest.raises(wb.ResourceError, match=r"^1000 Markov parameters of an order-3 "
                                                r"system would need about"):
        wb.markov_parameters(sys, n)


def test_as_inertance_model_from_every_form(plant):
    control = pytest.importorskip("control")
    from_plant = wb.as_inertance_model(plant)
    from_ss = wb.as_inertance_model(plant.inertance)
    for m in (from_plant, from_ss):
        np.testing.assert_array_equal(m.A, plant.A)
        np.testing.assert_array_equal(m.B, plant.B)
        np.testing.assert_array_equal(m.C_acc, plant.C_acc)
        np.testing.assert_array_equal(m.D_acc, plant.D_acc)
        assert m.ts == plant.ts
        np.testing.assert_array_equal(m.v, np.zeros(plant.C_acc.shape[0]))
        np.testing.assert_array_equal(m.x0, np.zeros(plant.A.shape[0]))
        assert m.singular_values.shape == (0,)
    assert wb.as_inertance_model(from_ss) is from_ss
    # a 3-state, 1-input, 2-output system: v has p entries, x0 has n
    wide = wb.as_inertance_model(control.ss(0.5 * np.eye(3), np.ones((3, 1)), np.ones((2, 3)),
                                            np.zeros((2, 1)), 0.1))
    assert wide.v.shape == (2,) and wide.x0.shape == (3,)
    with pytest.raises(wb.InputError, match=r"^the inertance should be a discrete-time "
                                            r"control\.StateSpace\.$"):
        wb.as_inertance_model(control.ss(-np.eye(2), np.ones((2, 1)), np.ones((1, 2)), 0))
    with pytest.raises(wb.InputError, match=r"^expected an InertanceModel, a Plant or a "
                                            r"discrete-time control\.StateSpace; got dict\.$"):
        wb.as_inertance_model({"A": 1})
    for missing in ("A", "B", "C_acc", "D_acc", "ts"):
        attrs = {k: getattr(plant, k) for k in ("A", "B", "C_acc", "D_acc", "ts") if k != missing}
        with pytest.raises(wb.InputError, match="got Partial"):
            wb.as_inertance_model(type("Partial", (), attrs)())


def test_relative_markov_error_refuses_systems_of_different_size(plant):
    control = pytest.importorskip("control")
    other = control.ss(0.5 * np.eye(2), np.ones((2, 1)), np.ones((3, 2)), np.zeros((3, 1)),
                       plant.ts)
    with pytest.raises(wb.InputError, match=r"^the systems differ in size: \(3, 1\) against "
                                            r"\(2, 2\)\.$"):
        wb.relative_markov_error(other, plant, 10)


# --- order selection -----------------------------------------------------------------------

def test_hankel_singular_values_show_the_order_and_match_identification(plant, id_data):
    u, y = id_data.u[:4000], id_data.y_acc[:4000]
    sv = wb.hankel_singular_values(u, y)  # default block_rows = 20: 20 p values
    assert sv.shape == (20 * 2,)
    assert np.all(np.diff(sv) <= 0)
    # noise-free order-4 record: a gap of many decades after the fourth value (measured 1e10)
    assert sv[3] / sv[4] > 1e8 and sv[2] / sv[3] < 1e3
    model = wb.identify_inertance(u, y, plant.ts, 4, block_rows=15)
    # the same projection: equal to round-off (below sv[4] ≈ 1e-15 the values are round-off)
    np.testing.assert_allclose(wb.hankel_singular_values(u, y, block_rows=15),
                               model.singular_values, rtol=0, atol=1e-14 * sv[0])
    np.testing.assert_allclose(wb.hankel_singular_values(u, y, block_rows=15)[:4],
                               model.singular_values[:4], rtol=1e-12)
    assert wb.hankel_singular_values(u, y, block_rows=15).shape == (30,)


@pytest.mark.parametrize("u_slice, y_slice, kwargs, match", [
    (slice(None), slice(0, 3999), {}, r"^u and y_acc should have the same number of samples; "
                                      r"got 4000 and 3999\.$"),
    (slice(0, 100), slice(0, 100), {}, r"^100 samples are too few for block_rows=20: need at "
                                       r"least 200\.$"),
    (slice(None), slice(None), {"block_rows": 1}, r"^block_rows should be >= 2; got 1\.$"),
])
def test_hankel_singular_values_bad_input(id_data, u_slice, y_slice, kwargs, match):
    u, y = id_data.u[:4000], id_data.y_acc[:4000]
    with pytest.raises(wb.InputError, match=match):
        wb.hankel_singular_values(u[u_slice], y[y_slice], **kwargs)
    bad = (np.arange(4000)[:, None] == 9) & (np.arange(2)[None, :] == 0)
    with pytest.raises(wb.InputError, match=r"^u contains 1 NaN or Inf sample"):
        wb.hankel_singular_values(np.where(bad, np.nan, u), y)
    with pytest.raises(wb.InputError, match=r"^y_acc contains 1 NaN or Inf sample"):
        wb.hankel_singular_values(u, np.where(bad, np.nan, y))


def test_lmi_matrix_is_the_dare_lmi_written_out():
    # M(P) = [[AᵀPA − P + Q, AᵀPB + S], [(AᵀPB + S)ᵀ, R + BᵀPB]], symmetric, by a direct
    # formula for an arbitrary (not optimal) symmetric P.
    from workbench.certificates import lmi_matrix

    rng = np.random.default_rng(5)
    n, m = 4, 2
    A, B, S = rng.standard_normal((n, n)), rng.standard_normal((n, m)), rng.standard_normal((n, m))
    Q, R, P = (lambda X: X @ X.T)(rng.standard_normal((n, n))), np.eye(m), np.eye(n)
    P[0, 1] = P[1, 0] = 0.3
    M = lmi_matrix(A, B, Q, R, S, P)
    top = np.hstack([A.T @ P @ A - P + Q, A.T @ P @ B + S])
    bottom = np.hstack([(A.T @ P @ B + S).T, R + B.T @ P @ B])
    np.testing.assert_allclose(M, np.vstack([top, bottom]), rtol=1e-13, atol=1e-13)
    np.testing.assert_array_equal(M, M.T)


def test_a_dare_with_no_state_cost_is_certified_with_p_zero():
    # Q = 0, S = 0, A stable: P = 0 is the stabilizing solution, and every state is in the
    # zero-cost subspace the structured SDP removes first (an empty reduced problem).
    import workbench as wb

    A = np.array([[0.5, 0.1], [0.0, 0.4]])
    B = np.array([[1.0], [0.5]])
    cert = wb.certify_dare(A, B, np.zeros((2, 2)), np.eye(1))
    assert cert.certified, cert.verdict
    np.testing.assert_allclose(cert.P, 0.0, atol=1e-12)


def test_a_noise_free_record_of_two_states_refuses_order_three():
    # One mass (2 states), no noise: singular value 3 is round-off (1.9e-15 against 1.16), the
    # order-3 model would be fitted to it; the error names that singular value.
    import workbench as wb
    from workbench.errors import NumericalError

    p = wb.chain_plant([1.0], [2.0], [0.3], ts=0.01)
    d = wb.simulate_experiment(p, duration=20.0, seed=1)
    assert wb.identify_inertance(d.u, d.y_acc, p.ts, 2).A.shape == (2, 2)
    with pytest.raises(NumericalError, match="the data support fewer than 3 states: singular "
                                             "value 3 is"):
        wb.identify_inertance(d.u, d.y_acc, p.ts, 3)


def test_a_certificate_reports_the_tolerances_it_applied():
    import workbench as wb

    A = np.array([[0.5, 0.1], [0.0, 0.4]])
    B = np.array([[1.0], [0.5]])
    cert = wb.certify_dare(A, B, np.eye(2), np.eye(1), sdp=False,
                           tolerances={"gap": 1e-5})
    assert cert.tolerances["gap"] == 1e-5
    assert cert.tolerances["feasibility"] == wb.certificates.TOLERANCES["feasibility"]


def test_the_structured_sdp_handles_a_problem_with_no_state_cost():
    # Every state in the zero-cost subspace: the reduced problem is empty, and the structured
    # formulation itself (not the fallback of certify_dare's plan) returns P = 0.
    from workbench import certificates

    A = np.array([[0.5, 0.1], [0.0, 0.4]])
    B = np.array([[1.0], [0.5]])
    r = certificates.sdp_dare(A, B, np.zeros((2, 2)), np.eye(1), P_ref=np.zeros((2, 2)),
                              formulation="structured")
    assert r.P is not None
    np.testing.assert_allclose(r.P, 0.0, atol=1e-12)


def test_approx_refuses_a_comparison_its_default_absolute_tolerance_would_decide():
    # tests/conftest.py: pytest.approx(5e-13, rel=1e-3) passes anything from 0 to 1.5e-12
    # (pytest's default abs=1e-12); the suite's approx refuses it and asks for abs
    with pytest.raises(AssertionError, match="the default abs=1e-12 decides"):
        assert 4e-13 == pytest.approx(5e-13, rel=1e-3)
    assert 4e-13 != pytest.approx(5e-13, rel=1e-3, abs=0)
    assert 0.0 == pytest.approx(0.0, rel=1e-3)  # zero: the absolute tolerance is the point
    assert 0.5 == pytest.approx(0.5 + 1e-14, rel=1e-15)  # abs 1e-12 is still 2e-12 relative
