"""Prediction-error (output-error) refinement of an identified inertance with CasADi + IPOPT.

Starting from a subspace estimate, minimize the simulation error

    Σ_k ‖y_k − (C x_k + D u_k + v)‖²,   x_{k+1} = A x_k + B u_k,  x_0 free,

over ``(A, B, C_acc, D_acc, v, x0)``.  The recursion is a CasADi ``Function`` folded over the
record with ``mapaccum``, so IPOPT gets exact derivatives at a cost linear in the record length.

Scaling and gauge: the problem is posed in the basis that balances the initial model's
observability Gramian (so every state has unit output energy) and with the outputs divided by
their RMS; the similarity freedom of a state-space model (n² directions along which the cost is
flat) is fixed softly by a small penalty on the distance to the initial estimate.  Stability is
not imposed; the refined A's spectral radius is reported, and a model that leaves the unit disk
raises, since the simulation error of an unstable model is not meaningful.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import scipy.linalg

from ._validation import as_record
from .errors import InputError, NumericalError, SolverError
from .identification import (
    InertanceModel,
    as_inertance_model,
    fit_statistics,
    simulate_output,
)

__all__ = ["refine_pem"]


def refine_pem(model: InertanceModel, u, y_acc, *, max_iter: int = 100, gauge: float = 1e-6,
               tol: float = 1e-10, hessian: str = "limited-memory") -> InertanceModel:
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

    Returns
    -------
    InertanceModel
        The refined model; its ``fit_percent`` and ``residual_rms`` are those of the refined
        model on the record (the subspace estimate's fit is kept in
        ``settings["pem"]["fit_percent_before"]``) and ``elapsed_s`` is the total time
        (identification plus refinement).  ``settings["pem"]`` also holds the initial and
        final cost, IPOPT's return status, iterations, the refinement time and the refined
        spectral radius.
    """
    import casadi as ca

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
    th = ca.MX.sym("theta", theta0.size)
    parts, k = [], 0
    for s in sizes:
        parts.append(th[k:k + s])
        k += s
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
    nlp = {"x": th, "f": obj}
    opts: dict = {"ipopt": {"max_iter": int(max_iter), "tol": tol, "print_level": 0, "sb": "yes",
                      "hessian_approximation": hessian},
            "print_time": False}
    solver = ca.nlpsol("pem", "ipopt", nlp, opts)
    sol = solver(x0=theta0)
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    if not stats.get("success", False) and status not in ("Maximum_Iterations_Exceeded",
                                                          "Solved_To_Acceptable_Level"):
        raise SolverError("ipopt", status, f"IPOPT did not refine the model (return status "
                                           f"{status!r}).")
    t = np.asarray(sol["x"], dtype=float).ravel()
    parts_v, k = [], 0
    for s in sizes:
        parts_v.append(t[k:k + s])
        k += s
    A2 = parts_v[0].reshape(n, n)
    B2 = parts_v[1].reshape(n, m) / us
    C2 = parts_v[2].reshape(p, n) * ys[:, None]
    D2 = parts_v[3].reshape(p, m) * ys[:, None] / us[None, :]
    v2 = parts_v[4] * ys
    x02 = parts_v[5]
    A_new, B_new, C_new = T @ A2 @ Ti, T @ B2, C2 @ Ti
    rho = float(max(abs(np.linalg.eigvals(A_new))))
    if not rho < 1:
        raise NumericalError(f"PEM left the unit disk (spectral radius {rho:.9f}); keep the "
                             "subspace estimate or use more data.")
    info: dict = {"initial_cost": float(f_cost(theta0)), "final_cost": float(f_cost(t)),
            "status": status, "iterations": int(stats.get("iter_count", -1)),
            "time_s": time.perf_counter() - t0, "spectral_radius": rho}
    x0_new = T @ x02
    stats_new = fit_statistics(y, simulate_output(A_new, B_new, C_new, D2, v2, x0_new, u))
    info["fit_percent_before"] = np.asarray(model.fit_percent, float).tolist()
    return replace(model, A=A_new, B=B_new, C_acc=C_new, D_acc=D2, v=v2, x0=x0_new,
                   settings={**model.settings, "pem": info}, **stats_new,
                   elapsed_s=model.elapsed_s + info["time_s"])
