"""Discrete-time algebraic Riccati equations: one entry point for the whole design.

Solves

.. math::

    A^T X A - X - (A^T X B + S)(R + B^T X B)^{-1}(B^T X A + S^T) + Q = 0

for the stabilizing solution X and returns it with a report in the spirit of MATLAB's ``idare``
info: the relative residual, the closed-loop spectral radius, the method used and the refinement
iterations.  The sign convention is the paper's, ``u = K x``: the closed loop is ``A + B K`` with

.. math::

    K = -(R + B^T X B)^{-1} (B^T X A + S^T).

Path: scipy's generalized-Schur solver (balanced), with SLICOT's SG02AD (through slycot) as a
fallback when scipy raises, then Newton (Hewer) refinement in defect-correction form: with the
current gain ``K`` and residual ``Res(X)`` solve the Stein equation
``(A + BK)^T Δ (A + BK) − Δ + Res(X) = 0`` and set ``X ← X + Δ`` (NOTES §3: recomputing X from
scratch each step stalls, the correction form converges to round-off).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ._validation import as_matrix
from .errors import InputError, NumericalError

__all__ = ["RiccatiSolution", "solve_dare", "dare_residual"]


@dataclass(frozen=True, repr=False)
class RiccatiSolution:
    """Stabilizing solution of a DARE and its diagnostics.

    Attributes
    ----------
    X : (n, n) ndarray
        Symmetric solution.
    K : (m, n) ndarray
        Gain with the closed loop ``A + B K`` (u = K x).
    relative_residual : float
        ``‖Res(X)‖_F`` divided by the sum of the Frobenius norms of the equation's four terms.
    spectral_radius : float
        Spectral radius of ``A + B K``; < 1 for a stabilizing solution.
    method : str
        Which solver produced the initial solution.
    refinement_steps : int
        Newton corrections applied.
    name : str
        The user's name for the equation (``"control"``, ``"estimator"``, ...).
    """

    X: np.ndarray
    K: np.ndarray
    relative_residual: float
    spectral_radius: float
    method: str
    refinement_steps: int
    name: str = "dare"

    @property
    def stabilizing(self) -> bool:
        return bool(self.spectral_radius < 1.0)

    def __repr__(self) -> str:
        return (f"RiccatiSolution({self.name}: n={self.X.shape[0]}, "
                f"relative_residual={self.relative_residual:.2e}, "
                f"spectral_radius={self.spectral_radius:.12f}, method={self.method!r}, "
                f"refinement_steps={self.refinement_steps})")


def _gain(A, B, R, S, X):
    G = R + B.T @ X @ B
    return -np.linalg.solve(G, B.T @ X @ A + S.T)


def dare_residual(A, B, Q, R, S, X) -> tuple[np.ndarray, float]:
    """The DARE residual matrix and its relative size (see `RiccatiSolution`)."""
    AXA = A.T @ X @ A
    H = A.T @ X @ B + S
    G = R + B.T @ X @ B
    T = H @ np.linalg.solve(G, H.T)
    res = AXA - X - T + Q
    res = (res + res.T) / 2
    scale = (np.linalg.norm(AXA) + np.linalg.norm(X) + np.linalg.norm(T) + np.linalg.norm(Q))
    return res, float(np.linalg.norm(res) / scale) if scale > 0 else 0.0


def _initial_solution(A, B, Q, R, S):
    """Try scipy (balanced), SLICOT SG02AD (scaled), scipy (unbalanced), in that order."""
    errors = []
    try:
        return scipy.linalg.solve_discrete_are(A, B, Q, R, s=S, balanced=True), "scipy (balanced)"
    except (np.linalg.LinAlgError, ValueError) as err:
        errors.append(f"scipy (balanced): {err}")
    try:
        from slycot import sg02ad

        n, m = B.shape
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            out = sg02ad("D", "B", "N", "U", "N", "G", "S", "R", n, m, 0, A, np.eye(n), B, Q, R,
                         S)
        note = " (warned: inaccurate, refined below)" if caught else ""
        return out[1], "slycot SG02AD (scaled)" + note
    except ImportError:  # pragma: no cover - slycot is a dependency
        errors.append("slycot: not installed")
    except Exception as err:  # slycot raises its own error classes
        errors.append(f"SLICOT SG02AD: {' '.join(str(err).split())}")
    try:
        return (scipy.linalg.solve_discrete_are(A, B, Q, R, s=S, balanced=False),
                "scipy (unbalanced)")
    except (np.linalg.LinAlgError, ValueError) as err:
        errors.append(f"scipy (unbalanced): {err}")
    raise NumericalError("no DARE solution was found; " + "; ".join(errors))


def solve_dare(A, B, Q, R, S=None, *, name: str = "dare", refine: bool = True,
               max_refinement_steps: int = 20, require_stabilizing: bool = True
               ) -> RiccatiSolution:
    """Stabilizing solution of the discrete-time algebraic Riccati equation.

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
    Q : (n, n) array_like
        Symmetric state weight.
    R : (m, m) array_like
        Symmetric positive definite input weight.
    S : (n, m) array_like, optional
        Cross weight; zero when omitted.
    name : str, keyword-only
        Name used in messages and the report (for the estimator equation, pass the dual data
        ``A.T, C.T, V, W, N`` and ``name="estimator"``).
    refine : bool, keyword-only
        Apply Newton refinement (default).
    require_stabilizing : bool, keyword-only
        Raise :class:`NumericalError` if the solution found is not stabilizing (default).  With
        False the solution is returned and its spectral radius tells the story (used to show the
        paper's as-printed estimator, which has a unit-circle pole).

    Returns
    -------
    RiccatiSolution

    Raises
    ------
    InputError
        On malformed or inconsistent matrices, asymmetric Q or R, or R not positive definite.
    NumericalError
        If no stabilizing solution is found.
    """
    A = as_matrix(A, "A", square=True)
    n = A.shape[0]
    B = as_matrix(B, "B", shape=(n, None))
    m = B.shape[1]
    Q = as_matrix(Q, "Q", shape=(n, n))
    R = as_matrix(R, "R", shape=(m, m))
    S = np.zeros((n, m)) if S is None else as_matrix(S, "S", shape=(n, m))
    for mat, label in ((Q, "Q"), (R, "R")):
        if not np.allclose(mat, mat.T, rtol=1e-10, atol=1e-14 * max(1.0, np.linalg.norm(mat))):
            raise InputError(f"{name}: matrix {label} should be symmetric.")
    Q, R = (Q + Q.T) / 2, (R + R.T) / 2
    if np.min(np.linalg.eigvalsh(R)) <= 0:
        raise InputError(f"{name}: R should be positive definite; its smallest eigenvalue is "
                         f"{np.min(np.linalg.eigvalsh(R)):.3g}.")
    X, method = _initial_solution(A, B, Q, R, S)
    X = (X + X.T) / 2
    res, rel = dare_residual(A, B, Q, R, S, X)
    steps = 0
    if refine:
        for _ in range(max_refinement_steps):
            K = _gain(A, B, R, S, X)
            Acl = A + B @ K
            if max(abs(np.linalg.eigvals(Acl))) >= 1:
                break  # the Stein equation has no unique solution; keep what we have
            delta = scipy.linalg.solve_discrete_lyapunov(Acl.T, res)
            X_new = X + (delta + delta.T) / 2
            res_new, rel_new = dare_residual(A, B, Q, R, S, X_new)
            if not rel_new < rel:
                break
            X, res, rel = X_new, res_new, rel_new
            steps += 1
            if rel < 1e-15:
                break
    K = _gain(A, B, R, S, X)
    rho = float(max(abs(np.linalg.eigvals(A + B @ K))))
    if require_stabilizing and not rho < 1:
        raise NumericalError(f"{name}: the Riccati solution is not stabilizing (spectral radius "
                             f"of the closed loop {rho:.15f} >= 1): a mode on or outside the unit "
                             f"circle is uncontrollable or unobservable in the cost.")
    return RiccatiSolution(X=X, K=K, relative_residual=rel, spectral_radius=rho, method=method,
                           refinement_steps=steps, name=name)
