"""Convex certificates for DARE solutions (cvxpy + Clarabel); design-level ones are in
:mod:`workbench.stability`.

A stabilizing DARE solution ``P`` is the maximal element of the LMI set

.. math::

    M(P) = \\begin{bmatrix} A^T P A - P + Q & A^T P B + S \\\\
                           B^T P A + S^T & R + B^T P B \\end{bmatrix} \\succeq 0,

so it solves the SDP ``maximize tr(P) s.t. M(P) ⪰ 0``.  Its Lagrange dual is
``minimize tr(N₀ Z) s.t. E Z Eᵀ − F Z Fᵀ = I, Z ⪰ 0`` with ``N₀ = [[Q, S], [Sᵀ, R]]``,
``E = [I 0]`` and ``F = [A B]``; the duality gap of a pair is ``tr(Z M(P))``.  Two certificates
come from this:

**The closed-form dual certificate.**  With ``K`` the gain of P and ``W`` the solution of the
closed-loop Lyapunov equation ``W − (A + BK) W (A + BK)ᵀ = I``, the matrix
``Z = [I; K] W [I; K]ᵀ`` is dual feasible (``W ⪰ I`` when A + BK is stable) and its gap is
``tr(W Res(P))``, because ``[I; K]ᵀ M(P) [I; K] = Res(P)`` for the gain of P.  Every P' in the
LMI set then has ``tr(P') ≤ tr(P) + gap``: a feasible P with a small gap is the maximal solution
up to that gap.  This costs one Lyapunov solve (milliseconds at n = 200), and everything is checked
in numpy: the eigenvalues of M(P), of W and the Lyapunov residual.

**The primal SDP**, solved with cvxpy and Clarabel in a formulation that works on this problem
class, found by measurement on the paper's 12-state augmented problems, where the naive form
(the LMI as written, default tolerances) fails outright:

1. *States with zero cost-to-go are removed.*  The largest A-invariant subspace inside
   ``ker [Q; Sᵀ]`` (G_bp and bias-model states in the control equation, plant states in the
   estimator equation, which no noise drives) carries P = 0 exactly, so the LMI there has only
   zero rows and the SDP has no interior.  It is found from (A, Q, S) alone by an orthogonal
   staircase, and only double-checked against P_ref (if P_ref does not vanish there, nothing
   is removed).
2. *A basis change makes the reference solution of order one*: whitening it
   (``Tᵀ P_ref T = I``, eigenvalues floored at ``floor · λ_max``) for small problems, or a
   block-diagonal basis of A with Jacobi scaling, whose sparse LMI is 10× faster at n = 48; and
   *the inputs are scaled* so that ``R + Bᵀ P_ref B = I``: the cheap-control weight
   E_u² = 1e-14 and the state weights meet at one scale.  The reference is the DARE solution
   being certified; it only conditions the problem (the SDP is exact in any basis), and the
   answer is mapped back and checked in the original coordinates, so a wrong reference cannot
   produce a false certificate (a 1 % wrong reference still gives the right P).
3. *Clarabel at tight tolerances* (1e-10 gap and feasibility): its iterates are infeasible by the
   feasibility tolerance, and along closed-loop modes near the unit circle that error is
   amplified by 1/(1 − ρ²).
4. *Where even that fails* (the paper's estimator equation: closed-loop pole 1 − 2.5e-9, an LMI
   interior 2.3e-9 wide, no basis above converges), *the SDP is written in the correction*
   ``Δ = P − P_k`` around a center ``P_k`` and re-centered, as in iterative refinement.  With
   ``K_k`` the gain of ``P_k`` and the congruence ``N = [[I, 0], [K_k, I]]``,
   ``Nᵀ M(P_k + Δ) N = Nᵀ M(P_k) N + [[A_clᵀ Δ A_cl − Δ, A_clᵀ Δ B], [Bᵀ Δ A_cl, Bᵀ Δ B]]``
   exactly, for any ``K_k``; the constant term, whose upper-left block is the Riccati residual
   of ``P_k``, is evaluated in extended precision (``numpy.longdouble``: 80 bits on x86-64
   Linux) in the user's data, ``Δ = δ X`` with ``δ`` the residual's norm, and the first block
   row and column are divided by ``√δ``, so Clarabel sees data of order one.  Each step is the
   same SDP (maximize tr P over the same LMI set), so the answer does not depend on the
   center in exact arithmetic.  Numerically Clarabel converges when the center is within about
   1e-9 to 1e-8 (relative) of the solution, which every DARE solution here is: the LMI's
   interior is 2.3e-9 wide in the whitened basis, the scaling by δ widens it to roughly
   2.3e-9/δ, so the correction problem is well posed only while δ is below that width.  From
   a 1e-7, 1e-6 or 1e-4 wrong center it stops ("insufficient progress") rather than agreeing;
   on the tests' random systems, whose interior is wide, it returns from a 1e-3 wrong center to
   round-off in two or three steps.
   On the estimator equation it returns P 3.7e-14 from the 40-digit reference in two steps
   (the DARE solution is 1.4e-10 from it).  ``formulation="auto"`` uses it after the others.

Solver status is never the verdict: the returned P is checked independently (eigenvalues of M(P),
its Riccati residual, its distance to the DARE solution).
"""

