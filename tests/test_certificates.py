"""DARE against SDP: convex certificates cross-validate every Riccati solution.

Tolerances, and why:

- ``solve_dare`` relative residual ≤ 1e-12: Newton refinement in defect-correction form reaches
  round-off (1e-16 to 1e-13 measured on every case here); 1e-12 leaves room for BLAS differences.
- certificate verdict: :data:`workbench.certificates.TOLERANCES` (feasibility 1e-11,
  gap 1e-7, dual residual 1e-12, SDP difference 1e-7; reasons beside them in the module).
- SDP difference ≤ 1e-7 relative (the issue's target); measured 1e-12 to 1e-8.
"""

import numpy as np
import pytest

import workbench as wb
from workbench.certificates import TOLERANCES, certify_dare, lmi_matrix, zero_cost_subspace

solvers_tests = pytest.importorskip("scipy.linalg.tests.test_solvers",
                                    reason="scipy's test suite is not installed")

# DAREX: P. Benner, A. J. Laub, V. Mehrmann, "A Collection of Benchmark Examples for the
# Numerical Solution of Algebraic Riccati Equations II: Discrete-Time Case", Tech. Report
# SPC 95_23, TU Chemnitz-Zwickau, 1995 -- as scipy's own tests use them
# (scipy/linalg/tests/test_solvers.py, TestSolveDiscreteAre.cases, indices 0-18).
DAREX = solvers_tests.TestSolveDiscreteAre.cases


def _darex(j):
    a, b, q, r, _ = DAREX[j]
    mats = [np.atleast_2d(np.asarray(x)) for x in (a, b, q, r)]
    if any(np.iscomplexobj(x) for x in mats):
        pytest.skip(f"DAREX case {j} is complex; the workbench's Riccati path is real")
    return [x.astype(float) for x in mats]


@pytest.mark.parametrize("j", range(len(DAREX)))
def test_darex_solve_and_certify(j):
    A, B, Q, R = _darex(j)
    sol = wb.solve_dare(A, B, Q, R)
    assert sol.relative_residual <= 1e-12
    assert sol.spectral_radius < 1
    # The SDP up to n = 24 (case 18 has n = 100: closed-form certificate only).
    cert = certify_dare(A, B, Q, R, P=sol.X, sdp=A.shape[0] <= 24)
    assert cert.certified, cert.verdict
    if cert.sdp is not None:
        assert cert.sdp_difference <= TOLERANCES["sdp_difference"]
        # The independent check of the SDP's answer: interior-point iterates are infeasible by
        # the solver tolerance, amplified along slow closed-loop modes (DAREX #14, case 17, has
        # ρ(A + BK) = 1 − 1e-8; measured λ_min(M(P_sdp))/‖M‖ = −3e-7 there, ≥ −1e-12 elsewhere).
        assert cert.sdp_min_eig_rel >= -1e-6


