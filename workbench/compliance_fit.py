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
_QUIET = {"qpoases": {"printLevel": "none"}, "highs": {"highs": {"output_flag": False}},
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


def casadi_fit(model, F, G, *, exact_markov: int = 0, continuous: str | None = None,
               continuous_weight: float = 1.0, weights=None, linear_constraints=(),
               qp_solver: str = "qpoases") -> tuple[np.ndarray, dict]:
    """Solve the constrained fit; returns ``(C_pos, info)`` (see the module docstring)."""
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

    def in_y(X):
        """The matrix Z with C_pos X = f_scale · Y Z."""
        return scipy.linalg.solve_triangular(Rf, X, trans="T", lower=False)

    opti = ca.Opti("conic")
    Y = opti.variable(p, n)
    target = Fw @ Qf / f_scale
    objective = ca.sumsqr(Y - target)
    info = {"exact_markov": exact_markov, "continuous": continuous, "qp_solver": qp_solver}
    if continuous is not None:
        from .compliance import continuous_model

        A_ct, _ = continuous_model(model)
        A2 = A_ct @ A_ct
        C_acc = np.asarray(model.C_acc, dtype=float)
        Z = in_y(A2)
        # Normalize the relation so it is O(1): rows of C_acc set its scale.
        c_scale = float(np.linalg.norm(C_acc)) or 1.0
        lhs = ca.mtimes(Y, Z) * (f_scale / c_scale)
        rhs = C_acc / c_scale
        if continuous == "hard":
            opti.subject_to(ca.vec(lhs) == ca.vec(rhs))
        else:
            objective = objective + continuous_weight * ca.sumsqr(lhs - rhs)
    if exact_markov:
        k = exact_markov * m
        Zk = in_y(G[:, :k])
        scale_k = float(np.linalg.norm(F[:, :k])) or 1.0
        opti.subject_to(ca.vec(ca.mtimes(Y, Zk) * (f_scale / scale_k))
                        == ca.vec(F[:, :k] / scale_k))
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
        expr = ca.mtimes(ca.mtimes(M, Y), in_y(N)) * f_scale
        # O(1) rows: the size C_pos has (‖F‖/‖G‖) times ‖M‖ ‖N‖, or the bound's own size.
        scale_b = max(float(np.linalg.norm(b)), float(np.linalg.norm(M) * np.linalg.norm(N)
                                                      * f_scale / np.linalg.norm(G)), 1e-300)
        lhs, rhs = ca.vec(expr) / scale_b, ca.vec(b) / scale_b
        opti.subject_to({"==": lhs == rhs, "<=": lhs <= rhs, ">=": lhs >= rhs}[sense])
    opti.minimize(objective)
    plugin = {"error_on_fail": False}
    plugin.update(_QUIET.get(qp_solver, {}))
    opti.solver(qp_solver, plugin)
    try:
        with _quiet_stdout():  # qpOASES prints its licence banner from C++ on every solve
            sol = opti.solve()
    except RuntimeError as err:  # casadi raises on an unusable (e.g. infeasible) problem
        first = next((ln for ln in str(err).splitlines() if "Error" in ln), str(err))[:160]
        raise SolverError(qp_solver, "exception",
                          f"CasADi/{qp_solver} failed on the compliance fit ({first.strip()}); "
                          "the constraints may be inconsistent: the hard continuous relation "
                          "fixes C_pos alone, so exact Markov parameters or further equalities "
                          "over-determine it.") from err
    stats = opti.stats()
    status = str(stats.get("return_status", "unknown"))
    if not stats.get("success", False):
        raise SolverError(qp_solver, status,
                          f"CasADi/{qp_solver} did not solve the compliance fit (return status "
                          f"{status!r}); the constraints may be inconsistent (the hard "
                          "continuous relation fixes C_pos alone, so exact Markov parameters "
                          "or further equalities over-determine it).")
    Yv = np.atleast_2d(np.asarray(sol.value(Y), dtype=float)).reshape(p, n)
    C_pos = f_scale * scipy.linalg.solve_triangular(Rf, Yv.T, lower=False).T
    info["return_status"] = status
    return C_pos, info