from __future__ import annotations

import contextlib
import contextvars
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.sparse

from ._results import Result
from ._validation import as_dare_data, as_matrix, as_positive_scalar
from .errors import InputError, TimeLimitError
from .lyapunov import solve_stein, stein_residual
from .riccati import balancing_scales, dare_residual, rescale_dare, solve_dare

__all__ = ["DareCertificate", "SdpResult", "certify_dare", "lmi_matrix", "zero_cost_subspace",
           "sdp_dare", "solve_problem", "balancing_scales", "TOLERANCES", "FORMULATIONS",
           "CENTERED_MAX_STEPS", "CENTERED_STEP_TOL"]

#: Default acceptance tolerances of a certificate, with their reasons.
TOLERANCES = {
    # λ_min(M(P)) / ‖M(P)‖: M(P) is singular at the solution (rank n), so its smallest
    # eigenvalue is round-off: a few eps times the condition of the data.
    "feasibility": 1e-11,
    # tr(W Res(P)) / tr(P): the residual is at round-off (1e-16 relative), amplified by ‖W‖,
    # which is 1/(1 − ρ²) ~ 2e8 for the paper's estimator (ρ = 1 − 2.5e-9).
    "gap": 1e-7,
    # ‖Acl W Aclᵀ − W + I‖ relative to the sum of the terms' norms: Lyapunov round-off.
    "dual_residual": 1e-12,
    # ‖P_sdp − P‖_F / ‖P‖_F: the target for the SDP cross-check.
    "sdp_difference": 1e-7,
}


_DEADLINE: contextvars.ContextVar = contextvars.ContextVar("workbench_deadline", default=None)


@contextlib.contextmanager
def time_limit(seconds: float | None):
    """Within this context, :func:`check_deadline` and every SDP solve stop after `seconds`
    (None: no limit) with :class:`~workbench.errors.TimeLimitError`.

    Parameters
    ----------
    seconds : float or None
        The limit.

    Yields
    ------
    None
    """
    if seconds is None:
        yield
        return
    token = _DEADLINE.set((time.perf_counter() + float(seconds), float(seconds)))
    try:
        yield
    finally:
        _DEADLINE.reset(token)


def check_deadline(stage: str) -> float | None:
    """Raise :class:`~workbench.errors.TimeLimitError` if the time limit has passed; return the
    seconds left (None without a limit).

    Parameters
    ----------
    stage : str
        What is being computed, for the message.

    Returns
    -------
    float or None
    """
    deadline = _DEADLINE.get()
    if deadline is None:
        return None
    left = deadline[0] - time.perf_counter()
    if left <= 0:
        raise TimeLimitError(f"the time limit of {deadline[1]:g} s was reached during {stage}.")
    return left


def solve_problem(prob, solver: str = "CLARABEL", **opts) -> tuple[str, float]:
    """Solve a cvxpy problem; return its status and the wall time.

    A solver that stops without a solution gives the status ``"solver_error (...)"`` instead of
    an exception (cvxpy's message is generic), and cvxpy's "inaccurate" warning is dropped:
    the status records it, and the callers check every answer independently.

    Parameters
    ----------
    prob : cvxpy.Problem
        The problem.
    solver : str
        A cvxpy solver name.
    **opts
        Solver options.

    Returns
    -------
    tuple
        ``(status, solve time in s)``.
    """
    import cvxpy as cp

    t0 = time.perf_counter()
    left = check_deadline(f"an SDP ({solver})")
    if left is not None and solver == "CLARABEL":
        opts = {**opts, "time_limit": left}
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            prob.solve(solver=solver, **opts)
        status = str(prob.status)
    except cp.error.SolverError:
        status = f"solver_error ({solver} stopped without a solution)"
    check_deadline(f"an SDP ({solver})")
    return status, time.perf_counter() - t0


def lmi_matrix(A, B, Q, R, S, P) -> np.ndarray:
    """``M(P)`` of the DARE's LMI, symmetrized.

    Parameters
    ----------
    A, B, Q, R, S : ndarray
        The DARE's data.
    P : ndarray
        The symmetric matrix at which M is evaluated.

    Returns
    -------
    cvxpy expression
        The symmetric matrix M(P) of the LMI.
    """
    H = A.T @ P @ B + S
    M = np.block([[A.T @ P @ A - P + Q, H], [H.T, R + B.T @ P @ B]])
    return (M + M.T) / 2


