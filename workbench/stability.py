"""Design-level certificates: both Riccati equations, closed-loop stability, H2 norm, and
quadratic stability over a polytope of plants.

Closed loops of this method have poles within 1e-9 of the unit circle (the controller's estimate
of the W_r states, NOTES §2 item 3), so a Lyapunov LMI written as ``AᵀXA − X ≺ 0`` in the user's
basis is hopeless: its margin is 5e-9 of its scale.  Every LMI here is posed in the basis that
whitens the nominal Lyapunov solution ``X₀`` (``AᵀX₀A − X₀ + I = 0``), where the nominal margin
matrix ``N = TᵀT`` is explicit and the LMI asks for a fraction of it:

    maximize t  s.t.  X − AᵢᵀXAᵢ ⪰ t N  (every vertex i),  X ⪰ 0,  tr X = n.

``t > 0`` with a positive definite X is a common quadratic Lyapunov function.  The solver's answer
is then checked in numpy: the eigenvalues of X and of every ``X − AᵢᵀXAᵢ`` (Sylvester's law of
inertia makes the check basis-independent), never the solver status.  When the solver's X fails
that check, the nominal Lyapunov solution (X = I in this basis) is checked the same way and, if
it passes, is the certificate (an 'optimal_inaccurate' X that misses by 1e-9 on one CPU is the
solver's failure, not the loop's).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import control
import numpy as np

from . import _arb
from ._results import Result
from ._validation import as_positive_scalar, finite_system_matrices, require_plant
from .certificates import (
    DareCertificate,
    _complement,
    certify_dare,
    solve_problem,
    zero_cost_subspace,
)
from .errors import InputError
from .hinf import HinfCertificate, certify_hinf
from .lyapunov import balancing_scales_of, solve_stein, stein_residual
from .resources import check_memory

__all__ = ["LyapunovCertificate", "H2Certificate", "DesignCertificate", "certify_stability",
           "certify_h2", "h2_extended", "certify_design", "design_closed_loop", "plant_polytope"]


@dataclass(frozen=True, repr=False, eq=False)
class LyapunovCertificate(Result):
    """Stability (one system) or quadratic stability (several) by a common Lyapunov matrix.

    Attributes
    ----------
    certified : bool
        The one verdict.
    verdict : str
    n_vertices : int
    equation_certified : bool
        Nominal system only: the Lyapunov equation's X₀ is positive definite and
        ``X₀ − AᵀX₀A`` = I to round-off (the closed-form certificate).
    equation_residual : float
    margin : float
        The LMI's t (> 0 certifies); NaN if the LMI was not solved.
    min_eig_X, min_eig_decrease : float
        Independent check of the LMI answer: the smallest eigenvalue of X and of all
        ``X − AᵢᵀXAᵢ`` (in the whitened basis, relative to ‖X‖).
    sdp_status : str
    sdp_time_s : float
    spectral_radii : list of float
        Of every vertex.
    """

    certified: bool
    verdict: str
    n_vertices: int
    equation_certified: bool
    equation_residual: float
    margin: float
    min_eig_X: float
    min_eig_decrease: float
    sdp_status: str
    sdp_time_s: float
    spectral_radii: list = field(default_factory=list)

    def summary(self) -> dict:
        return {k: getattr(self, k) for k in (
            "certified", "verdict", "n_vertices", "equation_certified", "equation_residual",
            "margin", "min_eig_X", "min_eig_decrease", "sdp_status", "sdp_time_s",
            "spectral_radii")}

    def __repr__(self) -> str:
        return (f"LyapunovCertificate({self.verdict}; vertices={self.n_vertices}, "
                f"margin t={self.margin:.3g}, λmin(X)={self.min_eig_X:.2e}, "
                f"λmin(X − AᵀXA)={self.min_eig_decrease:.2e}, "
                f"max ρ={max(self.spectral_radii):.12f}, "
                f"SDP {self.sdp_status} in {self.sdp_time_s:.2f} s)")


def _whitening(X0):
    w, U = np.linalg.eigh((X0 + X0.T) / 2)
    if w[0] <= 0:
        raise InputError("the nominal Lyapunov solution is not positive definite: the nominal "
                         "system is not stable.")
    return U / np.sqrt(w), U * np.sqrt(w)  # T, T^{-T}: x = T ξ


def _lyapunov_check(X, mats) -> tuple[float, float]:
    """λmin(X) and min over `mats` of λmin(X − MᵀXM), both relative to ‖X‖₂ (numpy)."""
    X = (np.asarray(X) + np.asarray(X).T) / 2
    scale = np.linalg.norm(X, 2)
    decreases = [X - M.T @ X @ M for M in mats]
    return (float(np.linalg.eigvalsh(X)[0] / scale),
            float(min(np.linalg.eigvalsh((D + D.T) / 2)[0] for D in decreases) / scale))


def certify_stability(A, vertices=None, *, sdp: bool = True, tol: float = 1e-10,
                      margin_shape: str = "nominal") -> LyapunovCertificate:
    """Certify that A is Schur stable, and that every matrix in `vertices` shares a quadratic
    Lyapunov function with it (quadratic stability of the polytope they span).

    Parameters
    ----------
    A : (n, n) array_like
        The nominal closed loop; its Lyapunov solution fixes the basis.
    vertices : sequence of (n, n) array_like, optional
        Further vertices of a polytope (the nominal one is always included).
    sdp : bool
        Solve the LMI (default); without it only the nominal equation certificate is formed.
    tol : float
        Clarabel's gap and feasibility tolerances.
    margin_shape : {"nominal", "uniform"}
        The matrix N of the decrease condition ``X − AᵢᵀXAᵢ ⪰ t N``: the nominal decrease
        (default; t = 1 is the nominal Lyapunov solution) or the identity (a uniform margin,
        at most 1 − ρ² of the slowest mode).  The nominal shape certified more of the paper's
        polytopes in the study; both are limited by margins of 1e-9 relative to ‖X‖.

    Returns
    -------
    LyapunovCertificate
    """
    import cvxpy as cp

    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    mats = [A] + [np.asarray(V, dtype=float) for V in (vertices or [])]
    for k, M in enumerate(mats):
        if M.shape != (n, n) or not np.all(np.isfinite(M)):
            raise InputError(f"vertex {k} should be a finite ({n}, {n}) matrix; got {M.shape}.")
    radii = [float(max(abs(np.linalg.eigvals(M)))) for M in mats]
    # Exact power-of-two balancing: the closed loops' controller gains reach 4e5 against plant
    # entries of 1e-3, and a Lyapunov equation evaluated in that basis carries 1e-10 of
    # round-off; balanced, 1e-16.
    d = balancing_scales_of(A)
    mats = [M * d[None, :] / d[:, None] for M in mats]  # exact: d holds powers of two
    A = mats[0]
    if not radii[0] < 1:
        return LyapunovCertificate(False, f"rejected: the nominal system is not stable "
                                   f"(spectral radius {radii[0]:.12f})", len(mats), False,
                                   float("nan"), float("nan"), float("nan"), float("nan"),
                                   "not run", 0.0, radii)
    X0 = solve_stein(A.T, np.eye(n))
    eq_res = stein_residual(A.T, np.eye(n), X0)
    T, Tinv_T = _whitening(X0)
    Ti = Tinv_T.T
    eq_ok = bool(np.linalg.eigvalsh(X0)[0] > 0 and eq_res < 1e-12)
    margin = min_x = min_dec = float("nan")
    status, t_sdp, note = "not run", 0.0, ""
    failures = [] if eq_ok else [f"the nominal Lyapunov equation certificate failed (residual "
                                 f"{eq_res:.1e})"]
    if sdp:
        Ah = [Ti @ M @ T for M in mats]
        if margin_shape == "nominal":
            N = T.T @ T  # image of the identity: the nominal decrease X0 - A^T X0 A = I
            N = N / np.linalg.norm(N, 2)
        else:
            N = np.eye(n)
        X = cp.Variable((n, n), symmetric=True)
        t = cp.Variable()
        cons = [X >> 0, cp.trace(X) == n]
        for M in Ah:
            D = X - M.T @ X @ M - t * N
            cons.append((D + D.T) / 2 >> 0)
        prob = cp.Problem(cp.Maximize(t), cons)
        status, t_sdp = solve_problem(prob, "CLARABEL", tol_gap_abs=tol, tol_gap_rel=tol,
                                      tol_feas=tol, max_iter=400)
        sdp_failure = None
        if X.value is None:
            sdp_failure = f"the LMI returned no solution ({status})"
        else:
            margin = float(t.value)  # type: ignore[arg-type]  # set: X.value is not None
            min_x, min_dec = _lyapunov_check(X.value, Ah)
            if not (min_x > 0 and min_dec > 0):
                sdp_failure = (f"the LMI's X fails the independent check (λmin(X) = "
                               f"{min_x:.2e}, λmin(X − AᵀXA) = {min_dec:.2e}, relative; solver "
                               f"status {status!r})")
        if sdp_failure is not None:
            # The nominal Lyapunov solution is X = I in this basis; when it decreases along
            # every vertex it is a certificate by itself, whatever the solver returned (an
            # 'optimal_inaccurate' X that misses by 1e-9 is the solver's failure, not the loop's).
            nominal_x, nominal_dec = _lyapunov_check(np.eye(n), Ah)
            if nominal_x > 0 and nominal_dec > 0:
                min_x, min_dec = nominal_x, nominal_dec
                margin = float("nan")  # the solver's t belongs to the X that failed
                note = f"{sdp_failure}; the nominal Lyapunov solution passes it instead"
            else:
                failures.append(f"{sdp_failure}; the nominal Lyapunov solution does not pass "
                                f"it either (λmin(X − AᵀXA) = {nominal_dec:.2e})")
    elif len(mats) > 1:
        failures.append("quadratic stability of a polytope needs the LMI (sdp=True)")
    verdict = "certified" if not failures else "rejected: " + "; ".join(failures)
    if not failures and note:
        verdict += f" ({note})"
    return LyapunovCertificate(not failures, verdict, len(mats), eq_ok, eq_res, margin, min_x,
                               min_dec, status, t_sdp, radii)


@dataclass(frozen=True, repr=False, eq=False)
class H2Certificate(Result):
    """The H2 norm of a discrete system, computed independently and cross-checked.

    The verdict rests on the workbench's own methods only: the Lyapunov equation, the LMI and,
    when those two disagree (or the LMI was not run), the 40-digit doubling as arbiter.
    python-control's values are reported as a peer comparison and never change the verdict.

    Attributes
    ----------
    lyapunov : float
        ``sqrt(tr(C W Cᵀ + D Dᵀ))`` with ``A W Aᵀ − W + B Bᵀ = 0`` (SLICOT SB03MD).
    lmi : float
        ``sqrt(min tr(C X Cᵀ) + tr(D Dᵀ))`` s.t. ``X ⪰ A X Aᵀ + B Bᵀ`` (cvxpy + Clarabel, in the
        basis whitening W); NaN if not solved or not run (``sdp=False``).
    python_control : float
        ``control.norm(sys, 2)``.  It returns inf whenever a pole is within a relative 1e-5 of
        the unit circle (``np.isclose``), which this method's loops always have.
    python_control_dlyap : float
        ``sqrt(tr(C W Cᵀ + D Dᵀ))`` with W from python-control's ``dlyap``: what ``norm``
        would compute without that guard, in the user's (unbalanced) basis.
    extended : float
        :func:`h2_extended` (40 digits unless ``digits=`` says otherwise) when it was evaluated:
        on request, or as the arbiter; else NaN.
    lmi_status : str
    lmi_time_s : float
    rtol : float
        Relative agreement asked of two independent methods.
    certified : bool
        Two of the workbench's own methods agree to `rtol`: the Lyapunov equation and the LMI,
        or the 40-digit doubling and one of them.
    value : float
        The certified value (the 40-digit one where it was evaluated, else the LMI's); NaN
        when not certified.
    basis : str
        Which methods agreed, or why none did.
    peer_rel_error : float
        ``|python-control dlyap / value − 1|``: reported only.
    """

    lyapunov: float
    lmi: float
    python_control: float
    python_control_dlyap: float
    extended: float
    lmi_status: str
    lmi_time_s: float
    rtol: float
    certified: bool
    value: float
    basis: str
    peer_rel_error: float

    def summary(self) -> dict:
        return {k: getattr(self, k) for k in (
            "lyapunov", "lmi", "python_control", "python_control_dlyap", "extended",
            "lmi_status", "lmi_time_s", "rtol", "certified", "value", "basis",
            "peer_rel_error")}

    def __repr__(self) -> str:
        return (f"H2Certificate(certified={self.certified}, value={self.value:.10g} "
                f"({self.basis}); Lyapunov={self.lyapunov:.10g}, LMI={self.lmi:.10g}, "
                f"40-digit={self.extended:.10g}; peers: python-control norm="
                f"{self.python_control:.10g}, dlyap={self.python_control_dlyap:.10g} "
                f"(rel. error {self.peer_rel_error:.1e}, not part of the verdict))")


def h2_extended(sys: control.StateSpace, digits: int = 40, doublings: int = 48) -> float:
    """H2 norm by squared Smith doubling in `digits`-digit ball arithmetic (Arb).

    ``W_{2k} = W_k + A^k W_k (A^k)ᵀ`` sums ``Σ A^k B Bᵀ (A^k)ᵀ`` over up to 2^`doublings`
    samples, so modes with time constants up to ~1e14 samples are fully summed; it stops early
    once ``‖A^k‖₁`` is below 10^−`digits` (36 doublings on the paper's design loop).  Exact
    for the float64 matrices up to the digits carried: the arbiter when double-precision
    methods disagree.

    Parameters
    ----------
    sys : control.StateSpace
        Stable discrete-time system.
    digits : int
        Significant digits of the working precision; the result is returned when its rigorous
        error bound is within double precision (the working precision is doubled, up to 4×,
        until it is, and NumericalError is raised beyond).
    doublings : int
        Number of doubling steps (2^doublings samples summed).

    Returns
    -------
    float
    """
    A, B, C, D = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
    return _arb.evaluate(functools.partial(_h2_doubling, A, B, C, D, digits, doublings), digits,
                         f"the {digits}-digit H2 norm",
                         f"the system is unstable, or a pole is too close to the unit circle for "
                         f"2^{doublings} samples")


def _h2_doubling(A, B, C, D, digits, doublings, dps):
    """Squared Smith doubling in ball arithmetic; the norm and its excess (see _arb)."""
    import flint

    Am, Bm, Cm = _arb.arb_matrix(A), _arb.arb_matrix(B), _arb.arb_matrix(C)
    W = Bm * Bm.transpose()
    Ak = Am
    negligible = flint.arb(10) ** (-digits)
    for _ in range(doublings):
        W = W + Ak * W * Ak.transpose()
        Ak = Ak * Ak
        if max(np.sum(_arb.magnitudes(Ak), axis=0), default=0.0) < negligible:
            break  # the tail A^k W (A^k)ᵀ is below the digits carried
    h2_squared = (Cm * W * Cm.transpose()).trace() + float(np.sum(D * D))
    if not h2_squared.is_finite():
        return np.inf, np.inf
    if h2_squared > 0:
        h2 = h2_squared.sqrt()
        value, radius = float(h2.mid()), float(h2.rad())
    else:  # the ball reaches zero: the norm is at most the root of its upper end
        value, radius = 0.0, float(h2_squared.upper().sqrt()) if h2_squared.upper() > 0 else 0.0
    return value, _arb.excess(np.array(value), np.array(radius), 0.0, digits)


def certify_h2(sys: control.StateSpace, *, rtol: float = 1e-6, tol: float = 1e-10,
               digits: int | None = None, sdp: bool = True,
               arbiter_digits: int = 40) -> H2Certificate:
    """H2 norm of a stable discrete-time system, certified by independent computations.

    The Lyapunov (Stein) equation and, with `sdp`, the LMI are computed first.  If they agree
    to `rtol` the norm is certified.  Otherwise (or without the LMI) the squared Smith doubling
    in `arbiter_digits`-digit arithmetic (:func:`h2_extended`) arbitrates: the norm is certified
    when it agrees with one of the double-precision methods to `rtol`.  With poles within 1e-9
    of the unit circle the Stein equation is ill-conditioned (eigenvalue pairs with
    λ_i λ_j ≈ 1): refined on a double-precision residual it lost up to 3e-6 on this method's
    loops; refined on an extended-precision residual (``solve_stein(..., extended=True)``)
    it stays within 5e-9 on the paper's loop and 2e-10 on the 3-mass chain's, and the LMI,
    posed in the basis that whitens W, within ~1e-9.  python-control's ``norm`` and ``dlyap``
    are evaluated and reported as peers; they never decide the verdict.

    Parameters
    ----------
    sys : control.StateSpace
        Stable discrete-time system.
    rtol : float
        Relative agreement asked of two independent methods.
    tol : float
        Clarabel's gap and feasibility tolerances for the LMI.
    digits : int, optional
        Always evaluate :func:`h2_extended` with this many digits (else only as the arbiter).
    sdp : bool
        Solve the LMI (default); without it the Lyapunov value is checked against the
        extended-precision doubling.
    arbiter_digits : int
        Digits of the arbiter when `digits` is not given.

    Returns
    -------
    H2Certificate

    Raises
    ------
    InputError
        If `sys` is not a stable discrete-time ``control.StateSpace``.
    """
    if not isinstance(sys, control.StateSpace) or not sys.isdtime(strict=True):
        raise InputError("sys should be a discrete-time control.StateSpace.")
    A, B, C, D = finite_system_matrices(sys)
    if not max(abs(np.linalg.eigvals(A))) < 1:
        raise InputError("the H2 norm needs a stable system; this one has spectral radius "
                         f"{max(abs(np.linalg.eigvals(A))):.12f}.")
    d = balancing_scales_of(A)  # exact similarity; the H2 norm is unchanged
    A, B, C = A * d[None, :] / d[:, None], B / d[:, None], C * d[None, :]
    # The Lyapunov value from the extended refinement; the LMI's whitening basis from the plain
    # solution, the one its accuracy was measured in (with the extended W as its basis the
    # paper loop's LMI value was 1.2e-8 from the doubling instead of < 1e-9).
    W = solve_stein(A, B @ B.T)
    W_ext = solve_stein(A, B @ B.T, extended=True)
    h2_lyap = float(np.sqrt(np.trace(C @ W_ext @ C.T) + np.trace(D @ D.T)))
    h2_pc = float(control.norm(sys, 2, print_warning=False))
    Wpc = control.dlyap(np.asarray(sys.A), np.asarray(sys.B) @ np.asarray(sys.B).T)
    h2_dlyap = float(np.sqrt(np.trace(np.asarray(sys.C) @ Wpc @ np.asarray(sys.C).T)
                             + np.trace(D @ D.T)))
    if sdp:
        h2_lmi, status, t_lmi = _h2_lmi(A, B, C, D, W, tol)
    else:
        h2_lmi, status, t_lmi = float("nan"), "not run", 0.0

    def close(a, b):
        return bool(np.isfinite(a) and np.isfinite(b) and abs(a - b) <= rtol * abs(b))

    h2_ext = h2_extended(sys, digits) if digits is not None else float("nan")
    if close(h2_lyap, h2_lmi) and not np.isfinite(h2_ext):
        certified, value, basis = True, h2_lmi, "Lyapunov equation and LMI agree"
    else:
        if not np.isfinite(h2_ext):
            h2_ext = h2_extended(sys, arbiter_digits)
        agreeing = [name for name, val in (("LMI", h2_lmi), ("Lyapunov equation", h2_lyap))
                    if close(val, h2_ext)]
        certified = bool(agreeing)
        value = h2_ext if certified else float("nan")
        basis = (f"{' and '.join(agreeing)} agree(s) with the {digits or arbiter_digits}-digit "
                 f"doubling" if certified else
                 f"no double-precision method agrees with the {digits or arbiter_digits}-digit "
                 f"doubling to rtol={rtol:g} (Lyapunov {h2_lyap:.10g}, LMI {h2_lmi:.10g}, "
                 f"doubling {h2_ext:.10g})")
    peer = abs(h2_dlyap / value - 1) if certified and np.isfinite(h2_dlyap) else float("nan")
    return H2Certificate(h2_lyap, h2_lmi, h2_pc, h2_dlyap, h2_ext, status, t_lmi, rtol,
                         certified, float(value), basis, float(peer))


def _h2_lmi(A, B, C, D, W, tol):
    """The H2 LMI on the reachable subspace, in the basis whitening W: (value, status, time)."""
    import cvxpy as cp

    # W is singular where B does not reach; the unreachable part is the A-invariant subspace
    # orthogonal to it.
    Vu = zero_cost_subspace(A.T, B @ B.T, np.zeros((A.shape[0], 0)))
    Tr = _complement(Vu, A.shape[0])
    Ar, Br, Cr = Tr.T @ A @ Tr, Tr.T @ B, C @ Tr
    w, U = np.linalg.eigh(Tr.T @ ((W + W.T) / 2) @ Tr)
    if w[0] <= 0:
        w = np.maximum(w, 1e-14 * w.max())
    T = U * np.sqrt(w)
    Ti = (U / np.sqrt(w)).T
    Ah, Bh, Ch = Ti @ Ar @ T, Ti @ Br, Cr @ T
    n = Ah.shape[0]
    X = cp.Variable((n, n), symmetric=True)
    G = X - Ah @ X @ Ah.T - Bh @ Bh.T
    prob = cp.Problem(cp.Minimize(cp.trace(Ch @ X @ Ch.T)), [(G + G.T) / 2 >> 0])
    status, t_lmi = solve_problem(prob, "CLARABEL", tol_gap_abs=tol, tol_gap_rel=tol,
                                  tol_feas=tol, max_iter=400)
    if X.value is None:
        return float("nan"), status, t_lmi
    Xv = (X.value + X.value.T) / 2
    Gv = Xv - Ah @ Xv @ Ah.T - Bh @ Bh.T
    if np.linalg.eigvalsh((Gv + Gv.T) / 2)[0] < -1e-8 * np.linalg.norm(Xv, 2):
        return float("nan"), status + " (fails the independent feasibility check)", t_lmi
    return float(np.sqrt(max(np.trace(Ch @ Xv @ Ch.T), 0.0) + np.trace(D @ D.T))), status, t_lmi


def design_closed_loop(design) -> control.StateSpace:
    """The design model closed by the controller: w → z of the standard problem (the LQG cost).

    ``x⁺ = 𝒜x + ℬu + 𝒟₁w``, ``y = 𝒞x + 𝒟u + 𝒟₂w``, ``z = ℰ₁x + ℰ₂u + D₁₁w``, with the
    strictly proper controller ``x_c⁺ = A_c x_c + B_c y``, ``u = C_c x_c``; D₁₁ (the
    problem's own w → z feedthrough, zero unless W_r has one) is the loop's direct term.

    Parameters
    ----------
    design : LQGDesign
        The design; its standard problem and controller are closed.

    Returns
    -------
    control.StateSpace
        w → z of the standard problem.
    """
    pr = design.problem
    Ac, Bc, Cc = design.A_c, design.B_c, design.C_c
    A = np.block([[pr.A, pr.B @ Cc], [Bc @ pr.C, Ac + Bc @ pr.D @ Cc]])
    B = np.vstack([pr.D1, Bc @ pr.D2])
    C = np.hstack([pr.E1, pr.E2 @ Cc])
    # the direct term w → z (a command model W_r with a feedthrough puts r on z_pos at once);
    # a strictly proper controller cannot change it, but the H2 and H∞ norms count it
    D = np.asarray(pr.system.D, dtype=float)[:C.shape[0], :B.shape[1]]
    return control.ss(A, B, C, D, pr.ts)


def default_vary(plant) -> list:
    """The parameters a plant family varies by default: every mass and spring (``m1, m2, …,
    k1, k2, …``), or ``"M"`` and ``"K"`` for a plant of
    :func:`~workbench.plant.mechanical_plant`.

    Parameters
    ----------
    plant : Plant

    Returns
    -------
    list of str
    """
    import re

    return [k for k in plant.parameters if re.fullmatch(r"[mk]\d+", k)] or ["M", "K"]


def plant_polytope(spread: float = 0.1, *, plant=None, vary=None, **nominal) -> list:
    """The vertex plants of ±`spread` on chosen physical parameters of a plant.

    Parameters
    ----------
    spread : float
        Relative spread, in [0, 1) (0.1 is ±10 %).
    plant : Plant, optional
        The nominal plant, made by :func:`~workbench.plant.two_mass_plant`,
        :func:`~workbench.plant.chain_plant` or :func:`~workbench.plant.mechanical_plant`
        (see :func:`~workbench.plant.perturbed_plant` for the names each takes).  Default: the
        paper's two-mass plant built from `nominal`.
    vary : sequence of str, optional
        The parameters that vary (default: every mass and spring, ``m1, m2, …, k1, k2, …``; for
        a plant of :func:`~workbench.plant.mechanical_plant`, ``"M"`` and ``"K"``).
    **nominal
        Keyword arguments of :func:`~workbench.plant.two_mass_plant` when `plant` is None.

    Returns
    -------
    list of Plant
        The 2^len(vary) vertices, in ``itertools.product((-1, +1), …)`` order of `vary`.
    """
    import itertools

    from .plant import perturbed_plant, two_mass_plant

    spread = float(spread)
    if not 0 <= spread < 1:
        raise InputError(f"spread should be in [0, 1) (a relative spread); got {spread}.")
    if plant is None:
        plant = two_mass_plant(**nominal)
    elif nominal:
        raise InputError(f"pass either plant= or the two-mass keywords, not both; got "
                         f"{sorted(nominal)}.")
    require_plant(plant)
    vary = default_vary(plant) if vary is None else list(vary)
    if len(vary) > 12:
        raise InputError(f"{len(vary)} varying parameters give 2^{len(vary)} vertices; vary at "
                         "most 12.")
    return [perturbed_plant(plant, {k: 1 + s * spread for k, s in zip(vary, signs, strict=True)})
            for signs in itertools.product((-1.0, 1.0), repeat=len(vary))]


@dataclass(frozen=True, repr=False, eq=False)
class DesignCertificate(Result):
    """Everything certified about one design (LQG, LMI or multi-model).

    :attr:`certified` is the conjunction of :attr:`checks`, the parts that were run:

    - ``control`` and ``estimator``: each Riccati solution certified by :func:`certify_dare`
      (closed-form dual certificate, and the primal SDP when ``sdp=True``);
    - ``stability``: the closed loop (with the true plant when one was given, else the design
      model's own loop) certified stable by its Lyapunov equation and, with ``sdp=True``, the
      Lyapunov LMI;
    - ``h2`` (when ``h2=True``): the design loop's H2 norm certified by two of the workbench's own
      methods (:func:`certify_h2`; peers are reported, never counted);
    - ``quadratic_stability`` (when a polytope was given): one Lyapunov matrix for every vertex;
    - ``claims``: what an LMI design (``region``, ``h2_bound``, ``hinf_bound``) or a
      multi-model design (``robust_stability``) says of itself, checked; :attr:`hinf` holds the
      H∞ certificate (:func:`~workbench.hinf.certify_hinf`) behind ``hinf_bound``.

    A lighter call (``sdp=False``, ``h2=False``) checks less; :attr:`scope` says what, and
    names a claim it could not check (``hinf_bound`` needs the bounded-real LMI).
    """

    control: DareCertificate | None
    estimator: DareCertificate | None
    stability: LyapunovCertificate
    h2: H2Certificate | None
    quadratic_stability: LyapunovCertificate | None
    sdp: bool = True
    claims: dict | None = None
    hinf: HinfCertificate | None = None
    unchecked: tuple = ()

    @property
    def checks(self) -> dict:
        """``{part: verdict}`` of every part that was run."""
        out = {}
        if self.control is not None:
            out["control"] = self.control.certified
        if self.estimator is not None:
            out["estimator"] = self.estimator.certified
        out["stability"] = self.stability.certified
        if self.h2 is not None:
            out["h2"] = self.h2.certified
        if self.quadratic_stability is not None:
            out["quadratic_stability"] = self.quadratic_stability.certified
        for key, ok in (self.claims or {}).items():
            out[key] = ok
        return out

    @property
    def certified(self) -> bool:
        return all(self.checks.values())

    @property
    def scope(self) -> str:
        """The parts that were run and whether the SDPs were part of them."""
        return (", ".join(self.checks) + (" (with SDPs)" if self.sdp else
                                          " (closed-form certificates, no SDP)")
                + "".join(f"; not checked: {u}" for u in self.unchecked))

    def summary(self) -> dict:
        return {"certified": self.certified, "checks": self.checks, "scope": self.scope,
                "control": None if self.control is None else self.control.summary(),
                "estimator": None if self.estimator is None else self.estimator.summary(),
                "stability": self.stability.summary(), "claims": self.claims,
                "hinf": None if self.hinf is None else self.hinf.summary(),
                "unchecked": list(self.unchecked),
                "h2": None if self.h2 is None else self.h2.summary(),
                "quadratic_stability": (None if self.quadratic_stability is None
                                        else self.quadratic_stability.summary())}

    def _repr_html_(self) -> str:
        from .reporting import html_repr

        return html_repr(self)

    def __repr__(self) -> str:
        lines = [f"DesignCertificate(certified={self.certified}; checked: {self.scope}"]
        if self.control is not None and self.estimator is not None:
            lines += [f"  control:   {self.control.verdict}",
                      f"  estimator: {self.estimator.verdict}"]
        lines.append(f"  stability: {self.stability.verdict}")
        for key, ok in (self.claims or {}).items():
            lines.append(f"  {key}: {'certified' if ok else 'rejected'}")
        if self.h2 is not None:
            lines.append(f"  H2: {self.h2!r}")
        if self.hinf is not None:
            lines.append(f"  H∞: {self.hinf!r}")
        for u in self.unchecked:
            lines.append(f"  not checked: {u}")
        if self.quadratic_stability is not None:
            lines.append(f"  quadratic stability over {self.quadratic_stability.n_vertices} "
                         f"plants: {self.quadratic_stability.verdict}")
        return "\n".join(lines) + ")"


def certify_design(design, plant=None, *, sdp: bool = True, h2: bool = True,
                   polytope=None, time_limit: float | None = None,
                   progress=None) -> DesignCertificate:
    """Certify an :class:`~workbench.synthesis.LQGDesign`, an
    :class:`~workbench.lmi_synthesis.LMIDesign` or a
    :class:`~workbench.robust_synthesis.RobustDesign` in one call.

    An LMI design has no Riccati solutions: instead of the ``control`` and ``estimator``
    parts, its claims are checked: ``region`` (the design loop's eigenvalues inside its disk),
    with `h2` ``h2_bound`` (the certified H2 norm within the LMI's bound) and, for a design
    with an H∞ constraint and `sdp`, ``hinf_bound`` (:func:`~workbench.hinf.certify_hinf` on
    the constrained channel of the design loop; without the SDP it is listed as not checked).
    A multi-model design's claim, ``robust_stability`` over its ±spread, is certified again
    when `plant` (its nominal plant) is given.

    Parameters
    ----------
    design : LQGDesign, LMIDesign or RobustDesign
    plant : Plant, optional
        The true plant: closed-loop stability is certified for the loop with it (default: the
        design model's own loop, w → z).
    sdp : bool
        Run the SDPs (primal DARE SDPs and Lyapunov LMIs); without them the closed-form
        certificates only.
    h2 : bool
        Certify the design loop's H2 norm (:func:`certify_h2`: Lyapunov equation, the LMI when
        `sdp`, the 40-digit doubling as arbiter; python-control reported only).
    polytope : sequence of Plant, optional
        Plants over which quadratic stability of the loop is certified (see
        :func:`plant_polytope`); needs `plant` as the nominal one.
    time_limit : float, optional
        Seconds; past them :class:`~workbench.errors.TimeLimitError` is raised (between the
        parts, and inside an SDP through Clarabel's own time limit).
    progress : callable, optional
        Called with a short description before each part (the command line prints it).

    Returns
    -------
    DesignCertificate
        ``certified`` is the conjunction of every part that was run (see
        :class:`DesignCertificate`); ``scope`` names them.
    """
    from .closed_loop import close_loop

    if polytope is not None and plant is None:
        raise InputError("quadratic stability over a polytope needs the nominal plant.")
    from .certificates import check_deadline
    from .certificates import time_limit as limit

    if time_limit is not None:
        time_limit = as_positive_scalar(time_limit, "time_limit")
    pr = design.problem
    loop_sys = design_closed_loop(design)
    A_nom = np.asarray(loop_sys.A) if plant is None else close_loop(plant, design).A_cl
    if sdp or polytope is not None:
        # an LMI in a symmetric size × size unknown has size(size + 1)/2 scalar unknowns; the
        # interior-point KKT matrix is dense in them: about four 8-byte copies of its square
        size = max(A_nom.shape[0], pr.A.shape[0] + pr.B.shape[1])
        check_memory(8.0 * 4 * (size * (size + 1) / 2) ** 2,
                     f"the SDPs of an order-{size} closed loop",
                     "Certify without SDPs (sdp=False, certify --no-sdp): the closed-form "
                     "certificates and the Lyapunov equations scale to large orders.")

    def stage(text):
        check_deadline(text)
        if progress is not None:
            progress(text)

    from .lmi_synthesis import LMIDesign
    from .robust_synthesis import RobustDesign
    from .synthesis import LQGDesign

    lmi = isinstance(design, LMIDesign)
    multi = isinstance(design, RobustDesign)
    with limit(time_limit):
        ctrl = est = None
        if isinstance(design, LQGDesign):  # the others have no Riccati solutions
            stage("the control Riccati equation")
            ctrl = certify_dare(pr.A, pr.B, pr.Q, pr.R, pr.S, P=design.P, sdp=sdp,
                                name="control")
            stage("the estimator Riccati equation")
            est = certify_dare(pr.A.T, pr.C.T, pr.V, pr.W, pr.N, P=design.Y, sdp=sdp,
                               name="estimator")
        stage("closed-loop stability")
        stab = certify_stability(A_nom, sdp=sdp)
        h2_cert = None
        if h2:
            stage("the H2 norm")
            h2_cert = certify_h2(loop_sys, sdp=sdp)
        qs = None
        if polytope is not None:
            stage(f"quadratic stability over {len(polytope)} plants")
            verts = [close_loop(p, design).A_cl for p in polytope]
            qs = certify_stability(A_nom, verts, sdp=True)
        claims, hinf_cert = None, None
        unchecked: tuple[str, ...] = ()
        if lmi:
            stage("the LMI design's claims (pole region, H2 bound)")
            radius = float(max(abs(np.linalg.eigvals(np.asarray(loop_sys.A)))))
            claims = {"region": bool(design.region_radius is None
                                     or radius <= design.region_radius)}
            if h2_cert is not None:
                claims["h2_bound"] = bool(h2_cert.certified and h2_cert.value
                                          <= design.h2_bound * (1 + 1e-6))
            if design.hinf_bound is not None and sdp:
                stage("the LMI design's H∞ bound (bounded-real LMI)")
                hinf_cert = certify_hinf(_hinf_channel_of(design, loop_sys), design.hinf_bound)
                claims["hinf_bound"] = hinf_cert.certified
            elif design.hinf_bound is not None:
                unchecked = ("hinf_bound (the bounded-real LMI needs the SDP)",)
        if multi and plant is not None:
            from .robust import certify_robust_stability

            stage(f"robust stability over ±{100 * design.spread:g} % (the design's claim)")
            verts = [close_loop(p, design).A_cl
                     for p in plant_polytope(design.spread, plant=plant, vary=design.vary)]
            claims = {"robust_stability": certify_robust_stability(
                verts, nominal=A_nom, ts=pr.ts).certified}
        check_deadline("the verdict")
    return DesignCertificate(ctrl, est, stab, h2_cert, qs, sdp, claims, hinf_cert, unchecked)


def _hinf_channel_of(design, loop_sys, hinf=None) -> control.StateSpace:
    """The channel of the design loop that an LMI design's H∞ constraint (or `hinf`) names."""
    from .lmi_synthesis import _hinf_channel

    spec = hinf if hinf is not None else design.settings.get("hinf")
    rows, cols, _ = _hinf_channel(design.problem, spec)
    return control.ss(np.asarray(loop_sys.A), np.asarray(loop_sys.B)[:, cols],
                      np.asarray(loop_sys.C)[rows],
                      np.asarray(loop_sys.D)[np.ix_(rows, cols)], loop_sys.dt)
