import re

import numpy as np
import pytest
import scipy.linalg
from numpy.testing import assert_allclose

import workbench as wb
from workbench.riccati import dare_residual


def _random_problem(n, m, seed):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= 1.2 / max(abs(np.linalg.eigvals(A)))  # unstable, but stabilizable by a full B
    B = rng.standard_normal((n, m))
    Cq = rng.standard_normal((n, n))
    return A, B, Cq.T @ Cq + 1e-3 * np.eye(n), np.eye(m)


@pytest.mark.parametrize("n, m, seed", [(2, 1, 0), (6, 2, 1), (12, 3, 2), (24, 4, 3)])
def test_random_stabilizable_systems(n, m, seed):
    A, B, Q, R = _random_problem(n, m, seed)
    sol = wb.solve_dare(A, B, Q, R)
    # After Newton refinement the residual is at round-off relative to the equation's terms.
    assert sol.relative_residual < 1e-13
    assert sol.spectral_radius < 1
    assert_allclose(sol.X, sol.X.T, rtol=0, atol=0)  # symmetrized on return
    ref = scipy.linalg.solve_discrete_are(A, B, Q, R)
    assert_allclose(sol.X, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


def test_sign_convention_u_equals_Kx():
    A, B, Q, R = _random_problem(4, 2, 7)
    sol = wb.solve_dare(A, B, Q, R)
    K = -np.linalg.solve(R + B.T @ sol.X @ B, B.T @ sol.X @ A)
    assert_allclose(sol.K, K, rtol=1e-12, atol=1e-12 * np.abs(K).max())
    assert max(abs(np.linalg.eigvals(A + B @ sol.K))) == pytest.approx(sol.spectral_radius)


def test_cross_term_matches_scipy():
    A, B, Q, R = _random_problem(5, 2, 11)
    S = 0.1 * np.random.default_rng(0).standard_normal((5, 2))
    sol = wb.solve_dare(A, B, Q, R, S)
    ref = scipy.linalg.solve_discrete_are(A, B, Q, R, s=S)
    assert_allclose(sol.X, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
    _, rel = dare_residual(A, B, Q, R, S, sol.X)
    assert rel == sol.relative_residual


def test_no_stabilizing_solution_is_an_error():
    # An unstable mode that B cannot reach: not stabilizable.
    A = np.diag([1.5, 0.5])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(wb.NumericalError, match="no DARE solution|not stabilizing"):
        wb.solve_dare(A, B, np.eye(2), np.eye(1))


def test_unit_circle_mode_reported_when_allowed():
    # A marginal mode invisible to the cost and unreachable: solvers find X, but A + BK keeps
    # |λ| = 1. With require_stabilizing=False the radius is reported, not hidden.
    A = np.diag([1.0, 0.5])
    B = np.array([[0.0], [1.0]])
    Q = np.diag([0.0, 1.0])
    with pytest.raises(wb.NumericalError):
        wb.solve_dare(A, B, Q, np.eye(1))
    sol = wb.solve_dare(A, B, Q, np.eye(1), require_stabilizing=False)
    assert sol.spectral_radius == pytest.approx(1.0, abs=1e-12)
    assert not sol.stabilizing


@pytest.mark.parametrize("args, match", [
    ((np.eye(2), np.ones((3, 1)), np.eye(2), np.eye(1)), "Incompatible dimensions of B"),
    ((np.eye(2), np.ones((2, 1)), np.eye(2), -np.eye(1)), "R should be positive semidefinite"),
    ((np.eye(2), np.ones((2, 1)), np.array([[1.0, 1.0], [0.0, 1.0]]), np.eye(1)),
     "Q should be symmetric"),
    ((np.ones((2, 3)), np.ones((2, 1)), np.eye(2), np.eye(1)), "should be square"),
])
def test_bad_input(args, match):
    with pytest.raises(wb.InputError, match=match):
        wb.solve_dare(*args)


def test_estimator_by_duality_on_the_paper_problem(paper_design):
    prob, est = paper_design.problem, paper_design.estimator_riccati
    Y = est.X
    L = (prob.A @ Y @ prob.C.T + prob.N) @ np.linalg.inv(prob.C @ Y @ prob.C.T + prob.W)
    # L from its formula against the dual gain: same Y, different arithmetic; |L| ~ 2.
    assert_allclose(paper_design.L, L, rtol=1e-9, atol=1e-9 * np.abs(L).max())
    assert est.relative_residual < 1e-13
    assert est.name == "estimator"


def test_dare_reference_uses_the_cross_term():
    # One refinement step from solve_dare's solution: with S in the equation the reference is
    # that solution to round-off; started from the solution without S it would still be far.
    rng = np.random.default_rng(5)
    n, m = 4, 2
    A = rng.standard_normal((n, n)) * 0.4
    B = rng.standard_normal((n, m))
    Q, R = np.eye(n) * 2.0, np.eye(m)
    S = 0.5 * rng.standard_normal((n, m))
    from workbench.riccati import dare_reference

    X, _ = dare_reference(A, B, Q, R, S, steps=1)
    ref = wb.solve_dare(A, B, Q, R, S).X
    assert_allclose(X, ref, rtol=1e-10, atol=0)
    assert not np.allclose(wb.solve_dare(A, B, Q, R).X, ref, rtol=1e-3)


def test_the_method_says_warned_only_when_slicot_warned(monkeypatch):
    # A benign equation solved by SLICOT alone: it does not warn, so its label is plain.
    from workbench import riccati

    monkeypatch.setattr(riccati, "_SOLVERS", tuple(s for s in riccati._SOLVERS
                                                   if s[0].startswith("slycot")))
    rng = np.random.default_rng(2)
    A = 0.5 * rng.standard_normal((3, 3))
    B = rng.standard_normal((3, 1))
    sol = wb.solve_dare(A, B, np.eye(3), np.eye(1))
    assert sol.method == "slycot SG02AD (scaled)", sol.method


def test_a_solver_that_is_not_installed_is_skipped_not_the_end(monkeypatch):
    from workbench import riccati

    def missing(*args):
        raise ImportError("no module named 'slycot'")

    monkeypatch.setattr(riccati, "_SOLVERS", (("missing solver", "none", missing),)
                        + riccati._SOLVERS)
    rng = np.random.default_rng(2)
    A, B = 0.5 * rng.standard_normal((3, 3)), rng.standard_normal((3, 1))
    sol = wb.solve_dare(A, B, np.eye(3), np.eye(1))
    assert sol.attempts[0] == "missing solver: not installed"
    assert sol.relative_residual < 1e-13 and not sol.method.startswith("missing")


def test_each_answered_attempt_is_recorded_with_its_residual_and_radius(monkeypatch):
    # An attempt that answers is recorded with the relative residual and closed-loop spectral
    # radius of its X: here a first backend that returns the stabilizing solution moved by
    # 1e-6 (refine=False keeps it as it is), then scipy's, accurate, which ends the search.
    from workbench import riccati

    A, B, Q, R = np.array([[1.2]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[1.0]])
    exact = wb.solve_dare(A, B, Q, R).X
    monkeypatch.setattr(riccati, "_SOLVERS", (("moved", "none", lambda *a: (exact + 1e-6, "")),)
                        + riccati._SOLVERS)
    sol = wb.solve_dare(A, B, Q, R, refine=False)
    moved = exact + 1e-6
    res, rel = riccati.dare_residual(A, B, Q, R, np.zeros((1, 1)), moved)
    x = float(moved[0, 0])
    rho = abs(1.2 - 1.2 * x / (1.0 + x))  # scalar: K = −(R + B X B)⁻¹ B X A
    assert sol.attempts == (
        f"moved: relative residual {rel:.1e}, spectral radius {rho:.12f}",
        f"scipy (balanced): relative residual {sol.relative_residual:.1e}, spectral radius "
        f"{sol.spectral_radius:.12f}")
    assert 1e-8 < rel < 1e-5 and sol.method == "scipy (balanced)"


def test_a_stabilizing_answer_is_preferred_to_a_more_accurate_one_that_is_not(monkeypatch):
    # Scalar DARE x = a²x − a²x²/(1 + x) + q (b = r = 1), a = 1.05, q = 0.01: the roots of
    # x² − (a² − 1 + q) x − q = 0; the negative one closes the loop at |a/(1 + x)| ≈ 1.06
    # (between 1 and 2). A backend giving it, then one giving the stabilizing root moved by
    # 1e-6: the stabilizing one is returned although the other is the more accurate.
    from workbench import riccati

    a, q = 1.05, 0.01
    lo, hi = sorted(np.roots([1.0, -(a * a - 1 + q), -q]).real)
    assert 1 < abs(a / (1 + lo)) < 2 and abs(a / (1 + hi)) < 1
    monkeypatch.setattr(riccati, "_SOLVERS", (
        ("anti", "none", lambda *args: (np.array([[lo]]), "")),
        ("moved", "none", lambda *args: (np.array([[hi + 1e-6]]), ""))))
    sol = wb.solve_dare(np.array([[a]]), np.array([[1.0]]), np.array([[q]]), np.array([[1.0]]),
                        refine=False)
    assert sol.method == "moved" and sol.X[0, 0] == hi + 1e-6 and sol.spectral_radius < 1
    assert sol.attempts[0].startswith("anti: relative residual ")
    rel_anti = float(sol.attempts[0].split("residual ")[1].split(",")[0])
    assert rel_anti < sol.relative_residual  # the other was the more accurate one


@pytest.mark.parametrize("solver, attempt", [
    (lambda *a: (_ for _ in ()).throw(ValueError("bad  pencil\n  at step 3")),
     "failing solver: bad pencil at step 3"),
    (lambda *a: (np.full((3, 3), np.nan), ""), "failing solver: returned NaN or Inf"),
    (lambda A, B, Q, R, S: (np.diag([-1.0, 0.0, 0.0]) / (B[0, 0] ** 2), ""),
     "failing solver: R + BᵀXB is singular at the solution found"),
])
def test_a_solver_that_fails_is_recorded_and_the_next_one_answers(monkeypatch, solver,
                                                                   attempt):
    """A backend that raises, returns NaN, or returns an X at which R + BᵀXB is singular is
    an attempt with its reason (whitespace of a library's message collapsed), not the end."""
    from workbench import riccati

    monkeypatch.setattr(riccati, "_SOLVERS", (("failing solver", "none", solver),)
                        + riccati._SOLVERS)
    rng = np.random.default_rng(2)
    A, B = 0.5 * rng.standard_normal((3, 3)), rng.standard_normal((3, 1))
    B[0, 0], B[1:, 0] = 2.0, 0.0  # R + BᵀXB = 1 + 4 X₁₁: singular at X₁₁ = −1/4
    sol = wb.solve_dare(A, B, np.eye(3), np.eye(1), refine=False)
    assert sol.attempts[0] == attempt
    assert sol.relative_residual < 1e-13 and not sol.method.startswith("failing")


def test_unrefined_solution_reports_the_residual_of_its_own_equation():
    # refine=False: the reported residual is the equation's with its cross term S.
    rng = np.random.default_rng(4)
    n, m = 4, 2
    A, B = 0.6 * rng.standard_normal((n, n)), rng.standard_normal((n, m))
    Q, R, S = np.eye(n), np.eye(m), 0.3 * rng.standard_normal((n, m))
    sol = wb.solve_dare(A, B, Q, R, S, refine=False)
    assert sol.refinement_steps == 0
    assert sol.relative_residual == dare_residual(A, B, Q, R, S, sol.X)[1]
    assert sol.relative_residual < 1e-12


def test_ill_conditioned_paper_equations_reach_the_40_digit_reference():
    # The paper design's control equation (E_u = 1e-6, accuracy estimate 0.99): its
    # double-precision residual stalls at round-off with X still 3.3e-9 (this design) to
    # 1.4e-6 (the command line's record) from the 40-digit reference; Newton steps with the
    # residual in long double bring it to 4.3e-12 (measured). The estimator's (estimate
    # 5e-8 to 1.4e-7, below EXTENDED_ACCURACY) is left as it is: 2.9e-11 (threaded BLAS) to
    # 3.1e-9 (single-threaded) from the reference, within its own estimate.
    from workbench import riccati

    if not riccati._LONGDOUBLE_IS_EXTENDED:  # pragma: no cover - x86-64 Linux has 80 bits
        pytest.skip("long double is double on this platform: no extended steps")
    plant = wb.two_mass_plant()
    data = wb.simulate_experiment(plant, duration=20.0, seed=1)
    model = wb.identify_inertance(data.u, data.y_acc, plant.ts, 4)
    pr = wb.design_lqg(model, wb.compliance_from_inertance(model)).problem
    for args, tol, extended in (((pr.A, pr.B, pr.Q, pr.R, pr.S), 1e-10, True),
                                ((pr.A.T, pr.C.T, pr.V, pr.W, pr.N), 1e-8, False)):
        sol = riccati.solve_dare(*args)
        assert ("extended-precision Newton step" in sol.method) is extended
        if extended:  # the method says which solver came first, then the extended steps
            m = re.fullmatch(r"(.+) \+ (\d+) extended-precision Newton step\(s\)", sol.method)
            assert m and m.group(1).startswith(("scipy", "slycot")) and int(m.group(2)) >= 1
        ref, _ = riccati.dare_reference(*args, X0=sol.X)
        assert np.linalg.norm(sol.X - ref) < tol * np.linalg.norm(ref)
        assert sol.spectral_radius < 1


def test_the_diagnosis_of_a_pencil_without_finite_eigenvalues_says_nan():
    # no state: the pencil [[R]] − λ[[0]] has only an infinite eigenvalue; the distance from
    # the unit circle is reported as NaN (there is none to measure), not an error
    from workbench.riccati import diagnose_no_solution

    assert diagnose_no_solution(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((0, 0)),
                                np.eye(1), np.zeros((0, 1))) == (
        "the symplectic pencil has eigenvalues on or near the unit circle (closest: "
        "||λ| − 1| = nan), so no stabilizing solution can be computed")
