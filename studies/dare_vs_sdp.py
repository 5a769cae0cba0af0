"""DARE solvers against SDP certificates on a hard suite, and what the certificates cost.

Writes ``reports/dare_vs_sdp/``: ``report.md``, ``summary.json`` (every number shown),
``fig_suite_errors.png`` and ``fig_time_vs_n.png``.  Run with
``python -m studies.dare_vs_sdp [--out DIR] [--quick]`` (``--quick`` skips the naive SDP above
n = 24; the full run takes a few minutes, most of it the naive SDP at n = 40 and 48).

The hard suite: the paper's augmented problems (E_u from 1e-2 to 1e-7, consistent and
as-printed standard problems, control and estimator equations), the same problems designed on
plants 0.1 % off the default, the paper's E_u = 1e-6 control equation in a badly scaled state
basis (an exact power-of-two similarity spreading the state scales over 2^±20), and DAREX
#12–#14 (Benner, Laub & Mehrmann 1995, as in scipy's tests).  On each: scipy's
``solve_discrete_are``, python-control's default ``dare``, the workbench's ``solve_dare``, the
primal SDP with Clarabel and with SCS (the workbench's conditioned formulation) and the naive
cvxpy + Clarabel SDP.  Errors are measured against a mixed-precision Newton reference (residuals
in 40 digits, :func:`workbench.riccati.dare_reference`).
"""

from __future__ import annotations

import argparse
import time
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import control  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import scipy.linalg  # noqa: E402

import workbench as wb  # noqa: E402
from workbench.certificates import certify_dare, sdp_dare  # noqa: E402
from workbench.reporting import (  # noqa: E402
    environment,
    fmt,
    markdown_table,
    save_figure,
)
from workbench.riccati import dare_reference, dare_residual  # noqa: E402

try:
    from studies.paths import report_dir, write_outputs
except ImportError:  # pragma: no cover
    from paths import report_dir, write_outputs


@dataclass(frozen=True)
class Scenario:
    name: str = "dare_vs_sdp"
    id_seed: int = 1
    E_u_sweep: tuple = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
    perturbed: tuple = (("m1", 1.001), ("k2", 0.999))
    perturbed_E_u: tuple = (1e-5, 1e-6)
    scale_exponent: int = 20
    timing_n: tuple = (4, 8, 12, 16, 24, 32, 40, 48)
    naive_max_n: int = 48
    closed_form_n: tuple = (4, 8, 12, 16, 24, 32, 40, 48, 100, 200)
    timing_seed: int = 0
    scs_max_iters: int = 20_000


def _paper_model(seed):
    plant = wb.two_mass_plant()
    data = wb.simulate_experiment(plant, duration=20.0, seed=seed)
    model = wb.identify_inertance(data.u, data.y_acc, plant.ts, 4, block_rows=20)
    return plant, model, wb.compliance_from_inertance(model)


def _equations(design, label):
    pr = design.problem
    return [dict(name=f"{label}, control", A=pr.A, B=pr.B, Q=pr.Q, R=pr.R, S=pr.S),
            dict(name=f"{label}, estimator", A=pr.A.T, B=pr.C.T, Q=pr.V, R=pr.W, S=pr.N)]


