"""LQG synthesis of the position-tracking controller, (2.14)–(2.18) and (4.1).

The controller is the strictly proper one-step predictor (NOTES §2 item 7):

.. math::

    x_c(k+1) = 𝒜 x_c + ℬ u + L (y − 𝒞 x_c − 𝒟 u),\\qquad u = K x_c,

with K from the control Riccati equation (Q = ℰ₁ᵀℰ₁, R = ℰ₂ᵀℰ₂, S = ℰ₁ᵀℰ₂) and
``L = (𝒜 Y 𝒞ᵀ + N)(𝒞 Y 𝒞ᵀ + W)⁻¹`` from the estimator Riccati equation (V = 𝒟₁𝒟₁ᵀ,
W = 𝒟₂𝒟₂ᵀ, N = 𝒟₁𝒟₂ᵀ), solved by duality through :func:`~workbench.riccati.solve_dare`.
So ``A_c = 𝒜 + ℬK − L(𝒞 + 𝒟K)``, ``B_c = L``, ``C_c = K`` (4.1), and the controller's inputs
are ``[ỹ_acc; r]`` (2.9).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from types import SimpleNamespace

import control
import numpy as np

from ._results import Result
from .compliance import ComplianceModel
from .compliance_check import DEFAULT_COMPLIANCE_TOL, check_compliance
from .errors import AssumptionError, InputError
from .filters import (
    dc_gain,
    default_bias_filter,
    paper_backward_path_filter,
    paper_reference_filter,
)
from .identification import InertanceModel
from .plant import Plant
from .riccati import RiccatiSolution, solve_dare
from .standard_problem import DEFAULT_E_U, DEFAULT_EPS, StandardProblem, standard_problem

__all__ = ["ControllerDesign", "LQGDesign", "design_lqg", "model_matrices", "DEFAULT_E_U",
           "DEFAULT_EPS"]


class ControllerDesign:
    """What every position-controller design offers (:class:`LQGDesign`,
    :class:`~workbench.lmi_synthesis.LMIDesign`): a strictly proper ``controller`` with inputs
    ``[ỹ_acc; r]``, its ``G_bp`` and the ``problem`` it was designed on, and their matrices."""

    controller: control.StateSpace
    G_bp: control.StateSpace
    problem: StandardProblem

    @property
    def A_c(self) -> np.ndarray:
        return np.asarray(self.controller.A)

    @property
    def B_c(self) -> np.ndarray:
        return np.asarray(self.controller.B)

    @property
    def C_c(self) -> np.ndarray:
        return np.asarray(self.controller.C)

    @property
    def B_cy(self) -> np.ndarray:
        """Columns of B_c fed by ỹ_acc."""
        return self.B_c[:, : self.G_bp.noutputs]

    @property
    def B_cr(self) -> np.ndarray:
        """Columns of B_c fed by r."""
        return self.B_c[:, self.G_bp.noutputs:]

    def channel_hinf(self, outputs=None, inputs=None) -> float:
        """H∞ norm of a channel of the design loop (w → z of the standard problem).

        Parameters
        ----------
        outputs, inputs : list of str, optional
            Labels of z and w (``["z_pos"]``, ``["w_d[0]"]``), as in ``design_lmi(hinf=)``;
            default all.

        Returns
        -------
        float
            SLICOT AB13DD, never below a frequency grid (:func:`~workbench.hinf.hinf_norm`):
            a value to choose an H∞ bound from, not a certificate
            (:func:`~workbench.hinf.certify_hinf` is).
        """
        from .hinf import hinf_norm
        from .stability import _hinf_channel_of, design_closed_loop

        spec = {"bound": 1.0, **({} if outputs is None else {"outputs": outputs}),
                **({} if inputs is None else {"inputs": inputs})}
        ch = _hinf_channel_of(self, design_closed_loop(self), spec)
        return hinf_norm(ch.A, ch.B, ch.C, ch.D, self.problem.ts)


@dataclass(frozen=True, repr=False, eq=False)
class LQGDesign(Result, ControllerDesign):
    """An LQG position-tracking controller and everything it was built from.

    Attributes
    ----------
    K : (m, n_c) ndarray
        State-feedback gain, ``u = K x_c``.
    L : (n_c, 2p) ndarray
        Predictor gain.
    P, Y : ndarray
        Control and estimator Riccati solutions.
    controller : control.StateSpace
        G_c (4.1) with inputs ``[ỹ_acc; r]`` and output u.
    control_riccati, estimator_riccati : RiccatiSolution
        Each with its relative residual and closed-loop spectral radius
        (``ρ(𝒜 + ℬK)`` and ``ρ(𝒜 − L𝒞)``).
    problem : StandardProblem
        The augmented plant the design solved.
    G_bp : control.StateSpace
        The backward-path filter the controller must be used with.
    W_r, W_b : control.StateSpace
        The command and bias models of the design.
    """

    K: np.ndarray
    L: np.ndarray
    P: np.ndarray
    Y: np.ndarray
    controller: control.StateSpace
    control_riccati: RiccatiSolution
    estimator_riccati: RiccatiSolution
    problem: StandardProblem
    G_bp: control.StateSpace
    settings: dict = field(default_factory=dict)
    elapsed_s: float = 0.0
    W_r: control.StateSpace | None = None
    W_b: control.StateSpace | None = None

    @property
    def stabilizing(self) -> bool:
        return self.control_riccati.stabilizing and self.estimator_riccati.stabilizing

    def _repr_html_(self) -> str:
        from .reporting import html_repr

        return html_repr(self)

    def __repr__(self) -> str:
        c, e = self.control_riccati, self.estimator_riccati
        return (f"LQGDesign(variant={self.problem.variant!r}, E_u={self.settings.get('E_u')}, "
                f"eps={self.settings.get('eps')}, n_c={self.A_c.shape[0]},\n"
                f"  control:   residual={c.relative_residual:.2e}, "
                f"rho(A+BK)={c.spectral_radius:.12f},\n"
                f"  estimator: residual={e.relative_residual:.2e}, "
                f"rho(A-LC)={e.spectral_radius:.12f}, stabilizing={self.stabilizing})")


def model_matrices(inertance, compliance=None) -> tuple:
    """``(A, B, C_acc, D_acc, C_pos, ts)`` from a plant or identified models.

    Parameters
    ----------
    inertance : Plant, InertanceModel or control.StateSpace
        Force → acceleration (a `control.StateSpace` must be discrete-time).
    compliance : ComplianceModel, control.StateSpace or (p, n) array_like, optional
        Force → position, or its output matrix; defaults to the plant's own when `inertance`
        is a :class:`Plant`.  Both must be in the same state basis (same A and B).

    Returns
    -------
    tuple
        ``(A, B, C_acc, D_acc, C_pos, ts)``.
    """
    if isinstance(inertance, (Plant, InertanceModel)):
        A, B, C_acc, D_acc, ts = (inertance.A, inertance.B, inertance.C_acc, inertance.D_acc,
                                  inertance.ts)
    elif isinstance(inertance, control.StateSpace) and inertance.isdtime(strict=True):
        A, B, C_acc, D_acc = (np.asarray(M, dtype=float) for M in
                              (inertance.A, inertance.B, inertance.C, inertance.D))
        ts = float(inertance.dt)
    else:
        raise InputError(f"inertance should be a Plant, an InertanceModel or a discrete-time "
                         f"control.StateSpace; got {type(inertance).__name__}.")
    if compliance is None:
        if not isinstance(inertance, Plant):
            raise InputError("compliance is required when the inertance is not a Plant "
                             "(use compliance_from_inertance).")
        C_pos = inertance.C_pos
    elif isinstance(compliance, (Plant, ComplianceModel, control.StateSpace)):
        Ac, Bc = (np.asarray(compliance.A, dtype=float), np.asarray(compliance.B, dtype=float))
        if Ac.shape != A.shape or Bc.shape != B.shape or not (
                np.allclose(Ac, A, rtol=0, atol=1e-12 * max(1.0, np.abs(A).max()))
                and np.allclose(Bc, B, rtol=0, atol=1e-12 * max(1.0, np.abs(B).max()))):
            raise InputError("the compliance should share the inertance's realization (same A "
                             "and B); build it with compliance_from_inertance.")
        C_pos = np.asarray(compliance.C if isinstance(compliance, control.StateSpace)
                           else compliance.C_pos, dtype=float)
    else:
        C_pos = np.asarray(compliance, dtype=float)
    return A, B, C_acc, D_acc, C_pos, float(ts)


def _uncontrollable_unstable(A, B, tol=1e-9):
    """Eigenvalues with |λ| >= 1 that fail the PBH rank test for (A, B)."""
    n = A.shape[0]
    bad = []
    for lam in np.linalg.eigvals(A):
        if abs(lam) >= 1.0:
            M = np.hstack([lam * np.eye(n) - A, B])
            sv = np.linalg.svd(M, compute_uv=False)
            if sv[-1] <= tol * max(1.0, sv[0]):
                bad.append(lam)
    return bad


def design_lqg(inertance, compliance=None, *, G_bp=None, W_r=None, W_b=None, E_u=DEFAULT_E_U,
               eps: float = DEFAULT_EPS, variant: str = "consistent", force_noise: float = 0.0,
               require_gbp_zero_dc: bool = True,
               compliance_tol: float | None = DEFAULT_COMPLIANCE_TOL) -> LQGDesign:
    """Design the LQG position-tracking controller of Sec. 2 and 4.

    Parameters
    ----------
    inertance, compliance
        The (identified or true) model, see :func:`model_matrices`.
    G_bp, W_r, W_b : control.StateSpace, keyword-only
        Backward-path filter, command model and bias model; default to (5.15), (5.14) and the
        NOTES §1 bias model :func:`~workbench.filters.default_bias_filter`.
    E_u : float or array_like, keyword-only
        Control weighting (2.11); default :data:`DEFAULT_E_U` = 1e-6, the value of the paper
        report (the command line's default too).
    eps : float, keyword-only
        ε of (2.18); default :data:`DEFAULT_EPS` = 1e-3.
    variant : {"consistent", "as-printed", "printed-eps"}, keyword-only
        See :mod:`workbench.standard_problem`.  Only ``"consistent"`` insists on a stabilizing
        estimator; the printed variants are returned as they come (``"printed-eps"`` has an
        estimator pole on the unit circle, shown by ``stabilizing=False`` rather than raised).
    force_noise : float, keyword-only
        Force-disturbance intensity σ_d (extension, default 0 = the paper), see
        :func:`~workbench.standard_problem.standard_problem`.
    require_gbp_zero_dc : bool, keyword-only
        Check G_bp(1) = 0 (Proposition 2.1).  Pass False only to build a baseline without bias
        rejection (e.g. ``G_bp = I``).
    compliance_tol : float or None, keyword-only
        Largest relative error of the compliance in the command band of `W_r` (against the
        double integral of the inertance, :func:`~workbench.compliance_check.check_compliance`)
        the design accepts; default 0.1.  ``None`` designs on any compliance (the check is
        still stored in ``settings["compliance_check"]``).  Not checked when the inertance is a
        :class:`Plant` and the compliance its own.

    Returns
    -------
    LQGDesign

    Raises
    ------
    AssumptionError
        Naming the failed standing assumption: ``"G_bp(1) = 0"``, ``"R > 0"``, ``"W > 0"``,
        ``"stabilizable"`` or ``"detectable"``.
    NumericalError
        If the consistent variant has no stabilizing Riccati solution.
    """
    start = time.perf_counter()
    A, B, C_acc, D_acc, C_pos, ts = model_matrices(inertance, compliance)
    p = C_acc.shape[0]
    G_bp = paper_backward_path_filter(p, ts) if G_bp is None else G_bp
    W_r = paper_reference_filter(p, ts) if W_r is None else W_r
    W_b = default_bias_filter(p, ts) if W_b is None else W_b
    prob = standard_problem(A, B, C_acc, D_acc, C_pos, ts, G_bp=G_bp, W_r=W_r, W_b=W_b, E_u=E_u,
                            eps=eps, variant=variant, force_noise=force_noise)
    gbp, g1 = check_gbp(G_bp, ts, require_gbp_zero_dc)
    _check_assumptions(prob)
    check = None
    if not (isinstance(inertance, Plant) and compliance is None):
        check = check_compliance(SimpleNamespace(A=A, B=B, C_acc=C_acc, D_acc=D_acc, ts=ts),
                                 C_pos, W_r=W_r,
                                 tol=DEFAULT_COMPLIANCE_TOL if compliance_tol is None
                                 else compliance_tol)
        if compliance_tol is not None and not check.trusted:
            raise AssumptionError(
                "compliance valid in the command band",
                f"the compliance cannot be trusted: {check.describe()} Re-identify (another "
                f"order, a record with low-frequency excitation), or pass compliance_tol=None "
                f"(workbench design --allow-untrusted-compliance) to design on it anyway.")
    ctrl = solve_dare(prob.A, prob.B, prob.Q, prob.R, prob.S, name="control")
    est = solve_dare(prob.A.T, prob.C.T, prob.V, prob.W, prob.N, name="estimator",
                     require_stabilizing=(variant == "consistent"))
    K = ctrl.K
    L = -est.K.T
    A_c = prob.A + prob.B @ K - L @ (prob.C + prob.D @ K)
    controller = control.ss(A_c, L, K, np.zeros((K.shape[0], L.shape[1])), ts,
                            inputs=[f"y_acc_tilde[{i}]" for i in range(p)]
                            + [f"r[{i}]" for i in range(p)],
                            outputs=[f"u[{i}]" for i in range(K.shape[0])], name="G_c")
    settings = dict(E_u=E_u if np.ndim(E_u) == 0 else np.asarray(E_u).tolist(), eps=eps,
                    variant=variant, force_noise=force_noise, n_c=int(A_c.shape[0]),
                    G_bp_dc_gain=float(np.linalg.norm(g1)),
                    compliance_check=None if check is None else {
                        **check.as_dict(), "enforced": compliance_tol is not None})
    return LQGDesign(K=K, L=L, P=ctrl.X, Y=est.X, controller=controller, control_riccati=ctrl,
                     estimator_riccati=est, problem=prob, G_bp=gbp, settings=settings,
                     elapsed_s=time.perf_counter() - start, W_r=W_r, W_b=W_b)


def check_gbp(G_bp, ts: float, require_zero_dc: bool = True) -> tuple:
    """G_bp as a `control.StateSpace` at `ts` and its DC gain, checked for G_bp(1) = 0.

    Raises
    ------
    AssumptionError
        ``"G_bp(1) = 0"`` when G_bp has a pole at z = 1, or (with `require_zero_dc`) a
        non-zero DC gain (Proposition 2.1 needs the zero).
    """
    gbp = control.ss(G_bp) if isinstance(G_bp, control.TransferFunction) else G_bp
    gbp = control.ss(gbp.A, gbp.B, gbp.C, gbp.D, ts)
    try:
        g1 = dc_gain(gbp)
    except AssumptionError:
        raise AssumptionError("G_bp(1) = 0", "G_bp has a pole at z = 1, so G_bp(1) is infinite; "
                              "bias rejection (Proposition 2.1) needs a zero there, "
                              "G_bp(1) = 0.") from None
    if require_zero_dc and np.linalg.norm(g1) > 1e-9 * max(1.0, float(np.linalg.norm(gbp.D))):
        raise AssumptionError("G_bp(1) = 0", f"G_bp(1) should be 0 for bias rejection "
                              f"(Proposition 2.1); ‖G_bp(1)‖ = {np.linalg.norm(g1):.3g}.")
    return gbp, g1


def _check_assumptions(prob: StandardProblem) -> None:
    if np.min(np.linalg.eigvalsh(prob.R)) <= 0:
        raise AssumptionError("R > 0", "R = E2ᵀE2 should be positive definite; E_u must have "
                              "full column rank.")
    w_min = np.min(np.linalg.eigvalsh(prob.W))
    if w_min <= 0:
        raise AssumptionError("W > 0", f"W = D2 D2ᵀ should be positive definite; its smallest "
                              f"eigenvalue is {w_min:.3g} (use eps > 0).")
    bad = _uncontrollable_unstable(prob.A, prob.B)
    if bad:
        raise AssumptionError("stabilizable", f"(𝒜, ℬ) should be stabilizable; the modes "
                              f"{np.round(bad, 6).tolist()} on or outside the unit circle are "
                              f"uncontrollable (are the plant, W_r, W_b and G_bp stable?).")
    bad = _uncontrollable_unstable(prob.A.T, prob.C.T)
    if bad:
        raise AssumptionError("detectable", f"(𝒜, 𝒞) should be detectable; the modes "
                              f"{np.round(bad, 6).tolist()} on or outside the unit circle are "
                              f"unobservable.")
