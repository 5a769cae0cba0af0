"""Discrete Lyapunov (Stein) equations, solved accurately.

``solve_stein(A, Q)`` returns X with ``A X Aᵀ − X + Q = 0`` (scipy's convention).  scipy's
``solve_discrete_lyapunov`` uses a bilinear transformation for n ≥ 10, which loses accuracy when
A has eigenvalues near −1 (cheap-control closed loops do): on the paper's E_u = 1e-7 control loop
its relative residual was 2e-6.  SLICOT's SB03MD (through slycot) solves the Stein equation
directly by the Bartels–Stewart method on the real Schur form; one step of iterative refinement
(solve again for the residual) takes it to round-off.  On slow loops a residual in double
precision is lost in the rounding of its terms; ``extended=True`` refines twice on a residual in
extended precision (the H2 norms use it).
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg

__all__ = ["solve_stein", "stein_residual", "balancing_scales_of", "eigenvalue_roundoff",
           "gramian_factor"]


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


def solve_stein(A, Q, *, refine: bool = True, balance: bool = True,
                extended: bool = False) -> np.ndarray:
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
        One step of iterative refinement on a double-precision residual (default).
    extended : bool
        Refine instead with `EXTENDED_REFINEMENT_STEPS` solves for the residual evaluated in
        extended precision (long double, or 40-digit ball arithmetic): for values computed
        from X (H2 norms), where a slow loop's residual in double precision is lost in the
        rounding of ``A X Aᵀ``.  Not the default: the Riccati refinements and the bases built
        on Gramians do not need it, and their results (and every design and report built on
        them) would move at round-off.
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
                         balance=False, extended=extended)
        return Xb * np.outer(d, d)
    try:
        solve = _sb03md
        X = solve(A, Q)
    except Exception:  # slycot missing or failing: scipy's solver
        def solve(A_, Q_):
            return scipy.linalg.solve_discrete_lyapunov(A_, Q_)
        X = solve(A, Q)
    X = (X + X.T) / 2
    if extended and np.all(np.isfinite(X)):
        for _ in range(EXTENDED_REFINEMENT_STEPS):
            X = X + solve(A, _extended_residual(A, X, Q))
            X = (X + X.T) / 2
    elif refine and np.all(np.isfinite(X)):
        E = A @ X @ A.T - X + Q
        X = X + solve(A, (E + E.T) / 2)
        X = (X + X.T) / 2
    return X


def gramian_factor(W) -> np.ndarray | None:
    """Lower Cholesky factor of a Gramian, or None when it is singular to working precision.

    Singular means an eigenvalue at most ``10 n ε`` of the largest (the absolute accuracy of a
    symmetric eigenvalue is about ε‖W‖), or a failed factorization.  A failed Cholesky alone is
    not a rank test: how the round-off of a zero eigenvalue falls decides it.  Refined on
    extended-precision residuals, the Gramians of the non-minimal one-mass LQG controller of the
    error corpus came out positive definite (relative eigenvalues 2.7e-19 and 4.6e-38).
    """
    W = (np.asarray(W, dtype=float) + np.asarray(W, dtype=float).T) / 2
    n = W.shape[0]
    e = np.linalg.eigvalsh(W)
    if not (n and np.all(np.isfinite(e)) and e[0] > 10 * n * np.finfo(float).eps * e[-1]):
        return None
    try:
        return np.linalg.cholesky(W)
    except np.linalg.LinAlgError:
        return None


#: Steps of the extended refinement of :func:`solve_stein`.  Measured on the closed loop of the
#: 3-mass chain design of the CLI tests (a pole at 1 − 2.5e-9, ‖X‖ = 6e14 against ‖Q‖ = 4e6):
#: the H2 norm from X is 3.7e-6 off the 40-digit doubling unrefined, 2.8e-6 after one step on a
#: double residual; on extended residuals 2.4e-6 after one step, 0.6e-10 to 1.6e-10 after two.
#: On the paper LQG's loop: 5.6e-8 after one, 1e-9 to 5e-9 after two, up to 9e-9 after three
#: (the floor is the rounding of X; one or two BLAS threads, long double or 40-digit balls).
EXTENDED_REFINEMENT_STEPS = 2


#: Significand bits of numpy's long double (64 for the x87 extended format of x86 Linux, 53
#: where it is a double, as on ARM macOS or Windows).
LONGDOUBLE_BITS = np.finfo(np.longdouble).nmant + 1


def _extended_residual(A, X, Q) -> np.ndarray:
    """``A X Aᵀ − X + Q`` of float64 matrices in extended precision, rounded once to double and
    symmetrized: numpy's 64-bit-significand long double where the platform has it (0.3 ms at
    n = 24), else 40-digit ball arithmetic (python-flint, 4 ms).

    In double precision the residual of a slow loop's Gramian is lost in the rounding of its
    terms (‖A X Aᵀ‖ ≈ ‖X‖ ≫ ‖Q‖), and refinement on it cannot go below the error it started from;
    11 more bits put the rounding of the terms (2⁻⁶⁴‖A‖²‖X‖) far below that of X itself.
    """
    if LONGDOUBLE_BITS >= 64:
        Al, Xl = A.astype(np.longdouble), X.astype(np.longdouble)
        E = (Al @ Xl @ Al.T - Xl + Q.astype(np.longdouble)).astype(float)
    else:
        from . import _arb

        flint = _arb._flint()
        with flint.ctx.workdps(40):
            Aa, Xa = _arb.arb_matrix(A), _arb.arb_matrix(X)
            E = _arb.midpoints(Aa * Xa * Aa.transpose() - Xa + _arb.arb_matrix(Q))
    return (E + E.T) / 2
