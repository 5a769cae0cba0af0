"""The CasADi compliance fit against an independent solution of the same constrained least
squares, written directly in C_pos and solved by cvxpy (Clarabel), on small well-conditioned
problems (t_s = 0.1 s: G is not the ill-conditioned matrix of the paper's 1 ms rate, so the
direct formulation is accurate). Every option changes the answer: weights, exact Markov
parameters, the continuous relation (hard and weighted), and each sense of linear constraint."""

from types import SimpleNamespace

import cvxpy as cp
import numpy as np
import pytest
import scipy.linalg

import workbench as wb
from workbench.compliance import continuous_model
from workbench.compliance_fit import casadi_fit

TS = 0.1


def _problem(seed=0, n=3, p=2, m=2, h=6):
    rng = np.random.default_rng(seed)
    A_ct = np.diag([-0.5, -1.0, -2.0]) + 0.1 * rng.standard_normal((n, n))
    A = scipy.linalg.expm(A_ct * TS)
    B = rng.standard_normal((n, m))
    model = SimpleNamespace(A=A, B=B, C_acc=rng.standard_normal((p, n)), ts=TS)
    G = np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(h)])
    F = rng.standard_normal((p, n)) @ G + 0.1 * rng.standard_normal((p, h * m))
    return model, F, G


def _reference(model, F, G, *, weights=None, exact_markov=0, continuous=None,
               continuous_weight=1.0, linear_constraints=()):
    p, n = F.shape[0], G.shape[0]
    m = model.B.shape[1]
    h = G.shape[1] // m
    w = np.ones(h) if weights is None else np.asarray(weights, float)
    C = cp.Variable((p, n))
    blocks = [slice(k * m, (k + 1) * m) for k in range(h)]
    f2 = np.linalg.norm(F) ** 2
    obj = sum(w[k] * cp.sum_squares(C @ G[:, b] - F[:, b]) for k, b in enumerate(blocks)) / f2
    cons = [C @ G[:, : exact_markov * m] == F[:, : exact_markov * m]] if exact_markov else []
    if continuous is not None:
        A_ct, _ = continuous_model(model)
        rel = C @ (A_ct @ A_ct) - model.C_acc
        if continuous == "hard":
            cons.append(rel == 0)
        else:
            obj = obj + continuous_weight * cp.sum_squares(rel) / np.linalg.norm(model.C_acc) ** 2
    for M, N, sense, b in linear_constraints:
        lhs = np.atleast_2d(M) @ C @ np.atleast_2d(N)
        b = np.asarray(b, float)
        cons.append({"==": lhs == b, "<=": lhs <= b, ">=": lhs >= b}[sense])
    prob = cp.Problem(cp.Minimize(obj), cons)
    prob.solve(solver="CLARABEL", tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
    assert prob.status == "optimal"
    return C.value


def _agree(got, want):
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-6 * np.abs(want).max())


CASES = {
    "plain": {},
    "weights": {"weights": [4.0, 2.0, 1.0, 0.5, 0.25, 0.0]},
    "exact_markov=1": {"exact_markov": 1},
    "continuous weighted": {"continuous": "weighted"},
    "continuous weighted x30": {"continuous": "weighted", "continuous_weight": 30.0},
    "continuous hard": {"continuous": "hard"},
}


@pytest.mark.parametrize("name", list(CASES))
def test_casadi_fit_equals_the_direct_constrained_least_squares(name):
    model, F, G = _problem()
    C, info = casadi_fit(model, F, G, **CASES[name])
    _agree(C, _reference(model, F, G, **CASES[name]))
    assert info["exact_markov"] == CASES[name].get("exact_markov", 0)
    assert info["continuous"] == CASES[name].get("continuous")
    assert info["qp_solver"] == "qpoases"
    free = 6 - (2 * 2 * CASES[name].get("exact_markov", 0)) if name != "continuous hard" else 0
    assert info["free_parameters"] == free
    assert info["equality_residual"] < 1e-12
    assert info["return_status"] == ("determined by the equalities" if free == 0 else
                                     info["return_status"])


