"""The compliance fit (3.21) as a constrained least-squares problem in CasADi.

Decision variable ``C_pos`` (p×n).  Objective: the (weighted) Markov-parameter residual
``Σ_k w_k ‖C_pos G_k − F_k‖²`` of (3.21)–(3.23).  Constraints, each optional:

- the first `exact_markov` Markov parameters equal to the ZOH cascade's, ``C_pos G_k = F_k``;
- the continuous-time relation ``C_pos A_ct² = C_acc`` (NOTES §3), hard or as a penalty;
- linear constraints ``M C_pos N {==, <=, >=} b`` the user passes (a known sign of the static
  compliance, for example).

Scaling: G's columns B, AB, A²B, … are nearly parallel at t_s = 1 ms (condition ~1e12), so the
normal equations would be hopeless.  With the thin QR factorization ``G_wᵀ = Q R`` the fit is
posed in ``Y = C_pos Rᵀ / ‖F‖``, where the objective is ``‖Y − F_w Q / ‖F‖‖²`` with identity
Hessian; constraints are rewritten in Y exactly (``C_pos X = ‖F‖ Y R⁻ᵀ X``).  The QP is solved
with ``casadi.Opti('conic')`` and qpOASES by default (HiGHS and OSQP work too; DAQP, in the
wheel as well, returned success while ignoring an active inequality here, so it is not the
default).
"""

from __future__ import annotations

import contextlib
import os
import sys

import numpy as np
import scipy.linalg

from .errors import InputError, SolverError

__all__ = ["casadi_fit"]

_SENSES = ("==", "<=", ">=")
_QUIET: dict[str, dict] = {"qpoases": {"printLevel": "none"},
                           "highs": {"highs": {"output_flag": False}},
                           "osqp": {"osqp": {"verbose": False}}}


