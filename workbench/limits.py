"""How far a linear controller can go with biased accelerometers: the bias–disturbance limit.

For the loop of Fig. 2 with any linear controller ``u = F y_acc + C_r r`` (F = C_y G_bp), the
force-disturbance-to-position map ``T_d`` and the bias-to-position map ``T_v`` are tied by

.. math::

    T_v \\, P_{acc} = T_d - P_{pos},

whatever F is (:func:`bias_disturbance_identity`): the accelerometers cannot tell a bias from the
acceleration ``P_acc d`` of a force, so wherever a controller rejects a force (``T_d ≪ P_pos``)
it passes the bias as ``−P_pos P_acc⁻¹ ≈ −1/s²``, a double integral.  Rejecting a force down to
a low frequency therefore makes a bias step look like a drift that lasts as long.

:func:`bias_disturbance_frontier` measures that trade-off over every stabilizing linear
controller of a stable plant (Youla: ``Q = F (I − P_acc F)⁻¹`` stable, ``T_d = P_pos (I + Q
P_acc)``, ``T_v = P_pos Q``, both affine in Q; G_bp(1) = 0 is ``Q(1) = 0``).  Q is expanded on
discrete Laguerre functions of several time constants, and the best position RMS under a white
force is a second-order cone program (cvxpy, Clarabel) subject to the bias step response staying
within a bound after a settling time.  The basis makes every answer *achievable* (an upper bound
of the infimum over all controllers, reached by the Q returned, which is checked by state-space
H2 norms and a simulated step); richer bases that do not lower it show how close it is.  The
other side, proved lower bounds of the same ratio, is :mod:`workbench.limit_bound`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ._results import Result
from ._validation import require_plant
from .errors import AssumptionError, InputError, SolverError
from .plant import Plant

__all__ = ["BiasDisturbanceLimit", "bias_disturbance_frontier", "bias_disturbance_identity",
           "identity_residual", "laguerre_basis"]

#: The step response may exceed the bound by this fraction at the 5 ms samples of the check;
#: beyond it the 0.25 s grid's bound is lowered by the overshoot and the program solved again
#: (at most MAX_EXCHANGE more rounds).
EXCHANGE_TOL = 1e-3
MAX_EXCHANGE = 6

#: A round the solver fails on is tried again at a level halfway from the last one solved, at
#: most this many times (Clarabel 0.11 stopped without a solution on a lowered level where a
#: level between that one and the last one solved was solved).
MAX_RETRIES = 3
#: Singular directions of the program's stacked rows below this fraction of the largest are
#: dropped (they move nothing the program sees).
BASIS_RCOND = 1e-8
#: Largest relative difference between the program's ratio (frequency grid) and the checked one
#: (Stein equation) before the status flags the answer.
AGREEMENT = 1e-2
#: Time constants (s) of the Laguerre sets of Q, and the functions per set.
DEFAULT_TIME_CONSTANTS = (0.02, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0)
DEFAULT_FUNCTIONS = 6


def _check_plant(plant) -> None:
    require_plant(plant)
    if plant.n_inputs != plant.n_outputs:
        raise InputError(f"the limit needs as many forces as accelerometers (P_acc square); the "
                         f"plant has {plant.n_inputs} and {plant.n_outputs}.")
    rho = float(max(abs(np.linalg.eigvals(plant.A))))
    if not rho < 1:
        raise AssumptionError("stable plant", f"the Youla parametrization used here needs a "
                              f"stable plant; its spectral radius is {rho:.12g}.")


def _limit_arguments(plant, settle_s, bias, within_m, horizon_s):
    """The arguments both sides of the limit (the frontier and its proved bound) share,
    checked: (settling times, bias vector, within_m, horizon_s)."""
    from ._validation import as_positive_scalar, as_real_array

    _check_plant(plant)
    p = plant.n_outputs
    within_m = as_positive_scalar(within_m, "within_m (m)")
    horizon_s = as_positive_scalar(horizon_s, "horizon_s (s)")
    b = as_real_array(bias, "bias", "one number per accelerometer").reshape(-1)
    if b.shape != (p,) or not np.all(np.isfinite(b)):
        raise InputError(f"bias should hold {p} finite values; got {np.asarray(bias).shape}.")
    settle = [float(s) for s in np.atleast_1d(as_real_array(settle_s, "settle_s",
                                                            "settling times (s)"))]
    if not settle or not all(0 < s < horizon_s for s in settle):
        raise InputError(f"settle_s should lie in (0, horizon_s = {horizon_s:g}); got {settle}.")
    return settle, b, within_m, horizon_s


def _freq(A, B, C, D, z):
    """C (zI − A)⁻¹ B + D at every point of z: (len(z), rows, cols), by one solve per point
    (no eigenvector basis: the Laguerre banks are defective)."""
    n = A.shape[0]
    X = np.linalg.solve(z[:, None, None] * np.eye(n)[None] - A[None], np.broadcast_to(
        B.astype(complex), (len(z), *B.shape)))
    return np.einsum("ij,fjk->fik", C, X) + D


def _laguerre_freq(ts, time_constants, n_functions, z):
    """The Laguerre functions of :func:`laguerre_basis` at every point of z, in closed form:
    (len(z), n)."""
    cols = []
    for tau in time_constants:
        a = float(np.exp(-ts / float(tau)))
        first = np.sqrt(1 - a * a) / (z - a)
        allpass = (1 - a * z) / (z - a)
        cols += [first * allpass ** k for k in range(int(n_functions))]
    return np.stack(cols, axis=1)


def bias_disturbance_identity(plant: Plant, design, freqs_hz) -> float:
    """Largest ``‖T_v P_acc − (T_d − P_pos)‖ / ‖P_pos‖`` over `freqs_hz` for a closed loop.

    ``T_d`` (force to position) and ``T_v`` (bias to position) are read from
    :func:`~workbench.closed_loop.close_loop`; the identity holds for every linear controller,
    so the value is round-off (a check of the loop algebra, and the reason of the trade-off).

    Parameters
    ----------
    plant : Plant
        The true plant (as many forces as accelerometers).
    design : LQGDesign or LMIDesign
        Any design :func:`~workbench.closed_loop.close_loop` accepts.
    freqs_hz : array_like
        Frequencies (Hz) at which the identity is evaluated.

    Returns
    -------
    float
        The largest relative residual.
    """
    from .closed_loop import close_loop

    _check_plant(plant)
    return identity_residual(close_loop(plant, design), plant, freqs_hz)


def identity_residual(loop, plant: Plant, freqs_hz) -> float:
    """``max ‖T_v P_acc − (T_d − P_pos)‖ / ‖P_pos‖`` of a :class:`ClosedLoop` over `freqs_hz`,
    with P_acc and P_pos taken from `plant` (round-off when `plant` is the loop's own)."""
    S = loop.system
    p, m = plant.n_outputs, plant.n_inputs
    A, B, C = (np.asarray(M, dtype=float) for M in (S.A, S.B, S.C))
    D = np.asarray(S.D, dtype=float)
    z = np.exp(2j * np.pi * np.asarray(freqs_hz, dtype=float) * plant.ts)
    # inputs [r; v; d], outputs [z_pos; y_pos; ...]
    rows = slice(p, 2 * p)
    Tv = _freq(A, B[:, p:2 * p], C[rows], D[rows, p:2 * p], z)
    Td = _freq(A, B[:, 2 * p:2 * p + m], C[rows], D[rows, 2 * p:2 * p + m], z)
    Pacc = _freq(plant.A, plant.B, plant.C_acc, plant.D_acc, z)
    Ppos = _freq(plant.A, plant.B, plant.C_pos, np.zeros((p, m)), z)
    err = np.linalg.norm(Tv @ Pacc - (Td - Ppos), axis=(1, 2))
    return float(np.max(err / np.linalg.norm(Ppos, axis=(1, 2))))


def laguerre_basis(ts: float, time_constants, n_functions: int):
    """Discrete Laguerre functions ``φ_k`` of each time constant, as one state-space system.

    ``φ_0(z) = √(1 − a²)/(z − a)``, ``φ_{k+1} = φ_k (1 − a z)/(z − a)``, a = exp(−t_s/τ): a
    strictly proper SISO system with one output per function (orthonormal within a set).

    Returns
    -------
    (A, B, C) : ndarray
        ``x⁺ = A x + B s``, ``φ(s) = C x``; ``len(time_constants) * n_functions`` outputs.
    """
    blocks = []
    for tau in time_constants:
        a = float(np.exp(-ts / float(tau)))
        g = np.sqrt(1 - a * a)
        n = int(n_functions)
        # state x_k = φ_k s (strictly proper).  With φ_k = AP φ_{k−1}, AP = (1 − a z)/(z − a)
        # = −a + (1 − a²)/(z − a): x_k⁺ = a x_k + x_{k−1} − a x_{k−1}⁺.
        A = np.zeros((n, n))
        B = np.zeros((n, 1))
        A[0, 0], B[0, 0] = a, g
        for k in range(1, n):
            A[k] = -a * A[k - 1]
            A[k, k] += a
            A[k, k - 1] += 1.0
            B[k, 0] = -a * B[k - 1, 0]
        blocks.append((A, B))
    n_all = sum(b[0].shape[0] for b in blocks)
    A = np.zeros((n_all, n_all))
    B = np.zeros((n_all, 1))
    i = 0
    for Ak, Bk in blocks:
        k = Ak.shape[0]
        A[i:i + k, i:i + k], B[i:i + k] = Ak, Bk
        i += k
    return A, B, np.eye(n_all)


@dataclass(frozen=True, repr=False, eq=False)
class BiasDisturbanceLimit(Result):
    """The best force rejection found for each settling time (:func:`bias_disturbance_frontier`).

    Attributes
    ----------
    settle_s : list of float
        Time after the bias step from which the positions must stay within `within_m`.
    ratio : list of float
        The best ``max_i RMS_i(T_d) / RMS_i(P_pos)`` reached (position RMS under a white force,
        relative to the open loop), per settling time; nan where the program failed.
    rms_m : list of list
        Position RMS under the white force (σ = 1 per sample), per output, state-space check.
    program_ratio : list of float
        The same ratio as the cone program computed it (frequency grid); `ratio` is its
        state-space check.
    step_after_m : list of float
        Largest ``|x_b(t)|`` for t ≥ settle_s, simulated (state space) to `horizon_s`.
    open_loop_rms_m : list of float
        RMS of ``P_pos`` under the same force.
    status, solve_s : list
        Solver status and total solve time per settling time.
    rounds : list of int
        Programs solved per settling time (the grid's bound lowered by the overshoot between
        its points, until the 5 ms simulation keeps the bound).
    step_traces : list
        The bias step response of each answer, every 0.1 s from the step (positions, m).
    coefficients : list
        Q_k of each answer (``nb × m × p``, the order of :func:`laguerre_basis`).
    settings : dict
        Bias, bound, basis, frequency grid.
    """

    settle_s: list
    ratio: list
    program_ratio: list
    rms_m: list
    step_after_m: list
    open_loop_rms_m: list
    status: list
    solve_s: list
    rounds: list
    step_traces: list
    coefficients: list
    settings: dict = field(default_factory=dict)
    elapsed_s: float = 0.0

    def disturbance_response(self, k: int, freqs_hz, plant: Plant) -> np.ndarray:
        """``T_d = P_pos (I + Q P_acc)`` of answer `k` at `freqs_hz`: (len, p, m)."""
        if not self.coefficients[k]:
            raise InputError(f"settling time {self.settle_s[k]:g} s has no answer "
                             f"({self.status[k]}).")
        z = np.exp(2j * np.pi * np.asarray(freqs_hz, dtype=float) * plant.ts)
        st = self.settings
        phi = _laguerre_freq(plant.ts, st["time_constants"], st["n_functions"], z)
        Q = np.einsum("fk,kac->fac", phi, np.asarray(self.coefficients[k]))
        Pacc = _freq(plant.A, plant.B, plant.C_acc, plant.D_acc, z)
        Ppos = _freq(plant.A, plant.B, plant.C_pos, np.zeros((plant.n_outputs,
                                                              plant.n_inputs)), z)
        return Ppos @ (np.eye(plant.n_inputs)[None] + Q @ Pacc)

    def __repr__(self) -> str:
        pairs = ", ".join(f"{s:g} s: {r:.3g}" for s, r in zip(self.settle_s, self.ratio,
                                                               strict=True))
        return f"BiasDisturbanceLimit(ratio by settling time: {pairs})"


def _h2_rows(A, B, C, D=None):
    from .lmi_synthesis import h2_norm

    return [h2_norm(A, B, C[i:i + 1], None if D is None else D[i:i + 1])
            for i in range(C.shape[0])]


def bias_disturbance_frontier(plant: Plant, settle_s, *, bias, within_m: float = 1e-3,
                              horizon_s: float = 300.0,
                              time_constants=DEFAULT_TIME_CONSTANTS,
                              n_functions: int = DEFAULT_FUNCTIONS, n_freq: int = 6000,
                              solver: str = "CLARABEL") -> BiasDisturbanceLimit:
    """Best position RMS under a white force for each bias-step settling time, over all
    linear controllers (Youla, Laguerre basis).

    Parameters
    ----------
    plant : Plant
        A stable plant with as many forces as accelerometers.
    settle_s : sequence of float
        Settling times (s) after the bias step.
    bias : array_like, keyword-only
        The bias step (one value per accelerometer).
    within_m : float, keyword-only
        The bound on every position from the settling time on.
    horizon_s : float, keyword-only
        How long the step response is constrained and checked.
    time_constants, n_functions : keyword-only
        The Laguerre sets of Q (see :func:`laguerre_basis`).
    n_freq : int, keyword-only
        Frequency points of the H2 objective (log-spaced from 1e-4 Hz to Nyquist).
    solver : str, keyword-only
        cvxpy solver of the cone program (Clarabel by default).

    Returns
    -------
    BiasDisturbanceLimit
    """
    import cvxpy as cp

    from .certificates import solve_problem
    from .resources import check_memory

    start = time.perf_counter()
    settle, b, within_m, horizon_s = _limit_arguments(plant, settle_s, bias, within_m, horizon_s)
    p, m, ts = plant.n_outputs, plant.n_inputs, plant.ts
    taus = np.atleast_1d(np.asarray(time_constants, dtype=float))
    if taus.ndim != 1 or not taus.size or not np.all(np.isfinite(taus) & (taus > 0)):
        raise InputError(f"time_constants should be positive numbers (s); got "
                         f"{list(np.atleast_1d(time_constants))}.")
    for name, val in (("n_functions", n_functions), ("n_freq", n_freq)):
        if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < 1:
            raise InputError(f"{name} should be a positive integer; got {val!r}.")
    time_constants = tuple(float(x) for x in taus)
    nb_all = len(time_constants) * int(n_functions)
    n_fine = horizon_s / max(ts, 0.005)
    # the objective's terms (complex, with two real copies), the 5 ms step responses, and the
    # stacked rows of the change of variables (one per step sample and position)
    check_memory(16.0 * (n_freq + 1) * p * (nb_all * m * p) * m * 3
                 + 8.0 * n_fine * p * nb_all * m * 1.1 + 8.0 * n_fine * p * nb_all * m * p,
                 lambda: f"the bias-disturbance frontier with {nb_all} Laguerre functions, "
                         f"{n_freq} frequencies and {horizon_s:g} s of step response",
                 "use fewer functions, frequencies or a shorter horizon")
    La, Lb, Lc = laguerre_basis(ts, time_constants, n_functions)
    nb = La.shape[0]
    # Q(z) = Σ_k φ_k(z) Q_k, Q_k ∈ R^{m×p}: variables q = vec of Q_k (k, i, j).
    # --- H2 objective on a frequency grid (trapezoid on θ = ω t_s in (0, π]) ---------------
    f = np.concatenate([[0.0], np.logspace(-4, np.log10(0.5 / ts), n_freq)])
    theta = 2 * np.pi * f * ts
    z = np.exp(1j * theta)
    w = np.gradient(theta) / np.pi  # (1/π) ∫_0^π dθ, the real-system H2 integral
    Pacc = _freq(plant.A, plant.B, plant.C_acc, plant.D_acc, z)  # (F, p, m)
    Ppos = _freq(plant.A, plant.B, plant.C_pos, np.zeros((p, m)), z)
    phi = _laguerre_freq(ts, time_constants, n_functions, z)  # (F, nb)
    # T_d[i, :] = Ppos[i, :] + Σ_{k,a,c} q[k,a,c] Ppos[i, a] φ_k Pacc[c, :]
    terms = np.einsum("fia,fk,fcj->fikacj", Ppos, phi, Pacc).reshape(len(f), p, nb * m * p, m)
    sw = np.sqrt(w)
    rows = []
    for i in range(p):
        # stack real and imaginary parts of every frequency and column: ‖T_d,i‖² = ‖G q + h‖²
        G = (terms[:, i] * sw[:, None, None]).transpose(0, 2, 1).reshape(-1, nb * m * p)
        h = (Ppos[:, i, :] * sw[:, None]).reshape(-1)
        G = np.vstack([G.real, G.imag])
        h = np.concatenate([h.real, h.imag])
        # reduce to an equivalent small system by QR: ‖G q + h‖ = ‖R q + Qᵀh‖ + const
        Qm, R = np.linalg.qr(G)
        c = Qm.T @ h
        rest = max(float(h @ h - c @ c), 0.0)
        rows.append((R, c, rest))
    open_rms = _h2_rows(plant.A, plant.B, plant.C_pos)
    # --- bias step response x_b(t) = Σ_k P_pos (φ_k step) (Q_k b), sampled every `stride` ---
    fine = max(1, int(round(0.005 / ts)))  # the check every 5 ms, constraints every 0.25 s
    stride = fine * max(1, int(round(0.25 / (fine * ts))))
    (t, resp), (t_fine, resp_fine) = _step_basis(plant, La, Lb, horizon_s, (stride, fine))
    # Q(1) = 0: Σ_k φ_k(1) Q_k = 0
    phi1 = (Lc @ np.linalg.solve(np.eye(nb) - La, Lb))[:, 0]
    Mb = np.zeros((nb * m, nb * m * p))  # (Q_k b)_a = Σ_c Q_k[a, c] b_c: linear in q
    for k in range(nb):
        for a in range(m):
            for cc in range(p):
                Mb[k * m + a, (k * m + a) * p + cc] = b[cc]
    E = np.kron(phi1[None, :], np.eye(m * p))  # Q(1) = Σ_k φ_k(1) Q_k, as E q
    fine_rows = resp_fine.reshape(len(t_fine), p, nb * m)

    def step_rows(X):  # x_b(t) / within = (rows) q at the rows of X
        return np.vstack([X[:, i, :] @ Mb for i in range(p)]) / within_m

    # Well-posed variables.  The Laguerre sets overlap and the objective sees Q's slow part
    # only through P_acc ≈ s² P_pos while the step response sees it whole: in q the program's
    # matrix has a condition number of 1e14 and the solver stops far from the optimum.  Every
    # row the program can have (objective, Q(1), step response on the fine grid from the
    # shortest settling time) is stacked, and q = V Σ⁻¹ w on its singular directions above
    # BASIS_RCOND: the stacked matrix becomes orthonormal in w, and a direction dropped moves
    # nothing the program sees by more than BASIS_RCOND of the largest.
    stack = [R for R, _, _ in rows] + [E, step_rows(fine_rows[t_fine >= min(settle)])]
    stack = [M / max(float(np.linalg.norm(M, 2)), 1e-300) for M in stack]  # blocks of norm 1
    _, sv, Vt = np.linalg.svd(np.vstack(stack), full_matrices=False)
    keep = sv > BASIS_RCOND * sv[0]
    T = Vt[keep].T / sv[keep]  # q = T w
    # Q(1) = 0 by construction: w in the null space of E T (no equality rows for the solver)
    T = T @ scipy.linalg.null_space(E @ T, rcond=BASIS_RCOND)
    w_var = cp.Variable(T.shape[1])
    s = cp.Variable()
    cons = []
    for i, (R, c, rest) in enumerate(rows):
        cons.append(cp.SOC(s, cp.hstack([(R @ T) @ w_var + c, np.sqrt(rest)]) / open_rms[i]))
    out: dict[str, list] = {key: [] for key in (
        "ratio", "program_ratio", "rms_m", "step_after_m", "status", "solve_s", "rounds",
        "step_traces", "coefficients")}

    for ts_settle in settle:
        sel = t >= ts_settle
        G = step_rows(resp[sel].reshape(int(sel.sum()), p, nb * m)) @ T
        level = cp.Parameter(nonneg=True, value=1.0)
        prob = cp.Problem(cp.Minimize(s), [*cons, G @ w_var <= level, G @ w_var >= -level])
        # The constraints hold on the 0.25 s grid; between its points the 5 ms simulation may
        # leave the bound.  The grid's bound is then lowered by the overshoot and the program
        # solved again (same rows, so no degenerate duplicates), until the simulation keeps it.
        # A later round the solver fails on (a lower level, tighter) is tried again halfway
        # (geometrically) from the last level it solved, at most MAX_RETRIES times.
        solve_s, rounds, answer, solved_level, retries = 0.0, 0, None, 1.0, 0
        while True:
            status, dt = solve_problem(prob, solver)
            solve_s += dt
            rounds += 1
            if w_var.value is None or status not in ("optimal", "optimal_inaccurate"):
                if answer is None or retries >= MAX_RETRIES:
                    break
                retries += 1
                tried = float(level.value)  # type: ignore[arg-type]
                level.value = float(np.sqrt(solved_level * tried))
                continue
            answer = (status, np.asarray(w_var.value), float(s.value))  # type: ignore[arg-type]
            solved_level = float(level.value)  # type: ignore[arg-type]
            qb = np.einsum("kac,c->ka", (T @ answer[1]).reshape(nb, m, p), b).reshape(-1)
            after = float(np.abs(fine_rows[t_fine >= ts_settle] @ qb).max())
            if after <= within_m * (1 + EXCHANGE_TOL) or rounds > MAX_EXCHANGE + retries:
                break
            level.value = solved_level * within_m / after
        out["solve_s"].append(solve_s)
        out["rounds"].append(rounds)
        if answer is None:
            out["status"].append(status)
            for key in ("ratio", "program_ratio", "step_after_m"):
                out[key].append(float("nan"))
            out["rms_m"].append([float("nan")] * p)
            out["step_traces"].append([])
            out["coefficients"].append([])
            continue
        # the last answer found (a later round, with a lower grid bound, may fail: then the
        # answer keeps the overshoot it had, and "after" says how much)
        status_ok, w_val, program = answer
        if status_ok != status:
            status_ok += f" (round {rounds}: {status})"
        out["status"].append(status_ok)
        qv = T @ w_val
        rms, after, x = _check(plant, La, Lb, qv, b, ts_settle, resp_fine, t_fine)
        every = max(1, int(round(0.1 / (t_fine[1] - t_fine[0]))))
        out["step_traces"].append(x[::every].tolist())
        out["coefficients"].append(qv.reshape(nb, m, p).tolist())
        ratio = float(max(r / o for r, o in zip(rms, open_rms, strict=True)))
        if abs(ratio / program - 1) > AGREEMENT:
            # the program's grid was fooled (coefficients that cancel on it): the checked
            # value is what the controller does, and the status says so
            out["status"][-1] += f" (the program's ratio {program:.4g} is not the checked one)"
        out["ratio"].append(ratio)
        out["program_ratio"].append(program)
        out["rms_m"].append(rms)
        out["step_after_m"].append(after)
    settings = dict(bias=b.tolist(), within_m=within_m, horizon_s=horizon_s,
                    time_constants=list(time_constants), n_functions=int(n_functions),
                    n_freq=int(n_freq), constraint_stride_s=stride * ts,
                    check_stride_s=fine * ts, solver=solver, basis_rcond=BASIS_RCOND,
                    n_variables=int(T.shape[1]))
    return BiasDisturbanceLimit(settle_s=settle, open_loop_rms_m=open_rms, settings=settings,
                                elapsed_s=time.perf_counter() - start, **out)


def _step_basis(plant, La, Lb, horizon_s, strides):
    """Responses of P_pos's columns to each Laguerre function's step response, sampled every
    ``stride`` samples up to `horizon_s`, for each stride: ``[(times, (n_t, p, nb, m)), ...]``.

    One pass of ``x_φ⁺ = L_a x_φ + L_b`` (the functions' step responses, x_φ = φ * step) and,
    for every function k and input a at once, ``x⁺ = A x + B[:, a] x_φ,k``.
    """
    nb = La.shape[0]
    n, p, m = plant.n_states, plant.n_outputs, plant.n_inputs
    n_steps = int(horizon_s / plant.ts) + 1
    A, B, C = plant.A, plant.B, plant.C_pos
    xl = np.zeros(nb)
    xp = np.zeros((n, nb, m))
    out = [(np.arange(0, n_steps, s) * plant.ts, np.empty((len(range(0, n_steps, s)), p, nb, m)))
           for s in strides]
    for j in range(n_steps):
        for (_, arr), s in zip(out, strides, strict=True):
            if j % s == 0:
                arr[j // s] = np.einsum("pi,ika->pka", C, xp)
        xp = np.einsum("ij,jka->ika", A, xp) + B[:, None, :] * xl[None, :, None]
        xl = La @ xl + Lb[:, 0]
    return out


def _check(plant, La, Lb, qv, b, settle, resp, t):
    """The program's answer checked by state space: H2 of ``P_pos (I + Q P_acc)`` by the Stein
    equation, and the bias step response of ``P_pos Q b`` at every sample from `settle` on."""
    p, m = plant.n_outputs, plant.n_inputs
    nb = La.shape[0]
    Qk = qv.reshape(nb, m, p)
    # Q as a system with p inputs: one Laguerre bank per input channel
    n = nb * p
    AQ = np.kron(np.eye(p), La)
    BQ = np.kron(np.eye(p), Lb)
    CQ = np.hstack([Qk[:, :, c].T for c in range(p)])  # (m, nb·p)
    # T_d = P_pos (I + Q P_acc): d → P_acc → Q → (+ d) → P_pos
    A1, B1, C1, D1 = plant.A, plant.B, plant.C_acc, plant.D_acc
    na = A1.shape[0]
    # states [x_acc (plant copy for P_acc), x_Q, x_pos]
    A = np.block([[A1, np.zeros((na, n)), np.zeros((na, na))],
                  [BQ @ C1, AQ, np.zeros((n, na))],
                  [np.zeros((na, na)), plant.B @ CQ, plant.A]])
    B = np.vstack([B1, BQ @ D1, plant.B])
    C = np.hstack([np.zeros((p, na + n)), plant.C_pos])
    if max(abs(np.linalg.eigvals(A))) >= 1:
        raise SolverError("numpy", "unstable", "the Youla map is not stable (the basis).")
    rms = _h2_rows(A, B, C)
    qb = np.einsum("kac,c->ka", Qk, b).reshape(-1)
    x = resp.reshape(resp.shape[0], p, nb * m) @ qb
    after = float(np.abs(x[t >= settle]).max())
    return rms, after, x
