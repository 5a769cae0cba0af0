"""Every check that can turn a DARE certificate into "rejected" is taken by a test: each test
feeds exactly one defect (a wrong SDP answer injected beside a correct P, no SDP answer, a wrong
dual, a non-PSD M(P), a non-stabilizing P, a P off by a small relative error) and asserts the
verdict and its reason.  A certificate whose check were disabled would pass one of these.
"""

import dataclasses

import numpy as np
import pytest

import workbench as wb
from workbench import certificates
from workbench.certificates import certify_dare


@pytest.fixture(scope="module")
def equation():
    rng = np.random.default_rng(11)
    n, m = 5, 2
    A = rng.standard_normal((n, n))
    A *= 1.1 / max(abs(np.linalg.eigvals(A)))  # unstable: the solution must stabilize it
    B = rng.standard_normal((n, m))
    Q, R = np.eye(n), np.eye(m)
    S = np.zeros((n, m))
    P = wb.solve_dare(A, B, Q, R).X
    return A, B, Q, R, S, P


def test_the_correct_solution_is_certified(equation):
    A, B, Q, R, S, P = equation
    cert = certify_dare(A, B, Q, R, S, P=P)
    assert cert.certified, cert.verdict
    assert cert.sdp_difference < 1e-7
    assert abs(cert.sdp_min_eig_rel) < 1e-7  # the SDP's answer is checked independently
    # the summary (what reports print) carries the certificate's and its SDP's numbers as they are
    s = cert.summary()
    assert s["certified"] is True and s["verdict"] == cert.verdict
    assert s["sdp_difference"] == cert.sdp_difference and s["residual"] == cert.residual
    sdp = cert.sdp
    assert (s["sdp_status"], s["sdp_solver"], s["sdp_iterations"], s["sdp_reduced_states"]) == (
        sdp.status, sdp.solver, sdp.iterations, sdp.reduced_states)
    assert s["sdp_solve_time_s"] == sdp.solve_time_s > 0
    assert s["sdp_wall_time_s"] == sdp.wall_time_s >= sdp.solve_time_s


def _inject_sdp(monkeypatch, transform):
    real = certificates.sdp_dare

    def wrong(*args, **kwargs):
        res = real(*args, **kwargs)
        return dataclasses.replace(res, P=transform(res.P))

    monkeypatch.setattr(certificates, "sdp_dare", wrong)


def test_a_wrong_sdp_answer_beside_a_correct_P_is_rejected(equation, monkeypatch):
    A, B, Q, R, S, P = equation
    _inject_sdp(monkeypatch, lambda X: X * (1 + 1e-5))
    cert = certify_dare(A, B, Q, R, S, P=P)
    assert not cert.certified
    assert "the SDP's P differs from P by 1.00e-05" in cert.verdict
    assert cert.verdict.count(";") == 0  # that is the only reason


def test_an_sdp_answer_outside_the_lmi_is_seen_by_the_independent_check(equation, monkeypatch):
    A, B, Q, R, S, P = equation
    _inject_sdp(monkeypatch, lambda X: X + 1e-3 * np.eye(X.shape[0]))
    cert = certify_dare(A, B, Q, R, S, P=P)
    assert not cert.certified
    assert cert.sdp_min_eig_rel < -1e-6  # M(P_sdp) has a negative eigenvalue
    assert cert.sdp_residual > 1e-6


def test_no_sdp_answer_is_rejected(equation, monkeypatch):
    A, B, Q, R, S, P = equation
    real = certificates.sdp_dare
    monkeypatch.setattr(certificates, "sdp_dare", lambda *a, **k: dataclasses.replace(
        real(*a, **k), P=None, status="infeasible"))
    cert = certify_dare(A, B, Q, R, S, P=P)
    assert not cert.certified and "the SDP returned no solution (infeasible)" in cert.verdict


