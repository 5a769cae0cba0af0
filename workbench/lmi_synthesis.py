"""Convex multi-objective output-feedback synthesis on the standard problem (LMIs, cvxpy).

The generalized plant is the one :func:`~workbench.synthesis.design_lqg` solves (Fig. 1, G_bp
in the loop, so that G_sens,v(1) = 0 still holds by structure), with a force-disturbance
channel ``σ_d w_d`` and the sensor noise ``ε w_ε``:

.. math::

    x⁺ = 𝒜x + 𝒟₁w + ℬu,\\qquad z = ℰ₁x + ℰ₂u,\\qquad y = 𝒞x + 𝒟₂w + 𝒟u.

The controller is strictly proper and full order, ``x_c⁺ = A_c x_c + B_c y``, ``u = C_c x_c``
(the form of (4.1)), found through the linearizing change of variables of Scherer, Gahinet &
Chilali (IEEE TAC 42(7), 1997) in its discrete-time form (Masubuchi, Ohara & Suda, IJRNC 8,
1998): with the closed-loop Lyapunov matrix partitioned by X, Y and ``MNᵀ = I − XY``, every
objective becomes an LMI in ``(X, Y, Â, B̂, Ĉ)``:

- **H2** from w to z: ``‖T_zw‖₂² < γ`` (observability form, one Lyapunov matrix);
- **H∞** on a chosen channel (rows of z, columns of w): the bounded-real lemma;
- **pole region**: every closed-loop mode decays with a time constant of at most
  ``tau_max`` s, i.e. the eigenvalues lie in the disk ``|z| ≤ ρ = exp(−t_s/τ_max)``
  (an LMI region of Chilali & Gahinet, IEEE TAC 41(3), 1996).

The objectives share one Lyapunov matrix (Scherer's multi-objective relaxation): the H2 value is
a guaranteed bound, not always the constrained optimum; without region and H∞ constraints it is
the H2 optimum, which :func:`design_lqg` reaches through Riccati equations (the cross-check of
the tests).  An H∞ bound is met with the H2's Lyapunov matrix as its storage function: a loose
bound leaves the H2 optimum in place, but a bound some controller meets can be infeasible here
(on one random 5-state plant of the tests, every bound below 3× the LQG loop's own norm).

Conditioning at fast sampling.  At t_s = 1 ms every pole is within 1e-2 of z = 1 and the
discrete LMIs ``[[P, AᵀP], [PA, P]] ≻ 0`` carry their information in differences of 1e-4 of
O(1) blocks.  Every LMI here is posed after the exact congruence ``[a; b] ↦ [a − b; b]`` and a
scaling by 1/√t_s, in the delta operator of Middleton & Goodwin (IEEE TAC 31(11), 1986):
``A = I + t_s F``, ``ℬ = t_s ℬ_δ``, ``Â = I + t_s Â_δ``, ``B̂ = t_s B̂_δ``, so that the solver
sees ``F X + XFᵀ``-like blocks of order one instead of ``P − AᵀPA``.  The controller is rebuilt
in the same form (``A_c = I + t_s A_δ``), with M and N from the SVD of ``I − XY`` split evenly,
and also in the observer form of the same variables (``Ĉ X⁻¹``, ``−Y⁻¹B̂``: no inverse of
``I − XY``), the better of the two that passes being kept; everything that comes back is
checked by numpy: the closed-loop eigenvalues against the region, the H2 norm by the Lyapunov
(Stein) equation against the bound, G_sens,v(1).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from types import SimpleNamespace

import control
import numpy as np

from ._results import Result
from ._validation import as_positive_scalar
from .compliance_check import DEFAULT_COMPLIANCE_TOL, check_compliance
from .errors import AssumptionError, InputError, SolverError
from .filters import default_bias_filter, paper_backward_path_filter, paper_reference_filter
from .hinf import hinf_norm
from .lyapunov import balancing_scales_of, gramian_factor, solve_stein
from .plant import Plant
from .standard_problem import DEFAULT_EPS, StandardProblem, standard_problem
from .synthesis import ControllerDesign, _check_assumptions, check_gbp, model_matrices

__all__ = ["LMIDesign", "design_lmi", "fixed_modes", "h2_norm", "DEFAULT_LMI_E_U"]

#: Control weighting of the LMI designs: heavier than the paper's 1e-6, which asks for forces
#: of 1e6 N per metre of error and leaves the Riccati solution with cond ~ 1e26 (NOTES §3).
DEFAULT_LMI_E_U = 1e-3


@dataclass(frozen=True, repr=False, eq=False)
class LMIDesign(Result, ControllerDesign):
    """A position-tracking controller from :func:`design_lmi`, and what certifies it.

    Attributes
    ----------
    controller : control.StateSpace
        G_c with inputs ``[ỹ_acc; r]`` and output u (strictly proper), like
        :attr:`LQGDesign.controller <workbench.synthesis.LQGDesign>`.
    problem : StandardProblem
        The generalized plant the design solved.
    G_bp, W_r, W_b : control.StateSpace
        Backward-path filter (to be used with the controller), command and bias models.
    h2_bound : float
        The guaranteed bound on ‖T_zw‖₂ of the design loop (the LMI's √γ).
    h2 : float
        ‖T_zw‖₂ recomputed by numpy (Stein equation) on the returned controller.
    hinf_bound, hinf : float or None
        The H∞ bound asked for and the value reached (frequency sweep), if requested.
    spectral_radius : float
        Of the design loop (generalized plant + controller).
    region_radius : float or None
        ρ = exp(−t_s/τ_max) of the pole region, if requested.
    lmi_margins : dict
        Smallest eigenvalue of each LMI at the returned point, relative to its norm (> 0:
        strictly feasible as returned).
    status : str
        The solver's status.
    solve_s, elapsed_s : float
        Solver time and total time.
    conditioning : dict
        How well posed the controller reconstruction was: ``cond_X``, ``cond_Y`` and
        ``cond_I_minus_XY`` (2-norm condition numbers of X, Y and I − XY in the LMI's basis),
        ``z_scale`` (the factor the performance output was scaled by, 1 / cost scale) and
        ``reconstructions`` (spectral radius and H2 norm of the loop closed by each controller
        rebuilt from X, Y: ``exact`` and ``observer``).
    settings : dict
        The design's inputs (weights, τ_max, channels, compliance check).
    """

    controller: control.StateSpace
    problem: StandardProblem
    G_bp: control.StateSpace
    W_r: control.StateSpace
    W_b: control.StateSpace
    h2_bound: float
    h2: float
    hinf_bound: float | None
    hinf: float | None
    spectral_radius: float
    region_radius: float | None
    lmi_margins: dict
    status: str
    solve_s: float
    conditioning: dict
    settings: dict = field(default_factory=dict)
    elapsed_s: float = 0.0

    @property
    def stabilizing(self) -> bool:
        return bool(self.spectral_radius < 1)

    @property
    def in_region(self) -> bool:
        """Every design-loop eigenvalue inside the requested disk (True without a region)."""
        return self.region_radius is None or self.spectral_radius <= self.region_radius

    def __repr__(self) -> str:
        tau = self.settings.get("tau_max")
        region = "" if tau is None else f", tau_max={tau:g} s, in_region={self.in_region}"
        return (f"LMIDesign(n_c={self.A_c.shape[0]}, h2={self.h2:.6g} <= "
                f"bound {self.h2_bound:.6g}, rho={self.spectral_radius:.9f}{region},\n"
                f"  status={self.status!r}, solve {self.solve_s:.2f} s)")


def fixed_modes(prob: StandardProblem, tol: float = 1e-9) -> np.ndarray:
    """Eigenvalues of 𝒜 that no controller moves: uncontrollable from u or unobservable from y.

    They stay eigenvalues of every closed loop (the command and bias models, for instance), so a
    pole region must contain them.
    """
    A = prob.A
    n = A.shape[0]
    out = []
    for lam in np.linalg.eigvals(A):
        for M in (np.hstack([lam * np.eye(n) - A, prob.B]),
                  np.vstack([lam * np.eye(n) - A, prob.C])):
            sv = np.linalg.svd(M, compute_uv=False)
            if sv[-1] <= tol * max(1.0, sv[0]):
                out.append(lam)
                break
    return np.asarray(out)


def h2_norm(A, B, C, D=None, *, extended: bool = True) -> float:
    """‖C(zI − A)⁻¹B + D‖₂ of a stable discrete system by the Stein equation (balanced basis),
    refined on extended-precision residuals unless `extended` is False (see
    :func:`~workbench.lyapunov.solve_stein`)."""
    A, B, C = (np.asarray(M, dtype=float) for M in (A, B, C))
    d = balancing_scales_of(A)
    A, B, C = A * d[None, :] / d[:, None], B / d[:, None], C * d[None, :]
    W = solve_stein(A, B @ B.T, extended=extended)
    val = np.trace(C @ W @ C.T) + (0.0 if D is None else float(np.sum(np.asarray(D) ** 2)))
    return float(np.sqrt(max(val, 0.0)))


def _sym(M):
    return (M + M.T) / 2


def design_lmi(inertance, compliance=None, *, G_bp=None, W_r=None, W_b=None,
               E_u=DEFAULT_LMI_E_U, eps: float = DEFAULT_EPS, force_noise: float = 1.0,
               tau_max: float | None = None, hinf: dict | None = None,
               variant: str = "consistent",
               compliance_tol: float | None = DEFAULT_COMPLIANCE_TOL,
               solver: str = "CLARABEL", tol: float = 1e-9,
               reconstruction_margin: float = 1e-3) -> LMIDesign:
    """Design a full-order output-feedback position controller by LMIs (H2, H∞, pole region).

    Parameters
    ----------
    inertance, compliance
        The (identified or true) model, see :func:`~workbench.synthesis.model_matrices`.
    G_bp, W_r, W_b : control.StateSpace, keyword-only
        As in :func:`~workbench.synthesis.design_lqg` (defaults (5.15), (5.14), NOTES §1).
    E_u : float or array_like, keyword-only
        Control weighting; default :data:`DEFAULT_LMI_E_U` = 1e-3.
    eps : float, keyword-only
        Sensor-noise level ε on both measurement channels.
    force_noise : float, keyword-only
        σ_d of the force-disturbance channel (default 1 N); > 0 makes the design use the
        accelerometers for disturbance rejection.
    tau_max : float, optional, keyword-only
        Slowest allowed closed-loop time constant (s): every eigenvalue of the design loop in
        ``|z| ≤ exp(−t_s/τ_max)``.  Must leave room for the fixed modes (command and bias
        models, :func:`fixed_modes`); an :class:`~workbench.errors.AssumptionError` says which
        one does not fit.
    hinf : dict, optional, keyword-only
        ``{"bound": γ∞, "outputs": [...], "inputs": [...]}``: ‖T‖∞ < γ∞ on the channel from the
        named inputs of w (labels of ``problem.system``, e.g. ``"w_d[0]"``) to the named
        outputs of z (e.g. ``"z_pos[0]"``); both lists default to all.  The bounded-real LMI
        shares the H2 LMIs' Lyapunov matrix, which is conservative: on the paper problem
        (τ_max = 10 s) a bound of 4 times the free design's w_d → z_pos norm γ₀ costs 1.48×
        its H2, and from 2γ₀ down Clarabel stops without a solution (``reports/hinf_bound/``).
        :meth:`~workbench.synthesis.ControllerDesign.channel_hinf` gives a design's norm to
        choose a bound from; :func:`~workbench.stability.certify_design` certifies the claim.
    variant : str, keyword-only
        Standard-problem variant (see :mod:`workbench.standard_problem`).
    compliance_tol : float or None, keyword-only
        As in :func:`design_lqg`: refuse a compliance not trusted in W_r's band.
    solver : str, keyword-only
        cvxpy solver (Clarabel by default).
    tol : float, keyword-only
        Solver tolerances (gap and feasibility).
    reconstruction_margin : float, keyword-only
        μ in ``X − Y⁻¹ ⪰ μX`` (the LMI ``[[(1 − μ)X, I], [I, Y]] ⪰ 0``), which keeps
        ``I − XY`` away from singular relative to X, so that the controller is rebuilt without
        inverting a nearly singular matrix and its first Markov parameter ``C_c B_c`` stays
        bounded; it raises the H2 bound.  0 disables it.  The controller is rebuilt both
        exactly (through ``(I − XY)⁻¹``) and in the observer form of the same variables
        (state feedback ``Ĉ X⁻¹``, predictor gain ``−Y⁻¹B̂``, no inverse of ``I − XY``); of the
        two, the one with the lower H2 norm among those that pass the numpy check (stable, in
        the region, H2 ≤ bound) is returned, and ``settings["reconstruction"]`` says which.

    Returns
    -------
    LMIDesign

    Raises
    ------
    AssumptionError
        A standing assumption of the standard problem fails, the compliance is not trusted, or
        a fixed mode lies outside the requested pole region.
    SolverError
        The LMIs are infeasible or the solver fails; or the rebuilt controller fails the
        independent numpy check (region, H2 bound).
    """
    start = time.perf_counter()
    prob, gbp, g1, check, ts, p, W_r, W_b = _prepare(inertance, compliance, G_bp, W_r, W_b,
                                                     E_u, eps, force_noise, variant,
                                                     compliance_tol)
    rho = None
    if tau_max is not None:
        tau_max = as_positive_scalar(tau_max, "tau_max (s)")
        rho = float(np.exp(-ts / tau_max))
        fm = fixed_modes(prob)
        slow = fm[np.abs(fm) > rho]
        if slow.size:
            taus = -ts / np.log(np.abs(slow))
            raise AssumptionError(
                "fixed modes inside the pole region",
                f"the generalized plant has modes no controller can move (the command, bias or "
                f"G_bp filters, or an uncontrollable/unobservable plant mode) with time "
                f"constants {np.round(np.sort(taus)[::-1], 4).tolist()} s, slower than "
                f"tau_max = {tau_max:g} s; choose tau_max above {taus.max():.4g} s or faster "
                f"filters.")
    hsel = _hinf_channel(prob, hinf)
    basis, _ = balanced_basis(prob.A, np.hstack([prob.D1, prob.B]), np.vstack([prob.E1, prob.C]))
    core = synthesize(prob.A, prob.D1, prob.B, prob.E1, prob.C, _d11(prob), prob.E2, prob.D2,
                      prob.D, ts, rho=rho, hinf=hsel, margin=reconstruction_margin,
                      solver=solver, tol=tol, basis=basis)
    controller = _controller(core["A_c"], core["B_c"], core["C_c"], ts, p)
    settings = dict(method="lmi", E_u=E_u if np.ndim(E_u) == 0 else np.asarray(E_u).tolist(),
                    eps=eps, force_noise=force_noise, variant=variant, tau_max=tau_max,
                    hinf=None if hinf is None else dict(hinf), solver=solver, tol=tol,
                    reconstruction_margin=reconstruction_margin,
                    reconstruction=core["reconstruction"], n_c=int(core["A_c"].shape[0]),
                    G_bp_dc_gain=float(np.linalg.norm(g1)),
                    h2_bound=core["h2_bound"],
                    compliance_check=None if check is None else {
                        **check.as_dict(), "enforced": compliance_tol is not None})
    return _assemble(prob, controller, gbp, W_r, W_b, hsel, rho, core["h2_bound"],
                     core["margins"], core["status"], core["solve_s"], core["conditioning"],
                     settings, start)


def verified_design(inertance, compliance, controller, *, G_bp, W_r, W_b, settings: dict
                    ) -> LMIDesign:
    """An LMI design rebuilt around a stored controller, and checked as :func:`design_lmi`
    checks what its solver returns (region, H2 against the stored bound, G_bp(1) = 0).

    The SDP is not solved again: the controller is the claim, and every property the design
    states is recomputed from the stored model, filters and settings.

    Raises
    ------
    SolverError
        If the controller fails the check.
    """
    start = time.perf_counter()
    s = settings
    tol = None
    if s.get("compliance_check") is not None and s["compliance_check"]["enforced"]:
        tol = s["compliance_check"]["tol"]
    elif s.get("compliance_check") is None:
        tol = DEFAULT_COMPLIANCE_TOL
    prob, gbp, _, _, ts, p, W_r, W_b = _prepare(inertance, compliance, G_bp, W_r, W_b, s["E_u"],
                                                s["eps"], s["force_noise"], s["variant"], tol)
    rho = None if s.get("tau_max") is None else float(np.exp(-ts / s["tau_max"]))
    Ac, Bc, Cc = (np.asarray(M, dtype=float) for M in (controller.A, controller.B,
                                                        controller.C))
    n_c = Ac.shape[0] if Ac.ndim == 2 else -1
    if (Ac.shape != (n_c, n_c) or Bc.ndim != 2 or Cc.ndim != 2 or Bc.shape[0] != n_c
            or Cc.shape[1] != n_c or Bc.shape[1] != prob.C.shape[0]
            or Cc.shape[0] != prob.B.shape[1]):
        raise InputError(f"the controller should take {prob.C.shape[0]} inputs and give "
                         f"{prob.B.shape[1]} outputs (A_c square, B_c and C_c of its order); "
                         f"got A_c {Ac.shape}, B_c {Bc.shape}, C_c {Cc.shape}.")
    ctrl = _controller(Ac, Bc, Cc, ts, p)
    return _assemble(prob, ctrl, gbp, W_r, W_b, _hinf_channel(prob, s.get("hinf")), rho,
                     float(s["h2_bound"]), {}, "verified (stored controller)", 0.0, {},
                     dict(s), start)


def _prepare(inertance, compliance, G_bp, W_r, W_b, E_u, eps, force_noise, variant,
             compliance_tol):
    A0, B0, C_acc, D_acc, C_pos, ts = model_matrices(inertance, compliance)
    p = C_acc.shape[0]
    G_bp = paper_backward_path_filter(p, ts) if G_bp is None else G_bp
    W_r = paper_reference_filter(p, ts) if W_r is None else W_r
    W_b = default_bias_filter(p, ts) if W_b is None else W_b
    prob = standard_problem(A0, B0, C_acc, D_acc, C_pos, ts, G_bp=G_bp, W_r=W_r, W_b=W_b,
                            E_u=E_u, eps=eps, variant=variant, force_noise=force_noise)
    gbp, g1 = check_gbp(G_bp, ts, True)
    _check_assumptions(prob)
    check = None
    if not (isinstance(inertance, Plant) and compliance is None):
        check = check_compliance(SimpleNamespace(A=A0, B=B0, C_acc=C_acc, D_acc=D_acc, ts=ts),
                                 C_pos, W_r=W_r,
                                 tol=DEFAULT_COMPLIANCE_TOL if compliance_tol is None
                                 else compliance_tol)
        if compliance_tol is not None and not check.trusted:
            raise AssumptionError(
                "compliance valid in the command band",
                f"the compliance cannot be trusted: {check.describe()} Re-identify, or pass "
                f"compliance_tol=None to design on it anyway.")
    return prob, gbp, g1, check, ts, p, W_r, W_b


def _d11(prob):
    return np.asarray(prob.system.D, dtype=float)[:prob.E1.shape[0], :prob.D1.shape[1]]


def _controller(Ac, Bc, Cc, ts, p):
    nu, ny = Cc.shape[0], Bc.shape[1]
    return control.ss(Ac, Bc, Cc, np.zeros((nu, ny)), ts,
                      inputs=[f"y_acc_tilde[{i}]" for i in range(p)]
                      + [f"r[{i}]" for i in range(p)],
                      outputs=[f"u[{i}]" for i in range(nu)], name="G_c")


def _assemble(prob, controller, gbp, W_r, W_b, hsel, rho, h2_bound, margins, status, solve_s,
              conditioning, settings, start) -> LMIDesign:
    """The design with its independent numpy check (raises SolverError when it fails)."""
    Ac, Bc, Cc = (np.asarray(M, dtype=float) for M in (controller.A, controller.B,
                                                        controller.C))
    pr = prob
    radius, h2v, hinf_val = _loop_check(pr.A, pr.D1, pr.B, pr.E1, pr.C, _d11(pr), pr.E2,
                                        pr.D2, pr.D, Ac, Bc, Cc, hsel, pr.ts)
    design = LMIDesign(controller=controller, problem=prob, G_bp=gbp, W_r=W_r, W_b=W_b,
                       h2_bound=h2_bound, h2=h2v, hinf_bound=None if hsel is None else hsel[2],
                       hinf=hinf_val, spectral_radius=radius, region_radius=rho,
                       lmi_margins=margins, status=status, solve_s=solve_s,
                       conditioning=conditioning, settings=settings,
                       elapsed_s=time.perf_counter() - start)
    _verify(design)
    return design


def synthesize(A, B1, B2, C1, C2, D11, D12, D21, D22, ts: float, *, rho: float | None = None,
               hinf=None, margin: float = 1e-3, solver: str = "CLARABEL", tol: float = 1e-9,
               basis=None, cost_scale: float | None = None) -> dict:
    """The LMI synthesis on a generic discrete plant; returns the controller and the LMI data.

    ``x⁺ = Ax + B1 w + B2 u``, ``z = C1 x + D11 w + D12 u``, ``y = C2 x + D21 w + D22 u``, a
    strictly proper controller ``x_c⁺ = A_c x_c + B_c y``, ``u = C_c x_c``.  `ts` sets the
    delta form (``A = I + ts F``); `basis` (n × n, invertible) is a state transformation
    applied first (default: exact power-of-two balancing), `cost_scale` the expected size of
    the H2 norm (z is divided by it so that γ is of order one).  `hinf` is ``(rows, cols,
    bound)`` of z and w.
    """
    return _synthesize_once(A, B1, B2, C1, C2, D11, D12, D21, D22, ts, rho, hinf, margin,
                            solver, tol, basis, cost_scale)


def _synthesize_once(A, B1, B2, C1, C2, D11, D12, D21, D22, ts, rho, hinf, margin, solver, tol,
                     basis, cost_scale) -> dict:
    import cvxpy as cp

    from .certificates import solve_problem

    A, B1, B2, C1, C2, D11, D12, D21, D22 = (np.asarray(M, dtype=float) for M in
                                             (A, B1, B2, C1, C2, D11, D12, D21, D22))
    n = A.shape[0]
    if basis is None:
        T = np.diag(balancing_scales_of(A))
    else:
        T = np.asarray(basis, dtype=float)
    Ti = np.linalg.inv(T)
    A, B1, B2 = Ti @ A @ T, Ti @ B1, Ti @ B2
    C1, C2 = C1 @ T, C2 @ T
    h = float(ts)
    F = (A - np.eye(n)) / h
    B2d = B2 / h
    nu, ny, nz, nw = B2.shape[1], C2.shape[0], C1.shape[0], B1.shape[1]
    if cost_scale is None:
        cost_scale = _cost_scale(A, B1, B2, C1, C2, D11, D12, D21, D22)
    zscale = 1.0 / cost_scale
    C1s, D12s, D11s = C1 * zscale, D12 * zscale, D11 * zscale

    X = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((n, n), symmetric=True)
    Ad = cp.Variable((n, n))
    Bd = cp.Variable((n, ny))
    Ch = cp.Variable((nu, n))
    Z = cp.Variable((nw, nw), symmetric=True)
    gamma = cp.Variable()
    I = np.eye(n)
    P = cp.bmat([[X, I], [I, Y]])
    # 𝐅 = (𝐀 − 𝐏)/t_s, the delta-form image of X_cl A_cl under the congruence by Π.
    Fb = cp.bmat([[F @ X + B2d @ Ch, F], [Ad, Y @ F + Bd @ C2]])
    Bb = cp.vstack([B1, Y @ B1 + h * Bd @ D21])
    Cb = cp.hstack([C1s @ X + D12s @ Ch, C1s])
    sq = np.sqrt(h)
    # H2, observability form [[P, (PA)ᵀ, Cᵀ], [PA, P, 0], [C, 0, I]] ≻ 0 and
    # [[Z, (PB)ᵀ], [PB, P]] ≻ 0, after [a; b] ↦ [a − b; b] on the first two blocks and 1/√h
    # on the second.
    L1 = cp.bmat([[P, sq * Fb.T, Cb.T],
                  [sq * Fb, -(Fb + Fb.T), -Cb.T / sq],
                  [Cb, -Cb / sq, np.eye(nz)]])
    L2 = cp.bmat([[Z, Bb.T], [Bb, P]])
    lmis = {"h2_lyapunov": L1, "h2_input": L2}
    cons = [_sym(L1) >> 0, _sym(L2) >> 0,
            cp.trace(Z) + float(np.sum(D11s ** 2)) <= gamma]
    if margin > 0:
        # [[(1 − μ)X, I], [I, Y]] ⪰ 0, i.e. X − Y⁻¹ ⪰ μX: keeps I − YX = −Y(X − Y⁻¹) away from
        # singular relative to X, so that C_c B_c = Ĉ (I − YX)⁻¹ B̂ stays bounded.
        cons.append(_sym(cp.bmat([[(1 - margin) * X, I], [I, Y]])) >> 0)
    if rho is not None:
        beta = (1 - rho) / h
        Rg = cp.bmat([[rho * P, sq * (beta * P + Fb).T],
                      [sq * (beta * P + Fb), -(2 * beta * P + Fb + Fb.T)]])
        lmis["region"] = Rg
        cons.append(_sym(Rg) >> 0)
    if hinf is not None:
        rows, cols, bound = hinf
        # Bounded real lemma [[P, PA, PB, 0], [(PA)ᵀ, P, 0, Cᵀ], [(PB)ᵀ, 0, γI, Dᵀ],
        # [0, C, D, γI]] ≻ 0 with the P of the H2 LMIs (γ = bound in the units of z/cost_scale),
        # after the congruence diag(I, I, γ^-½ I, γ^-½ I): B and C divided by √γ, D by γ, so
        # that the last two blocks are identities.  The congruence keeps P, which the H2 LMIs
        # share; dividing C and D alone by γ (‖T/γ‖∞ < 1) asks the same P to be the storage
        # of T/γ, P/γ in the γ-form, and a loose bound then conflicts with the H2 cost.
        ginf = bound * zscale
        Bs, Cs = Bb[:, cols] / np.sqrt(ginf), Cb[rows, :] / np.sqrt(ginf)
        nr, nc = len(rows), len(cols)
        Ds = D11s[np.ix_(rows, cols)] / ginf
        # same congruence on the first two blocks as the H2 LMI
        Hm = cp.bmat([
            [P, sq * Fb, Bs, np.zeros((2 * n, nr))],
            [sq * Fb.T, -(Fb + Fb.T), -Bs / sq, Cs.T / sq],
            [Bs.T, -Bs.T / sq, np.eye(nc), Ds.T],
            [np.zeros((nr, 2 * n)), Cs / sq, Ds, np.eye(nr)]])
        lmis["hinf"] = Hm
        cons.append(_sym(Hm) >> 0)
    problem = cp.Problem(cp.Minimize(gamma), cons)
    opts = (dict(tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol, max_iter=500)
            if solver == "CLARABEL" else {})
    status, solve_s = solve_problem(problem, solver, **opts)
    if X.value is None or status not in ("optimal", "optimal_inaccurate"):
        raise SolverError(solver, status, f"the LMIs returned no solution (solver status "
                          f"{status!r}); the objectives may be infeasible together (tau_max, "
                          f"H∞ bound).")
    Xv, Yv = _sym(X.value), _sym(Y.value)
    margins = {}
    for key, M in lmis.items():
        Mv = _sym(np.asarray(M.value))
        margins[key] = float(np.linalg.eigvalsh(Mv)[0] / max(np.linalg.norm(Mv, 2), 1e-300))
    # --- controller, delta form: M Nᵀ = I − XY split evenly by its SVD ----------------------
    U, S, Vt = np.linalg.svd(np.eye(n) - Xv @ Yv)
    Minv_T = U / np.sqrt(S)  # (Mᵀ)⁻¹ with M = U S^½
    Ninv = Vt / np.sqrt(S)[:, None]  # N⁻¹ with N = V S^½
    Cc = Ch.value @ Minv_T
    Bcd = Ninv @ Bd.value
    Acd = Ninv @ (Ad.value - Yv @ F @ Xv - Bd.value @ C2 @ Xv - Yv @ B2d @ Ch.value) @ Minv_T
    candidates = {"exact": (Acd, Bcd, Cc)}
    # The observer-based controller of the same LMI variables: state feedback Ĉ X⁻¹ and
    # predictor gain −Y⁻¹B̂ (the H2 optimum of the unconstrained problem, where the LMI
    # separates into the two Riccati problems).  It needs no inverse of I − XY, whose
    # condition number reaches 1e12 when the optimal loop has a mode within 1e-8 of |z| = 1;
    # it is kept only when it passes the same numpy check and reaches a lower H2 norm.
    Chv, Bdv = np.asarray(Ch.value), np.asarray(Bd.value)
    Kf = np.linalg.solve(Xv, Chv.T).T
    Gd = -np.linalg.solve(Yv, Bdv)
    candidates["observer"] = (F + B2d @ Kf - Gd @ C2, Gd, Kf)
    checks = {}
    for key, (Acd_k, Bcd_k, Cc_k) in candidates.items():
        Acd_k = Acd_k - Bcd_k @ D22 @ Cc_k  # designed for y − D22 u
        candidates[key] = (Acd_k, Bcd_k, Cc_k)
        checks[key] = _loop_check(A, B1, B2, C1, C2, D11, D12, D21, D22, np.eye(n) + h * Acd_k,
                                  h * Bcd_k, Cc_k, hinf, h)
    bound = float(np.sqrt(max(float(gamma.value), 0.0)) / zscale)  # type: ignore[arg-type]
    passing = [k for k, (r, h2v, hv) in checks.items()
               if r < 1 and (rho is None or r <= rho) and h2v <= bound * (1 + 1e-6)
               and (hinf is None or (hv is not None and hv <= hinf[2] * (1 + 1e-6)))]
    choice = min(passing, key=lambda k: checks[k][1]) if passing else "exact"
    Acd, Bcd, Cc = candidates[choice]
    return {"A_c": np.eye(n) + h * Acd, "B_c": h * Bcd, "C_c": Cc, "A_delta": Acd,
            "B_delta": Bcd, "X": Xv, "Y": Yv, "basis": T, "cost_scale": cost_scale,
            "reconstruction": choice,
            "h2_bound": bound,
            "margins": margins,
            "status": status, "solve_s": solve_s,
            "conditioning": {"cond_X": float(np.linalg.cond(Xv)),
                             "cond_Y": float(np.linalg.cond(Yv)),
                             "cond_I_minus_XY": float(S[0] / S[-1]), "z_scale": zscale,
                             "reconstructions": {k: {"spectral_radius": r, "h2": h2v}
                                                 for k, (r, h2v, _) in checks.items()}}}


def _loop_check(A, B1, B2, C1, C2, D11, D12, D21, D22, Ac, Bc, Cc, hinf, ts):
    """Spectral radius, H2 norm and H∞ norm (of the channel `hinf` = (rows, cols, bound), None
    without one) of the loop closed by a strictly proper controller, in numpy; the norms are
    inf and None for an unstable loop."""
    Acl = np.block([[A, B2 @ Cc], [Bc @ C2, Ac + Bc @ D22 @ Cc]])
    radius = float(max(abs(np.linalg.eigvals(Acl))))
    if not radius < 1:
        return radius, float("inf"), None
    Bcl = np.vstack([B1, Bc @ D21])
    Ccl = np.hstack([C1, D12 @ Cc])
    hinf_val = None
    if hinf is not None:
        rows, cols, _ = hinf
        hinf_val = hinf_norm(Acl, Bcl[:, cols], Ccl[rows], D11[np.ix_(rows, cols)], ts)
    return radius, h2_norm(Acl, Bcl, Ccl, D11), hinf_val


def balanced_basis(A, B, C) -> tuple[np.ndarray, np.ndarray]:
    """T with T⁻¹AT, T⁻¹B, CT balanced (square-root method), and the Hankel singular values.

    At fast sampling a balanced realization is close to ``I + t_s F`` with F of the order of the
    modes' rates, which is what the delta-form LMIs need; the companion forms of the filters
    (entries of 2 in ``A − I``) are not.
    """
    Wc = solve_stein(A, B @ B.T)
    Wo = solve_stein(A.T, C.T @ C)
    Lc, Lo = gramian_factor(Wc), gramian_factor(Wo)
    if Lc is None or Lo is None:
        raise AssumptionError("stabilizable", "the generalized plant should be stable, "
                              "controllable from [w; u] and observable from [z; y] (a Gramian "
                              "is not positive definite).")
    U, S, Vt = np.linalg.svd(Lo.T @ Lc)
    return Lc @ Vt.T / np.sqrt(S), S


def lqg_h2(A, B1, B2, C1, C2, D11, D12, D21, D22, *, extended: bool = True) -> float:
    """H2 norm of the LQG (predictor) loop: the optimum of the unconstrained synthesis."""
    from .riccati import solve_dare

    ctrl = solve_dare(A, B2, C1.T @ C1, D12.T @ D12, C1.T @ D12, name="control")
    est = solve_dare(A.T, C2.T, B1 @ B1.T, D21 @ D21.T, B1 @ D21.T, name="estimator")
    K, L = ctrl.K, -est.K.T
    Ac = A + B2 @ K - L @ (C2 + D22 @ K)
    Acl = np.block([[A, B2 @ K], [L @ C2, Ac + L @ D22 @ K]])
    return h2_norm(Acl, np.vstack([B1, L @ D21]), np.hstack([C1, D12 @ K]), D11,
                   extended=extended)


def _cost_scale(A, B1, B2, C1, C2, D11, D12, D21, D22) -> float:
    """The LQG optimum's H2 norm (a lower bound of every constrained design), else the open
    loop's: z is divided by it so that γ is of order one, which Clarabel needs."""
    # Only a scale, so the plain Stein solution: the LMI's answers move with a round-off change
    # of the scale (measured on the one-mass design of the tests: its H2 bound by 1.5e-4 when
    # the scale came from the extended refinement), and the designs should not move with it.
    try:
        val = lqg_h2(A, B1, B2, C1, C2, D11, D12, D21, D22, extended=False)
    except Exception:  # noqa: BLE001 - only a scale: any failure falls back to the open loop
        val = (h2_norm(A, B1, C1, D11, extended=False) if max(abs(np.linalg.eigvals(A))) < 1
               else 1.0)
    return float(val) if np.isfinite(val) and val > 0 else 1.0


#: Keys of the `hinf` argument of :func:`design_lmi`.
HINF_KEYS = ("bound", "outputs", "inputs")


def check_hinf(hinf) -> dict:
    """The `hinf` argument of :func:`design_lmi`, checked and normalized.

    Parameters
    ----------
    hinf : dict
        ``{"bound": γ∞}`` with γ∞ a finite number > 0, and optional ``"outputs"`` and
        ``"inputs"``, non-empty lists of labels of the standard problem's z and w (checked
        against the problem when it is built).

    Returns
    -------
    dict
        ``{"bound": float, "outputs": [...], "inputs": [...]}`` (the lists only if given).

    Raises
    ------
    InputError
        Naming the key that is wrong and what was expected.
    """
    if not isinstance(hinf, dict) or "bound" not in hinf or set(hinf) - set(HINF_KEYS):
        raise InputError("hinf should be a dict with a 'bound' and optional 'inputs' and "
                         "'outputs' (lists of labels of the standard problem's w and z, e.g. "
                         f"['w_d'] and ['z_pos']); got {hinf!r}.")
    out: dict = {"bound": as_positive_scalar(hinf["bound"], "hinf['bound']")}
    for key in ("outputs", "inputs"):
        names = hinf.get(key)
        if names is None:
            continue
        if not (isinstance(names, (list, tuple)) and names
                and all(isinstance(x, str) for x in names)):
            raise InputError(f"hinf['{key}'] should be a non-empty list of labels (e.g. "
                             f"['z_pos'] or ['w_d[0]']); got {names!r}.")
        out[key] = list(names)
    return out


def is_hinf_spec(hinf) -> bool:
    """Whether :func:`check_hinf` accepts `hinf` (the design file's schema)."""
    try:
        check_hinf(hinf)
    except InputError:
        return False
    return True


def _hinf_channel(prob: StandardProblem, hinf):
    if hinf is None:
        return None
    hinf = check_hinf(hinf)
    bound = hinf["bound"]
    nw, nz = prob.D1.shape[1], prob.E1.shape[0]
    w_labels = list(prob.system.input_labels[:nw])
    z_labels = list(prob.system.output_labels[:nz])

    def pick(names, labels, what):
        if names is None:
            return list(range(len(labels)))
        idx = []
        for name in names:
            matches = [k for k, lab in enumerate(labels) if lab == name
                       or lab.startswith(f"{name}[")]
            if not matches:
                raise InputError(f"hinf {what} {name!r} is not one of {labels}.")
            idx += matches
        return sorted(set(idx))

    return (pick(hinf.get("outputs"), z_labels, "output"),
            pick(hinf.get("inputs"), w_labels, "input"), bound)


def _verify(design: LMIDesign) -> None:
    """The independent numpy check: fail loudly rather than return a wrong design."""
    problems = []
    if not design.spectral_radius < 1:
        problems.append(f"the design loop is not stable (spectral radius "
                        f"{design.spectral_radius:.12f})")
    elif design.region_radius is not None and design.spectral_radius > design.region_radius:
        problems.append(f"a closed-loop eigenvalue lies outside the region (|λ| = "
                        f"{design.spectral_radius:.12f} > ρ = {design.region_radius:.12f})")
    if np.isfinite(design.h2) and design.h2 > design.h2_bound * (1 + 1e-6):
        problems.append(f"the recomputed H2 norm {design.h2:.10g} exceeds the bound "
                        f"{design.h2_bound:.10g}")
    if (design.hinf is not None and design.hinf_bound is not None
            and design.hinf > design.hinf_bound * (1 + 1e-6)):
        problems.append(f"the H∞ norm {design.hinf:.6g} exceeds the bound "
                        f"{design.hinf_bound:.6g}")
    if problems:
        raise SolverError(design.settings["solver"], design.status,
                          "the LMI design fails the independent check: " + "; ".join(problems)
                          + f" (solver status {design.status!r}, conditioning "
                          f"{design.conditioning}).")