def hard_suite(sc: Scenario) -> list[dict]:
    """The cases of the suite, each a dict with name, group, A, B, Q, R, S."""
    plant, model, comp = _paper_model(sc.id_seed)
    cases = []
    for variant in ("consistent", "as-printed"):
        for k, E_u in enumerate(sc.E_u_sweep):
            d = wb.design_lqg(model, comp, E_u=E_u, eps=1e-3, variant=variant)
            eqs = _equations(d, f"paper {variant}, E_u = {E_u:g}")
            # The estimator equation does not depend on E_u: once per variant.
            for c in eqs if k == 0 else eqs[:1]:
                cases.append(dict(c, group="paper"))
    for par, factor in sc.perturbed:
        p = wb.two_mass_plant(**{par: factor})
        for E_u in sc.perturbed_E_u:
            d = wb.design_lqg(p, E_u=E_u, eps=1e-3)
            for c in _equations(d, f"plant {par} × {factor:g}, E_u = {E_u:g}"):
                cases.append(dict(c, group="perturbed plant"))
    # Badly scaled: x = D ξ with D = diag(2^k), k spread over ±scale_exponent (exact).
    d = wb.design_lqg(model, comp, E_u=1e-6, eps=1e-3)
    pr = d.problem
    n = pr.A.shape[0]
    ks = np.round(np.linspace(-sc.scale_exponent, sc.scale_exponent, n))
    D = 2.0 ** ks
    cases.append(dict(name=f"paper E_u = 1e-6 control, states scaled by 2^±{sc.scale_exponent}",
                      group="badly scaled", A=pr.A * D[None, :] / D[:, None],
                      B=pr.B / D[:, None], Q=pr.Q * np.outer(D, D), R=pr.R,
                      S=pr.S * D[:, None]))
    from scipy.linalg.tests.test_solvers import TestSolveDiscreteAre

    for j, label in ((15, "DAREX #12 (A entry 1e6)"), (16, "DAREX #13 (weights 1e6)"),
                     (17, "DAREX #14 (pole 1 − 1e-8)")):
        a, b, q, r, _ = TestSolveDiscreteAre.cases[j]
        a, b, q, r = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (a, b, q, r))
        cases.append(dict(name=label, group="badly scaled", A=a, B=b, Q=q, R=r,
                          S=np.zeros(b.shape)))
    return cases


def _try(fn):
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            out = fn()
            err = None
        except Exception as exc:  # every failure is recorded, never dropped
            out, err = None, f"{type(exc).__name__}: {' '.join(str(exc).split())[:160]}"
    return out, err, time.perf_counter() - t0


def run_case(case: dict, sc: Scenario) -> dict:
    A, B, Q, R, S = (case[k] for k in "ABQRS")
    sol = wb.solve_dare(A, B, Q, R, S, name=case["name"])
    X_ref, hist = dare_reference(A, B, Q, R, S, sol.X)
    nref = np.linalg.norm(X_ref)
    row = {"name": case["name"], "group": case["group"], "n": A.shape[0], "m": B.shape[1],
           "reference_residual": hist[-1], "closed_loop_rho": sol.spectral_radius}

    def record(key, X, err, t, extra=None):
        entry = {"error": err, "time_s": t}
        if X is not None and err is None:
            X = np.asarray(X, dtype=float)
            entry["relative_residual"] = dare_residual(A, B, Q, R, S, (X + X.T) / 2)[1]
            entry["P_error"] = float(np.linalg.norm(X - X_ref) / nref)
        entry.update(extra or {})
        row[key] = entry

    X, err, t = _try(lambda: scipy.linalg.solve_discrete_are(A, B, Q, R, s=S))
    record("scipy", X, err, t)
    out, err, t = _try(lambda: control.dare(A, B, Q, R, S))
    record("python_control", None if out is None else out[0], err, t)
    X, err, t = _try(lambda: wb.solve_dare(A, B, Q, R, S).X)
    record("workbench", X, err, t, {"method": sol.method, "scaling": sol.scaling,
                                    "accuracy_estimate": sol.accuracy_estimate})
    cert, err, t = _try(lambda: certify_dare(A, B, Q, R, S, P=sol.X, sdp=False))
    row["certificate"] = (cert.summary() if cert is not None else {"error": err})
    for key, kwargs in (("sdp_clarabel", dict(formulation="auto", solver="CLARABEL")),
                        ("sdp_scs", dict(formulation="auto", solver="SCS")),
                        ("sdp_naive", dict(formulation="naive", solver="CLARABEL"))):
        res, err, t = _try(lambda kw=kwargs: sdp_dare(A, B, Q, R, S, P_ref=sol.X, **kw))
        if res is not None and res.P is None:
            err = res.status
        record(key, None if res is None else res.P, err, t,
               {} if res is None else {"status": res.status, "formulation": res.formulation,
                                       "solve_time_s": res.solve_time_s,
                                       "iterations": res.iterations})
    return row