def test_a_wrong_dual_is_rejected(equation, monkeypatch):
    A, B, Q, R, S, P = equation
    real = certificates.solve_stein
    monkeypatch.setattr(certificates, "solve_stein", lambda Acl, Qs: 1.01 * real(Acl, Qs))
    cert = certify_dare(A, B, Q, R, S, P=P, sdp=False)
    assert not cert.certified
    assert "the dual certificate is not accurate" in cert.verdict
    assert cert.dual_residual > 1e-4


def test_a_P_below_the_solution_violates_the_lmi(equation):
    A, B, Q, R, S, P = equation
    cert = certify_dare(A, B, Q, R, S, P=P * (1 + 1e-3), sdp=False)
    assert not cert.certified
    assert "M(P) is not positive semidefinite" in cert.verdict


def test_a_non_stabilizing_P_has_no_dual(equation):
    A, B, Q, R, S, _ = equation
    cert = certify_dare(A, B, Q, R, S, P=np.zeros_like(A), sdp=False)
    assert not cert.certified
    assert "P is not stabilizing" in cert.verdict
    assert cert.spectral_radius >= 1


def test_a_slightly_wrong_P_fails_the_duality_gap(equation):
    """1e-6 below the solution keeps M(P) feasible to the tolerance but not the gap."""
    A, B, Q, R, S, P = equation
    cert = certify_dare(A, B, Q, R, S, P=P * (1 - 1e-6), sdp=False)
    assert not cert.certified
    assert "duality gap" in cert.verdict
    assert cert.relative_gap > certificates.TOLERANCES["gap"]


def _failing_attempts(monkeypatch, n):
    """sdp_dare's 'auto' plan with every attempt failing: which attempts, in which order."""
    calls = []

    def single(A, B, Q, R, S, P_ref, formulation, solver, tol, floor, prescale, max_iter,
               verbose):
        calls.append((formulation, floor, prescale))
        return certificates.SdpResult(P=None, status="solver_error (injected)", solver=solver,
                                      solve_time_s=0.0, wall_time_s=0.0, iterations=None,
                                      formulation=formulation, reduced_states=0)

    monkeypatch.setattr(certificates, "_sdp_single", single)
    A = 0.5 * np.eye(n)
    res = certificates.sdp_dare(A, np.ones((n, 1)), np.eye(n), np.eye(1), P_ref=np.eye(n))
    return calls, res


def test_the_auto_plan_falls_back_through_every_formulation(monkeypatch):
    # Small problems: whitened, the same Jacobi-scaled, a lower floor, structured (scaled),
    # then the centered one; large ones: structured first. When none reports "optimal" the
    # plan runs once more after balancing, and every attempt is listed.
    plan = [("whitened", 1e-9, False), ("whitened", 1e-9, True), ("whitened", 1e-12, False),
            ("structured", 1e-9, True), ("centered", 1e-9, False)]
    calls, res = _failing_attempts(monkeypatch, 3)
    assert calls == plan + plan
    assert res.status.startswith("solver_error") and res.formulation == "balanced, whitened"
    assert res.attempts == tuple(f"{f}: solver_error (injected)" for f, _, _ in plan) + tuple(
        f"balanced, {f}: solver_error (injected)" for f, _, _ in plan)
    calls, _ = _failing_attempts(monkeypatch, certificates.AUTO_WHITENED_MAX_STATES + 1)
    big = [("structured", 1e-9, True), ("whitened", 1e-9, False), ("centered", 1e-9, False)]
    assert calls == big + big


def test_the_jacobi_scaled_attempt_is_labelled_so(equation):
    A, B, Q, R, S, P = equation
    plain = certificates._sdp_single(A, B, Q, R, S, P, "whitened", "CLARABEL", 1e-10, 1e-9,
                                     False, 400, False)
    scaled = certificates._sdp_single(A, B, Q, R, S, P, "whitened", "CLARABEL", 1e-10, 1e-9,
                                      True, 400, False)
    assert plain.formulation == "whitened (floor 1e-09)"
    assert scaled.formulation == "whitened (floor 1e-09, Jacobi-scaled)"
    with pytest.raises(wb.InputError, match=r"formulation should be one of .*; got 'qr'"):
        certificates._sdp_single(A, B, Q, R, S, P, "qr", "CLARABEL", 1e-10, 1e-9, False, 400,
                                 False)