@pytest.mark.parametrize("sense", ["==", "<=", ">="])
def test_each_sense_of_linear_constraint_binds(sense):
    """A constraint on C_pos[0, 0] that the unconstrained optimum violates in its direction."""
    model, F, G = _problem()
    free, _ = casadi_fit(model, F, G)
    target = free[0, 0] + {"==": 0.3, "<=": -0.3, ">=": 0.3}[sense]
    con = [(np.array([[1.0, 0.0]]), np.array([[1.0], [0.0], [0.0]]), sense, [[target]])]
    C, info = casadi_fit(model, F, G, linear_constraints=con)
    _agree(C, _reference(model, F, G, linear_constraints=con))
    assert C[0, 0] == pytest.approx(target, abs=1e-9)
    if sense != "==":
        # the other direction is inactive: the unconstrained optimum comes back
        flip = {"<=": ">=", ">=": "<="}[sense]
        C2, _ = casadi_fit(model, F, G, linear_constraints=[(*con[0][:2], flip, [[target]])])
        _agree(C2, free)


def test_constraint_scaled_to_huge_numbers_still_binds():
    model, F, G = _problem()
    free, _ = casadi_fit(model, F, G)
    target = 1e6 * (free[1, 2] + 0.2)
    con = [(np.array([[0.0, 1e6]]), np.array([[0.0], [0.0], [1.0]]), ">=", [[target]])]
    C, _ = casadi_fit(model, F, G, linear_constraints=con)
    assert 1e6 * C[1, 2] == pytest.approx(target, rel=1e-9)


def test_hard_relation_with_an_active_inequality_is_refused():
    model, F, G = _problem()
    fixed, _ = casadi_fit(model, F, G, continuous="hard")
    con = [(np.array([[1.0, 0.0]]), np.array([[1.0], [0.0], [0.0]]), ">=",
            [[fixed[0, 0] + 0.1]])]
    with pytest.raises(wb.SolverError, match=r"the equalities fix C_pos, and there an inequality "
                                             r"of the compliance fit fails by \d\.\d\de-\d\d "
                                             r"\(relative to its scale\)\."):
        casadi_fit(model, F, G, continuous="hard", linear_constraints=con)
    # satisfied at the fixed point: accepted, and the answer is that point
    ok = [(con[0][0], con[0][1], "<=", [[fixed[0, 0] + 0.1]])]
    C, info = casadi_fit(model, F, G, continuous="hard", linear_constraints=ok)
    _agree(C, fixed)
    assert info["return_status"] == "determined by the equalities"


def test_inconsistent_equalities_are_refused():
    model, F, G = _problem()
    with pytest.raises(wb.SolverError, match=r"inconsistent \(relative residual .* rank 6 of 10 "
                                             r"rows\)"):
        casadi_fit(model, F, G, continuous="hard", exact_markov=1)


def test_the_equalities_are_consistent_up_to_a_relative_residual_of_1e_8(monkeypatch):
    # The elimination's residual decides: 1e-8 itself is accepted (and reported), the next
    # double above it refused.
    from workbench import compliance_fit

    model, F, G = _problem()
    real = compliance_fit._eliminate
    for resid, refused in ((1e-8, False), (np.nextafter(1e-8, 1.0), True)):
        def eliminate(E, e, resid=resid):
            y_p, Nz, _, rank = real(E, e)
            return y_p, Nz, resid, rank

        monkeypatch.setattr(compliance_fit, "_eliminate", eliminate)
        if refused:
            with pytest.raises(wb.SolverError, match=r"inconsistent \(relative residual "
                                                     r"1\.0e-08 of the best point"):
                casadi_fit(model, F, G, continuous="hard")
        else:
            _, info = casadi_fit(model, F, G, continuous="hard")
            assert info["equality_residual"] == 1e-8


def test_infeasible_inequalities_make_the_qp_fail():
    model, F, G = _problem()
    M, N = np.array([[1.0, 0.0]]), np.array([[1.0], [0.0], [0.0]])
    con = [(M, N, ">=", [[1.0]]), (M, N, "<=", [[-1.0]])]
    with pytest.raises(wb.SolverError, match=r"CasADi/qpoases .*the inequality constraints may "
                                             r"be inconsistent with the equalities\."):
        casadi_fit(model, F, G, linear_constraints=con)


