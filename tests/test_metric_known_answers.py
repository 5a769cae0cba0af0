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