@contextlib.contextmanager
def _quiet_stdout():
    """Silence C-level writes to stdout (file descriptor 1) for the duration."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _vec_map(M, N):
    """The matrix of ``vec(Y) ↦ vec(M Y N)`` (column-major vec): ``Nᵀ ⊗ M``."""
    return np.kron(np.asarray(N, float).T, np.asarray(M, float))


def _eliminate(E, e):
    """``y = y_p + N z`` spans every solution of ``E y = e``; returns (y_p, N, residual, rank).

    By the SVD of E with numpy's rank tolerance: the equalities are removed from the QP before
    it is posed, so a set of equalities that fixes C_pos alone (the hard continuous relation)
    leaves no freedom and no QP, and nearly dependent equalities cannot make the solver
    declare an infeasible problem.
    """
    k = E.shape[1]
    if E.shape[0] == 0:
        return np.zeros(k), np.eye(k), 0.0, 0
    U, sv, Vt = np.linalg.svd(E)
    rank = int(np.sum(sv > max(E.shape) * np.finfo(float).eps * sv[0])) if sv.size else 0
    y_p = Vt[:rank].T @ ((U[:, :rank].T @ e) / sv[:rank])
    resid = float(np.linalg.norm(E @ y_p - e) / max(float(np.linalg.norm(e)), 1.0))
    return y_p, Vt[rank:].T, resid, rank


def casadi_fit(model, F, G, *, exact_markov: int = 0, continuous: str | None = None,
               continuous_weight: float = 1.0, weights=None, linear_constraints=(),
               qp_solver: str = "qpoases") -> tuple[np.ndarray, dict]:
    """Solve the constrained fit; returns ``(C_pos, info)`` (see the module docstring).

    Every equality (exact Markov parameters, the hard continuous relation, user ``==`` rows) is
    eliminated first (:func:`_eliminate`): the QP in CasADi is posed over the remaining free
    parameters z of ``vec(Y) = y_p + N z``, with the inequalities only.  When the equalities fix
    C_pos (no free parameter) the inequalities are checked at that point instead.

    Parameters
    ----------
    model : InertanceModel
        The identified inertance (``A``, ``B``, ``C_acc``, ``ts``).
    F, G : ndarray
        Markov parameters of the cascade (p × h·m) and of ``(A, B)`` (n × h·m).
    exact_markov, continuous, continuous_weight, weights, linear_constraints, qp_solver
        See :func:`~workbench.compliance.compliance_from_inertance`.

    Returns
    -------
    C_pos : (p, n) ndarray
    info : dict
        The options, the QP's return status, the number of free parameters left after the
        equalities and the equalities' relative residual.

    Raises
    ------
    InputError
        On malformed weights, constraints or options.
    SolverError
        If the equalities are inconsistent, an inequality cannot hold, or the QP fails.
    """
    import casadi as ca

    n = G.shape[0]
    p = F.shape[0]
    m = model.B.shape[1]
    h = G.shape[1] // m
    w = np.ones(h) if weights is None else np.asarray(weights, dtype=float).ravel()
    if w.shape != (h,) or np.any(~np.isfinite(w)) or np.any(w < 0):
        raise InputError(f"weights should be {h} finite non-negative numbers (one per Markov "
                         f"parameter); got shape {w.shape}.")
    if continuous not in ("hard", "weighted", None):
        raise InputError(f"continuous should be 'hard', 'weighted' or None; got {continuous!r}.")
    exact_markov = int(exact_markov)
    if not 0 <= exact_markov <= h:
        raise InputError(f"exact_markov should be between 0 and the horizon {h}; got "
                         f"{exact_markov}.")
    sw = np.repeat(np.sqrt(w), m)
    Gw, Fw = G * sw[None, :], F * sw[None, :]
    Qf, Rf = np.linalg.qr(Gw.T)  # Gw^T = Q R, R (n×n)
    if np.min(np.abs(np.diag(Rf))) <= 1e-14 * np.max(np.abs(np.diag(Rf))):
        raise InputError("the weighted Markov data do not determine C_pos (rank-deficient G); "
                         "use a longer horizon or positive weights.")
    f_scale = float(np.linalg.norm(F)) or 1.0
    I_p = np.eye(p)

    def in_y(X):
        """The matrix Z with C_pos X = f_scale · Y Z."""
        return scipy.linalg.solve_triangular(Rf, X, trans="T", lower=False)

    # Objective ‖H y − t‖² over y = vec(Y); equalities E y = e; inequalities L y ≤ l.
    H_rows, t_rows = [np.eye(p * n)], [(Fw @ Qf / f_scale).ravel(order="F")]
    E_rows, e_rows, L_rows, l_rows = [], [], [], []
    info = {"exact_markov": exact_markov, "continuous": continuous, "qp_solver": qp_solver}
    if continuous is not None:
        from .compliance import continuous_model

        A_ct, _ = continuous_model(model)
        C_acc = np.asarray(model.C_acc, dtype=float)
        # Normalize the relation so it is O(1): rows of C_acc set its scale.
        c_scale = float(np.linalg.norm(C_acc)) or 1.0
        lhs = _vec_map(I_p, in_y(A_ct @ A_ct)) * (f_scale / c_scale)
        rhs = C_acc.ravel(order="F") / c_scale
        if continuous == "hard":
            E_rows.append(lhs)
            e_rows.append(rhs)
        else:
            H_rows.append(np.sqrt(continuous_weight) * lhs)
            t_rows.append(np.sqrt(continuous_weight) * rhs)
    if exact_markov:
        k = exact_markov * m
        scale_k = float(np.linalg.norm(F[:, :k])) or 1.0
        E_rows.append(_vec_map(I_p, in_y(G[:, :k])) * (f_scale / scale_k))
        e_rows.append(F[:, :k].ravel(order="F") / scale_k)
    for j, item in enumerate(linear_constraints):
        try:
            M, N, sense, b = item
            M, N = np.atleast_2d(np.asarray(M, float)), np.atleast_2d(np.asarray(N, float))
            b = np.atleast_2d(np.asarray(b, float))
        except (TypeError, ValueError) as err:
            raise InputError(f"linear_constraints[{j}] should be (M, N, sense, b); {err}") from err
        if sense not in _SENSES or M.shape[1] != p or N.shape[0] != n or \
                b.shape != (M.shape[0], N.shape[1]):
            raise InputError(f"linear_constraints[{j}]: expected M (r×{p}), N ({n}×q), sense in "
                             f"{_SENSES} and b (r×q); got M {M.shape}, N {N.shape}, "
                             f"sense {sense!r}, b {b.shape}.")
        # O(1) rows: the size C_pos has (‖F‖/‖G‖) times ‖M‖ ‖N‖, or the bound's own size.
        scale_b = max(float(np.linalg.norm(b)), float(np.linalg.norm(M) * np.linalg.norm(N)
                                                      * f_scale / np.linalg.norm(G)), 1e-300)
        lhs = _vec_map(M, in_y(N)) * (f_scale / scale_b)
        rhs = b.ravel(order="F") / scale_b
        if sense == "==":
            E_rows.append(lhs)
            e_rows.append(rhs)
        else:
            sign = 1.0 if sense == "<=" else -1.0
            L_rows.append(sign * lhs)
            l_rows.append(sign * rhs)
    E = np.vstack(E_rows) if E_rows else np.zeros((0, p * n))
    y_p, Nz, eq_resid, rank = _eliminate(E, np.concatenate(e_rows) if e_rows else np.zeros(0))
    info.update(free_parameters=int(Nz.shape[1]), equality_residual=eq_resid)
    if eq_resid > 1e-8:
        raise SolverError("elimination", "inconsistent",
                          f"the equality constraints of the compliance fit are inconsistent "
                          f"(relative residual {eq_resid:.1e} of the best point, rank {rank} of "
                          f"{E.shape[0]} rows): the hard continuous relation fixes C_pos "
                          "alone, so exact Markov parameters or further equalities "
                          "over-determine it.")
    H, t = np.vstack(H_rows), np.concatenate(t_rows)
    L = np.vstack(L_rows) if L_rows else np.zeros((0, p * n))
    l_bound = np.concatenate(l_rows) if l_rows else np.zeros(0)
    if Nz.shape[1] == 0:
        y = y_p
        status = "determined by the equalities"
        slack = L @ y - l_bound
        if slack.size and slack.max() > 1e-9:
            raise SolverError("elimination", "infeasible",
                              f"the equalities fix C_pos, and there an inequality of the "
                              f"compliance fit fails by {slack.max():.2e} (relative to its "
                              "scale).")
    else:
        opti = ca.Opti("conic")
        z = opti.variable(Nz.shape[1])
        y_expr = y_p + ca.mtimes(Nz, z)
        opti.minimize(ca.sumsqr(ca.mtimes(H, y_expr) - t))
        if L.shape[0]:
            opti.subject_to(ca.mtimes(L, y_expr) <= l_bound)
        plugin: dict = {"error_on_fail": False}
        plugin.update(_QUIET.get(qp_solver, {}))
        opti.solver(qp_solver, plugin)
        try:
            with _quiet_stdout():  # qpOASES prints its licence banner from C++ on every solve
                sol = opti.solve()
        except RuntimeError as err:  # casadi raises on an unusable (e.g. infeasible) problem
            first = next((ln for ln in str(err).splitlines() if "Error" in ln), str(err))[:160]
            raise SolverError(qp_solver, "exception",
                              f"CasADi/{qp_solver} failed on the compliance fit "
                              f"({first.strip()}); the inequality constraints may be "
                              "inconsistent with the equalities.") from err
        stats = opti.stats()
        status = str(stats.get("return_status", "unknown"))
        if not stats.get("success", False):
            raise SolverError(qp_solver, status,
                              f"CasADi/{qp_solver} did not solve the compliance fit (return "
                              f"status {status!r}); the inequality constraints may be "
                              "inconsistent with the equalities.")
        y = y_p + Nz @ np.atleast_1d(np.asarray(sol.value(z), dtype=float)).ravel()
    Yv = y.reshape((p, n), order="F")
    C_pos = f_scale * scipy.linalg.solve_triangular(Rf, Yv.T, lower=False).T
    info["return_status"] = status
    return C_pos, info