def zero_cost_subspace(A, Q, S, *, rtol: float = 1e-10) -> np.ndarray:
    """Orthonormal basis of the largest A-invariant subspace in ``ker [Q; Sᵀ]``.

    From a state in this subspace the zero input keeps the state there at zero cost, so the
    DARE solution vanishes on it.  Computed by the orthogonal staircase
    ``V₀ = ker C``, ``V_{k+1} = V_k ∩ A⁻¹ V_k`` with SVD rank decisions at `rtol`.

    Parameters
    ----------
    A : (n, n) ndarray
        State matrix.
    Q, S : ndarray
        State and cross weights (the cost sees ``[Q; Sᵀ] x``).
    rtol : float, keyword-only
        Relative tolerance of the SVD rank decisions.

    Returns
    -------
    (n, k) ndarray
        Orthonormal basis of the subspace.
    """
    n = A.shape[0]
    C = np.vstack([Q, S.T])

    def kernel(M, ref):
        _, s, vt = np.linalg.svd(M)
        r = int(np.sum(s > rtol * ref)) if ref > 0 else 0
        return vt[r:].T

    V = kernel(C, np.linalg.norm(C))
    a_scale = max(float(np.linalg.norm(A)), 1.0)
    while V.shape[1] > 0:
        W = kernel((np.eye(n) - V @ V.T) @ A @ V, a_scale)
        if W.shape[1] == V.shape[1]:
            break
        V, _ = np.linalg.qr(V @ W)
    return V


@dataclass(frozen=True, eq=False)
class SdpResult(Result):
    """The primal SDP's answer and how it was obtained."""

    P: np.ndarray | None
    status: str
    solver: str
    solve_time_s: float
    wall_time_s: float
    iterations: int | None
    formulation: str
    reduced_states: int
    attempts: tuple = ()


def _complement(V, n):
    if V.shape[1] == 0:
        return np.eye(n)
    q, _ = np.linalg.qr(np.hstack([V, np.eye(n)]))
    return q[:, V.shape[1]:n]


FORMULATIONS = ("auto", "structured", "whitened", "centered", "naive")

#: Reduced state dimension up to which ``formulation="auto"`` uses the whitened basis.
AUTO_WHITENED_MAX_STATES = 16


def _block_diagonal_basis(A, pmax: float = 100.0) -> np.ndarray:
    """A well-conditioned T with T⁻¹AT block diagonal (real Schur form, then SLICOT MB03RD)."""
    from slycot import mb03rd

    if A.shape[0] == 0:  # every state carries no cost: nothing to transform (MB03RD needs n ≥ 1)
        return np.zeros((0, 0))
    Ts, Z = scipy.linalg.schur(A, output="real")
    _, X, _, _ = mb03rd(A.shape[0], Ts, Z.copy(), "U", "S", pmax, 0.0)
    return X


def sdp_dare(A, B, Q, R, S=None, *, P_ref=None, formulation: str = "auto",
             solver: str = "CLARABEL", tol: float = 1e-10, floor: float = 1e-9,
             max_iter: int = 400, verbose: bool = False) -> SdpResult:
    """Solve ``maximize tr(P) s.t. M(P) ⪰ 0`` with cvxpy.

    Parameters
    ----------
    A, B, Q, R, S : array_like
        The DARE's data (S optional).
    P_ref : ndarray, optional
        The DARE solution; it chooses the basis of the conditioned formulations.
    formulation : {"auto", "structured", "whitened", "naive"}
        ``"structured"``: zero-cost states removed, a block-diagonal basis of A scaled so that
        diag(P_ref) = 1, inputs scaled so that R + BᵀP_ref B = I, tight tolerances (see the
        module docstring); its sparse LMI is 10× faster than the dense forms at n = 48.
        ``"whitened"``: the same with the basis that whitens P_ref (dense O(n⁴) coefficients;
        the more robust on the paper's ill-conditioned problems).  Both need `P_ref`.
        ``"centered"``: the SDP in the correction around re-centered iterates starting at
        P_ref, whitened basis, residual in extended precision (module docstring, step 4); it
        needs P_ref within about 1e-9 of the solution.
        ``"naive"``: the LMI as written, with the solver's default tolerances (the baseline the
        study measures).  ``"auto"`` (default) tries, until the solver reports "optimal":
        whitened, whitened after a power-of-two Jacobi scaling of P_ref, whitened with a 1e-12
        eigenvalue floor, then structured, for n ≤ :data:`AUTO_WHITENED_MAX_STATES`; structured
        then whitened above; centered last in both cases; and if none reports "optimal", the
        same plan once more after the exact power-of-two balancing of P_ref's closed loop
        (:func:`~workbench.riccati.balancing_scales`).  The paper's E_u ≤ 1e-6 control
        equations converge in one basis and not in another that differs only by a diagonal
        scaling, hence the sequence; the answer is checked independently whichever basis
        produced it.
    solver : str
        A cvxpy solver name: ``"CLARABEL"`` (default) or ``"SCS"``.
    tol : float
        Gap and feasibility tolerances passed to the solver (conditioned formulation).
    floor : float
        Relative eigenvalue floor of `P_ref` in the whitening.
    max_iter : int
        Clarabel's iteration limit.
    verbose : bool
        Print the solver's log.

    Returns
    -------
    SdpResult
    """
    A, B, Q, R, S, n, m = as_dare_data(A, B, Q, R, S)  # real, finite, of matching sizes
    res = _sdp_plan(A, B, Q, R, S, P_ref, formulation, solver, tol, floor, max_iter, verbose)
    if res.status == "optimal" or formulation == "naive" or P_ref is None:
        return res
    # Every attempt failed in the user's basis: once more after the exact power-of-two
    # balancing of P_ref's closed loop that certify_dare's checks use.  A 2^±20 state scaling
    # of the paper's control equation defeats every formulation above, not this.
    P_ref = np.asarray(P_ref, dtype=float)
    try:
        d, e = balancing_scales(A, B, R, S, P_ref)
    except np.linalg.LinAlgError:
        return res
    Ab, Bb, Qb, Rb, Sb = rescale_dare(A, B, Q, R, S, d, e)
    bal = _sdp_plan(Ab, Bb, Qb, Rb, Sb, P_ref * np.outer(d, d), formulation, solver, tol, floor,
                    max_iter, verbose)
    attempts = (res.attempts or (f"{res.formulation}: {res.status}",)) + tuple(
        f"balanced, {a}" for a in (bal.attempts or (f"{bal.formulation}: {bal.status}",)))
    if bal.status != "optimal" and res.P is not None:
        return SdpResult(**{**res.__dict__, "attempts": attempts})
    return SdpResult(**{**bal.__dict__, "attempts": attempts,
                        "formulation": "balanced, " + bal.formulation,
                        "P": None if bal.P is None else bal.P / np.outer(d, d)})