def _interior_width(A, B, Q, R, S, P):
    """Largest t with M(P') ⪰ t I and −2I ⪯ P' ⪯ 2I, in the conditioned (whitened) basis.

    A measure of how thin the LMI's feasible set is around its maximal point.
    """
    import cvxpy as cp

    from workbench.certificates import _complement, zero_cost_subspace

    n, m = B.shape
    V = zero_cost_subspace(A, Q, S)
    Tc = _complement(V, n)
    Ar, Br, Qr, Sr, Pr = Tc.T @ A @ Tc, Tc.T @ B, Tc.T @ Q @ Tc, Tc.T @ S, Tc.T @ P @ Tc
    w, U = np.linalg.eigh((Pr + Pr.T) / 2)
    w = np.abs(w)
    T = U / np.sqrt(np.maximum(w, 1e-9 * w.max()))
    G = R + Br.T @ Pr @ Br
    Uu = np.linalg.inv(np.linalg.cholesky((G + G.T) / 2)).T
    Ti = np.linalg.inv(T)
    Ah, Bh, Qh, Sh, Rh = Ti @ Ar @ T, Ti @ Br @ Uu, T.T @ Qr @ T, T.T @ Sr @ Uu, Uu.T @ R @ Uu
    nr = Ah.shape[0]
    X = cp.Variable((nr, nr), symmetric=True)
    t = cp.Variable()
    M12 = Ah.T @ X @ Bh + Sh
    M = cp.bmat([[Ah.T @ X @ Ah - X + Qh, M12], [M12.T, Rh + Bh.T @ X @ Bh]])
    prob = cp.Problem(cp.Maximize(t), [(M + M.T) / 2 >> t * np.eye(nr + m),
                                       X << 2 * np.eye(nr), X >> -2 * np.eye(nr)])
    prob.solve(solver="CLARABEL")
    return {"status": str(prob.status), "t_max": None if t.value is None else float(t.value)}


def estimator_analysis(sc: Scenario) -> dict:
    """Why the direct SDP formulations fail on the paper's estimator equation: thin LMI
    interior, ill-conditioned equation; and what each formulation returns."""
    _, model, comp = _paper_model(sc.id_seed)
    d = wb.design_lqg(model, comp, E_u=1e-6, eps=1e-3)
    pr = d.problem
    est = (pr.A.T, pr.C.T, pr.V, pr.W, pr.N)
    out = {"estimator_rho": d.estimator_riccati.spectral_radius,
           "control_rho": d.control_riccati.spectral_radius,
           "interior_estimator": _interior_width(*est, d.Y),
           "interior_control_E_u_1e-6": _interior_width(pr.A, pr.B, pr.Q, pr.R, pr.S, d.P),
           "estimator_accuracy_estimate": d.estimator_riccati.accuracy_estimate}
    # Sensitivity: relative data perturbations of 1e-10 (V on its support, W scaled).
    rng = np.random.default_rng(0)
    E = rng.standard_normal(pr.V.shape)
    E = (E + E.T) / 2 * (np.abs(pr.V) > 0)
    V2 = pr.V + 1e-10 * np.linalg.norm(pr.V) * E / np.linalg.norm(E)
    Y1 = wb.solve_dare(pr.A.T, pr.C.T, V2, pr.W, pr.N).X
    Y2 = wb.solve_dare(pr.A.T, pr.C.T, pr.V, pr.W * (1 + 1e-10), pr.N).X
    nY = np.linalg.norm(d.Y)
    out["sensitivity_1e-10"] = {"V_perturbed": float(np.linalg.norm(Y1 - d.Y) / nY),
                                "W_scaled": float(np.linalg.norm(Y2 - d.Y) / nY)}
    attempts = []
    for form, solver in (("auto", "CLARABEL"), ("naive", "CLARABEL"), ("auto", "SCS")):
        res = sdp_dare(*est, P_ref=d.Y, formulation=form, solver=solver)
        err = (float(np.linalg.norm(res.P - d.Y) / nY) if res.P is not None else None)
        attempts.append({"formulation": form, "solver": solver, "status": res.status,
                         "tried": list(res.attempts) or [res.formulation], "P_error": err})
    out["sdp_attempts"] = attempts
    return out