def test_solve_problem_keeps_cvxpy_s_inaccuracy_warning_out_of_the_users_way():
    # The status records an inaccurate solution and every answer is checked independently,
    # so cvxpy's "Solution may be inaccurate" warning is not passed on; other warnings are.
    import warnings

    class Problem:
        status = "optimal_inaccurate"

        def solve(self, **kw):
            warnings.warn("Solution may be inaccurate. Try another solver, adjusting the solver "
                          "settings, or solve with verbose=True for more information.",
                          UserWarning, stacklevel=2)
            warnings.warn("another warning", UserWarning, stacklevel=2)

    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        status, _ = certificates.solve_problem(Problem(), "SCS")
    assert status == "optimal_inaccurate"
    assert [str(w.message) for w in seen] == ["another warning"]


@pytest.mark.parametrize("formulation, solver, options", [
    ("whitened", "CLARABEL", dict(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10,
                                  tol_ktratio=1e-8, max_iter=400)),
    ("structured", "SCS", dict(eps_abs=1e-10, eps_rel=1e-10, max_iters=20_000)),
    ("naive", "CLARABEL", {}), ("naive", "SCS", {}),  # the baseline: the solver's defaults
])
def test_solver_options_per_formulation(formulation, solver, options):
    assert certificates._solver_options(formulation, solver, 1e-10, 400) == options


def test_solve_problem_passes_the_time_left_to_clarabel():
    seen = {}

    class Problem:
        status = "optimal"

        def solve(self, **kw):
            seen.update(kw)

    with certificates.time_limit(30.0):
        certificates.solve_problem(Problem(), "CLARABEL", max_iter=10)
    assert seen["solver"] == "CLARABEL" and seen["max_iter"] == 10
    assert 0 < seen["time_limit"] <= 30.0
    seen.clear()
    certificates.solve_problem(Problem(), "CLARABEL")  # no deadline: no limit passed
    assert "time_limit" not in seen


def test_a_reference_that_cannot_be_balanced_ends_the_plan_after_the_first_pass(monkeypatch):
    # The second pass needs the balancing of P_ref's closed loop; when that fails (a P_ref
    # with R + BᵀP_ref B singular, say), the first pass's answer is returned as it is.
    def no_balancing(*args):
        raise np.linalg.LinAlgError("injected")

    monkeypatch.setattr(certificates, "balancing_scales", no_balancing)
    calls, res = _failing_attempts(monkeypatch, 3)
    assert len(calls) == 5 and res.status == "solver_error (injected)"
    assert res.formulation == "whitened" and res.attempts == tuple(
        f"{f}: solver_error (injected)" for f in ("whitened", "whitened", "whitened",
                                                   "structured", "centered"))


def test_a_failed_plan_keeps_the_first_answer_with_every_attempt(monkeypatch):
    # Every attempt returns a P but none reports "optimal": the user's-basis answer is kept
    # (its P is checked independently later) and the attempts of both passes are listed.
    def single(A, B, Q, R, S, P_ref, formulation, solver, tol, floor, prescale, max_iter,
               verbose):
        return certificates.SdpResult(P=np.eye(A.shape[0]), status="optimal_inaccurate",
                                      solver=solver, solve_time_s=0.0, wall_time_s=0.0,
                                      iterations=None, formulation=formulation,
                                      reduced_states=0)

    monkeypatch.setattr(certificates, "_sdp_single", single)
    res = certificates.sdp_dare(0.5 * np.eye(3), np.ones((3, 1)), np.eye(3), np.eye(1),
                                P_ref=np.eye(3))
    assert res.formulation == "whitened" and res.status == "optimal_inaccurate"
    assert len(res.attempts) == 10 and res.attempts[5].startswith("balanced, whitened")