@pytest.mark.parametrize("kwargs, match", [
    ({"weights": [1.0] * 5}, r"^weights should be 6 finite non-negative numbers \(one per Markov "
                             r"parameter\); got shape \(5,\)\.$"),
    ({"weights": [1.0] * 5 + [-1e-9]}, r"^weights should be 6"),
    ({"weights": [1.0] * 5 + [np.inf]}, r"^weights should be 6"),
    ({"weights": [0.0] * 6}, r"^the weighted Markov data do not determine C_pos \(rank-deficient "
                             r"G\); use a longer horizon or positive weights\.$"),
    ({"continuous": "soft"}, r"^continuous should be 'hard', 'weighted' or None; got 'soft'\.$"),
    ({"exact_markov": 7}, r"^exact_markov should be between 0 and the horizon 6; got 7\.$"),
    ({"exact_markov": -1}, r"^exact_markov should be between 0 and the horizon 6; got -1\.$"),
    ({"linear_constraints": [(np.ones((1, 2)), np.ones((3, 1)), "=<", [[0.0]])]},
     r"^linear_constraints\[0\]: expected M \(r×2\), N \(3×q\), sense in \('==', '<=', '>='\) "
     r"and b \(r×q\); got M \(1, 2\), N \(3, 1\), sense '=<', b \(1, 1\)\.$"),
    ({"linear_constraints": [(np.ones((1, 2)), np.ones((3, 1)), "<=", [[0.0, 1.0]])]},
     r"^linear_constraints\[0\]: expected"),
    ({"linear_constraints": [(np.ones((1, 2)), np.ones((2, 1)), "<=", [[0.0]])]},
     r"^linear_constraints\[0\]: expected"),
    ({"linear_constraints": [(np.ones((1, 3)), np.ones((3, 1)), "<=", [[0.0]])]},
     r"^linear_constraints\[0\]: expected"),
    ({"linear_constraints": [(1.0, 2.0, "<=")]}, r"^linear_constraints\[0\] should be \(M, N, "
                                                 r"sense, b\); "),
    ({"linear_constraints": [(np.ones((1, 2)), "x", "<=", [[0.0]])]},
     r"^linear_constraints\[0\] should be \(M, N, sense, b\); could not convert"),
])
def test_casadi_fit_bad_options(kwargs, match):
    model, F, G = _problem()
    with pytest.raises(wb.InputError, match=match):
        casadi_fit(model, F, G, **kwargs)


@pytest.mark.parametrize("E, e, rank, resid", [
    (np.zeros((1, 3)), np.zeros(1), 0, 0.0),          # a zero row constrains nothing
    (np.zeros((1, 3)), np.array([2.0]), 0, 1.0),      # 0 = 2: inconsistent, residual |e|/|e|
    (np.array([[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]), np.array([1.0, 2.0]), 1, 0.0),  # dependent
    (np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 3.0]]), np.array([2.0, 3.0]), 2, 0.0),
])
def test_eliminate_known_answers(E, e, rank, resid):
    from workbench.compliance_fit import _eliminate

    y_p, N, res, r = _eliminate(E, e)
    assert r == rank and N.shape == (3, 3 - rank)
    assert res == pytest.approx(resid, abs=1e-15)
    assert np.all(np.isfinite(y_p))
    np.testing.assert_allclose(E @ N, 0, atol=1e-15)  # N spans the null space
    np.testing.assert_allclose(N.T @ N, np.eye(3 - rank), atol=1e-15)
    if resid == 0:
        np.testing.assert_allclose(E @ y_p, e, atol=1e-15)
        assert np.linalg.norm(y_p) == pytest.approx(np.linalg.norm(np.linalg.pinv(E) @ e))


def test_the_refusal_at_the_fixed_point_names_the_elimination_not_a_solver():
    # no QP was run: the SolverError says the elimination found it infeasible
    model, F, G = _problem()
    fixed, _ = casadi_fit(model, F, G, continuous="hard")
    con = [(np.array([[1.0, 0.0]]), np.array([[1.0], [0.0], [0.0]]), ">=",
            [[fixed[0, 0] + 0.1]])]
    with pytest.raises(wb.SolverError) as info:
        casadi_fit(model, F, G, continuous="hard", linear_constraints=con)
    assert (info.value.solver, info.value.status) == ("elimination", "infeasible")