def _random_problem(n, seed):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= 1.2 / max(abs(np.linalg.eigvals(A)))
    m = max(1, n // 4)
    B = rng.standard_normal((n, m))
    Cq = rng.standard_normal((max(1, n // 2), n))
    return A, B, Cq.T @ Cq + 1e-3 * np.eye(n), np.eye(m)


def timing(sc: Scenario, quick: bool) -> dict:
    rows = []
    for n in sc.timing_n:
        A, B, Q, R = _random_problem(n, sc.timing_seed * 1000 + n)
        X = wb.solve_dare(A, B, Q, R).X
        row = {"n": n}
        for key, form in (("sdp", "auto"), ("naive", "naive")):
            if key == "naive" and (n > sc.naive_max_n or (quick and n > 24)):
                row[key] = None
                continue
            res, err, t = _try(lambda f=form, A=A, B=B, Q=Q, R=R, X=X: sdp_dare(
                A, B, Q, R, None, P_ref=X, formulation=f))
            P = None if res is None else res.P
            row[key] = {"status": None if res is None else res.status, "error": err,
                        "wall_s": t, "solve_s": None if res is None else res.solve_time_s,
                        "iterations": None if res is None else res.iterations,
                        "formulation": None if res is None else res.formulation,
                        "P_error": (float(np.linalg.norm(P - X) / np.linalg.norm(X))
                                    if P is not None else None)}
        rows.append(row)
    closed = []
    for n in sc.closed_form_n:
        A, B, Q, R = _random_problem(n, sc.timing_seed * 1000 + n)
        X = wb.solve_dare(A, B, Q, R).X
        certify_dare(A, B, Q, R, P=X, sdp=False)  # warm-up (imports, BLAS threads)
        t0 = time.perf_counter()
        cert = certify_dare(A, B, Q, R, P=X, sdp=False)
        closed.append({"n": n, "time_s": time.perf_counter() - t0,
                       "closed_form_time_s": cert.closed_form_time_s,
                       "certified": cert.certified, "relative_gap": cert.relative_gap})
    return {"sdp": rows, "closed_form": closed}


METHODS = (("scipy", "scipy solve_discrete_are"), ("python_control", "python-control dare"),
           ("workbench", "workbench solve_dare"), ("sdp_clarabel", "SDP Clarabel (workbench)"),
           ("sdp_scs", "SDP SCS (workbench)"), ("sdp_naive", "SDP naive cvxpy + Clarabel"))


def _cell(entry, key):
    if entry.get("error"):
        return "fails"
    v = entry.get(key)
    return "—" if v is None else fmt(v, 2)


def _figures(out: Path, suite: list, tim: dict):
    fig, ax = plt.subplots(figsize=(9, 4.2), layout="constrained")
    x = np.arange(len(suite))
    markers = "osD^vx"
    for k, (key, label) in enumerate(METHODS):
        ys = [r[key].get("P_error", np.nan) if not r[key].get("error") else np.nan for r in suite]
        ys = np.clip(np.asarray(ys, dtype=float), 1e-17, 1.0)  # > 1 drawn at 1
        ax.semilogy(x + (k - 2.5) * 0.1, ys, markers[k], ms=4, label=label)
        fails = [i for i, r in enumerate(suite) if r[key].get("error")]
        if fails:
            ax.semilogy(np.asarray(fails) + (k - 2.5) * 0.1, np.full(len(fails), 3.0),
                        markers[k], ms=4, color=f"C{k}", mfc="none")
    ax.axhline(1e-7, color="k", ls=":", lw=1)
    ax.set_xticks(x, [f"{i + 1}" for i in x], fontsize=7)
    ax.set_xlabel("case (numbered as in the report's table)")
    ax.set_ylabel("‖P − P_ref‖ / ‖P_ref‖")
    ax.set_ylim(1e-17, 10)
    ax.set_title("P error on the hard suite (errors > 1 drawn at 1; open markers at 3: failed)")
    ax.legend(fontsize=7, ncol=3, loc="lower left")
    save_figure(fig, out / "fig_suite_errors.png")

    fig, ax = plt.subplots(figsize=(7, 4.2), layout="constrained")
    rows = tim["sdp"]
    for key, style, label in (("sdp", "o-", "SDP, workbench formulation (Clarabel)"),
                              ("naive", "s--", "SDP, naive cvxpy + Clarabel")):
        pts = [(r["n"], r[key]["solve_s"]) for r in rows if r[key] and r[key]["solve_s"]]
        if pts:
            ax.loglog(*zip(*pts, strict=True), style, label=label + " (solver time)")
    cf = tim["closed_form"]
    ax.loglog([c["n"] for c in cf], [c["time_s"] for c in cf], "^-",
              label="closed-form dual certificate")
    ax.axhline(1.0, color="k", ls=":", lw=1)
    ax.set_xlabel("states n (inputs n/4)")
    ax.set_ylabel("time (s)")
    ax.set_title("Certificate cost against problem size (random stabilizable systems)")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    save_figure(fig, out / "fig_time_vs_n.png")


def _report(sc, s) -> str:
    suite, tim = s["suite"], s["timing"]
    lines = [
        "# DARE solvers against SDP certificates",
        "",
        "Generated by `studies/dare_vs_sdp.py`; every number is in `summary.json`. Errors are "
        "relative Frobenius-norm differences to a reference solution obtained by Newton "
        "refinement with residuals evaluated in 40-digit arithmetic "
        "(`workbench.riccati.dare_reference`); residuals are the relative DARE residual of "
        "`workbench.riccati.dare_residual` in the user's basis. 'fails' means the method raised "
        "or returned nothing (the reason is in the failure list below).",
        "",
        "## The hard suite",
        "",
    ]
    head = ["#", "case", "n", "ρ(A+BK)"]
    for _, label in METHODS:
        head += [f"{label}: residual", "P error"]
    rows = []
    for i, r in enumerate(suite):
        row = [i + 1, r["name"], r["n"], f"{r['closed_loop_rho']:.10f}"]
        for key, _ in METHODS:
            row += [_cell(r[key], "relative_residual"), _cell(r[key], "P_error")]
        rows.append(row)
    lines += [markdown_table(head, rows), ""]
    wbres = [r["workbench"]["relative_residual"] for r in suite]
    lines += [
        f"The workbench's `solve_dare` reaches a relative residual of at most {fmt(max(wbres))} "
        f"on all {len(suite)} cases (target ≤ 1e-12) and a P error of at most "
        f"{fmt(max(r['workbench']['P_error'] for r in suite))}.",
        "",
        "![P errors](fig_suite_errors.png)",
        "",
        "*P error of each method on each case of the table (log scale; dotted: 1e-7; errors "
        "above 1, such as SCS's 'optimal_inaccurate' answers on the estimator equations, are "
        "drawn at 1). Open markers at the top: the method failed on that case.*",
        "",
        "### Failures, every one",
        "",
    ]
    fails = [(i + 1, r["name"], label, r[key]["error"]) for i, r in enumerate(suite)
             for key, label in METHODS if r[key].get("error")]
    lines += [markdown_table(["#", "case", "method", "what happened"], fails) if fails
              else "None.", ""]
    lines += [
        "### Closed-form dual certificate of the workbench solution",
        "",
        markdown_table(["#", "case", "verdict", "λ_min(M(P))/‖M‖", "gap / tr P", "time (ms)"],
                       [[i + 1, r["name"], r["certificate"].get("verdict", "error")[:60],
                         fmt(r["certificate"].get("min_eig_rel", np.nan), 2),
                         fmt(r["certificate"].get("relative_gap", np.nan), 2),
                         fmt(1e3 * r["certificate"].get("closed_form_time_s", np.nan), 2)]
                        for i, r in enumerate(suite)]),
        "",
    ]
    paper_sdp = [r for r in suite if r["group"] == "paper"]
    ctrl = [r for r in paper_sdp if r["name"].endswith("control")]
    est = [r for r in paper_sdp if r["name"].endswith("estimator")]
    ea = s["estimator_analysis"]
    att = "; ".join(f"{a['solver']} {a['formulation']}: {a['status'].split(':')[0]}"
                    + (f" (differs from solve_dare's Y by {fmt(a['P_error'], 2)})"
                       if a["P_error"] is not None else "")
                    + f" [{', '.join(t.split(':')[0] for t in a['tried'])}]"
                    for a in ea["sdp_attempts"])
    lines += [
        "## The paper's problems",
        "",
        f"Control equations ({len(ctrl)} cases, E_u from 1e-2 to 1e-7, both variants): the "
        "workbench SDP (Clarabel) has status "
        + ", ".join(sorted({r['sdp_clarabel'].get('status') or 'fails' for r in ctrl}))
        + " and a P error of at most "
        + fmt(max(r["sdp_clarabel"].get("P_error", np.inf) for r in ctrl))
        + f", in at most {fmt(max(r['sdp_clarabel']['time_s'] for r in ctrl))} s wall time each "
        "(cvxpy compilation included). The naive SDP fails on "
        f"{sum(1 for r in ctrl if r['sdp_naive'].get('error'))} of them.",
        "",
        f"Estimator equations ({len(est)} cases): every formulation that solves for P "
        "itself fails, and the workbench SDP falls back to the centered formulation (the SDP "
        "in the correction around re-centered iterates, residual in extended precision, "
        "`workbench.certificates` step 4): "
        + "; ".join(f"{r['name']}: {r['sdp_clarabel'].get('status') or 'fails'}, "
                    f"{r['sdp_clarabel'].get('formulation', '')}, P error "
                    f"{fmt(r['sdp_clarabel'].get('P_error', np.nan), 2)} against the 40-digit "
                    f"reference (solve_dare: {fmt(r['workbench'].get('P_error', np.nan), 2)}), "
                    f"{fmt(r['sdp_clarabel']['time_s'], 2)} s wall time"
                    for r in est)
        + f". Attempt by attempt on the consistent design at E_u = 1e-6: {att}. Why the "
        f"direct formulations fail: the estimator's closed loop has a pole at "
        f"{ea['estimator_rho']:.10f} (the W_r zero at z = 1 seen through ε = 1e-3 measurement "
        "noise). Along that mode the LMI's interior is thin: the largest t with M(P) ⪰ t I and "
        "−2I ⪯ P ⪯ 2I (whitened basis) is "
        f"{fmt(ea['interior_estimator']['t_max'], 2)}, against "
        f"{fmt(ea['interior_control_E_u_1e-6']['t_max'], 2)} for the control equation at "
        "E_u = 1e-6 (closed-loop pole "
        f"{ea['control_rho']:.4f}). The equation itself is ill-conditioned: relative "
        "perturbations of 1e-10 in its data move Y by "
        f"{fmt(ea['sensitivity_1e-10']['V_perturbed'], 2)} (V) and "
        f"{fmt(ea['sensitivity_1e-10']['W_scaled'], 2)} (W), and solve_dare's own accuracy "
        f"estimate is {fmt(ea['estimator_accuracy_estimate'], 2)}: an interior-point method "
        "whose iterates are infeasible by 1e-10 of the data cannot resolve it. The centered "
        "formulation evaluates the constant part of the LMI (the Riccati residual of the "
        "center) in long double in the user's coordinates and gives Clarabel only the "
        "correction, scaled to order one. Scaling by the residual δ widens the interior to "
        "t/δ, so it converges when the center is within about 1e-9 to 1e-8 of the solution "
        "(solve_dare's Y is) and fails, never agrees, from a 1e-6 wrong one "
        "(tests/test_certificates.py).",
        "",
        "## Cost against size",
        "",
    ]
    rows = []
    for r in tim["sdp"]:
        def c(e):
            if e is None:
                return ["not run", "", ""]
            return [fmt(e["solve_s"], 3) if e["solve_s"] else "fails", e["status"] or "fails",
                    fmt(e["P_error"], 2) if e["P_error"] is not None else "—"]
        rows.append([r["n"], *c(r["sdp"]), *c(r["naive"])])
    lines += [markdown_table(["n", "workbench SDP solver time (s)", "status", "P error",
                              "naive SDP solver time (s)", "status", "P error"], rows), ""]
    last = [r for r in tim["sdp"] if r["naive"] and r["naive"]["solve_s"]]
    if last:
        r = last[-1]
        lines += [f"At n = {r['n']} the workbench formulation takes "
                  f"{fmt(r['sdp']['solve_s'], 3)} s "
                  f"of solver time against {fmt(r['naive']['solve_s'], 3)} s for the naive one: "
                  f"{r['naive']['solve_s'] / r['sdp']['solve_s']:.1f}× faster (target 4×), with "
                  f"P error {fmt(r['sdp']['P_error'], 2)} against "
                  f"{fmt(r['naive']['P_error'], 2)}.", ""]
    cf = tim["closed_form"]
    lines += [
        markdown_table(["n", "closed-form certificate (s)", "certified", "gap / tr P"],
                       [[c["n"], fmt(c["time_s"], 3), c["certified"], fmt(c["relative_gap"], 2)]
                        for c in cf]),
        "",
        f"The closed-form certificate at n = {cf[-1]['n']} takes {fmt(cf[-1]['time_s'], 3)} s "
        "(target < 1 s).",
        "",
        "![time against n](fig_time_vs_n.png)",
        "",
        "*Solver time of the primal SDP (workbench formulation: whitened basis up to 16 states, "
        "block-diagonal above; naive: the LMI as written) and wall time of the closed-form "
        "dual certificate, against the number of states (log-log; dotted: 1 s).*",
        "",
        "## Why the workbench formulation works",
        "",
        "The primal LMI `M(P) ⪰ 0` is singular at the solution. Three things make it solvable "
        "on the paper's control equations (P error ≤ "
        + fmt(max(r["sdp_clarabel"].get("P_error", np.inf) for r in ctrl), 2)
        + " above): removing the states with zero cost-to-go (the largest "
        "A-invariant subspace in ker [Q; Sᵀ]: the G_bp and W_b states of the control equation), "
        "where P = 0 and the LMI has no interior; a basis in which the reference solution is "
        "of order one (whitening P_ref for small problems, a block-diagonal basis of A with "
        "Jacobi scaling above 16 states, whose sparsity cuts the LMI's coefficient matrix from "
        "O(n⁴) to O(n²m) entries); and inputs scaled so that R + BᵀP_ref B = I, which puts the "
        "E_u² = 1e-14 input weight and the state weights on one scale. The reference only "
        "chooses the basis: a 1 % wrong reference still gives the right P "
        "(tests/test_certificates.py).",
        "",
        "## Reproducibility",
        "",
        f"Seeds: identification {sc.id_seed}, timing systems {sc.timing_seed}. Python "
        f"{s['environment']['python']}; "
        + ", ".join(f"{k} {v}" for k, v in s["environment"]["packages"].items()) + ". "
        "Times are wall-clock on this machine and vary from run to run.",
        "",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--quick", action="store_true",
                        help="skip the naive SDP above n = 24 (minutes otherwise)")
    args = parser.parse_args(argv)
    sc = Scenario()
    out = args.out if args.out is not None else report_dir(sc.name)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    suite = [run_case(c, sc) for c in hard_suite(sc)]
    est = estimator_analysis(sc)
    tim = timing(sc, args.quick)
    s = {"scenario": asdict(sc), "suite": suite, "timing": tim, "estimator_analysis": est,
         "environment": environment(),
         "quick": args.quick, "wall_time_s": time.perf_counter() - t0}
    _figures(out, suite, tim)
    write_outputs(out, s, _report(sc, s))
    print(f"wrote {out} in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
