"""The other side of the bias–disturbance limit: what no linear controller can do.

:func:`~workbench.limits.bias_disturbance_frontier` finds controllers (an upper bound on the best
force rejection a settling time allows).  This module proves lower bounds: for a stable plant
with as many forces as accelerometers and an invertible ``D_acc``, **every** linear
time-invariant controller whose bias step response keeps position ``i`` within `within_m` at the
times of a grid from the settling time on has ``RMS_i(T_d) ≥ rms_lower`` under a white force.

Why it holds.  For any linear controller, ``T_v P_acc = T_d − P_pos`` (the identity of
:mod:`workbench.limits`), and P_acc is causally invertible when D_acc is, so the bias-to-position
row ``T_v,i = (T_d,i − P_pos,i) P_acc⁻¹``: the bias step response of position i is a linear
function of the impulse response ``e`` of the row ``T_d,i`` alone,
``x_i(t) = Σ_j (e − h)(j) K(t − j)``, with ``h`` the open loop's row and ``K`` the step response
of ``P_acc⁻¹ b``.  Forgetting everything else a controller must satisfy (one Q for both rows,
its stability, Q(1) = 0, the constraint between the grid's points and after the horizon) leaves
a minimum-norm problem, ``min ‖e‖² s.t. |x_i(t)| ≤ w on the grid``, whose Lagrange dual gives,
for *any* multipliers λ,

.. math::

    ‖T_{d,i}‖_2^2 \\ge ‖h‖^2 − ‖h − e_λ‖^2 − w ‖λ‖_1, \\qquad
    e_λ(j) = −\\tfrac12 \\sum_t λ_t K(t − j).

The multipliers come from a cone program (cvxpy, Clarabel) on third differences of the grid (in
which the Gram matrix of the problem is well conditioned); whatever they are, the right-hand
side is then evaluated in ball arithmetic (Arb) on the plant's exact float64 matrices, in
eigenvector bases where the recursions do not inflate the radii, so the bound is proved, not
estimated.  The open-loop RMS it is compared with is enclosed the same way (with a bound of the
tail after the horizon).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ._arb import acb_matrix
from ._results import Result
from ._validation import as_positive_scalar
from .errors import AssumptionError
from .limits import _h2_rows, _limit_arguments
from .plant import Plant
from .resources import check_memory

__all__ = ["BiasDisturbanceBound", "bias_disturbance_lower_bound"]

#: Working precision (bits) of the ball-arithmetic evaluation.
PRECISION_BITS = 128
#: Largest precision the backward pass may need (complex modes of P_acc⁻¹ rotating the balls).
MAX_BITS = 4096
#: Most steps of the forward pass between fresh powers of A (fewer for faster modes).
ANCHOR = 1000
#: The open loop's energy is summed until the bound of what is left is below this fraction.
TAIL = 1e-9
#: ... or for at most this many samples (the bound of the rest is then added as it is).
MAX_TAIL_STEPS = 5_000_000
#: Samples of the Gram matrix computed per pass (memory: grid points × this × 16 bytes).
CHUNK = 8192


@dataclass(frozen=True, repr=False, eq=False)
class BiasDisturbanceBound(Result):
    """Proved lower bounds of the force rejection each settling time allows
    (:func:`bias_disturbance_lower_bound`).

    Attributes
    ----------
    settle_s : list of float
        Time after the bias step from which the positions must stay within `within_m`.
    ratio_lower : list of list
        Per settling time and position: a proved lower bound of ``RMS_i(T_d) / RMS_i(P_pos)``
        for every linear controller whose bias step response keeps that position within the
        bound at the grid's times (0 where nothing could be proved).
    worse_lower : list of float
        Per settling time, ``max_i ratio_lower``: a lower bound of the worse position's ratio
        (what :func:`~workbench.limits.bias_disturbance_frontier` minimizes).
    rms_lower_m : list of list
        The bound on ``RMS_i(T_d)`` itself (σ = 1 per sample), m.
    open_loop_rms_m : list of float
        ``RMS_i(P_pos)``, upper ends of their enclosures.
    dual_value : list of list
        The dual's value in float64 (m²), which the ball evaluation proves to within its radius.
    radius : list of list
        Radius of the ball enclosure of the dual's value (m²).
    status : list of list
        Solver status of each dual program.
    solve_s : list of float
        Time per settling time (Gram matrix, program, ball evaluation).
    settings : dict
        Bias, bound, grid, horizon.
    """

    settle_s: list
    ratio_lower: list
    worse_lower: list
    rms_lower_m: list
    open_loop_rms_m: list
    dual_value: list
    radius: list
    status: list
    solve_s: list
    settings: dict = field(default_factory=dict)
    elapsed_s: float = 0.0

    def __repr__(self) -> str:
        pairs = ", ".join(f"{s:g} s: ≥ {r:.4g}" for s, r in zip(self.settle_s, self.worse_lower,
                                                               strict=True))
        return f"BiasDisturbanceBound(worse-position ratio by settling time: {pairs})"


def _inverse(plant: Plant, b):
    """``P_acc⁻¹`` driven by the constant b: (A, B b, C, D b) of ``u = D⁻¹ (y − C x)``."""
    D = np.asarray(plant.D_acc, dtype=float)
    cond = float(np.linalg.cond(D))
    if not cond <= 1e12:
        raise AssumptionError("D_acc invertible", "the bound writes the bias response through "
                              "P_acc⁻¹, causal only when D_acc is invertible (every force felt "
                              "at once by the accelerometers); " + (
                                  "it is singular." if not np.isfinite(cond) else
                                  f"its condition number is {cond:.3g}."))
    Di = np.linalg.inv(D)
    return plant.A - plant.B @ Di @ plant.C_acc, plant.B @ Di @ b, -Di @ plant.C_acc, Di @ b


def _kernel(Ai, Bb, Ci, Db, n):
    """K(l), l = 0 … n − 1: the step response of ``P_acc⁻¹ b`` (n, m)."""
    K = np.empty((n, Db.shape[0]))
    x = np.zeros(Ai.shape[0])
    for ell in range(n):
        K[ell] = Ci @ x + Db
        x = Ai @ x + Bb
    return K


def _drift(plant, Ai, Bb, Ci, Db, n):
    """The step response of ``P_pos P_acc⁻¹ b`` (the bias response of a controller that would
    reject the force perfectly), samples 0 … n − 1: (n, p)."""
    out = np.empty((n, plant.n_outputs))
    xa = np.zeros(Ai.shape[0])
    xp = np.zeros(plant.n_states)
    for ell in range(n):
        out[ell] = plant.C_pos @ xp
        ua = Ci @ xa + Db
        xa = Ai @ xa + Bb
        xp = plant.A @ xp + plant.B @ ua
    return out


def _difference_basis(M: int) -> np.ndarray:
    """λ = T μ: three unit columns, then third differences of consecutive grid points.  K is
    nearly quadratic, so the third differences of the functions ``K(t − ·)`` are localized
    (B-spline-like) and their Gram matrix is well conditioned where that of the points is not
    (condition 1e14 on the paper plant)."""
    T = np.zeros((M, M))
    for k in range(min(3, M)):
        T[k, k] = 1.0
    for k in range(3, M):
        T[k - 3:k + 1, k] = [-1.0, 3.0, -3.0, 1.0]
    return T


def _gram(K, S, T):
    """Gram matrix of the functions ``g_k(j) = Σ_r T[r, k] K(S_r − j)`` (j ≥ 0, every channel),
    accumulated over chunks of j; rows that vanish on a chunk (S_k below it) are skipped."""
    import scipy.sparse

    M = len(S)
    G = np.zeros((M, M))
    Tsp = scipy.sparse.csc_matrix(T)
    used = [Tsp.indices[Tsp.indptr[k]:Tsp.indptr[k + 1]] for k in range(M)]
    last = np.array([S[u.max()] for u in used])
    for j0 in range(0, int(S[-1]) + 1, CHUNK):
        j = np.arange(j0, min(int(S[-1]) + 1, j0 + CHUNK))
        rows = np.nonzero(last >= j0)[0]  # g_k vanishes beyond the last point it uses
        if not len(rows):
            break
        first = int(min(used[k].min() for k in rows))
        L = S[first:][:, None] - j[None, :]
        Kv = np.where((L >= 0)[..., None], K[np.clip(L, 0, None)], 0.0)
        g = Tsp[first:, rows].T @ Kv.reshape(len(L), -1)
        G[np.ix_(rows, rows)] += g @ g.T
    return G


def _solve_dual(G, T, c, w, scale, solver):
    """Multipliers λ = T μ maximizing ``−¼ μᵀ G μ − (Tᵀc)ᵀ μ − w ‖T μ‖₁`` (Jacobi-scaled)."""
    import cvxpy as cp

    from .certificates import solve_problem

    d = 1.0 / np.sqrt(np.maximum(np.diag(G), 1e-300))
    Gs = d[:, None] * G * d[None, :]
    ev, V = np.linalg.eigh((Gs + Gs.T) / 2)
    keep = ev > 1e-13 * ev[-1]
    L = V[:, keep] * np.sqrt(ev[keep])
    nu = cp.Variable(len(d))
    TD = T * d[None, :]
    obj = (-0.25 * cp.sum_squares(L.T @ nu) - (TD.T @ c) @ nu - w * cp.norm1(TD @ nu)) / scale
    prob = cp.Problem(cp.Maximize(obj))
    status, _ = solve_problem(prob, solver)
    if nu.value is None:
        return status, np.zeros(len(d))
    return status, TD @ np.asarray(nu.value)


def _ball_basis(A, A_ball=None):
    """``(V, V⁻¹ A V, V⁻¹)`` as complex balls, V the float eigenvectors of A: a basis where a
    recursion by A multiplies the radii by about its spectral radius (in the standard basis
    |A| can exceed 1 entrywise-summed although A is stable: the wrapping effect).  `A_ball`,
    when given, is the exact matrix (a ball) that the float `A` approximates."""
    _, V = np.linalg.eig(A)
    Vb = acb_matrix(V)
    Vi = Vb.inv()  # ZeroDivisionError when the balls cannot exclude a singular V (defective A)
    return Vb, Vi * (acb_matrix(A.astype(complex)) if A_ball is None else A_ball) * Vb, Vi


def _inverse_balls(plant: Plant, b):
    """``P_acc⁻¹`` driven by b as complex balls from the plant's exact float64 matrices
    (not from the rounded ones of :func:`_inverse`): (A_i, B_i b, C_i, D_i b)."""
    def ball(M):
        return acb_matrix(np.atleast_2d(np.asarray(M, dtype=float)).astype(complex))

    Di = ball(plant.D_acc).inv()
    B, C = ball(plant.B), ball(plant.C_acc)
    bb = ball(np.asarray(b, dtype=float).reshape(-1, 1))
    return ball(plant.A) - B * Di * C, B * (Di * bb), -(Di * C), Di * bb


def _abs_upper(M) -> np.ndarray:
    """Entrywise upper bounds of |M| for a ball matrix."""
    return np.array([float(abs(x).upper()) if x.is_finite() else np.inf
                     for x in M.entries()]).reshape(M.nrows(), M.ncols())


def _tail_bound(X, cu, beta) -> float:
    """Upper bound of ``Σ_{k ≥ 0} ‖h(j + k)‖²`` from the state X = X(j) (balls), with
    ``|h(j + k)| ≤ cu β^k max|X(j)|`` column by column."""
    xs = _abs_upper(X)
    tail = sum((cu * float(np.max(xs[:, a]))) ** 2 for a in range(xs.shape[1])) / (1 - beta ** 2)
    return tail * (1 + 1e-9)  # the float sums above, rounded up by far more than their round-off


def _ball_value(plant, i, lam, S, w, b, Ai, Db):
    """``‖h‖² − ‖h − e_λ‖² − w‖λ‖₁`` and ``‖h‖²`` (with the tail after the grid), as real
    balls, computed on the exact float64 matrices: (value, open_loop_sq)."""
    import flint

    n_last = int(S[-1])
    at = {int(s): float(v) for s, v in zip(S, lam, strict=True) if v != 0.0}
    # backward pass for e_λ: ψ(j) = φ(j+1) B b + A_i ψ(j+1), φ(j) = Σ_{S_r ≥ j} λ_r,
    # e(j) = −½ (φ(j) D b + C_i ψ(j)); ψ = V y in the eigenvector basis of A_i.  A complex
    # eigenvalue of angle θ rotates the (rectangular) complex balls, which grow by up to
    # 1 + |θ| a step: the precision is raised by the log2 of that growth over the pass.
    angle = float(np.max(np.abs(np.angle(np.linalg.eigvals(Ai)))))
    bits = PRECISION_BITS + int(np.ceil(1.5 * angle * (n_last + 1)))
    if bits > MAX_BITS:
        return flint.arb(0, float("inf")), flint.arb(0, float("inf"))
    flint.ctx.prec = bits
    Ai_b, Bb_b, Ci_b, Db_b = _inverse_balls(plant, b)
    try:
        Vb, Lt, Vi = _ball_basis(Ai, Ai_b)
    except ZeroDivisionError:
        return flint.arb(0, float("inf")), flint.arb(0, float("inf"))
    u = Vi * Bb_b
    CV = Ci_b * Vb
    Dbb = Db_b
    half = flint.acb(-0.5)
    y = acb_matrix(np.zeros((Ai.shape[0], 1), complex))
    phi = flint.acb(0)
    m = Db.shape[0]
    e_mid = np.empty((n_last + 1, m))
    e_rad = np.empty((n_last + 1, m))
    for j in range(n_last, -1, -1):
        y = Lt * y + u * phi
        if j in at:
            phi += at[j]
        e = (Dbb * phi + CV * y) * half
        for a in range(m):
            r = e[a, 0].real
            mid = float(r.mid())  # within 2⁻⁵³|mid| of the ball's midpoint
            e_mid[j, a] = mid
            e_rad[j, a] = float(r.rad()) * (1 + 2.0 ** -50) + 2.0 ** -52 * abs(mid)
    flint.ctx.prec = PRECISION_BITS
    if not np.all(np.isfinite(e_rad)):
        return flint.arb(0, float("inf")), flint.arb(0, float("inf"))
    # forward pass for h(j) = C_pos,i A^{j−1} B, in the eigenvector basis of A; every ANCHOR
    # steps the power is computed afresh (by squaring: a few products, so the rotation of
    # complex modes cannot inflate the radii over the whole pass)
    try:
        Ub, La, Ui = _ball_basis(plant.A)
    except ZeroDivisionError:
        return flint.arb(0, float("inf")), flint.arb(0, float("inf"))
    X1 = Ui * acb_matrix(plant.B.astype(complex))
    X = X1
    # a step rotates the balls by the modes' angles θ (growth up to 1 + θ): fresh powers every
    # 1/θ steps keep the growth between them below e
    theta = float(np.max(np.abs(np.angle(np.linalg.eigvals(plant.A)))))
    anchor = int(max(1, min(ANCHOR, np.floor(1.0 / max(theta, 1e-300)))))
    CU = acb_matrix(plant.C_pos[i:i + 1].astype(complex)) * Ub
    # after the grid e = 0, and ‖h‖² is summed on until the bound of what is left is below TAIL
    # of it: |h(j + k)| ≤ ‖C U‖₁ β^k max|X(j)|, β = max row sum of |V⁻¹AV|
    beta = float(np.max(np.sum(_abs_upper(La), axis=1))) * (1 + 1e-12)
    if beta >= 1:
        return flint.arb(0, float("inf")), flint.arb(0, float("inf"))
    cu = float(np.sum(_abs_upper(CU))) * (1 + 1e-12)
    gain = flint.arb(0)
    open_sq = flint.arb(0)
    # ‖h‖² − ‖h − e‖² = Σ_j (2 h·e − e·e); h(0) = 0 (strictly proper)
    for a in range(m):
        e0 = flint.arb(e_mid[0, a], e_rad[0, a])
        gain -= e0 * e0
    j = 1
    while True:
        if j > n_last and (j - n_last - 1) % ANCHOR == 0:
            tail = _tail_bound(X, cu, beta)
            if tail <= TAIL * float(open_sq.mid()) or j > MAX_TAIL_STEPS:
                break
        if j > 1 and (j - 1) % anchor == 0:
            X = (La ** (j - 1)) * X1
        h = CU * X
        for a in range(m):
            hr = h[0, a].real
            open_sq += hr * hr
            if j <= n_last:
                e = flint.arb(e_mid[j, a], e_rad[j, a])
                gain += (2 * hr - e) * e
        X = La * X
        j += 1
    open_sq += flint.arb(tail / 2, tail / 2)  # the tail lies in [0, tail]
    ell1 = sum(abs(flint.arb(v)) for v in at.values())
    return gain - w * ell1, open_sq


def bias_disturbance_lower_bound(plant: Plant, settle_s, *, bias, within_m: float = 1e-3,
                                 horizon_s: float = 300.0, grid_s: float = 0.25,
                                 solver: str = "CLARABEL") -> BiasDisturbanceBound:
    """Proved lower bounds of ``RMS_i(T_d)/RMS_i(P_pos)`` over all linear controllers, for each
    bias-step settling time.

    Parameters
    ----------
    plant : Plant
        A stable plant with as many forces as accelerometers and an invertible ``D_acc``.
    settle_s : sequence of float
        Settling times (s) after the bias step.
    bias : array_like, keyword-only
        The bias step (one value per accelerometer).
    within_m : float, keyword-only
        The bound on every position from the settling time on.
    horizon_s : float, keyword-only
        The constraint is used up to this time.
    grid_s : float, keyword-only
        Spacing (s) of the times the constraint is used at.  More times (a longer horizon, a
        grid holding these times and others) can only raise the relaxation's optimum, which
        the dual reaches to the solver's tolerance.
    solver : str, keyword-only
        cvxpy solver of the dual programs.

    Returns
    -------
    BiasDisturbanceBound

    Notes
    -----
    The bound holds for every linear time-invariant controller (any order, designed with any
    knowledge of the plant, with or without G_bp) for which the loop's force-to-position map is
    stable; it is a statement about these float64 matrices and sampling time, not about a family
    of plants.  It is a relaxation: the best controller may be worse than the bound.
    """
    start = time.perf_counter()
    settle, b, within_m, horizon_s = _limit_arguments(plant, settle_s, bias, within_m, horizon_s)
    p, ts = plant.n_outputs, plant.ts
    grid_s = as_positive_scalar(grid_s, "grid_s (s)")
    stride = max(1, int(round(grid_s / ts)))
    n = int(round(horizon_s / ts)) + 1
    n_grid = (n - int(round(min(settle) / ts))) // stride + 1
    check_memory(8.0 * (n_grid ** 2 * 4 + n_grid * CHUNK * 2 * 3 + n * 16),
                 lambda: f"the bias-disturbance lower bound with {n_grid} grid points",
                 "use a coarser grid_s or a shorter horizon_s")
    Ai, Bb, Ci, Db = _inverse(plant, b)
    K = _kernel(Ai, Bb, Ci, Db, n)
    drift = _drift(plant, Ai, Bb, Ci, Db, n)
    open_rms = _h2_rows(plant.A, plant.B, plant.C_pos)
    import flint

    out: dict[str, list] = {k: [] for k in ("ratio_lower", "worse_lower", "rms_lower_m",
                                            "dual_value", "radius", "status", "solve_s")}
    open_hi = [0.0] * p
    old = flint.ctx.prec
    flint.ctx.prec = PRECISION_BITS
    try:
        for s in settle:
            t0 = time.perf_counter()
            S = np.arange(int(round(s / ts)), n, stride)
            T = _difference_basis(len(S))
            G = _gram(K, S, T)
            row: dict[str, list] = {k: [] for k in ("ratio", "rms", "value", "radius", "status")}
            for i in range(p):
                # c = K h on the grid: the drift of the bias response when T_d,i = 0
                status, lam = _solve_dual(G, T, drift[S, i], within_m, open_rms[i] ** 2,
                                          solver)
                value, open_sq = _ball_value(plant, i, lam, S, within_m, b, Ai, Db)
                # rounded outwards: float() of a ball's end rounds to nearest
                lo = float(value.lower()) if value.is_finite() else -np.inf
                lo = lo * (1 - 2.0 ** -50) if lo > 0 else lo
                hi_open = (float(open_sq.upper()) * (1 + 2.0 ** -50) if open_sq.is_finite()
                           else np.inf)
                open_hi[i] = max(open_hi[i], float(np.sqrt(hi_open)))
                rms = float(np.sqrt(lo)) * (1 - 2.0 ** -50) if lo > 0 else 0.0
                row["ratio"].append(rms / float(np.sqrt(hi_open)) * (1 - 2.0 ** -50)
                                    if rms else 0.0)
                row["rms"].append(rms)
                row["value"].append(float(value.mid()) if value.is_finite() else float("nan"))
                row["radius"].append(float(value.rad()) if value.is_finite() else float("inf"))
                row["status"].append(status if value.is_finite() and open_sq.is_finite()
                                     else f"{status} (not proved: the ball evaluation did not "
                                          "close; the bound is 0)")
            out["ratio_lower"].append(row["ratio"])
            out["worse_lower"].append(max(row["ratio"]))
            out["rms_lower_m"].append(row["rms"])
            out["dual_value"].append(row["value"])
            out["radius"].append(row["radius"])
            out["status"].append(row["status"])
            out["solve_s"].append(time.perf_counter() - t0)
    finally:
        flint.ctx.prec = old
    settings = dict(bias=b.tolist(), within_m=within_m, horizon_s=horizon_s,
                    grid_s=stride * ts, solver=solver, precision_bits=PRECISION_BITS)
    return BiasDisturbanceBound(settle_s=settle, open_loop_rms_m=open_hi, settings=settings,
                                elapsed_s=time.perf_counter() - start, **out)
