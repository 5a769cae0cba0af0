"""Discrete-time algebraic Riccati equations: one entry point for the whole design.

Solves

.. math::

    A^T X A - X - (A^T X B + S)(R + B^T X B)^{-1}(B^T X A + S^T) + Q = 0

for the stabilizing solution X and returns it with a report in the spirit of MATLAB's ``idare``
info: the relative residual, the closed-loop spectral radius, the method used and the refinement
iterations.  The sign convention is the paper's, ``u = K x``: the closed loop is ``A + B K`` with

.. math::

    K = -(R + B^T X B)^{-1} (B^T X A + S^T).

Path: scipy's generalized-Schur solver (balanced), then SLICOT's SG02AD (through slycot, with
its scaling on), then scipy unbalanced; each initial solution gets Newton (Hewer) refinement in
defect-correction form: with the current gain ``K`` and residual ``Res(X)`` solve the Stein
equation ``(A + BK)^T Δ (A + BK) − Δ + Res(X) = 0`` and set ``X ← X + Δ`` (NOTES §3:
recomputing X from scratch each step stalls, the correction form converges to round-off).  The
next solver is tried only when a solver raises, returns a non-stabilizing solution or cannot be
refined to a relative residual of 1e-13; when all three fail on the user's basis they are tried
again on an exactly balanced one (power-of-two state scaling from LAPACK's balancing of A); the
best solution found is returned.  When none is
stabilizing, :func:`diagnose_no_solution` says why.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from . import _arb
from ._results import Result
from ._validation import as_dare_data, as_matrix
from .errors import InputError, NumericalError
from .lyapunov import balancing_scales_of, solve_stein

__all__ = ["RiccatiSolution", "solve_dare", "dare_residual", "diagnose_no_solution",
           "dare_reference", "balancing_scales", "rescale_dare"]


@dataclass(frozen=True, repr=False, eq=False)
class RiccatiSolution(Result):
    """Stabilizing solution of a DARE and its diagnostics (in the spirit of MATLAB's ``idare``).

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
    scaling : str
        The scaling the initial solver used (``"balanced"``, ``"SLICOT scaling"``, ``"none"``).
    accuracy_estimate : float
        First-order estimate of the relative forward error, ``‖Res‖_F ‖G‖_2 / ‖X‖_F`` with
        ``(A + BK)ᵀ G (A + BK) − G + I = 0``: a residual ``E`` moves X by the solution of the
        Stein equation driven by E, and ``‖G‖`` bounds that map.  Large when A + BK has poles
        near the unit circle (the slow modes of NOTES §2 item 3).
    attempts : tuple of str
        Every solver tried, with its outcome, in order.
    """

    X: np.ndarray
    K: np.ndarray
    relative_residual: float
    spectral_radius: float
    method: str
    refinement_steps: int
    name: str = "dare"
    scaling: str = "none"
    accuracy_estimate: float = float("nan")
    attempts: tuple = ()

    @property
    def stabilizing(self) -> bool:
        return bool(self.spectral_radius < 1.0)

    def __repr__(self) -> str:
        return (f"RiccatiSolution({self.name}: n={self.X.shape[0]}, "
                f"relative_residual={self.relative_residual:.2e}, "
                f"spectral_radius={self.spectral_radius:.12f}, method={self.method!r}, "
                f"scaling={self.scaling!r}, refinement_steps={self.refinement_steps}, "
                f"accuracy_estimate={self.accuracy_estimate:.1e})")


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


def balancing_scales(A, B, R, S, P):
    """Power-of-two state and input scales ``(d, e)`` for a DARE at a solution P.

    ``d`` balances the closed loop ``A + BK`` (LAPACK's balancing), ``e`` brings the diagonal of
    ``R + BᵀPB`` near one.  With ``x = diag(d) ξ`` and ``u = diag(e) ν`` the transformation is
    exact in floating point and the DARE and its LMI transform by congruence.

    Parameters
    ----------
    A, B, R, S : ndarray
        The DARE's data.
    P : ndarray
        The solution at which the closed loop A + BK is balanced.

    Returns
    -------
    (n,) ndarray
        Powers of two; the similarity with them is exact in floating point.
    """
    G = R + B.T @ P @ B
    K = -np.linalg.solve(G, B.T @ P @ A + S.T)
    d = balancing_scales_of(A + B @ K)
    e = 2.0 ** np.round(-0.5 * np.log2(np.maximum(np.abs(np.diag(G)), 1e-300)))
    return d, e


def rescale_dare(A, B, Q, R, S, d, e=None):
    """The DARE's data in the basis ``x = diag(d) ξ``, ``u = diag(e) ν``.

    With powers of two in `d` and `e` the transformation is exact; a solution P becomes
    ``P * outer(d, d)`` and a gain K becomes ``K * d / e[:, None]``.

    Parameters
    ----------
    A, B, Q, R, S : ndarray
        The DARE's data.
    d : (n,) ndarray
        State scales.
    e : (m,) ndarray, optional
        Input scales (ones by default).
    """
    e = np.ones(B.shape[1]) if e is None else e
    return (A * d[None, :] / d[:, None], B * e[None, :] / d[:, None], Q * np.outer(d, d),
            R * np.outer(e, e), S * np.outer(d, e))


def _scipy(balanced):
    def solve(A, B, Q, R, S):
        return scipy.linalg.solve_discrete_are(A, B, Q, R, s=S, balanced=balanced), ""
    return solve


def _slicot(A, B, Q, R, S):
    from slycot import sg02ad

    n, m = B.shape
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = sg02ad("D", "B", "N", "U", "N", "G", "S", "R", n, m, 0, A, np.eye(n), B, Q, R, S)
    return out[1], " (warned: inaccurate, refined below)" if caught else ""


#: The initial solvers, in the order tried: (label, scaling, function).
_SOLVERS = (
    ("scipy (balanced)", "balanced", _scipy(True)),
    ("slycot SG02AD (scaled)", "SLICOT scaling", _slicot),
    ("scipy (unbalanced)", "none", _scipy(False)),
)


def _refine(A, B, Q, R, S, X, max_steps):
    """Newton (Hewer) refinement in defect-correction form; returns X, residual, rel, steps."""
    res, rel = dare_residual(A, B, Q, R, S, X)
    steps = 0
    for _ in range(max_steps):
        K = _gain(A, B, R, S, X)
        Acl = A + B @ K
        if max(abs(np.linalg.eigvals(Acl))) >= 1:
            break  # the Stein equation has no unique solution; keep what we have
        delta = solve_stein(Acl.T, res, refine=False)
        X_new = X + (delta + delta.T) / 2
        res_new, rel_new = dare_residual(A, B, Q, R, S, X_new)
        if not rel_new < rel:
            break
        X, res, rel = X_new, res_new, rel_new
        steps += 1
        if rel < 1e-15:
            break
    return X, res, rel, steps


#: Above this first-order accuracy estimate (:func:`_accuracy_estimate`) :func:`solve_dare`
#: adds Newton steps whose residual is evaluated in extended precision: the double-precision
#: residual of an ill-conditioned equation stalls at round-off while X is still far off
#: (measured on a paper design, E_u = 1e-6, estimate 0.13: 1.4e-6 from the 40-digit
#: reference after the double-precision refinement, 2.4e-12 after the extended steps).
#: Below it the double-precision X is kept: the paper's estimator equations (estimate 5e-8)
#: are 3e-11 from the reference already, and refining the tutorial's chain estimator
#: (5.4e-8) moved its closed loop to where Clarabel stops on the H2 LMI.
EXTENDED_ACCURACY = 1e-6

#: Largest double-precision relative residual with which the extended steps' X replaces the
#: double-precision one (the workbench's residual target for solve_dare).
EXTENDED_RESIDUAL = 1e-12

#: numpy's long double carries more digits than double on this platform (80-bit x87 on
#: x86-64 Linux; on some platforms it is double itself and the extended steps are skipped).
_LONGDOUBLE_IS_EXTENDED = bool(np.finfo(np.longdouble).eps < np.finfo(float).eps)


def _refine_extended(A, B, Q, R, S, X, max_steps: int = 4) -> tuple[np.ndarray, int]:
    """Newton corrections with the residual in long double (:func:`dare_reference`'s idea at
    numpy's extended precision), in the power-of-two balanced basis of the closed loop.

    Returns ``(X, steps)``: the corrections are kept while they shrink (the iteration
    converges to the solution of the double-precision data, to about eps of it, where the
    double-precision residual cannot see the difference); none if the first does not.
    """
    d, e = balancing_scales(A, B, R, S, X)
    A, B, Q, R, S = rescale_dare(A, B, Q, R, S, d, e)
    X = X * np.outer(d, d)
    ld = np.longdouble
    Al, Bl, Ql, Rl, Sl = (np.asarray(M, dtype=float).astype(ld) for M in (A, B, Q, R, S))
    eye = np.eye(B.shape[1], dtype=ld)
    steps, last = 0, np.inf
    for _ in range(max_steps):
        Xl = X.astype(ld)
        H = Al.T @ Xl @ Bl + Sl
        G = Rl + Bl.T @ Xl @ Bl
        Gi = np.linalg.inv(G.astype(float)).astype(ld)
        Gi = Gi + Gi @ (eye - G @ Gi)  # one refinement: the inverse to long-double accuracy
        res = (Al.T @ Xl @ Al - Xl - H @ Gi @ H.T + Ql).astype(float)
        res = (res + res.T) / 2
        Acl = A + B @ _gain(A, B, R, S, X)
        if not max(abs(np.linalg.eigvals(Acl))) < 1:
            break
        delta = solve_stein(Acl.T, res)
        size = float(np.linalg.norm(delta)) / max(float(np.linalg.norm(X)), 1e-300)
        if not size < last:
            break
        X, last, steps = X + (delta + delta.T) / 2, size, steps + 1
        if size < 1e-15:
            break
    return X / np.outer(d, d), steps


def _accuracy_estimate(Acl, res, X) -> float:
    if not max(abs(np.linalg.eigvals(Acl))) < 1:
        return float("inf")
    G = solve_stein(Acl.T, np.eye(Acl.shape[0]))
    nx = np.linalg.norm(X)
    return float(np.linalg.norm(res) * np.linalg.norm(G, 2) / nx) if nx > 0 else 0.0


def diagnose_no_solution(A, B, Q, R, S, *, tol: float = 1e-9) -> str:
    """Why a DARE has no stabilizing solution, in words.

    Checks, in order: a mode with ``|λ| ≥ 1`` that B cannot reach (not stabilizable); a mode on the
    unit circle that the cost ``[Q S]`` does not see (unobservable unit-circle mode); otherwise
    the distance of the symplectic pencil's eigenvalues from the unit circle.
    """
    n, m = B.shape
    lam, vecs = np.linalg.eig(A)
    scale = max(float(np.linalg.norm(A)), float(np.linalg.norm(B)), 1.0)
    for k in np.argsort(-np.abs(lam)):
        if abs(lam[k]) < 1 - tol:
            break
        sv = np.linalg.svd(np.hstack([A - lam[k] * np.eye(n), B]), compute_uv=False)
        if sv[-1] < 1e-10 * scale:
            return (f"(A, B) is not stabilizable: the mode λ = {lam[k]:.6g} (|λ| = "
                    f"{abs(lam[k]):.12f}) cannot be reached by B")
    cost = np.vstack([Q, S.T])
    cscale = max(float(np.linalg.norm(cost)), 1e-300)
    for k in np.argsort(np.abs(np.abs(lam) - 1)):
        if abs(abs(lam[k]) - 1) > tol:
            break
        if np.linalg.norm(cost @ vecs[:, k]) < 1e-10 * cscale:
            return (f"the mode λ = {lam[k]:.6g} on the unit circle is unobservable in the cost "
                    "[Q S]: no feedback that minimizes the cost moves it")
    # Symplectic pencil  [[A, 0, B], [-Q, I, -S], [S^T, 0, R]] - z [[I, 0, 0], [0, A^T, 0],
    # [0, -B^T, 0]]: its finite eigenvalues come in pairs (λ, 1/λ).
    H = np.block([[A, np.zeros((n, n)), B], [-Q, np.eye(n), -S], [S.T, np.zeros((m, n)), R]])
    J = np.block([[np.eye(n), np.zeros((n, n + m))],
                  [np.zeros((n, n)), A.T, np.zeros((n, m))],
                  [np.zeros((m, n)), -B.T, np.zeros((m, m))]])
    ev = scipy.linalg.eigvals(H, J)
    ev = ev[np.isfinite(ev)]
    closest = float(np.min(np.abs(np.abs(ev) - 1))) if ev.size else float("nan")
    return ("the symplectic pencil has eigenvalues on or near the unit circle (closest: "
            f"||λ| − 1| = {closest:.2e}), so no stabilizing solution can be computed")


def hamiltonian_balancing_scales(A, B, Q, R, S) -> np.ndarray | None:
    """Power-of-two state scales ``d`` (``x = diag(d) ξ``) that balance the DARE's Hamiltonian
    ``[[Ã, G], [Q̃, Ãᵀ]]`` (``G = B R⁻¹ Bᵀ``, ``Ã = A − B R⁻¹ Sᵀ``, ``Q̃ = Q − S R⁻¹ Sᵀ``).

    Balancing A alone cannot undo a scaling across blocks that A does not couple (a plant and
    its filters); the Hamiltonian couples them through B and Q.  xGEBAL gives free scales
    ``(t₁, t₂)``; a state scaling needs ``t₂ = 1/t₁``, so ``d = 2^round(log₂ √(t₁/t₂))``.
    Measured: on the paper's control equation scaled by 2^±20, no solver succeeds in the user's
    basis or A's balanced basis with single-threaded BLAS, and all do in this one.

    Returns
    -------
    ndarray or None
        The scales, or None when R is singular.
    """
    n = A.shape[0]
    try:
        RiB = np.linalg.solve(R, B.T)
        RiS = np.linalg.solve(R, S.T)
    except np.linalg.LinAlgError:
        return None
    H = np.block([[np.abs(A - B @ RiS), np.abs(B @ RiB)],
                  [np.abs(Q - S @ RiS), np.abs((A - B @ RiS).T)]])
    if not np.all(np.isfinite(H)):
        return None
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="invalid value encountered in cast")
        _, (t, _) = scipy.linalg.matrix_balance(H, permute=False, separate=True)
    return 2.0 ** np.round(0.5 * (np.log2(t[:n]) - np.log2(t[n:])))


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
    max_refinement_steps : int, keyword-only
        Largest number of Newton corrections.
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
    A, B, Q, R, S, n, m = as_dare_data(A, B, Q, R, S)
    for mat, label in ((Q, "Q"), (R, "R")):
        atol = 1e-14 * max(1.0, float(np.linalg.norm(mat)))
        if not np.allclose(mat, mat.T, rtol=1e-10, atol=atol):
            raise InputError(f"{name}: matrix {label} should be symmetric.")
    Q, R = (Q + Q.T) / 2, (R + R.T) / 2
    r_min = float(np.min(np.linalg.eigvalsh(R))) if m else 1.0
    if r_min < -1e-14 * max(1.0, float(np.linalg.norm(R))):
        raise InputError(f"{name}: R should be positive semidefinite (positive definite for a "
                         f"regular problem); its smallest eigenvalue is {r_min:.3g}.")
    best = None
    attempts = []
    d_bal = balancing_scales_of(A)
    bases = [("", np.ones(n))]
    if not np.all(d_bal == 1):
        bases.append((" on the balanced state basis", d_bal))
    d_ham = hamiltonian_balancing_scales(A, B, Q, R, S)
    if d_ham is not None and not np.all(d_ham == 1) and not np.array_equal(d_ham, d_bal):
        bases.append((" on the Hamiltonian-balanced state basis", d_ham))
    done = False
    for basis_label, d in bases:
        Ab, Bb, Qb, _, Sb = rescale_dare(A, B, Q, R, S, d)
        for label, scaling, solver in _SOLVERS:
            label = label + basis_label
            try:
                Xb, note = solver(Ab, Bb, Qb, R, Sb)
            except ImportError:  # pragma: no cover - slycot is a dependency
                attempts.append(f"{label}: not installed")
                continue
            except Exception as err:  # scipy: LinAlgError/ValueError; slycot: its own classes
                attempts.append(f"{label}: {' '.join(str(err).split())}")
                continue
            if not np.all(np.isfinite(Xb)):
                attempts.append(f"{label}: returned NaN or Inf")
                continue
            X0 = Xb / np.outer(d, d)
            X0 = (X0 + X0.T) / 2
            try:
                if refine:
                    X, res, rel, steps = _refine(A, B, Q, R, S, X0, max_refinement_steps)
                else:
                    (res, rel), X, steps = dare_residual(A, B, Q, R, S, X0), X0, 0
                K = _gain(A, B, R, S, X)
            except np.linalg.LinAlgError:
                attempts.append(f"{label}: R + BᵀXB is singular at the solution found")
                continue
            rho = float(max(abs(np.linalg.eigvals(A + B @ K))))
            attempts.append(f"{label}: relative residual {rel:.1e}, spectral radius {rho:.12f}")
            sc = scaling + (" + state balancing" if basis_label else "")
            candidate = (rho < 1, -rel, X, K, rho, res, rel, steps, label + note, sc)
            if best is None or candidate[:2] > best[:2]:
                best = candidate
            if rho < 1 and rel <= 1e-13:
                done = True  # accurate and stabilizing: no need to try further
                break
        if done:
            break
    if best is None:
        raise NumericalError(f"{name}: no DARE solution was found ("
                             + "; ".join(attempts) + "); "
                             + diagnose_no_solution(A, B, Q, R, S) + ".")
    _, _, X, K, rho, res, rel, steps, method, scaling = best
    if require_stabilizing and not rho < 1:
        raise NumericalError(f"{name}: the Riccati solution is not stabilizing (spectral radius "
                             f"of the closed loop {rho:.15f} >= 1): "
                             + diagnose_no_solution(A, B, Q, R, S) + ".")
    accuracy = _accuracy_estimate(A + B @ K, res, X)
    if refine and rho < 1 and accuracy > EXTENDED_ACCURACY and _LONGDOUBLE_IS_EXTENDED:
        try:
            X_ext, ext_steps = _refine_extended(A, B, Q, R, S, X)
            K_ext = _gain(A, B, R, S, X_ext)
            rho_ext = float(max(abs(np.linalg.eigvals(A + B @ K_ext))))
            res_ext, rel_ext = dare_residual(A, B, Q, R, S, X_ext)
        except np.linalg.LinAlgError:  # a singular R + BᵀXB on the way: keep the double X
            ext_steps, rho_ext, rel_ext = 0, np.inf, np.inf
        # the accurate X, rounded to double, can have a larger double-precision residual than
        # the X that double-precision Newton left (whose errors offset the rounding): kept
        # within the residual target (measured on the paper's E_u = 1e-7 control equation:
        # residual 2.5e-13 -> 1.1e-12 for a P error 7e-9 -> 4.9e-12, so it is not taken there)
        if ext_steps and rho_ext < 1 and rel_ext <= max(rel, EXTENDED_RESIDUAL):
            X, K, rho, steps = X_ext, K_ext, rho_ext, steps + ext_steps
            res, rel = res_ext, rel_ext
            accuracy = _accuracy_estimate(A + B @ K, res, X)
            method += f" + {ext_steps} extended-precision Newton step(s)"
    return RiccatiSolution(X=X, K=K, relative_residual=rel, spectral_radius=rho, method=method,
                           refinement_steps=steps, name=name, scaling=scaling,
                           accuracy_estimate=accuracy, attempts=tuple(attempts))


def dare_reference(A, B, Q, R, S=None, X0=None, *, digits: int = 40, steps: int = 6
                   ) -> tuple[np.ndarray, float]:
    """A reference solution for verification: Newton refinement with extended-precision residuals.

    Each step evaluates the residual ``Res(X)`` in `digits`-digit ball arithmetic (Arb) for the
    float64 data and solves the Stein correction in double precision; the correction's relative
    error is κ·eps of a small quantity, so the iteration converges to the solution of the
    float64 data rounded to double, even where the double-precision residual stalls at
    round-off.  Returns ``(X, history)``: the residual norm relative to ‖X‖, evaluated in
    extended precision, before each step and after the last.  That residual does not fall
    below the effect of rounding X itself to double (‖AᵀEA‖ for the rounding E, 1e-13 of ‖X‖
    on the paper's E_u = 1e-6 control equation), while X keeps converging.  For studies and
    tests.
    """
    A, B, Q, R, S, n, m = as_dare_data(A, B, Q, R, S)
    X = solve_dare(A, B, Q, R, S).X if X0 is None else as_matrix(X0, "X0", shape=(n, n))
    # Work in the exactly (power-of-two) balanced basis of the closed loop: in the user's basis
    # ‖A + BK‖ can be 1e6, and the rounding of X alone then leaves a residual of 1e-13.
    try:
        d, e = balancing_scales(A, B, R, S, X)
    except np.linalg.LinAlgError as exc:
        raise NumericalError("dare_reference: R + BᵀXB is singular at the starting point X0; "
                             "the gain, and Newton's step, are not defined there.") from exc
    A, B, Q, R, S = rescale_dare(A, B, Q, R, S, d, e)
    X = X * np.outer(d, d)
    history = []
    for step in range(steps + 1):
        res = _arb.evaluate(functools.partial(_residual_balls, A, B, Q, R, S, X, digits),
                            digits, f"the {digits}-digit DARE residual", "R + BᵀXB is singular")
        res = (res + res.T) / 2
        history.append(float(np.linalg.norm(res) / max(float(np.linalg.norm(X)), 1e-300)))
        if step == steps:
            break
        K = _gain(A, B, R, S, X)
        delta = solve_stein((A + B @ K).T, res)
        X = X + (delta + delta.T) / 2
    return X / np.outer(d, d), history  # type: ignore[return-value]  # (X, list), as documented


def _residual_balls(A, B, Q, R, S, X, digits, dps):
    """``AᵀXA − X − (AᵀXB + S)(R + BᵀXB)⁻¹(AᵀXB + S)ᵀ + Q`` in ball arithmetic, and its excess.

    The excess (see :mod:`workbench._arb`) measures each radius against `digits` digits of the
    magnitude of the terms summed, which the residual cancels to a small difference.
    """
    Am, Bm, Qm, Rm, Sm, Xm = (_arb.arb_matrix(M) for M in (A, B, Q, R, S, X))
    H = Am.transpose() * Xm * Bm + Sm
    G = Rm + Bm.transpose() * Xm * Bm
    HGH = H * G.solve(H.transpose(), nonstop=True)
    res = Am.transpose() * Xm * Am - Xm - HGH + Qm
    value = _arb.midpoints(res)
    aA, aX = np.abs(A), np.abs(X)
    scale = aA.T @ aX @ aA + aX + _arb.magnitudes(HGH) + np.abs(Q)
    return value, _arb.excess(value, _arb.radii(res), scale, digits)