def _sdp_plan(A, B, Q, R, S, P_ref, formulation, solver, tol, floor, max_iter,
              verbose) -> SdpResult:
    n = A.shape[0]
    if formulation != "auto":
        return _sdp_single(A, B, Q, R, S, P_ref, formulation, solver, tol, floor,
                           formulation == "structured", max_iter, verbose)
    if n <= AUTO_WHITENED_MAX_STATES:
        plan = [("whitened", floor, False), ("whitened", floor, True),
                ("whitened", 1e-12, False), ("structured", floor, True)]
    else:
        plan = [("structured", floor, True), ("whitened", floor, False)]
    plan.append(("centered", floor, False))
    attempts, first = [], None
    for form, fl, prescale in plan:
        res = _sdp_single(A, B, Q, R, S, P_ref, form, solver, tol, fl, prescale, max_iter,
                          verbose)
        attempts.append(f"{res.formulation}: {res.status}")
        first = first or res
        if res.status == "optimal":
            break
    else:
        assert first is not None  # the plan has at least one step
        res = first
    return SdpResult(**{**res.__dict__, "attempts": tuple(attempts)})


def _sdp_single(A, B, Q, R, S, P_ref, formulation, solver, tol, floor, prescale, max_iter,
                verbose) -> SdpResult:
    if formulation == "centered":
        return _sdp_centered(A, B, Q, R, S, P_ref, solver, tol, floor, max_iter, verbose)
    return _sdp_once(A, B, Q, R, S, P_ref, formulation, solver, tol, floor, prescale, max_iter,
                     verbose)


def _conditioned_basis(A, B, Q, R, S, P_ref, formulation, floor, prescale):
    """Steps 1–2 of the module docstring: ``(A, B, Q, R, S, P_ref)`` after the exact Jacobi
    scaling ``d``, and ``Tc, T, U`` with ``x = Tc T ξ``, ``u = U ν``; ``Tc`` spans the states
    that carry cost."""
    n, m = B.shape
    if formulation == "naive":
        return (A, B, Q, R, S, P_ref), np.ones(n), np.eye(n), np.eye(n), np.eye(m)
    if P_ref is None:
        raise InputError(f"the {formulation} SDP formulation needs P_ref (the DARE "
                         "solution).")
    # Exact power-of-two Jacobi scaling of P_ref first (diag P_ref ≈ 1 where it is not
    # zero), so that the rank decisions below and the basis do not depend on how the user
    # scaled the states: a 2^±20 spread broke them.
    dp = np.abs(np.diag(P_ref))
    live = dp > 1e-14 * max(dp.max(initial=0.0), 1e-300)
    d_bal = np.where(live, 2.0 ** np.round(-0.5 * np.log2(np.where(live, dp, 1.0))), 1.0)
    if not prescale:
        d_bal = np.ones(n)
    # States only: the input scaling below (R + BᵀP_ref B = I) handles the inputs.
    A, B, Q, R, S = rescale_dare(A, B, Q, R, S, d_bal)
    P_ref = P_ref * np.outer(d_bal, d_bal)
    V = zero_cost_subspace(A, Q, S)
    # The reduction is structural; P_ref only double-checks it (P vanishes there).
    if V.shape[1] and np.linalg.norm(P_ref @ V) > 1e-8 * np.linalg.norm(P_ref):
        V = V[:, :0]
    Tc = _complement(V, n)
    Pr = Tc.T @ P_ref @ Tc
    Pr = (Pr + Pr.T) / 2
    if formulation in ("whitened", "centered"):
        w, Uw = np.linalg.eigh(Pr)  # P may be indefinite when Q is (DAREX #4)
        w = np.abs(w)
        T = Uw / np.sqrt(np.maximum(w, floor * max(w.max(initial=0.0), 1e-300)))
    else:
        T = _block_diagonal_basis(Tc.T @ A @ Tc)
        dP = np.abs(np.diag(T.T @ Pr @ T))
        T = T / np.sqrt(np.maximum(dP, floor * max(dP.max(initial=0.0), 1e-300)))
    Br = Tc.T @ B
    G = R + Br.T @ Pr @ Br
    U = np.linalg.inv(np.linalg.cholesky((G + G.T) / 2)).T
    return (A, B, Q, R, S, P_ref), d_bal, Tc, T, U