def _random(n, seed):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= 1.2 / max(abs(np.linalg.eigvals(A)))  # unstable, stabilizable by a generic B
    m = max(1, n // 4)
    B = rng.standard_normal((n, m))
    Cq = rng.standard_normal((max(1, n // 2), n))  # rank-deficient state cost
    return A, B, Cq.T @ Cq + 1e-3 * np.eye(n), np.eye(m)


@pytest.mark.parametrize("n", [2, 4, 8, 12, 16, 20, 24])
@pytest.mark.parametrize("seed", [0, 1])
def test_random_systems_certified_by_sdp(n, seed):
    A, B, Q, R = _random(n, 100 * n + seed)
    cert = certify_dare(A, B, Q, R)
    assert cert.certified, cert.verdict
    assert cert.sdp_difference <= 1e-7


@pytest.fixture(scope="module")
def paper_problems(model, compliance):
    out = {}
    for variant in ("consistent", "as-printed"):
        for E_u in (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7):
            out[variant, E_u] = wb.design_lqg(model, compliance, E_u=E_u, eps=1e-3,
                                              variant=variant)
    return out


def _equations(design):
    pr = design.problem
    return {"control": (pr.A, pr.B, pr.Q, pr.R, pr.S, design.P),
            "estimator": (pr.A.T, pr.C.T, pr.V, pr.W, pr.N, design.Y)}


@pytest.mark.parametrize("variant", ["consistent", "as-printed"])
@pytest.mark.parametrize("E_u", [1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7])
def test_paper_control_equation_certified_by_sdp(paper_problems, variant, E_u):
    A, B, Q, R, S, P = _equations(paper_problems[variant, E_u])["control"]
    cert = certify_dare(A, B, Q, R, S, P=P, name="control")
    assert cert.certified, cert.verdict
    assert cert.sdp_difference <= 1e-7
    assert cert.sdp.reduced_states == 4  # the G_bp and W_b states carry no cost


@pytest.mark.parametrize("variant", ["consistent", "as-printed"])
@pytest.mark.parametrize("E_u", [1e-2, 1e-7])
def test_paper_estimator_equation_certified_in_closed_form(paper_problems, variant, E_u):
    # The estimator equation does not depend on E_u; two values check that nothing leaks.
    A, B, Q, R, S, P = _equations(paper_problems[variant, E_u])["estimator"]
    cert = certify_dare(A, B, Q, R, S, P=P, sdp=False, name="estimator")
    assert cert.certified, cert.verdict
    # W ⪰ I for the exact Lyapunov solution; computed W has eigenvalues up to 2e8 (the slow
    # estimator pole), so its eigenvalues near 1 carry ~eps * 2e8 = 2e-8 of round-off
    # (measured 1 − 3.5e-8).
    assert cert.dual_min_eig >= 1 - 1e-6


@pytest.mark.parametrize("variant", ["consistent", "as-printed"])
def test_paper_estimator_equation_certified_by_sdp(paper_problems, variant):
    # The estimator LMI has an interior 2.3e-9 wide (closed-loop pole 1 − 2.5e-9): every
    # formulation in P fails and "auto" falls back to the centered one (SDP in the correction,
    # residual in long double), whose answer agrees with the 40-digit reference to 3.7e-14
    # (consistent variant).
    A, B, Q, R, S, P = _equations(paper_problems[variant, 1e-6])["estimator"]
    cert = certify_dare(A, B, Q, R, S, P=P, name="estimator")
    assert cert.certified, cert.verdict
    assert cert.sdp.formulation.startswith("centered") and cert.sdp.status == "optimal"
    assert cert.sdp_difference <= 1e-7  # measured 1.4e-10 / 2.1e-10: the DARE's own error
    # States that no noise drives carry no estimation error (measured 4 and 6).
    assert cert.sdp.reduced_states == {"consistent": 4, "as-printed": 6}[variant]


@pytest.mark.parametrize("offset", [0.0, 1e-12, 1e-10, 1e-9])
def test_centered_sdp_does_not_just_return_its_center(paper_problems, offset):
    # Started from a center `offset` (relative) away from the DARE solution, the centered SDP
    # lands on the same answer: it solves the SDP, not the center.  Against the 40-digit
    # reference its error is measured 2.4e-14 to 3.8e-14, the DARE solution's 1.4e-10.
    from workbench.certificates import sdp_dare
    from workbench.riccati import dare_reference

    A, B, Q, R, S, P = _equations(paper_problems["consistent", 1e-6])["estimator"]
    ref = np.asarray(dare_reference(A, B, Q, R, S, X0=P)[0], dtype=float)
    res = sdp_dare(A, B, Q, R, S, P_ref=P * (1 + offset), formulation="centered")
    assert res.status == "optimal"
    assert np.linalg.norm(res.P - ref) <= 1e-12 * np.linalg.norm(ref)


def test_centered_sdp_far_from_the_solution_fails_instead_of_agreeing(paper_problems):
    # A 1e-6 wrong center is outside the centered formulation's basin (measured: Clarabel
    # stops, "insufficient progress"); whatever it returns is checked, never a certificate.
    A, B, Q, R, S, P = _equations(paper_problems["consistent", 1e-6])["estimator"]
    cert = certify_dare(A, B, Q, R, S, P=P * (1 + 1e-6), formulation="centered")
    assert not cert.certified


@pytest.mark.parametrize("case", ["control", "estimator", "random"])
@pytest.mark.parametrize("kind", ["random", "up", "down"])
def test_perturbed_solution_is_rejected(paper_problems, case, kind):
    # A 1e-6 relative perturbation is 10x the gap tolerance and far above round-off.
    if case == "random":
        A, B, Q, R = _random(12, 5)
        S, P = None, wb.solve_dare(A, B, Q, R).X
    else:
        A, B, Q, R, S, P = _equations(paper_problems["consistent", 1e-6])[case]
    assert certify_dare(A, B, Q, R, S, P=P, sdp=False).certified
    if kind == "random":
        E = np.random.default_rng(3).standard_normal(P.shape)
        E = (E + E.T) / 2
        Pp = P + 1e-6 * np.linalg.norm(P) * E / np.linalg.norm(E)
    else:
        Pp = P * (1 + 1e-6 if kind == "up" else 1 - 1e-6)
    cert = certify_dare(A, B, Q, R, S, P=Pp, sdp=False)
    assert not cert.certified
    assert cert.verdict.startswith("rejected")


def test_sdp_alone_rejects_a_wrong_reference(paper_problems):
    # The conditioned SDP uses P only to choose its basis: with a 1 % wrong reference it still
    # finds the true solution, and the certificate rejects the wrong P by the comparison.
    A, B, Q, R, S, P = _equations(paper_problems["consistent", 1e-3])["control"]
    cert = certify_dare(A, B, Q, R, S, P=1.01 * P)
    assert not cert.certified
    assert cert.sdp_difference == pytest.approx(0.01 / 1.01, rel=1e-3)


def test_zero_cost_subspace_is_invariant_and_costless(paper_problems):
    pr = paper_problems["consistent", 1e-6].problem
    V = zero_cost_subspace(pr.A, pr.Q, pr.S)
    assert V.shape[1] == 4
    assert np.linalg.norm(pr.Q @ V) < 1e-12 and np.linalg.norm(pr.S.T @ V) < 1e-12
    # A-invariant: A V stays in span V.
    AV = pr.A @ V
    # The staircase decides ranks by SVD at rtol 1e-10, so the basis is invariant to that level
    # (measured 1.7e-11 relative).
    assert np.linalg.norm(AV - V @ (V.T @ AV)) < 1e-10 * np.linalg.norm(pr.A)
    assert np.linalg.norm(paper_problems["consistent", 1e-6].P @ V) < 1e-12


def test_lmi_matrix_is_singular_at_the_solution():
    A, B, Q, R = _random(6, 9)
    sol = wb.solve_dare(A, B, Q, R)
    M = lmi_matrix(A, B, Q, R, np.zeros((6, 1)), sol.X)
    IK = np.vstack([np.eye(6), sol.K])
    # [I; K] spans the null space of M(P): M(P) [I; K] = [Res(P); 0].
    assert np.linalg.norm(M @ IK) <= 1e-12 * np.linalg.norm(M)


def test_certificate_reports_non_stabilizing_solution():
    A = np.diag([1.0, 0.5])
    B = np.array([[0.0], [1.0]])
    Q = np.diag([0.0, 1.0])
    sol = wb.solve_dare(A, B, Q, np.eye(1), require_stabilizing=False)
    cert = certify_dare(A, B, Q, np.eye(1), P=sol.X, sdp=False)
    assert not cert.certified and "not stabilizing" in cert.verdict


@pytest.mark.parametrize("kwargs, match", [
    (dict(A=np.ones((2, 3))), "should be square"),
    (dict(P=np.ones((3, 3))), "P"),
    (dict(tolerances={"gap": -1.0}), "gap"),
    (dict(tolerances={"gapp": 1e-7}), "unknown tolerance"),
])
def test_certify_bad_input(kwargs, match):
    args = dict(A=np.eye(2) * 0.5, B=np.ones((2, 1)), Q=np.eye(2), R=np.eye(1))
    args.update(kwargs)
    with pytest.raises(wb.InputError, match=match):
        certify_dare(args.pop("A"), args.pop("B"), args.pop("Q"), args.pop("R"), **args,
                     sdp=False)


def test_solve_dare_reports_accuracy_and_scaling(paper_problems):
    pr = paper_problems["consistent", 1e-6].problem
    sol = wb.solve_dare(pr.A.T, pr.C.T, pr.V, pr.W, pr.N, name="estimator")
    assert sol.name == "estimator" and sol.scaling in ("balanced", "SLICOT scaling", "none")
    # The estimator's pole at 1 - 2.5e-9 makes the forward-error estimate large (~1e-7): the
    # report must say so rather than quote the 1e-16 residual alone.
    assert 1e-9 < sol.accuracy_estimate < 1e-5
    assert sol.attempts and "estimator" in repr(sol)


@pytest.mark.parametrize("A, B, Q, match", [
    (np.diag([1.5, 0.5]), np.array([[0.0], [1.0]]), np.eye(2), "not stabilizable"),
    (np.diag([1.0, 0.5]), np.array([[1.0], [1.0]]), np.diag([0.0, 1.0]),
     "unobservable in the cost"),
])
def test_no_solution_is_explained(A, B, Q, match):
    with pytest.raises(wb.NumericalError, match=match):
        wb.solve_dare(A, B, Q, np.eye(1))


def test_badly_scaled_paper_equation_certified_by_sdp(paper_problems):
    # x = diag(2^k) ξ with k spread over ±20 (exact): every formulation fails in the user's
    # basis; the retry after the exact balancing of P's closed loop succeeds (measured P
    # difference 3.8e-9 on the study's identified model).
    A, B, Q, R, S, P = _equations(paper_problems["consistent", 1e-6])["control"]
    D = 2.0 ** np.round(np.linspace(-20, 20, A.shape[0]))
    As, Bs, Qs, Ss = A * D[None, :] / D[:, None], B / D[:, None], Q * np.outer(D, D), S * D[:, None]
    Ps = wb.solve_dare(As, Bs, Qs, R, Ss).X
    cert = certify_dare(As, Bs, Qs, R, Ss, P=Ps)
    assert cert.certified, cert.verdict
    assert cert.sdp_difference <= 1e-7
    assert cert.sdp.formulation.startswith("balanced")


@pytest.mark.parametrize("n", [4, 8, 12, 16])
def test_centered_sdp_on_random_systems(n):
    # Started 1e-3 (relative, random symmetric direction) away from the DARE solution, the
    # centered formulation returns to it in two or three re-centerings (measured ≤ 2e-15): its
    # basin is the LMI's interior width, wide here and 2.3e-9 on the paper's estimator.
    from workbench.certificates import sdp_dare

    A, B, Q, R = _random(n, 100 * n)
    P = wb.solve_dare(A, B, Q, R).X
    E = np.random.default_rng(n).standard_normal((n, n))
    E = (E + E.T) / 2 * np.linalg.norm(P) / np.linalg.norm((E + E.T) / 2)
    res = sdp_dare(A, B, Q, R, P_ref=P + 1e-3 * E, formulation="centered")
    assert res.status == "optimal"
    assert np.linalg.norm(res.P - P) <= 1e-12 * np.linalg.norm(P)


@pytest.mark.parametrize("formulation", ["structured", "whitened", "centered"])
def test_a_conditioned_sdp_formulation_needs_the_dare_solution(formulation):
    from workbench.certificates import sdp_dare

    A, B = np.array([[0.9, 0.2], [0.0, 0.7]]), np.array([[0.0], [1.0]])
    with pytest.raises(wb.InputError, match=rf"^the {formulation} SDP formulation needs P_ref "
                                            r"\(the DARE solution\)\.$"):
        sdp_dare(A, B, np.eye(2), np.eye(1), formulation=formulation)
    # the naive one does not, and reports the solver's own iteration count
    naive = sdp_dare(A, B, np.eye(2), np.eye(1), formulation="naive")
    assert naive.status == "optimal" and isinstance(naive.iterations, int)
    assert naive.iterations > 0
