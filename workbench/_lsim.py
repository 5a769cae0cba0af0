"""Output of a discrete state-space system driven by a sampled input, by SLICOT's TF01MD.

``scipy.signal.dlsim`` (and python-control's ``forced_response``, which calls it) steps the
state in a Python loop: about 1 s per 60 000 samples of an 18-state loop.  TF01MD runs the same
recursion ``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k] + D u[k]`` in Fortran (30× faster here),
and agrees with dlsim to round-off (tested).
"""

from __future__ import annotations

import numpy as np


def lsim(A, B, C, D, u, x0=None) -> np.ndarray:
    """Outputs ``y[k] = C x[k] + D u[k]`` for ``x[k+1] = A x[k] + B u[k]``, shape (N, p).

    Parameters
    ----------
    A, B, C, D : array_like
        Discrete-time state-space matrices, (n, n), (n, m), (p, n), (p, m).
    u : (N, m) array_like
        Input, one row per sample.
    x0 : (n,) array_like, optional
        Initial state (zero by default).
    """
    A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C, D))
    u = np.asarray(u, dtype=float).reshape(len(u), -1)
    n, p, N = A.shape[0], C.shape[0], u.shape[0]
    m = u.shape[1]
    x0 = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).reshape(n)
    if n == 0 or m == 0 or N == 0:
        return _lsim_python(A, B.reshape(n, m), C.reshape(p, n), D.reshape(p, m), u, x0)
    from slycot import tf01md

    _, y = tf01md(n, m, p, N, A, B, C, D, np.asfortranarray(u.T), x0.copy())
    return np.ascontiguousarray(np.asarray(y).T)


def _lsim_python(A, B, C, D, u, x0):
    """The same recursion in numpy, for the degenerate sizes TF01MD is not called with."""
    y = np.empty((u.shape[0], C.shape[0]))
    x = x0
    for k in range(u.shape[0]):
        y[k] = C @ x + D @ u[k]
        x = A @ x + B @ u[k]
    return y