def _solver_options(formulation, solver, tol, max_iter) -> dict:
    if formulation != "naive" and solver == "CLARABEL":
        return dict(tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol, tol_ktratio=1e-8,
                    max_iter=max_iter)
    if formulation != "naive" and solver == "SCS":
        return dict(eps_abs=tol, eps_rel=tol, max_iters=20_000)
    return {}


def _solver_stats(prob):
    stats = prob.solver_stats
    solve_time = float(stats.solve_time) if stats is not None and stats.solve_time else float("nan")
    iters = getattr(stats, "num_iters", None) if stats is not None else None
    return solve_time, iters


def _sdp_once(A, B, Q, R, S, P_ref, formulation, solver, tol, floor, prescale, max_iter,
              verbose) -> SdpResult:
    import cvxpy as cp

    n = B.shape[0]
    t_wall = time.perf_counter()
    if formulation not in ("naive", "structured", "whitened"):
        raise InputError(f"formulation should be one of {FORMULATIONS}; got {formulation!r}.")
    (A, B, Q, R, S, P_ref), d_bal, Tc, T, U = _conditioned_basis(A, B, Q, R, S, P_ref,
                                                                 formulation, floor, prescale)
    reduced = n - Tc.shape[1]
    if Tc.shape[1] == 0:  # no state carries cost: P = 0 on all of them, nothing to solve
        return SdpResult(P=np.zeros((n, n)), status="optimal", solver=solver, solve_time_s=0.0,
                         wall_time_s=time.perf_counter() - t_wall, iterations=0,
                         formulation=f"{formulation} (no state carries cost: P = 0)",
                         reduced_states=reduced)
    # Reduced, transformed data: x = Tc T ξ, u = U ν.
    Ti = np.linalg.inv(T)
    Ah = Ti @ (Tc.T @ A @ Tc) @ T
    Bh = Ti @ (Tc.T @ B) @ U
    Qh = T.T @ (Tc.T @ Q @ Tc) @ T
    Sh = T.T @ (Tc.T @ S) @ U
    Rh = U.T @ R @ U
    nr = Ah.shape[0]
    if formulation == "structured":
        # Block diagonal to round-off: drop the round-off so cvxpy sees the sparsity, which is
        # what makes this formulation fast (the LMI's coefficient matrix has O(n²m) nonzeros
        # instead of O(n⁴)).
        Ah = scipy.sparse.csr_matrix(np.where(np.abs(Ah) > 1e-14 * np.abs(Ah).max(), Ah, 0.0))
    P = cp.Variable((nr, nr), symmetric=True)
    M12 = Ah.T @ P @ Bh + Sh
    M = cp.bmat([[Ah.T @ P @ Ah - P + Qh, M12], [M12.T, Rh + Bh.T @ P @ Bh]])
    prob = cp.Problem(cp.Maximize(cp.trace(P)), [(M + M.T) / 2 >> 0])
    status, _ = solve_problem(prob, solver, verbose=verbose,
                              **_solver_options(formulation, solver, tol, max_iter))
    solve_time, iters = _solver_stats(prob)
    P_full = None
    if P.value is not None:
        Ph = (P.value + P.value.T) / 2
        P_full = Tc @ (Ti.T @ Ph @ Ti) @ Tc.T
        P_full = (P_full + P_full.T) / 2 / np.outer(d_bal, d_bal)
    label = formulation
    if formulation == "whitened":
        label += f" (floor {floor:g}{', Jacobi-scaled' if prescale else ''})"
    return SdpResult(P=P_full, status=str(status), solver=solver, solve_time_s=solve_time,
                     wall_time_s=time.perf_counter() - t_wall, iterations=iters,
                     formulation=label, reduced_states=reduced)


