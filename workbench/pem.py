"""Prediction-error (output-error) refinement of an identified inertance with CasADi + IPOPT.

Starting from a subspace estimate, minimize the simulation error

    Σ_k ‖y_k − (C x_k + D u_k + v)‖²,   x_{k+1} = A x_k + B u_k,  x_0 free,

over ``(A, B, C_acc, D_acc, v, x0)``.  The recursion is a CasADi ``Function`` folded over the
record with ``mapaccum``, so IPOPT gets exact derivatives at a cost linear in the record length.

Scaling and gauge: the problem is posed in the basis that balances the initial model's
observability Gramian (so every state has unit output energy) and with the outputs divided by
their RMS; the similarity freedom of a state-space model (n² directions along which the cost is
flat) is fixed softly by a small penalty on the distance to the initial estimate.  Stability is
not imposed; iterates outside the unit disk are never kept.

Never worse than the start (issue 12): every IPOPT iterate is scored (the training cost, or
the fit on a held-out `validation` record when one is given) by an iteration callback, and the
best one is returned, whatever IPOPT's status.  With a validation record the search stops when
the held-out fit has not improved for `patience` iterations.  IPOPT's return status is
reported as it is (``Maximum_Iterations_Exceeded`` is not convergence), and CasADi's
evaluation warnings ("nlp_f failed: NaN detected" at trial points) are not printed.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import scipy.linalg

from ._validation import as_record
from .errors import InputError, SolverError
from .identification import (
    InertanceModel,
    as_inertance_model,
    fit_statistics,
    simulate_output,
)

__all__ = ["refine_pem"]


def refine_pem(model: InertanceModel, u, y_acc, *, max_iter: int = 100, gauge: float = 1e-6,
               tol: float = 1e-10, hessian: str = "limited-memory", validation=None,
               patience: int = 10) -> InertanceModel:
    """Refine `model` on the record (u, y_acc) at the model's own sampling time.

    Parameters
    ----------
    model : InertanceModel
        The initial (subspace) estimate, at the rate of the record.
    u, y_acc : (N, m), (N, p) array_like
    max_iter : int
        IPOPT iterations.
    gauge : float
        Weight of ``‖θ − θ₀‖²`` (scaled parameters) relative to the normalized cost; fixes the
        similarity freedom.
    tol : float
        IPOPT's tolerance.
    hessian : {"limited-memory", "exact"}
        IPOPT's Hessian: L-BFGS (default) or CasADi's exact second derivatives.  On a
        3000-sample record both reach the same cost (2.47753e-3 against 2.47741e-3, normalized)
        in 100 iterations; L-BFGS takes 1.7 s, the exact Hessian 33 s.
    validation : (u_val, y_val), optional
        A held-out record (same rate).  The iterate with the best mean simulation fit on it is
        returned (:func:`~workbench.validate_model`, x0 and v re-estimated), and the search
        stops after `patience` iterations without improvement.  Without it the iterate of the
        lowest training cost is returned.
    patience : int
        See `validation`.

    Returns
    -------
    InertanceModel
        The best model seen (the start if no iterate beat it); its ``fit_percent`` and
        ``residual_rms`` are those on the record (the start's fit is kept in
        ``settings["pem"]["fit_percent_before"]``) and ``elapsed_s`` is the total time.
        ``settings["pem"]`` holds the initial and final cost, IPOPT's ``status`` as returned,
        ``converged`` (IPOPT reported success), ``improved``, the best iteration, the
        iterations run, the held-out fit before and after (with `validation`), the time and
        the refined spectral radius.

    Raises
    ------
    SolverError
        If IPOPT fails before evaluating a single iterate.
    """
    import casadi as ca

    from .multirate import validate_model

    t0 = time.perf_counter()
    model = as_inertance_model(model)
    u, y = as_record(u, y_acc)
    A0, B0, C0, D0 = (np.asarray(M, float) for M in (model.A, model.B, model.C_acc,
                                                     model.D_acc))
    n, m = B0.shape
    p = C0.shape[0]
    if u.shape[1] != m or y.shape[1] != p:
        raise InputError(f"the model has {m} inputs and {p} outputs; the record has "
                         f"{u.shape[1]} and {y.shape[1]}.")
    if not max(abs(np.linalg.eigvals(A0))) < 1:
        raise InputError("the initial model is not stable; PEM on simulation error needs a "
                         "stable start.")
    if validation is not None:
        u_val, y_val = as_record(*validation)
        if u_val.shape[1] != m or y_val.shape[1] != p:
            raise InputError(f"the validation record has {u_val.shape[1]} inputs and "
                             f"{y_val.shape[1]} outputs; the model has {m} and {p}.")
    patience = int(patience)
    # Basis with unit observability Gramian: x = T ξ.
    Wo = scipy.linalg.solve_discrete_lyapunov(A0.T, C0.T @ C0)
    L = np.linalg.cholesky((Wo + Wo.T) / 2)  # Wo = L Lᵀ; ξ = Lᵀ x has unit Gramian
    T, Ti = np.linalg.inv(L.T), L.T
    A1, B1, C1 = Ti @ A0 @ T, Ti @ B0, C0 @ T
    ys = np.sqrt(np.mean((y - y.mean(axis=0)) ** 2, axis=0))
    ys[ys == 0] = 1.0
    us = np.sqrt(np.mean(u**2, axis=0))
    us[us == 0] = 1.0
    yn, un = y / ys, u / us
    x00 = Ti @ np.asarray(model.x0, float)
    v0 = np.asarray(model.v, float)
    theta0 = np.concatenate([A1.ravel(), (B1 * us).ravel(), (C1 / ys[:, None]).ravel(),
                             (D0 * us[None, :] / ys[:, None]).ravel(), v0 / ys, x00])
    sizes = [n * n, n * m, p * n, p * m, p, n]

    def unpack(t):
        """(A, B, C, D, v, x0) in the original basis and units from scaled parameters."""
        parts_v = np.split(np.asarray(t, float).ravel(), np.cumsum(sizes)[:-1])
        A2 = parts_v[0].reshape(n, n)
        B2 = parts_v[1].reshape(n, m) / us
        C2 = parts_v[2].reshape(p, n) * ys[:, None]
        D2 = parts_v[3].reshape(p, m) * ys[:, None] / us[None, :]
        return T @ A2 @ Ti, T @ B2, C2 @ Ti, D2, parts_v[4] * ys, T @ parts_v[5]

    th = ca.MX.sym("theta", theta0.size)
    parts = ca.vertsplit(th, list(np.concatenate([[0], np.cumsum(sizes)]).astype(int)))
    A = ca.reshape(parts[0], n, n).T
    B = ca.reshape(parts[1], m, n).T
    C = ca.reshape(parts[2], n, p).T
    D = ca.reshape(parts[3], m, p).T
    v, x0 = parts[4], parts[5]
    xs = ca.MX.sym("x", n)
    uk = ca.MX.sym("u", m)
    Am, Bm = ca.MX.sym("A", n, n), ca.MX.sym("B", n, m)
    step = ca.Function("step", [xs, uk, Am, Bm], [ca.mtimes(Am, xs) + ca.mtimes(Bm, uk)])
    N = u.shape[0]
    sim = step.mapaccum("sim", N)
    X = sim(x0, un.T, ca.repmat(A, 1, N), ca.repmat(B, 1, N))  # states x_1 … x_N
    Xk = ca.horzcat(x0, X[:, :N - 1])  # x_0 … x_{N-1}
    Yhat = ca.mtimes(C, Xk) + ca.mtimes(D, un.T) + ca.repmat(v, 1, N)
    cost = ca.sumsqr(Yhat - yn.T) / (N * p)
    obj = cost + gauge * ca.sumsqr(th - theta0)
    f_cost = ca.Function("cost", [th], [cost])

    def score(t) -> float:
        """Higher is better: minus the training cost, or the held-out mean fit."""
        A_t, B_t, C_t, D_t, v_t, _ = unpack(t)
        if not np.all(np.isfinite(A_t)) or not max(abs(np.linalg.eigvals(A_t))) < 1:
            return -np.inf
        if validation is None:
            c = float(f_cost(t))
            return -c if np.isfinite(c) else -np.inf
        trial = replace(model, A=A_t, B=B_t, C_acc=C_t, D_acc=D_t, v=v_t)
        fit = float(np.mean(validate_model(trial, u_val, y_val).fit_percent))
        return fit if np.isfinite(fit) else -np.inf

    tracker = _best_iterate_class()(theta0.size, score,
                                    patience if validation is not None else None)
    tracker.consider(theta0, iteration=0)
    opts: dict = {"ipopt": {"max_iter": int(max_iter), "tol": tol, "print_level": 0, "sb": "yes",
                            "hessian_approximation": hessian},
                  "print_time": False, "show_eval_warnings": False,
                  "iteration_callback": tracker, "iteration_callback_ignore_errors": False}
    solver = ca.nlpsol("pem", "ipopt", {"x": th, "f": obj}, opts)
    sol = solver(x0=theta0)
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    final = np.asarray(sol["x"], dtype=float).ravel()
    tracker.consider(final, iteration=int(stats.get("iter_count", -1)))
    if tracker.evaluated == 0:  # pragma: no cover - the start is always scored
        raise SolverError("ipopt", status, f"IPOPT did not refine the model (return status "
                                           f"{status!r}).")
    best = tracker.best_x
    A_new, B_new, C_new, D2, v2, x0_new = unpack(best)
    rho = float(max(abs(np.linalg.eigvals(A_new))))
    info: dict = {"initial_cost": float(f_cost(theta0)), "final_cost": float(f_cost(best)),
                  "status": status, "converged": bool(stats.get("success", False)),
                  "improved": tracker.best_iteration != 0,
                  "best_iteration": tracker.best_iteration,
                  "iterations": int(stats.get("iter_count", -1)),
                  "stopped_early": tracker.stopped, "selection": "held-out fit"
                  if validation is not None else "training cost",
                  "time_s": time.perf_counter() - t0, "spectral_radius": rho}
    if validation is not None:
        info["validation_fit_before"] = float(tracker.first_score)
        info["validation_fit_after"] = float(tracker.best_score)
    stats_new = fit_statistics(y, simulate_output(A_new, B_new, C_new, D2, v2, x0_new, u))
    info["fit_percent_before"] = np.asarray(model.fit_percent, float).tolist()
    return replace(model, A=A_new, B=B_new, C_acc=C_new, D_acc=D2, v=v2, x0=x0_new,
                   settings={**model.settings, "pem": info}, **stats_new,
                   elapsed_s=model.elapsed_s + info["time_s"])


def _best_iterate_class():
    import casadi as ca

    class BestIterate(ca.Callback):
        """IPOPT iteration callback: scores every iterate, keeps the best, stops on patience."""

        def __init__(self, nx, score, patience):
            ca.Callback.__init__(self)
            self.nx, self.score, self.patience = nx, score, patience
            self.best_x, self.best_score, self.first_score = None, -np.inf, None
            self.best_iteration, self.evaluated, self.stopped = 0, 0, False
            self.iteration = -1  # IPOPT calls back at iteration 0 (the start) too
            self.construct("best_iterate", {})

        def consider(self, x, iteration):
            value = self.score(x)
            self.evaluated += 1
            if self.first_score is None:
                self.first_score = value
            if value > self.best_score or self.best_x is None:
                self.best_x, self.best_score = np.array(x, dtype=float), value
                self.best_iteration = iteration

        def get_n_in(self):
            return ca.nlpsol_n_out()

        def get_n_out(self):
            return 1

        def get_name_in(self, i):
            return ca.nlpsol_out(i)

        def get_name_out(self, i):
            return "ret"

        def get_sparsity_in(self, i):
            name = ca.nlpsol_out(i)
            if name == "f":
                return ca.Sparsity.scalar()
            if name in ("x", "lam_x"):
                return ca.Sparsity.dense(self.nx)
            return ca.Sparsity(0, 0)

        def eval(self, arg):
            self.iteration += 1
            if self.iteration > 0:  # iteration 0 is the start, scored before IPOPT runs
                self.consider(np.asarray(arg[0], dtype=float).ravel(), self.iteration)
            if (self.patience is not None
                    and self.iteration - self.best_iteration >= self.patience):
                self.stopped = True
                return [1]  # a nonzero return asks IPOPT to stop
            return [0]

    return BestIterate