def test_every_failed_check_is_listed_in_the_verdict(equation, monkeypatch):
    # A P too large (M(P) not PSD) with a wrong dual: both reasons, in order, "; "-separated.
    A, B, Q, R, S, P = equation
    real = certificates.solve_stein
    monkeypatch.setattr(certificates, "solve_stein", lambda Acl, Qs: 1.01 * real(Acl, Qs))
    cert = certify_dare(A, B, Q, R, S, P=P * (1 + 1e-3), sdp=False)
    assert cert.verdict.startswith("rejected: ")
    reasons = cert.verdict.removeprefix("rejected: ").split("; ")
    # measured: M(P) not PSD, the duality gap, the dual's accuracy, in that order
    assert [r.split(" (")[0].split(" = ")[0] for r in reasons] == [
        "M(P) is not positive semidefinite", "duality gap tr(W Res)/tr(P)",
        "the dual certificate is not accurate"]


@pytest.mark.parametrize("reported", [None, 7])
def test_centered_sdp_counts_the_iterations_the_solver_reports(equation, monkeypatch,
                                                               reported):
    # a solver that reports no iteration count adds none (not one per centering step)
    from workbench import certificates

    A, B, Q, R, S, P = equation
    monkeypatch.setattr(certificates, "_solver_stats", lambda prob: (0.01, reported))
    res = certificates.sdp_dare(A, B, Q, R, S, P_ref=P, formulation="centered")
    steps = int(res.formulation.split("; ")[1].split(" step")[0])
    assert steps >= 1 and res.solve_time_s == pytest.approx(0.01 * steps)
    assert res.iterations == (0 if reported is None else reported * steps)


def test_complementarity_is_normalized_and_sees_a_wrong_P(equation):
    # ‖M(P) Z‖ / (‖M(P)‖ ‖Z‖) lies in [0, 1] (submultiplicativity); it vanishes with the
    # residual at the solution and grows with the error of P. Measured: 4.2e-17 at the solution,
    # 1.8e-5 with P × 1.001, 8.5e-4 with P × 1.05.
    A, B, Q, R, S, P = equation
    exact = certify_dare(A, B, Q, R, S, P=P, sdp=False).complementarity
    near = certify_dare(A, B, Q, R, S, P=1.001 * P, sdp=False).complementarity
    off = certify_dare(A, B, Q, R, S, P=1.05 * P, sdp=False).complementarity
    assert 0 <= exact < 1e-14
    assert 5e-6 < near < 5e-5 and 3e-4 < off < 3e-3


def test_the_h2_lmi_answer_is_checked_against_its_own_lmi(monkeypatch):
    """stability._h2_lmi recomputes X − ÂXÂᵀ − B̂B̂ᵀ from the solver's X: an X shrunk by 10 %
    after the solve (the optimum sits on the cone's boundary, so it leaves it by about
    0.1 B̂B̂ᵀ) is refused, while the untouched answer gives the Lyapunov H2 norm."""
    from workbench import stability
    from workbench.lmi_synthesis import h2_norm
    from workbench.lyapunov import solve_stein

    A = np.array([[0.9, 0.2], [0.0, 0.7]])
    B = np.array([[1.0], [0.5]])
    C = np.array([[1.0, -1.0]])
    D = np.zeros((1, 1))
    W = solve_stein(A, B @ B.T)
    value, status, _ = stability._h2_lmi(A, B, C, D, W, 1e-9)
    assert value == pytest.approx(h2_norm(A, B, C), rel=1e-6)
    solve = stability.solve_problem

    def shrunk(prob, solver, **opts):
        out = solve(prob, solver, **opts)
        X = prob.variables()[0]
        X.value = 0.9 * X.value
        return out

    monkeypatch.setattr(stability, "solve_problem", shrunk)
    value, status, _ = stability._h2_lmi(A, B, C, D, W, 1e-9)
    assert np.isnan(value) and status.endswith("(fails the independent feasibility check)")


