"""Every path of the Riccati module taken with a known answer: each solver of the chain on its
own (the chain hides a broken solver behind the next one), every diagnosis of a DARE without a
stabilizing solution, and the extended-precision reference's iteration."""

import numpy as np
import pytest

import workbench as wb
from workbench import riccati
from workbench.riccati import dare_reference, dare_residual, diagnose_no_solution


def _cross_weighted_dare(seed=4, n=5, m=2):
    """A random DARE with a cross weight S, and Q − S R⁻¹ Sᵀ ⪰ 0."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= 1.1 / max(abs(np.linalg.eigvals(A)))  # open-loop unstable
    B = rng.standard_normal((n, m))
    R = np.eye(m) + 0.1 * np.ones((m, m))
    S = 0.2 * rng.standard_normal((n, m))
    L = rng.standard_normal((n, n))
    Q = L @ L.T / n + S @ np.linalg.solve(R, S.T)
    return A, B, Q, R, S


@pytest.mark.parametrize("label, solver", [(lbl, s) for lbl, _, s in riccati._SOLVERS],
                         ids=[lbl for lbl, _, _ in riccati._SOLVERS])
def test_every_solver_of_the_chain_solves_a_cross_weighted_dare(label, solver):
    A, B, Q, R, S = _cross_weighted_dare()
    X, note = solver(A, B, Q, R, S)
    _, rel = dare_residual(A, B, Q, R, S, X)
    assert rel < 1e-12, (label, rel)  # measured 1e-16 to 3e-15
    assert isinstance(note, str)
    if label.startswith("scipy"):
        assert note == ""
    K = -np.linalg.solve(R + B.T @ X @ B, B.T @ X @ A + S.T)
    assert max(abs(np.linalg.eigvals(A + B @ K))) < 1
    # the same X as the chain's answer (the chain refines, so to its accuracy)
    np.testing.assert_allclose(X, wb.solve_dare(A, B, Q, R, S).X, rtol=0,
                               atol=1e-10 * np.abs(X).max())


# --- diagnose_no_solution: each of its three answers, and its order of checks ---------------

def test_diagnosis_unreachable_unstable_mode():
    A = np.diag([1.5, 0.5])
    B = np.array([[0.0], [1.0]])
    msg = diagnose_no_solution(A, B, np.eye(2), np.eye(1), np.zeros((2, 1)))
    assert msg == ("(A, B) is not stabilizable: the mode λ = 1.5 (|λ| = 1.500000000000) cannot "
                   "be reached by B")


def test_diagnosis_unreachable_mode_of_a_larger_system():
    # three states: the smallest singular value of [A − λI, B] is the last, not the second
    A = np.diag([1.5, 0.5, 0.2])
    B = np.array([[0.0], [1.0], [1.0]])
    msg = diagnose_no_solution(A, B, np.eye(3), np.eye(1), np.zeros((3, 1)))
    assert msg.startswith("(A, B) is not stabilizable: the mode λ = 1.5 ")


def test_diagnosis_ignores_unreachable_stable_modes():
    """A stable mode B cannot reach (0.5) is no obstacle; the unit-circle mode the cost does
    not see is the reason."""
    A = np.diag([0.5, 1.0])
    B = np.array([[0.0], [1.0]])
    Q = np.diag([1.0, 0.0])
    msg = diagnose_no_solution(A, B, Q, np.eye(1), np.zeros((2, 1)))
    assert msg == ("the mode λ = 1 on the unit circle is unobservable in the cost [Q S]: no "
                   "feedback that minimizes the cost moves it")


def test_diagnosis_unreachable_mode_just_inside_the_tolerance():
    # |λ| = 1 − 1e-10 counts as on the circle (tol 1e-9); 1 − 1e-8 does not
    B = np.array([[0.0], [1.0]])
    for lam, stuck in ((1 - 1e-10, True), (1 - 1e-8, False)):
        msg = diagnose_no_solution(np.diag([lam, 0.5]), B, np.eye(2), np.eye(1),
                                   np.zeros((2, 1)))
        assert msg.startswith("(A, B) is not stabilizable") == stuck, (lam, msg)


def test_diagnosis_cost_seen_through_the_cross_weight():
    """Q blind to the unit-circle mode but S sees it: not the 'unobservable' answer."""
    A = np.diag([0.5, 1.0])
    B = np.array([[0.0], [1.0]])
    msg = diagnose_no_solution(A, B, np.diag([1.0, 0.0]), np.eye(1), np.array([[0.0], [0.5]]))
    assert msg.startswith("the symplectic pencil has eigenvalues")


@pytest.mark.parametrize("q", [-0.5, 0.1, 2.0])
def test_diagnosis_pencil_distance_matches_the_scalar_closed_form(q):
    """Scalar DARE (a, b, q, r): the pencil's finite eigenvalues solve
    λ + 1/λ = (1 + a² + b² q / r) / a, so their distance from the circle is known."""
    a, b, r = 0.5, 1.0, 1.0
    t = (1 + a * a + b * b * q / r) / a
    lam = np.roots([1.0, -t, 1.0])
    want = float(np.min(np.abs(np.abs(lam) - 1)))
    msg = diagnose_no_solution(np.array([[a]]), np.array([[b]]), np.array([[q]]),
                               np.array([[r]]), np.zeros((1, 1)))
    prefix = ("the symplectic pencil has eigenvalues on or near the unit circle (closest: "
              "||λ| − 1| = ")
    assert msg.startswith(prefix) and msg.endswith("), so no stabilizing solution can be "
                                                   "computed")
    got = float(msg[len(prefix):].split(")")[0])
    assert got == pytest.approx(want, rel=5e-3, abs=1e-14)  # printed to three digits


def test_solve_dare_error_names_the_reason():
    A = np.diag([1.5, 0.5])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(wb.NumericalError, match=r"^dare: .*\(A, B\) is not stabilizable: the mode "
                                                r"λ = 1\.5 "):
        wb.solve_dare(A, B, np.eye(2), np.eye(1))


# --- dare_reference ----------------------------------------------------------------------

def test_dare_reference_history_and_its_starting_point():
    A, B, Q, R, S = _cross_weighted_dare(seed=2, n=4, m=1)
    X_ref, history = dare_reference(A, B, Q, R, S)
    assert len(history) == 7  # steps = 6: before each step and after the last
    _, rel = dare_residual(A, B, Q, R, S, X_ref)
    assert rel < 1e-14 and history[-1] < 1e-14
    # from a perturbed start: the first entry is that start's residual relative to ‖X‖
    # (this DARE's balancing scales are all 1, so the bases agree), and it converges back
    X0 = X_ref * (1 + 1e-5)
    X, hist = dare_reference(A, B, Q, R, S, X0, steps=3)
    assert len(hist) == 4
    res0, _ = dare_residual(A, B, Q, R, S, X0)
    assert hist[0] == pytest.approx(np.linalg.norm(res0) / np.linalg.norm(X0), rel=1e-6)
    assert hist[0] > 1e-7 > hist[-1]
    np.testing.assert_allclose(X, X_ref, rtol=0, atol=1e-13 * np.abs(X_ref).max())


def test_a_failure_in_the_extended_steps_keeps_the_double_precision_solution(monkeypatch):
    # the extended-precision steps are asked for (accuracy target 0) and fail on a singular
    # R + BᵀXB: the Newton solution in double precision is returned, with its own residual
    A, B, Q, R, S = _cross_weighted_dare()
    plain = riccati.solve_dare(A, B, Q, R, S, refine=True)
    monkeypatch.setattr(riccati, "EXTENDED_ACCURACY", 0.0)

    def singular(*args):
        raise np.linalg.LinAlgError("singular matrix")

    monkeypatch.setattr(riccati, "_refine_extended", singular)
    sol = riccati.solve_dare(A, B, Q, R, S, refine=True)
    assert "extended" not in sol.method and sol.spectral_radius < 1
    assert "extended" not in plain.method
    np.testing.assert_array_equal(sol.X, plain.X)
    assert sol.relative_residual == plain.relative_residual


def test_a_slicot_warning_is_noted_in_the_method(monkeypatch):
    # SG02AD warns (rather than fails) on an inaccurate solution: the warning is caught and
    # said in the method's note, and the solution is refined afterwards either way
    import warnings

    import slycot

    A, B, Q, R, S = _cross_weighted_dare()
    X, note = riccati._slicot(A, B, Q, R, S)
    assert note == "" and dare_residual(A, B, Q, R, S, X)[1] < 1e-10
    real = slycot.sg02ad

    def warns(*args):
        warnings.warn("SG02AD: the computed solution may be inaccurate", UserWarning,
                      stacklevel=2)
        return real(*args)

    monkeypatch.setattr(slycot, "sg02ad", warns)
    X2, note = riccati._slicot(A, B, Q, R, S)
    assert note == " (warned: inaccurate, refined below)"
    np.testing.assert_array_equal(X2, X)
