"""H∞ norm of a discrete-time system: computed, and certified below a bound.

:func:`hinf_norm` is the value an LMI design reports (SLICOT AB13DD through python-control,
never below the peak of a frequency grid).  :func:`certify_hinf` certifies a claim
``‖G‖∞ ≤ γ`` by the workbench's own bounded-real LMI (discrete bounded-real lemma: some
``P = Pᵀ`` with

    [[AᵀPA − P + CᵀC/γ², AᵀPB + CᵀD/γ²], [BᵀPA + DᵀC/γ², BᵀPB + DᵀD/γ² − I]] ≺ 0

exists iff A is Schur and ‖G‖∞ < γ; no minimality is needed), solved by cvxpy + Clarabel
in a balanced basis (and once more in the basis where the first answer is I, when the first
fails its check), and checked in 40-digit ball arithmetic on the exact input matrices, never on
the solver's status: the matrix at the solver's P, taken through a congruence, is enclosed in
balls, and Weyl's inequality with the radii and LAPACK's eigenvalue error bounds its largest
eigenvalue.  A negative bound proves ‖G‖∞ < γ (and, with P ≻ 0 checked the same way, A Schur)
whatever rounding the basis changes had.  States that the channel's input cannot reach or its
output cannot see by structure (exact zeros: a command or bias model of another channel) are
deleted first, which is exact; such modes near the unit circle otherwise cap the LMI's margin.
A frequency grid can only reject: a grid point above the bound refutes the claim whatever the
LMI says.  AB13DD is reported as a peer and never decides the verdict.

Measured (the construction of tests/test_hinf.py, which runs ζ = 1e-4): a resonance between
two grid points at t_s = 1 ms with its poles 5.6e-7 to 5.6e-10 inside ``|z| = 1`` (ζ = 1e-3
to 1e-6; the grid sees 5 % to 0 % of its peak) is certified at 1.001 × its AB13DD norm and
refused at 0.99 ×; the one-mass LMI loop without a pole region (two modes within 1.1e-7 of
the circle) is certified at its norm × (1 + 1e-6).  Where the margin is below what the check
resolves the answer is "not certified", never a wrong yes.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from . import _arb
from ._results import Result
from ._validation import as_positive_scalar, finite_system_matrices
from .certificates import solve_problem
from .errors import InputError
from .lyapunov import balancing_scales_of, solve_stein
from .resources import check_memory

__all__ = ["HinfCertificate", "certify_hinf", "hinf_norm"]

#: Points of the frequency grid (log-spaced to Nyquist, plus ω = 0).
GRID_POINTS = 400


def _grid_peak(A, B, C, D, ts, points: int = GRID_POINTS) -> tuple[float, float]:
    """max over the grid of σ_max(G(e^{jωt_s})) and the frequency (Hz) where it is."""
    w = np.concatenate([[0.0], np.logspace(-4, np.log10(np.pi / ts), points)])
    n = A.shape[0]
    peaks = [np.linalg.svd(C @ np.linalg.solve(np.exp(1j * wk * ts) * np.eye(n) - A, B) + D,
                           compute_uv=False)[0] for wk in w]
    k = int(np.argmax(peaks))
    return float(peaks[k]), float(w[k] / (2 * np.pi))


def _ab13dd(sys) -> float:
    """SLICOT AB13DD through ``control.linfnorm``.  Not ``control.norm(sys, "inf")``: that
    returns inf for any pole within a relative 1e-5 of the unit circle (``np.isclose``), which
    every loop of this method at t_s = 1 ms has."""
    return float(control.linfnorm(sys, tol=1e-10)[0])


def hinf_norm(A, B, C, D, ts) -> float:
    """‖C(zI − A)⁻¹B + D‖∞ of a stable discrete system: SLICOT AB13DD (Bruinsma–Steinbuch,
    through python-control), never below the peak of σ_max on a frequency grid.

    Parameters
    ----------
    A, B, C, D : array_like
        The realization.
    ts : float
        Sampling time (s).

    Returns
    -------
    float
        The norm (a value, not a certificate: see :func:`certify_hinf`).
    """
    A, B, C, D = (np.asarray(M, dtype=float) for M in (A, B, C, D))
    return float(max(_ab13dd(control.ss(A, B, C, D, ts)), _grid_peak(A, B, C, D, ts)[0]))


@dataclass(frozen=True, repr=False, eq=False)
class HinfCertificate(Result):
    """A claim ``‖G‖∞ ≤ bound`` checked by the bounded-real LMI and a frequency grid.

    Attributes
    ----------
    bound : float
        The claimed bound; the LMI is solved at ``bound · (1 + rtol)``.
    rtol : float
    lmi_margin : float
        A rigorous lower bound of ``−λ_max`` of the bounded-real matrix at the solver's P (in
        the basis of the LMI, from the 40-digit check; > 0: the LMI holds strictly, which
        proves the claim); NaN when not solved.
    lmi_status : str
    lmi_time_s : float
    grid_peak : float
        Largest σ_max(G) on the frequency grid (a lower bound of the norm).
    grid_peak_hz : float
        Where it is.
    peer : float
        SLICOT AB13DD (``control.linfnorm``): reported only.
    certified : bool
        The LMI holds strictly at ``bound · (1 + rtol)`` in the ball-arithmetic check and no
        grid point exceeds that.
    basis : str
        What decided the verdict.
    """

    bound: float
    rtol: float
    lmi_margin: float
    lmi_status: str
    lmi_time_s: float
    grid_peak: float
    grid_peak_hz: float
    peer: float
    certified: bool
    basis: str

    def summary(self) -> dict:
        return {k: getattr(self, k) for k in (
            "bound", "rtol", "lmi_margin", "lmi_status", "lmi_time_s", "grid_peak",
            "grid_peak_hz", "peer", "certified", "basis")}

    def __repr__(self) -> str:
        return (f"HinfCertificate(certified={self.certified}, ‖G‖∞ ≤ {self.bound:.8g} "
                f"({self.basis}); grid peak {self.grid_peak:.8g} at {self.grid_peak_hz:.4g} Hz; "
                f"peer: AB13DD {self.peer:.8g}, not part of the verdict)")


def _structural_part(A, B, C):
    """Indices of the states that the inputs reach and the outputs see through exact non-zero
    entries (a graph search on the sparsity of A, B, C).  The other states are exactly
    uncontrollable or unobservable by structure (a command or bias model on another channel),
    so deleting them is exact: a permutation and a truncation, no rounding."""
    n = A.shape[0]
    nz = A != 0

    def closure(seed, step):
        seen = np.zeros(n, dtype=bool)
        front = seed.copy()
        while front.any():
            seen |= front
            front = step(front) & ~seen
        return seen

    reach = closure(np.any(B != 0, axis=1), lambda f: np.any(nz[:, f], axis=1))
    see = closure(np.any(C != 0, axis=0), lambda f: np.any(nz[f, :], axis=0))
    return np.flatnonzero(reach & see)


#: Floor of the Gramians' and Hankel values' spread in :func:`_basis` (relative).
BASIS_FLOOR = 1e-12


def _basis(A, B, C):
    """(T, T⁻¹) balancing the Gramians of (A, B, C), their forcing BBᵀ and CᵀC regularized by
    BASIS_FLOOR of its trace (and their eigenvalues floored at BASIS_FLOOR of the largest) so
    that states B does not reach or C does not see still get a scale.  Any
    nonsingular T is correct (the check is exact whatever the basis); this one keeps the LMI
    well scaled."""
    n = A.shape[0]

    def factor(M, Q):
        W = solve_stein(M, Q + BASIS_FLOOR * max(np.trace(Q), 1.0) / n * np.eye(n))
        w, U = np.linalg.eigh((W + W.T) / 2)
        top = max(float(w[-1]), np.finfo(float).tiny)
        return U * np.sqrt(np.maximum(w, BASIS_FLOOR * top))

    Lc, Lo = factor(A, B @ B.T), factor(A.T, C.T @ C)
    _, S, Vt = np.linalg.svd(Lo.T @ Lc)
    S = np.maximum(S, BASIS_FLOOR * S[0]) if S.size and S[0] > 0 else np.ones_like(S)
    T = Lc @ Vt.T / np.sqrt(S)
    if not np.all(np.isfinite(T)) or np.linalg.cond(T) > 1e12:
        T = np.eye(A.shape[0])
    return T, np.linalg.solve(T, np.eye(A.shape[0]))


def _solve_brl(A, B, C, D, tol):
    """maximize t s.t. BRL(P) ⪯ −t I (C, D already divided by γ): (P or None, status, time)."""
    import cvxpy as cp

    n, m = B.shape
    P = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    M = cp.bmat([[A.T @ P @ A - P + C.T @ C, A.T @ P @ B + C.T @ D],
                 [B.T @ P @ A + D.T @ C, B.T @ P @ B + D.T @ D - np.eye(m)]])
    prob = cp.Problem(cp.Maximize(t), [(M + M.T) / 2 << -t * np.eye(n + m), t <= 1])
    status, secs = solve_problem(prob, "CLARABEL", tol_gap_abs=tol, tol_gap_rel=tol,
                                 tol_feas=tol, max_iter=400)
    return None if P.value is None else (P.value + P.value.T) / 2, status, secs


#: Working digits of the ball-arithmetic check of the bounded-real LMI.
CHECK_DIGITS = 40


def _ball_margin(A, B, C, D, gamma, T, Ti, Pt) -> float:
    """A rigorous lower bound of −λ_max of the bounded-real matrix of the exact (A, B, C, D)
    at ``P = Tiᵀ Pt Ti``, seen through the congruence ``G = diag(T, I)`` (and of λ_min of
    ``TᵀPT``: P ≻ 0, so the LMI also proves A Schur); the smaller of the two.

    A, B, C, D, γ, T, Ti and Pt are float64 and enter exactly; the products are 40-digit balls
    (Arb), the eigenvalues of the midpoints are bounded by Weyl's inequality with the radii and
    the backward error of LAPACK's symmetric eigensolver.  The similarity need not be exact:
    T and Ti only choose P and the congruence, and a strictly negative GᵀMG proves G
    nonsingular and M ≺ 0.
    """
    flint = _arb._flint()
    n, m = B.shape
    eps = np.finfo(float).eps
    with flint.ctx.workdps(CHECK_DIGITS):
        Aa, Ba, Ca, Da = (_arb.arb_matrix(M) for M in (A, B, C, D))
        Ta, Tia, Pa = _arb.arb_matrix(T), _arb.arb_matrix(Ti), _arb.arb_matrix(Pt)
        inv_g = 1 / flint.arb(float(gamma))
        Cs, Ds = Ca * inv_g, Da * inv_g
        Po = Tia.transpose() * Pa * Tia
        PoA, PoB = Po * Aa, Po * Ba
        top = Ta.transpose() * (Aa.transpose() * PoA - Po + Cs.transpose() * Cs) * Ta
        off = Ta.transpose() * (Aa.transpose() * PoB + Cs.transpose() * Ds)
        low = Ba.transpose() * PoB + Ds.transpose() * Ds - flint.arb_mat(m, m, 1)  # − I
        PT = Ta.transpose() * Po * Ta
        blocks = [[_arb.midpoints(top), _arb.midpoints(off)],
                  [_arb.midpoints(off).T, _arb.midpoints(low)]]
        rads = [[_arb.radii(top), _arb.radii(off)], [_arb.radii(off).T, _arb.radii(low)]]
        mid, rad = np.block(blocks), np.block(rads)
        mid_p, rad_p = _arb.midpoints(PT), _arb.radii(PT)

    def bound(Mm, Rr, sign):
        Mm = sign * (Mm + Mm.T) / 2
        if not (np.all(np.isfinite(Mm)) and np.all(np.isfinite(Rr))):
            return -np.inf
        return float(np.linalg.eigvalsh(Mm)[0] - np.linalg.norm(Rr)
                     - 4 * Mm.shape[0] * eps * np.linalg.norm(Mm))

    return min(bound(mid, rad, -1.0), bound(mid_p, rad_p, 1.0))


def _brl_certificate(A, B, C, D, gamma, tol):
    """Solve the bounded-real LMI in a balanced basis, then once more centred on its answer;
    check each answer in ball arithmetic: (best margin, status, total solver time)."""
    d = balancing_scales_of(A)
    T, Ti = _basis(A * d[None, :] / d[:, None], B / d[:, None], C * d[None, :])
    T, Ti = d[:, None] * T, Ti / d[None, :]
    best, status, secs = -np.inf, "no solution", 0.0
    for _ in range(2):
        Pt, st, dt = _solve_brl(Ti @ A @ T, Ti @ B, C @ T / gamma, D / gamma, tol)
        secs += dt
        if Pt is None:
            status = st if best == -np.inf else status
            break
        margin = _ball_margin(A, B, C, D, gamma, T, Ti, Pt)
        if margin > best:
            best, status = margin, st
        w, U = np.linalg.eigh(Pt)
        if best > 0 or w[0] <= 0:
            break
        T, Ti = T @ (U / np.sqrt(w)), (U * np.sqrt(w)).T @ Ti  # P = I in the new basis
    return float(best) if np.isfinite(best) else float("nan"), status, secs


def certify_hinf(sys: control.StateSpace, bound: float, *, rtol: float = 1e-6,
                 sdp: bool = True, tol: float = 1e-10) -> HinfCertificate:
    """Certify ``‖sys‖∞ ≤ bound`` by the bounded-real LMI; a frequency grid can only reject.

    Parameters
    ----------
    sys : control.StateSpace
        Stable discrete-time system.
    bound : float
        The claimed bound (> 0).
    rtol : float
        The LMI is solved at ``bound · (1 + rtol)`` (a design that meets its bound with
        equality is strictly inside this one).
    sdp : bool
        Solve the LMI; without it nothing can certify the claim (``certified`` is False, the
        grid and the peer are still reported).
    tol : float
        Clarabel's gap and feasibility tolerances.

    Returns
    -------
    HinfCertificate

    Raises
    ------
    InputError
        If `sys` is not a stable discrete-time ``control.StateSpace`` or `bound` not > 0.
    """
    if not isinstance(sys, control.StateSpace) or not sys.isdtime(strict=True):
        raise InputError("sys should be a discrete-time control.StateSpace.")
    bound = as_positive_scalar(bound, "bound")
    rtol = as_positive_scalar(rtol, "rtol", allow_zero=True)
    tol = as_positive_scalar(tol, "tol")
    if not np.isfinite(bound * (1 + rtol)):
        raise InputError(f"bound · (1 + rtol) should be finite; got {bound!r} and {rtol!r}.")
    A, B, C, D = finite_system_matrices(sys)
    if not max(abs(np.linalg.eigvals(A)), default=0.0) < 1:
        raise InputError("the H∞ norm needs a stable system; this one has spectral radius "
                         f"{max(abs(np.linalg.eigvals(A))):.12f}.")
    gamma = bound * (1 + rtol)
    keep = _structural_part(A, B, C)
    if sdp:  # P has n(n + 1)/2 unknowns; the KKT matrix is dense in them
        n = keep.size
        check_memory(8.0 * 4 * (n * (n + 1) / 2) ** 2, f"the bounded-real LMI of order {n}",
                     "Certify a smaller realization (a minimal one, or the channel alone), or "
                     "without the LMI (sdp=False: the grid can still refute the claim).")
    peak, peak_hz = _grid_peak(A, B, C, D, sys.dt)
    peer = _ab13dd(sys)
    margin, status, secs = float("nan"), "not run", 0.0
    A, B, C = A[np.ix_(keep, keep)], B[keep], C[:, keep]
    if sdp and A.shape[0]:
        margin, status, secs = _brl_certificate(A, B, C, D, gamma, tol)
    elif sdp:  # a static gain: ‖D‖₂ by the SVD, with its rounding (a few ε of ‖D‖_F)
        margin = 1 - (float(np.linalg.norm(D, 2)) + 4 * max(D.shape, default=1)
                      * np.finfo(float).eps * float(np.linalg.norm(D))) / gamma
        status = "static gain"
    if peak > gamma:
        certified, basis = False, (f"refuted: σ_max = {peak:.10g} > {gamma:.10g} at "
                                   f"{peak_hz:.6g} Hz on the grid")
    elif not sdp:
        certified, basis = False, "not certified: the bounded-real LMI was not run (sdp=False)"
    elif np.isfinite(margin) and margin > 0:
        certified, basis = True, (f"bounded-real LMI holds at {gamma:.10g} (margin "
                                  f"{margin:.3g} in the 40-digit check)")
    else:
        certified, basis = False, (f"bounded-real LMI not verified at {gamma:.10g} (solver "
                                   f"{status!r}, margin {margin:.3g} in the 40-digit check)")
    return HinfCertificate(float(bound), float(rtol), float(margin), status, float(secs),
                           peak, peak_hz, peer, certified, basis)