def test_a_P_that_makes_R_plus_BtPB_singular_is_rejected_not_an_exception():
    """G = R + BᵀPB = 0 for this P: no gain K exists, and the verdict says the P is not
    stabilizing (the gain is taken as NaN) instead of raising numpy's LinAlgError."""
    A = np.array([[0.5, 0.1], [0.0, 0.4]])
    B = np.array([[1.0], [0.0]])
    cert = certify_dare(A, B, np.eye(2), np.array([[1.0]]), P=np.diag([-1.0, 0.0]), sdp=False)
    assert not cert.certified
    assert cert.verdict.startswith("rejected: P is not stabilizing (spectral radius of A + BK "
                                   "inf)")


def test_an_sdp_answer_that_makes_R_plus_BtPB_singular_has_an_infinite_residual(monkeypatch):
    """The SDP's answer is checked independently through its Riccati residual, which needs
    (R + BᵀP_sdp B)⁻¹: an answer for which it is exactly singular is reported with residual inf
    (and rejected for its distance from P), not raised as numpy's LinAlgError."""
    A = np.array([[0.5, 0.1], [0.0, 0.4]])
    B = np.array([[1.0], [0.0]])
    Q, R, S = np.eye(2), np.array([[1.0]]), np.zeros((2, 1))
    P = wb.solve_dare(A, B, Q, R).X
    _inject_sdp(monkeypatch, lambda X: np.diag([-1.0, 0.0]))  # R + BᵀPB = 1 − 1 = 0
    cert = certify_dare(A, B, Q, R, S, P=P)
    assert not cert.certified and cert.sdp_residual == float("inf")
    assert cert.verdict.startswith("rejected: the SDP's P differs from P by ")
    assert cert.verdict.count(";") == 0


@pytest.mark.parametrize("formulation", ["whitened", "centered", "structured"])
def test_the_conditioned_basis_whitens_P_or_only_its_diagonal(equation, formulation):
    # The whitened and centered SDPs work in the basis where P_ref is the identity (T from its
    # eigendecomposition: Tᵀ P_ref T = I); the structured one in a block-diagonal basis of A
    # scaled to a unit diagonal of Tᵀ P_ref T only.  Both scale the inputs so that
    # Uᵀ (R + BᵀP_ref B) U = I.
    A, B, Q, R, S, P = equation
    (As, Bs, Qs, Rs, Ss, Ps), d, Tc, T, U = certificates._conditioned_basis(
        A, B, Q, R, S, P, formulation, 1e-9, True)
    assert np.all(np.log2(d) == np.round(np.log2(d)))  # exact powers of two
    np.testing.assert_array_equal(Ps, P * np.outer(d, d))
    M = T.T @ (Tc.T @ Ps @ Tc) @ T
    np.testing.assert_allclose(np.diag(M), 1.0, rtol=0, atol=1e-12)
    off = np.abs(M - np.diag(np.diag(M))).max()
    if formulation == "structured":
        assert off > 1e-3  # only the diagonal is scaled
    else:
        assert off < 1e-12
    Br = Tc.T @ Bs
    np.testing.assert_allclose(U.T @ (Rs + Br.T @ (Tc.T @ Ps @ Tc) @ Br) @ U, np.eye(2),
                               rtol=0, atol=1e-12)


def _captured_problem(monkeypatch, formulation):
    rng = np.random.default_rng(0)
    n, m = 10, 2
    A = 0.9 * np.linalg.qr(rng.standard_normal((n, n)))[0]
    B = rng.standard_normal((n, m))
    P = wb.riccati.solve_dare(A, B, np.eye(n), np.eye(m)).X
    seen = {}
    solve = certificates.solve_problem

    def capture(prob, solver, **opts):
        seen["prob"] = prob
        return solve(prob, solver, **opts)

    monkeypatch.setattr(certificates, "solve_problem", capture)
    certificates.sdp_dare(A, B, np.eye(n), np.eye(m), P_ref=P, formulation=formulation)
    return seen["prob"].get_problem_data("CLARABEL")[0]["A"]