#: Re-centerings of the ``"centered"`` formulation, and the relative step at which it stops.
CENTERED_MAX_STEPS = 6
CENTERED_STEP_TOL = 1e-13


def _sdp_centered(A, B, Q, R, S, P_ref, solver, tol, floor, max_iter, verbose) -> SdpResult:
    """Step 4 of the module docstring: the SDP in the correction around re-centered iterates."""
    import cvxpy as cp

    n = B.shape[0]
    t_wall = time.perf_counter()
    (A, B, Q, R, S, P_ref), d_bal, Tc, T, U = _conditioned_basis(A, B, Q, R, S, P_ref,
                                                                 "centered", floor, False)
    W = Tc @ T  # x = W ξ on the states with cost
    Wp = np.linalg.solve(T, Tc.T)  # ξ = Wp x there
    ld = np.longdouble  # 80-bit on x86-64 Linux; equal to double on some platforms
    Al, Bl, Ql, Rl, Sl = (x.astype(ld) for x in (A, B, Q, R, S))
    Pk = P_ref.astype(ld)
    status, solve_time, iters, steps = "not run", 0.0, 0, []
    for _ in range(CENTERED_MAX_STEPS):
        Pd = Pk.astype(float)
        G = R + B.T @ Pd @ B
        K = -np.linalg.solve((G + G.T) / 2, B.T @ Pd @ A + S.T)
        Kl = K.astype(ld)
        # N = [[I, 0], [K, I]]: Nᵀ M(P_k) N in extended precision, exact for any K.
        M12 = Al.T @ Pk @ Bl + Sl
        M22 = Rl + Bl.T @ Pk @ Bl
        C11 = Al.T @ Pk @ Al - Pk + Ql + M12 @ Kl + Kl.T @ M12.T + Kl.T @ M22 @ Kl
        C12 = M12 + Kl.T @ M22
        c11 = W.T @ ((C11 + C11.T) / 2).astype(float) @ W
        c12 = W.T @ C12.astype(float) @ U
        c22 = U.T @ M22.astype(float) @ U
        delta = float(np.linalg.norm(c11))
        if delta == 0.0:
            break
        Ah = Wp @ (A + B @ K) @ W
        Bh = Wp @ B @ U
        X = cp.Variable(Ah.shape, symmetric=True)
        sd = np.sqrt(delta)
        top = c12 / sd + sd * (Ah.T @ X @ Bh)
        Mx = cp.bmat([[c11 / delta + Ah.T @ X @ Ah - X, top],
                      [top.T, c22 + delta * (Bh.T @ X @ Bh)]])
        prob = cp.Problem(cp.Maximize(cp.trace(X)), [(Mx + Mx.T) / 2 >> 0])
        status, _ = solve_problem(prob, solver, verbose=verbose,
                                  **_solver_options("centered", solver, tol, max_iter))
        t_s, it = _solver_stats(prob)
        solve_time += t_s if np.isfinite(t_s) else 0.0
        iters += it or 0
        if X.value is None:
            break
        D = delta * (Wp.T @ ((X.value + X.value.T) / 2) @ Wp)
        Pk = Pk + D.astype(ld)
        Pk = (Pk + Pk.T) / 2
        steps.append(float(np.linalg.norm(D) / max(float(np.linalg.norm(Pd)), 1e-300)))
        if steps[-1] <= CENTERED_STEP_TOL:
            break
    P_full = None
    if steps:
        P_full = Pk.astype(float) / np.outer(d_bal, d_bal)
        P_full = (P_full + P_full.T) / 2
    label = (f"centered (whitened, floor {floor:g}; {len(steps)} step(s), last relative step "
             + (f"{steps[-1]:.1e})" if steps else "none)"))
    return SdpResult(P=P_full, status=str(status), solver=solver, solve_time_s=solve_time,
                     wall_time_s=time.perf_counter() - t_wall, iterations=iters,
                     formulation=label, reduced_states=n - Tc.shape[1])


