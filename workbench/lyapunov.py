"""Discrete Lyapunov (Stein) equations, solved accurately.

``solve_stein(A, Q)`` returns X with ``A X Aᵀ − X + Q = 0`` (scipy's convention).  scipy's
``solve_discrete_lyapunov`` uses a bilinear transformation for n ≥ 10, which loses accuracy when
A has eigenvalues near −1 (cheap-control closed loops do): on the paper's E_u = 1e-7 control loop
its relative residual was 2e-6.  SLICOT's SB03MD (through slycot) solves the Stein equation
directly by the Bartels–Stewart method on the real Schur form; one step of iterative refinement
(solve again for the residual) takes it to round-off.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg

__all__ = ["solve_stein", "stein_residual", "balancing_scales_of", "eigenvalue_roundoff"]


def balancing_scales_of(A) -> np.ndarray:
    """Power-of-two diagonal ``d`` with ``D⁻¹ A D`` balanced (LAPACK's xGEBAL, scaling only).

    The scaling is exact in floating point.  scipy's ``matrix_balance(..., permute=False)``
    casts an unset permutation array and warns; the warning is meaningless here and dropped.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="invalid value encountered in cast")
        _, (d, _) = scipy.linalg.matrix_balance(np.asarray(A, dtype=float), permute=False,
                                                separate=True)
    return d


def eigenvalue_roundoff(A) -> tuple[np.ndarray, np.ndarray]:
    """The eigenvalues of A and, for each, how far round-off can have moved it.

    First-order bound of a backward-stable eigensolver run on the exactly balanced matrix
    ``Â = D⁻¹ A D`` (:func:`balancing_scales_of`): ``δᵢ = n·ε·κᵢ·‖Â‖₂``, with ``κᵢ`` the
    eigenvalue's condition number ``‖yᵢ‖‖xᵢ‖ / |yᵢᴴxᵢ|`` (left and right eigenvectors) and ε
    the float64 unit round-off.  A closed loop whose slowest mode lies within ``δ`` of the unit
    circle is not decided by its float64 matrix: another BLAS, CPU or summation order puts the
    mode on the other side (the paper's printed-ε loop: 1 − 8.6e-13 against δ = 2.6e-11).

    Returns
    -------
    eigenvalues : (n,) complex ndarray
    delta : (n,) ndarray
        ``inf`` for an eigenvalue whose left and right eigenvectors are orthogonal to round-off
        (a defective eigenvalue: first-order bounds do not hold).
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    if n == 0:
        return np.zeros(0, complex), np.zeros(0)
    d = balancing_scales_of(A)
    Ab = A * d[None, :] / d[:, None]  # exact: d holds powers of two
    lam, vl, vr = scipy.linalg.eig(Ab, left=True, right=True)
    dots = np.abs(np.sum(vl.conj() * vr, axis=0))
    norms = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0)
    with np.errstate(divide="ignore"):
        kappa = np.where(dots > norms * np.finfo(float).eps, norms / np.maximum(dots, 1e-300),
                         np.inf)
    delta = n * np.finfo(float).eps * kappa * np.linalg.norm(Ab, 2)
    return lam, delta


def stein_residual(A, Q, X) -> float:
    """``‖A X Aᵀ − X + Q‖_F / (‖A X Aᵀ‖_F + ‖X‖_F + ‖Q‖_F)``."""
    AXA = A @ X @ A.T
    scale = np.linalg.norm(AXA) + np.linalg.norm(X) + np.linalg.norm(Q)
    return float(np.linalg.norm(AXA - X + Q) / scale) if scale > 0 else 0.0


def _sb03md(A, Q):
    from slycot import sb03md57

    # SB03MD solves op(A)ᵀ X op(A) − X = scale C; op(A) = Aᵀ gives A X Aᵀ − X = scale C.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, _, X, scale, *_ = sb03md57(np.array(A, dtype=float), C=-np.array(Q, dtype=float),
                                      dico="D", job="X", trana="T")
    return X / scale


def solve_stein(A, Q, *, refine: bool = True, balance: bool = True) -> np.ndarray:
    """Solve ``A X Aᵀ − X + Q = 0`` for symmetric Q (SLICOT SB03MD, scipy as fallback).

    With `balance` (default) the equation is solved for ``D⁻¹ X D⁻¹`` with the balanced
    ``D⁻¹ A D`` (D a power-of-two diagonal, so the transformation is exact): closed loops of
    cheap-control designs have ‖A‖ ~ 1e6 in the user's basis, where the solver loses 1e-9.

    Parameters
    ----------
    A : (n, n) array_like
    Q : (n, n) array_like
        Symmetric right-hand side.
    refine : bool
        One step of iterative refinement (default).
    balance : bool
        Solve on the exactly balanced basis (default).

    Returns
    -------
    (n, n) ndarray
        The symmetric solution X.
    """
    A = np.asarray(A, dtype=float)
    Q = (np.asarray(Q, dtype=float) + np.asarray(Q, dtype=float).T) / 2
    if balance and A.size:
        d = balancing_scales_of(A)
        Xb = solve_stein(A * d[None, :] / d[:, None], Q / np.outer(d, d), refine=refine,
                         balance=False)
        return Xb * np.outer(d, d)
    try:
        solve = _sb03md
        X = solve(A, Q)
    except Exception:  # slycot missing or failing: scipy's solver
        def solve(A_, Q_):
            return scipy.linalg.solve_discrete_lyapunov(A_, Q_)
        X = solve(A, Q)
    X = (X + X.T) / 2
    if refine and np.all(np.isfinite(X)):
        E = A @ X @ A.T - X + Q
        X = X + solve(A, (E + E.T) / 2)
        X = (X + X.T) / 2
    return X
