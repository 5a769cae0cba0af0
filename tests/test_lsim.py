"""The state-space simulation behind every record and tracking run (SLICOT TF01MD) against
scipy's dlsim, the reference it replaced."""

import numpy as np
import pytest
import scipy.signal
from numpy.testing import assert_allclose

from workbench._lsim import lsim


@pytest.mark.parametrize("n, m, p, N", [(18, 6, 8, 3000), (1, 1, 1, 10), (3, 1, 2, 1),
                                        (0, 2, 2, 5), (2, 0, 1, 4)])
def test_lsim_equals_dlsim(n, m, p, N):
    rng = np.random.default_rng(n * 100 + m * 10 + p)
    A = rng.standard_normal((n, n))
    if n:
        A *= 0.98 / max(abs(np.linalg.eigvals(A)))
    B, C, D = rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))
    u, x0 = rng.standard_normal((N, m)), rng.standard_normal(n)
    y = lsim(A, B, C, D, u, x0)
    assert y.shape == (N, p)
    if n and m:
        _, ref, _ = scipy.signal.dlsim((A, B, C, D, 1.0), u, x0=x0)
    else:  # the recursion written out: y[k] = C A^k x0 + D u[k] when nothing drives the state
        ref = np.array([C @ np.linalg.matrix_power(A, k) @ x0 + D @ u[k] for k in range(N)])
    assert_allclose(y, ref, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(ref).max()))


def test_lsim_leaves_its_arguments_alone():
    rng = np.random.default_rng(0)
    A, B, C, D = 0.5 * np.eye(2), np.ones((2, 1)), np.ones((1, 2)), np.zeros((1, 1))
    u, x0 = rng.standard_normal((7, 1)), np.array([1.0, -1.0])
    u_copy, x0_copy = u.copy(), x0.copy()
    lsim(A, B, C, D, u, x0)
    assert np.array_equal(u, u_copy) and np.array_equal(x0, x0_copy)