@dataclass(frozen=True, repr=False, eq=False)
class DareCertificate(Result):
    """What the convex certificates say about one DARE solution.

    Attributes
    ----------
    name : str
        The equation's name (``"control"``, ``"estimator"``, ...).
    P : ndarray
        The solution certified (the DARE solution unless one was passed in).
    certified : bool
        The one verdict: every check below passed.
    verdict : str
        ``"certified"`` or the reasons for rejection.
    residual : float
        Relative DARE residual of P.
    min_eig_rel : float
        ``λ_min(M(P)) / ‖M(P)‖₂``: primal feasibility (≥ −tolerance).
    gap, relative_gap : float
        Closed-form duality gap ``tr(W Res(P))`` and the same divided by ``tr(P)``.
    dual_residual : float
        ``‖Acl W Aclᵀ − W + I‖_F`` relative to the sum of the three terms' norms.
    dual_min_eig : float
        ``λ_min(W)``; ≥ 1 for an exact solution (Z ⪰ 0 follows).
    complementarity : float
        ``‖M(P) Z‖_F / (‖M(P)‖_F ‖Z‖_F)``.
    closed_form_time_s : float
    sdp : SdpResult or None
        The primal SDP, when it was run.
    sdp_difference : float
        ``‖P_sdp − P‖_F / ‖P‖_F`` (NaN without SDP).
    sdp_min_eig_rel, sdp_residual : float
        The independent check of the SDP's answer: ``λ_min(M(P_sdp))/‖M‖`` and its DARE residual.
    tolerances : dict
    """

    name: str
    P: np.ndarray
    certified: bool
    verdict: str
    residual: float
    spectral_radius: float
    min_eig_rel: float
    gap: float
    relative_gap: float
    dual_residual: float
    dual_min_eig: float
    complementarity: float
    closed_form_time_s: float
    sdp: SdpResult | None
    sdp_difference: float
    sdp_min_eig_rel: float
    sdp_residual: float
    tolerances: dict = field(default_factory=dict)

    def summary(self) -> dict:
        """The numbers of the certificate as a plain dict (for reports)."""
        out = {k: getattr(self, k) for k in (
            "name", "certified", "verdict", "residual", "spectral_radius", "min_eig_rel", "gap",
            "relative_gap", "dual_residual", "dual_min_eig", "complementarity",
            "closed_form_time_s", "sdp_difference", "sdp_min_eig_rel", "sdp_residual")}
        if self.sdp is not None:
            out.update(sdp_status=self.sdp.status, sdp_solver=self.sdp.solver,
                       sdp_solve_time_s=self.sdp.solve_time_s,
                       sdp_wall_time_s=self.sdp.wall_time_s, sdp_iterations=self.sdp.iterations,
                       sdp_reduced_states=self.sdp.reduced_states)
        return out

    def _repr_html_(self) -> str:
        from .reporting import html_repr

        return html_repr(self)

    def __repr__(self) -> str:
        s = (f"DareCertificate({self.name}: {self.verdict}\n"
             f"  residual={self.residual:.1e}, min eig M(P)/|M|={self.min_eig_rel:.1e}, "
             f"gap/tr(P)={self.relative_gap:.1e}, dual residual={self.dual_residual:.1e}, "
             f"closed form in {1e3 * self.closed_form_time_s:.1f} ms")
        if self.sdp is not None:
            s += (f"\n  SDP ({self.sdp.solver}, {self.sdp.formulation}): {self.sdp.status}, "
                  f"|P_sdp - P|/|P|={self.sdp_difference:.1e}, "
                  f"min eig M(P_sdp)/|M|={self.sdp_min_eig_rel:.1e}, "
                  f"{self.sdp.solve_time_s:.3f} s")
        return s + ")"


def _min_eig_rel(M) -> float:
    ev = np.linalg.eigvalsh(M)
    scale = max(abs(ev).max(initial=0.0), 1e-300)
    return float(ev[0] / scale)


