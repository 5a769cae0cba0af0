"""Multi-model synthesis: one controller made robustly stable over the vertices of a plant family.

With the plant uncertain (every mass and spring within ±x %), the linearizing change of
variables of :mod:`workbench.lmi_synthesis` is no longer linear: the plant matrices of each
vertex enter ``Â`` multiplied by the common Lyapunov variables.  No convex program is known to
give the best robust controller of that family.  What *is* convex is the extended stability LMI
of de Oliveira, Bernussou & Geromel (Systems & Control Letters 37, 1999),

.. math::

    \\begin{bmatrix} P_i & A_i(K) G \\\\ G^T A_i(K)^T & G + G^T − P_i \\end{bmatrix} ⪰ t I
    \\quad (i = 1 … N),

in ``(P_i, G)`` for a fixed controller K (the certificate of :mod:`workbench.robust`) and in
``(P_i, K)`` for a fixed slack G, as long as the vertex loops ``A_i(K)`` are affine in the free
part of K.  They are not affine in the whole controller: the accelerometers see the force
directly (D_acc = M⁻¹F), and the loop holds the product ``B_c,y D_acc C_c``.  So the synthesis
alternates three convex steps, each maximizing the common margin t (Peaucelle & Arzelier's
slack-variable iterations, here on an output-feedback loop):

1. analysis: G and P_i for the current controller;
2. G and C_c fixed: A_c, B_c,y and P_i;
3. G and B_c,y fixed: A_c, C_c and P_i.

Every step starts from a feasible point (the previous step's), so in exact arithmetic t never
decreases (the solver's inaccuracy can lose a little of it; ``history`` records every step's
value); t > 0 is a certificate for the matrix polytope of the vertex loops.  The design's nominal
H2 cost (on the generalized plant it was designed on) may rise by a budget that starts at 10 %
and doubles, up to ``h2_slack``, whenever an iteration stalls inside it: each new controller is
moved towards the old one (a convex combination, which keeps the step's t) until its H2 cost is
within the budget.  The command path ``B_c,r`` and G_bp are kept, so Proposition 2.1
(G_sens,v(1) = 0) holds by structure for every controller this returns.

What comes back is checked as everything else is: the final controller's vertex loops are
certified again by :func:`~workbench.robust.certify_robust_stability` (its own basis and its own
numpy check of the LMI), and its design loop's H2 norm and spectral radius are recomputed.  It is
a local method: when it stops without a certificate, a larger spread is not shown infeasible.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import control
import numpy as np

from ._results import Result
from ._validation import as_int, as_positive_scalar, require_design, require_plant
from .errors import InputError
from .robust import RobustStabilityCertificate, extended_lmi, whitening_basis
from .standard_problem import StandardProblem
from .synthesis import ControllerDesign

__all__ = ["RobustDesign", "design_multi_model"]


@dataclass(frozen=True, repr=False, eq=False)
class RobustDesign(Result, ControllerDesign):
    """A controller made robustly stable over a plant family by :func:`design_multi_model`.

    Attributes
    ----------
    controller : control.StateSpace
        G_c with inputs ``[ỹ_acc; r]`` (strictly proper), to be used with `G_bp`.
    problem : StandardProblem
        The generalized plant of the starting design (on which `h2` is measured).
    G_bp, W_r, W_b : control.StateSpace
        As in the starting design.
    certificate : RobustStabilityCertificate
        The independent certificate of the final controller's vertex loops.
    spread : float
    vary : list of str
    h2, h2_start : float
        The design-loop H2 norm of the returned and of the starting controller.
    spectral_radius : float
        Of the design loop.
    history : list of dict
        Per iteration: the margins t of the three steps, the H2 norm, the largest vertex
        spectral radius.
    start : ControllerDesign
        The design the iterations started from.
    """

    controller: control.StateSpace
    problem: StandardProblem
    G_bp: control.StateSpace
    W_r: control.StateSpace | None
    W_b: control.StateSpace | None
    certificate: RobustStabilityCertificate
    spread: float
    vary: list
    h2: float
    h2_start: float
    spectral_radius: float
    history: list
    start: object
    settings: dict = field(default_factory=dict)
    elapsed_s: float = 0.0

    @property
    def certified(self) -> bool:
        return bool(self.certificate.certified)

    def __repr__(self) -> str:
        return (f"RobustDesign(±{100 * self.spread:g} % on {', '.join(self.vary)}: "
                f"{self.certificate.verdict}; h2={self.h2:.6g} (start {self.h2_start:.6g}), "
                f"{len(self.history)} iterations, {self.elapsed_s:.0f} s)")


def _loop_blocks(A, B, C, D, Gbp, Ac, Bcy, Cc, bmat):
    """The plant closed by G_c(G_bp ·): ``[[A, B C_k], [B_k,y C, A_k + B_k,y D C_k]]``.

    Written with `bmat` (numpy's or cvxpy's), so that the same expression is the numpy loop
    and, with some of (A_c, B_c,y, C_c) cvxpy variables, the affine expression of a step.
    """
    Ab, Bb, Cb, Db = Gbp
    nb, nc = Ab.shape[0], Cc.shape[1]
    Ak = bmat([[Ab, np.zeros((nb, nc))], [Bcy @ Cb, Ac]])
    Bky = bmat([[Bb], [Bcy @ Db]])
    Ck = bmat([[np.zeros((Cc.shape[0], nb)), Cc]])
    return bmat([[A, B @ Ck], [Bky @ C, Ak + Bky @ D @ Ck]])


def _np_bmat(rows):
    return np.block(rows)


def _design_h2(problem, Ac, Bc, Cc) -> tuple[float, float]:
    """(spectral radius, H2 norm) of the design loop: generalized plant + controller."""
    from .lmi_synthesis import _d11, _loop_check

    pr = problem
    radius, h2, _ = _loop_check(pr.A, pr.D1, pr.B, pr.E1, pr.C, _d11(pr), pr.E2, pr.D2, pr.D,
                                Ac, Bc, Cc, None, pr.ts)
    return radius, h2


def _step(loops, S, Si, h, G, variables, solver, tol, extra=()):
    """:func:`~workbench.robust.extended_lmi` on `loops`; the values of `variables`, of G when
    it was free, and t (None when the solver returned nothing)."""
    lmi = extended_lmi(loops, S, Si, h, G, extra, solver=solver, tol=tol)
    if lmi["t"].value is None:
        return None, lmi["status"]
    vals: dict = {k: np.asarray(v.value) for k, v in variables.items()}
    if G is None:
        vals["G"] = np.asarray(lmi["G"].value)
    vals["t"] = float(lmi["t"].value)
    return vals, lmi["status"]


def design_multi_model(design, plant, spread: float, *, vary=None, iterations: int = 8,
                       h2_slack: float = 0.5, solver: str = "CLARABEL", tol: float = 1e-8,
                       verbose: bool = False) -> RobustDesign:
    """Make `design`'s controller robustly stable over ±`spread` of `plant`'s parameters.

    Parameters
    ----------
    design : LQGDesign or LMIDesign
        The starting controller (with its G_bp and generalized plant).
    plant : Plant
        The nominal physical plant (:func:`~workbench.plant.two_mass_plant`,
        :func:`~workbench.plant.chain_plant`, :func:`~workbench.plant.mechanical_plant`).
    spread : float
        Relative half-width of the parameter box, in (0, 1).
    vary : sequence of str, optional
        The parameters that vary (default: every mass and spring, as
        :func:`~workbench.stability.plant_polytope`).
    iterations : int
        At most this many rounds of the three steps.
    h2_slack : float
        The design-loop H2 norm may rise to ``(1 + h2_slack)`` times the starting design's.
        The budget starts at 10 % and doubles whenever an iteration makes no step within it.
    solver, tol
        cvxpy solver and its tolerances for the steps (the final certificate uses its own).
    verbose : bool
        Print each iteration's margins.

    Returns
    -------
    RobustDesign
        Check ``.certified``: the iterations may stop without a certificate.
    """
    import cvxpy as cp

    from .robust import certify_robust_stability
    from .stability import default_vary, plant_polytope

    start = time.perf_counter()
    require_design(design)
    require_plant(plant, "the nominal physical plant")
    if np.abs(np.asarray(design.controller.D, dtype=float)).max(initial=0.0) != 0.0:
        raise InputError("the controller should be strictly proper (D_c = 0), as (4.1).")
    spread = as_positive_scalar(spread, "spread")
    if not 0 < spread < 1:
        raise InputError(f"spread should be in (0, 1); got {spread}.")
    iterations = as_int(iterations, "iterations", minimum=1)
    h2_slack = as_positive_scalar(h2_slack, "h2_slack", allow_zero=True)
    vertices = plant_polytope(spread, plant=plant, vary=vary)
    mats = [(v.A, v.B, v.C_acc, v.D_acc) for v in vertices]
    nominal = (plant.A, plant.B, plant.C_acc, plant.D_acc)
    g = design.G_bp
    Gbp = tuple(np.asarray(M, dtype=float) for M in (g.A, g.B, g.C, g.D))
    p = g.noutputs
    Ac = np.asarray(design.controller.A, dtype=float)
    Bc = np.asarray(design.controller.B, dtype=float)
    Cc = np.asarray(design.controller.C, dtype=float)
    Bcy, Bcr = Bc[:, :p], Bc[:, p:]
    h = float(plant.ts)
    _, h2_0 = _design_h2(design.problem, Ac, Bc, Cc)
    # the H2 budget grows only when the iterations stall inside it: 10 %, then doubled, up to
    # h2_slack, so that the certificate is bought with as little H2 cost as this method finds
    budget = min(0.1, h2_slack)

    def loops_np(Ac_, Bcy_, Cc_):
        return [_loop_blocks(*m, Gbp, Ac_, Bcy_, Cc_, _np_bmat) for m in mats]

    def accept(old, new, budget):
        """The new (Ac, Bcy, Cc) moved towards the old until the H2 cost is within budget."""
        lam = 1.0
        for _ in range(6):
            cand = tuple(lam * b + (1 - lam) * a for a, b in zip(old, new, strict=True))
            r, h2v = _design_h2(design.problem, cand[0], np.hstack([cand[1], Bcr]), cand[2])
            if r < 1 and h2v <= h2_0 * (1 + budget):
                return cand, lam
            lam /= 2
        return old, 0.0

    history = []
    for it in range(iterations):
        A0 = _loop_blocks(*nominal, Gbp, Ac, Bcy, Cc, _np_bmat)
        S, Si = whitening_basis(A0)
        rec: dict = {"iteration": it}
        vals, status = _step(loops_np(Ac, Bcy, Cc), S, Si, h, None, {}, solver, tol)
        if vals is None:
            rec["status"] = status
            history.append(rec)
            break
        G = vals["G"]
        rec["t_analysis"] = vals["t"]
        if vals["t"] > 0:  # the current controller is certified: stop
            history.append(rec)
            break
        # step 2: A_c, B_c,y free; step 3: A_c, C_c free.  The variables are the changes in
        # delta form (A_c = A_c,old + t_s dA, B_c,y = B_c,y,old + t_s dB, C_c = C_c,old + dC),
        # which enter the delta-form blocks at order one, inside a trust region of the size of
        # the current delta-form matrices (the steps stay bounded and the solver well posed).
        # (floored: a controller that ignores the accelerometers has B_c,y ~ 1e-18)
        rA = max(float(np.linalg.norm((Ac - np.eye(Ac.shape[0])) / h)), 1e-12)
        rB = max(float(np.linalg.norm(Bcy / h)), 1e-12)
        rC = max(float(np.linalg.norm(Cc)), 1e-12)
        for free, tag in ((("A", "B"), "B"), (("A", "C"), "C")):
            dA = cp.Variable(Ac.shape)
            dB = cp.Variable(Bcy.shape) if "B" in free else np.zeros(Bcy.shape)
            dC = cp.Variable(Cc.shape) if "C" in free else np.zeros(Cc.shape)
            sizes = [cp.norm(dA, "fro") / rA]
            if "B" in free:
                sizes.append(cp.norm(dB, "fro") / rB)
            if "C" in free:
                sizes.append(cp.norm(dC, "fro") / rC)
            cons = [sz <= 1 for sz in sizes]
            exprs = [_loop_blocks(*m, Gbp, Ac + h * dA, Bcy + h * dB, Cc + dC, cp.bmat)
                     for m in mats]
            vals, status = _step(exprs, S, Si, h, G, {"dA": dA, **({"dB": dB} if "B" in free
                                                               else {"dC": dC})},
                                 solver, tol, cons)
            rec[f"status_{tag}"] = status
            if vals is None:
                continue
            new = (Ac + h * vals["dA"], Bcy + h * vals.get("dB", 0.0), Cc + vals.get("dC", 0.0))
            (Ac, Bcy, Cc), rec[f"lambda_{tag}"] = accept((Ac, Bcy, Cc), new, budget)
            rec[f"t_{tag}"] = vals["t"]
        rec["max_vertex_radius"] = max(float(max(abs(np.linalg.eigvals(M))))
                                       for M in loops_np(Ac, Bcy, Cc))
        rec["h2"] = _design_h2(design.problem, Ac, np.hstack([Bcy, Bcr]), Cc)[1]
        rec["h2_budget"] = budget
        if not (rec.get("lambda_B", 0.0) or rec.get("lambda_C", 0.0)):
            if budget >= h2_slack:
                history.append(rec)
                break  # stalled at the largest budget
            budget = min(2 * budget, h2_slack)
        history.append(rec)
        if verbose:
            print(rec, flush=True)
    Bc = np.hstack([Bcy, Bcr])
    radius, h2v = _design_h2(design.problem, Ac, Bc, Cc)
    cert = certify_robust_stability(loops_np(Ac, Bcy, Cc),
                                    nominal=_loop_blocks(*nominal, Gbp, Ac, Bcy, Cc, _np_bmat),
                                    ts=h)
    c = design.controller
    controller = control.ss(Ac, Bc, Cc, np.zeros((Cc.shape[0], Bc.shape[1])), c.dt,
                            inputs=c.input_labels, outputs=c.output_labels, name="G_c")
    return RobustDesign(controller=controller, problem=design.problem, G_bp=g,
                        W_r=getattr(design, "W_r", None), W_b=getattr(design, "W_b", None),
                        certificate=cert, spread=spread,
                        vary=default_vary(plant) if vary is None else list(vary),
                        h2=h2v, h2_start=h2_0, spectral_radius=radius, history=history,
                        start=design,
                        settings=dict(method="multi_model", spread=spread, iterations=iterations,
                                      h2_slack=h2_slack, solver=solver, tol=tol),
                        elapsed_s=time.perf_counter() - start)