def test_the_structured_formulation_hands_the_solver_a_sparse_lmi(monkeypatch):
    """What makes "structured" fast: the LMI's coefficient matrix keeps the block structure
    (measured: 676 nonzeros against 4290 for the naive form, n = 10, m = 2)."""
    structured = _captured_problem(monkeypatch, "structured")
    naive = _captured_problem(monkeypatch, "naive")
    assert structured.shape == naive.shape
    assert structured.nnz < 0.3 * naive.nnz


def test_sdp_dare_verbose_shows_the_solver_log(capfd):
    A = np.array([[0.5, 0.1], [0.0, 0.4]])
    B = np.array([[1.0], [0.5]])
    P = wb.riccati.solve_dare(A, B, np.eye(2), np.eye(1)).X
    certificates.sdp_dare(A, B, np.eye(2), np.eye(1), P_ref=P, verbose=False)
    assert "Clarabel" not in capfd.readouterr().out
    certificates.sdp_dare(A, B, np.eye(2), np.eye(1), P_ref=P, verbose=True)
    assert "Clarabel" in capfd.readouterr().out


def test_a_solver_that_stops_without_a_solution_gives_a_status_not_an_exception():
    import cvxpy as cp

    class Problem:
        status = None

        def solve(self, **kw):
            raise cp.error.SolverError("Solver 'CLARABEL' failed.")

    status, wall = certificates.solve_problem(Problem(), "CLARABEL")
    assert status == "solver_error (CLARABEL stopped without a solution)" and wall >= 0


def test_centered_sdp_adds_the_solver_time_of_every_step(equation, monkeypatch):
    # with the step tolerance at zero the centering runs all its steps (or stops where the
    # solver returns nothing); the time is the sum over the steps, not the last one's
    from workbench import certificates

    A, B, Q, R, S, P = equation
    monkeypatch.setattr(certificates, "_solver_stats", lambda prob: (0.01, 3))
    monkeypatch.setattr(certificates, "CENTERED_STEP_TOL", 0.0)
    res = certificates.sdp_dare(A, B, Q, R, S, P_ref=P, formulation="centered")
    steps = int(res.formulation.split("; ")[1].split(" step")[0])
    assert steps >= 2
    assert res.solve_time_s == pytest.approx(0.01 * steps) and res.iterations == 3 * steps


def test_centered_sdp_leaves_out_the_steps_whose_time_the_solver_does_not_report(
        equation, monkeypatch):
    # a step whose solver reports no time (NaN) adds nothing: the sum stays a number
    from workbench import certificates

    A, B, Q, R, S, P = equation
    times = iter([0.02, float("nan")] + [0.01] * 50)
    monkeypatch.setattr(certificates, "_solver_stats", lambda prob: (next(times), 1))
    monkeypatch.setattr(certificates, "CENTERED_STEP_TOL", 0.0)
    res = certificates.sdp_dare(A, B, Q, R, S, P_ref=P, formulation="centered")
    steps = int(res.formulation.split("; ")[1].split(" step")[0])
    assert steps >= 2
    assert res.solve_time_s == pytest.approx(0.02 + 0.01 * (steps - 2), abs=1e-15)


@pytest.mark.parametrize("bad, match", [
    (dict(S=np.array([[0.0], [1j]])), "S should be real"),
    (dict(Q=np.eye(3)), r"^Incompatible dimensions of Q; expected \(2, 2\) but found \(3, 3\)"),
    (dict(A=np.array([[np.nan, 0.0], [0.0, 0.5]])), "^A contains NaN or Inf entries"),
])
def test_the_dare_sdp_refuses_data_the_certificate_refuses(bad, match):
    # sdp_dare validates as certify_dare does: a complex S is not cut to its real part
    args = dict(A=np.array([[0.9, 0.1], [0.0, 0.8]]), B=np.array([[0.0], [1.0]]), Q=np.eye(2),
                R=np.eye(1), S=None)
    args.update(bad)
    with pytest.raises(wb.InputError, match=match):
        certificates.sdp_dare(args["A"], args["B"], args["Q"], args["R"], args["S"])