def certify_dare(A, B, Q, R, S=None, *, P=None, sdp: bool = True, solver: str = "CLARABEL",
                 formulation: str = "auto", name: str = "dare",
                 tolerances: dict | None = None, sdp_tol: float = 1e-10) -> DareCertificate:
    """Certify a DARE solution by the closed-form dual certificate and, optionally, the SDP.

    Parameters
    ----------
    A, B, Q, R, S : array_like
        The DARE ``AᵀPA − P − (AᵀPB + S)(R + BᵀPB)⁻¹(BᵀPA + Sᵀ) + Q = 0`` (S optional).
    P : array_like, optional
        The solution to certify; by default :func:`~workbench.riccati.solve_dare`'s.
    sdp : bool
        Also solve the primal SDP and compare (default).  Without it the certificate is the
        closed-form one alone (milliseconds).
    solver, formulation, sdp_tol :
        Passed to :func:`sdp_dare`.
    name : str
        The equation's name in the certificate and its messages.
    tolerances : dict, optional
        Overrides of :data:`TOLERANCES`.

    Returns
    -------
    DareCertificate
    """
    A, B, Q, R, S, n, m = as_dare_data(A, B, Q, R, S)
    Q, R = (Q + Q.T) / 2, (R + R.T) / 2
    unknown = set(tolerances or {}) - set(TOLERANCES)
    if unknown:
        raise InputError(f"unknown tolerance(s) {sorted(unknown)}; expected keys from "
                         f"{sorted(TOLERANCES)}.")
    tol = dict(TOLERANCES, **(tolerances or {}))
    for key, value in tol.items():
        as_positive_scalar(value, f"tolerances[{key!r}]")
    if P is None:
        P = solve_dare(A, B, Q, R, S, name=name).X
    else:
        P = as_matrix(P, "P", shape=(n, n))
    P = (P + P.T) / 2
    failures = []

    A0, B0, Q0, R0, S0, P0 = A, B, Q, R, S, P
    d, e = np.ones(n), np.ones(m)
    t0 = time.perf_counter()
    Gm = R + B.T @ P @ B
    try:
        K = -np.linalg.solve(Gm, B.T @ P @ A + S.T)
    except np.linalg.LinAlgError:
        K = np.full((m, n), np.nan)
    if np.all(np.isfinite(K)):
        # Exact rescaling by powers of two (state: balancing of A + BK; input: diag(G)), so the
        # checks run where round-off is benign: at E_u = 1e-7, ‖A + BK‖ ~ 1e6 in the user's
        # basis and the Lyapunov residual evaluated there is 1e-9 of round-off, 3e-16 after
        # balancing.  Every quantity below is invariant under this congruence.
        d, e = balancing_scales(A, B, R, S, P)
        A, B, Q, R, S = rescale_dare(A, B, Q, R, S, d, e)
        P, K = P * np.outer(d, d), K * d[None, :] / e[:, None]
    res, rel_res = dare_residual(A, B, Q, R, S, P) if np.all(np.isfinite(K)) else (None, np.inf)
    Acl = A + B @ K
    rho = float(max(abs(np.linalg.eigvals(Acl)))) if np.all(np.isfinite(K)) else np.inf
    M = lmi_matrix(A, B, Q, R, S, P)
    min_eig = _min_eig_rel(M)
    if rho < 1:
        W = solve_stein(Acl, np.eye(n))
        W = (W + W.T) / 2
        dual_res = stein_residual(Acl, np.eye(n), W)
        dual_min = float(np.linalg.eigvalsh(W)[0])
        gap = float(np.sum(W * res))  # tr(W Res), both symmetric
        trP = float(np.trace(P))
        rel_gap = abs(gap) / trP if trP > 0 else abs(gap)
        IK = np.vstack([np.eye(n), K])
        Z = IK @ W @ IK.T
        compl = float(np.linalg.norm(M @ Z)
                      / max(float(np.linalg.norm(M) * np.linalg.norm(Z)), 1e-300))
    else:
        dual_res = dual_min = gap = rel_gap = compl = float("nan")
        failures.append(f"P is not stabilizing (spectral radius of A + BK {rho:.12f}), so no "
                        "dual certificate exists")
    t_cf = time.perf_counter() - t0
    if not min_eig >= -tol["feasibility"]:
        failures.append(f"M(P) is not positive semidefinite (λ_min/‖M‖ = {min_eig:.2e} < "
                        f"−{tol['feasibility']:.0e})")
    if rho < 1:
        if not rel_gap <= tol["gap"]:
            failures.append(f"duality gap tr(W Res)/tr(P) = {rel_gap:.2e} > {tol['gap']:.0e}")
        if not (dual_res <= tol["dual_residual"] and dual_min > 0):
            failures.append(f"the dual certificate is not accurate (Lyapunov residual "
                            f"{dual_res:.1e}, λ_min(W) = {dual_min:.2e})")

    sdp_result, sdp_diff, sdp_min, sdp_res = None, float("nan"), float("nan"), float("nan")
    if sdp:
        # The SDP sees the user's data (the naive baseline must); the conditioned formulation
        # makes its own basis.  Its answer is compared in the user's basis and checked in the
        # balanced one.
        sdp_result = sdp_dare(A0, B0, Q0, R0, S0, P_ref=P0, formulation=formulation,
                              solver=solver, tol=sdp_tol)
        if sdp_result.P is None:
            failures.append(f"the SDP returned no solution ({sdp_result.status})")
        else:
            nP = np.linalg.norm(P0)
            sdp_diff = (float(np.linalg.norm(sdp_result.P - P0) / nP) if nP > 0
                        else float(np.linalg.norm(sdp_result.P)))
            Ps = sdp_result.P * np.outer(d, d)
            sdp_min = _min_eig_rel(lmi_matrix(A, B, Q, R, S, Ps))
            try:
                sdp_res = dare_residual(A, B, Q, R, S, Ps)[1]
            except np.linalg.LinAlgError:
                sdp_res = float("inf")
            if not sdp_diff <= tol["sdp_difference"]:
                failures.append(f"the SDP's P differs from P by {sdp_diff:.2e} (relative) > "
                                f"{tol['sdp_difference']:.0e} (solver status "
                                f"{sdp_result.status!r})")
    verdict = "certified" if not failures else "rejected: " + "; ".join(failures)
    return DareCertificate(name=name, P=P0, certified=not failures, verdict=verdict,
                           residual=rel_res, spectral_radius=rho, min_eig_rel=min_eig, gap=gap,
                           relative_gap=rel_gap, dual_residual=dual_res, dual_min_eig=dual_min,
                           complementarity=compl, closed_form_time_s=t_cf, sdp=sdp_result,
                           sdp_difference=sdp_diff, sdp_min_eig_rel=sdp_min, sdp_residual=sdp_res,
                           tolerances=tol)

