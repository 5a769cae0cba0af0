"""Design-level certificates: closed-loop stability, H2 norm, quadratic stability."""

import control
import numpy as np
import pytest

import workbench as wb
from workbench.stability import (
    certify_design,
    certify_h2,
    certify_stability,
    design_closed_loop,
    h2_extended,
    plant_polytope,
)


@pytest.fixture(scope="module")
def certified_with_stages(plant, paper_design):
    # ±0.1 %: at ±1 % the LMI's margin is positive (t = 3e-6) but its X fails the
    # independent check by round-off (λmin = −4e-13 relative), so it is not certified; at ±10 %
    # even the open-loop plant family has no common quadratic Lyapunov function.
    stages = []
    cert = certify_design(paper_design, plant, polytope=plant_polytope(0.001),
                          progress=stages.append)
    return cert, stages


@pytest.fixture(scope="module")
def design_cert(certified_with_stages):
    return certified_with_stages[0]


def test_design_certificate_reports_every_stage(certified_with_stages):
    _, stages = certified_with_stages
    assert stages == ["the control Riccati equation", "the estimator Riccati equation",
                      "closed-loop stability", "the H2 norm",
                      f"quadratic stability over {len(plant_polytope(0.001))} plants"]


def test_design_certificate_parts(design_cert):
    # Control equation by SDP and dual certificate; estimator by the dual certificate (its SDP
    # fails: see test_certificates); closed loop with the true plant by Lyapunov LMI.
    assert design_cert.control.certified, design_cert.control.verdict
    assert design_cert.estimator.relative_gap <= 1e-7
    assert design_cert.estimator.min_eig_rel >= -1e-11
    assert design_cert.stability.certified, design_cert.stability.verdict
    assert design_cert.stability.equation_certified
    assert design_cert.quadratic_stability.certified, design_cert.quadratic_stability.verdict
    assert design_cert.quadratic_stability.n_vertices == 17
    assert "DesignCertificate" in repr(design_cert)


def test_stability_margin_is_positive_but_tiny(design_cert):
    # The slowest closed-loop pole is 1 - 2.5e-9: the LMI certifies a strictly positive decrease,
    # small relative to ‖X‖, in the whitened basis. The LMI is posed so that t = 1 is the nominal
    # Lyapunov solution; the solver must reach it to its tolerance.
    s = design_cert.stability
    assert s.margin == pytest.approx(1.0, abs=1e-6)
    assert s.min_eig_X > 0 and s.min_eig_decrease > 0
    assert max(s.spectral_radii) == pytest.approx(1 - 2.5e-9, abs=1e-11)


def test_h2_lmi_matches_extended_precision(paper_design):
    # The 40-digit doubling sums the impulse response exactly for the float64 matrices. The LMI
    # (whitened basis) matches it to ~1e-9; the Stein-equation solvers do not (the loop's
    # eigenvalue pairs with λ_i λ_j ≈ 1 make them lose up to 1e-3), which is why the
    # certificate reports all of them.
    sys = design_closed_loop(paper_design)
    cert = certify_h2(sys, digits=30)  # the 30-digit doubling, evaluated once, is cert.extended
    exact = cert.extended
    # measured: LMI 6e-13 (one BLAS thread) to 1.6e-12 (threaded); Lyapunov 4.8e-7 to 1.1e-6
    # on one x86_64 machine and 3.6e-5 on an AMD EPYC one (OpenBLAS picks other kernels): the
    # Stein solution's error is round-off amplified by the loop's conditioning, so its bound
    # covers the platforms seen, not one of them
    assert cert.lmi == pytest.approx(exact, rel=1e-10)
    assert cert.lyapunov == pytest.approx(exact, rel=1e-4)
    assert cert.python_control == np.inf  # control.norm refuses poles within 1e-5 of |z| = 1


def test_h2_three_ways_agree_on_a_well_conditioned_system(plant):
    cert = certify_h2(plant.inertance)
    assert cert.certified and cert.basis == "Lyapunov equation and LMI agree"
    assert np.isnan(cert.extended)  # no arbiter needed
    assert cert.python_control == pytest.approx(cert.lyapunov, rel=1e-9)
    assert cert.lmi == pytest.approx(cert.lyapunov, rel=1e-6)


def _lyapunov_off_by(monkeypatch, rel):
    """Make certify_h2's Lyapunov solution wrong by `rel` (its H2 value by about rel/2): the
    verdict logic is tested on a known disagreement, not on the platform's round-off (on the
    paper's loop the true Lyapunov error is 1.9e-9 to 2.8e-9 depending on BLAS threading; it was
    0.5e-6 to 1.1e-6 with the refinement on a double-precision residual)."""
    from workbench import stability

    real = stability.solve_stein
    monkeypatch.setattr(stability, "solve_stein", lambda A, Q, **kw: (1 + rel) * real(A, Q, **kw))


def test_a_peers_error_never_vetoes_the_h2_certificate(paper_design, monkeypatch):
    from workbench import stability

    sys = design_closed_loop(paper_design)
    honest = certify_h2(sys)
    assert honest.certified
    real_dlyap = stability.control.dlyap
    monkeypatch.setattr(stability.control, "dlyap", lambda A, Q: 1.5 * real_dlyap(A, Q))
    cert = certify_h2(sys)
    assert cert.certified and cert.value == honest.value
    # reported only: the peer's value is sqrt(1.5) times its honest one (whose own error, 0.1 %
    # to 2.1 % by platform and by the last digits of the identified model, is the peer's),
    # and its error is measured against the verdict's value (to 1e-8: the trace of C X Cᵀ
    # cancels, so the rounding of 1.5·X shows at 5e-10)
    assert cert.python_control_dlyap == pytest.approx(np.sqrt(1.5) * honest.python_control_dlyap,
                                                      rel=1e-8)
    assert cert.peer_rel_error == pytest.approx(
        abs(cert.python_control_dlyap / cert.value - 1), rel=1e-12)
    # sqrt(1.5) - 1 = 0.225, less the honest peer's own error (measured 0.1 % to 2.1 %)
    assert cert.peer_rel_error > 0.15
    assert abs(cert.lmi / h2_extended(sys, 40) - 1) < 1e-9


@pytest.mark.parametrize("bits", [64, 53])
def test_the_stein_h2_of_a_slow_loop_matches_the_40_digit_doubling(paper_design, monkeypatch,
                                                                   bits):
    # The paper LQG's loop has a pole at 1 − 2.5e-9: its Gramian is 1e8 times BBᵀ, and a
    # residual in double precision is lost in the rounding of A X Aᵀ.  Refined twice on an
    # extended-precision residual (long double: bits = 64 where numpy has it; else 40-digit
    # ball arithmetic: bits = 53) the Stein H2 is 1e-9 to 5e-9 from the doubling (measured,
    # one or two BLAS threads); refined once on a double residual it is 7.9e-6 to 1.5e-5 off
    # (0.5e-6 to 2.4e-5 by platform).  2e-8: the floor is the rounding of X itself (three steps
    # gave up to 9e-9).
    from workbench import lyapunov
    from workbench.lmi_synthesis import h2_norm

    if bits == 64 and lyapunov.LONGDOUBLE_BITS < 64:
        pytest.skip("numpy's long double is a double on this platform")
    monkeypatch.setattr(lyapunov, "LONGDOUBLE_BITS", bits)
    sys = design_closed_loop(paper_design)
    A, B, C, D = (np.asarray(M) for M in (sys.A, sys.B, sys.C, sys.D))
    assert 1 - max(abs(np.linalg.eigvals(A))) < 1e-8
    exact = h2_extended(sys, 40)
    assert abs(h2_norm(A, B, C, D) / exact - 1) <= 2e-8
    assert abs(certify_h2(sys, sdp=False).lyapunov / exact - 1) <= 2e-8


def test_the_extended_residual_is_the_same_in_both_precisions(monkeypatch):
    # long double (64-bit significand) and 40-digit balls: the same A X Aᵀ − X + Q rounded to
    # double, on a slow loop's scales (‖X‖ = 1e8 ‖Q‖, the residual 1e-8 of the terms)
    from workbench import lyapunov

    rng = np.random.default_rng(7)
    n = 12
    A = np.linalg.qr(rng.standard_normal((n, n)))[0] * (1 - 1e-8)
    Q = rng.standard_normal((n, n))
    Q = Q @ Q.T
    X = lyapunov.solve_stein(A, Q, refine=False)
    if lyapunov.LONGDOUBLE_BITS < 64:
        pytest.skip("numpy's long double is a double on this platform")
    ld = lyapunov._extended_residual(A, X, Q)
    monkeypatch.setattr(lyapunov, "LONGDOUBLE_BITS", 53)
    ball = lyapunov._extended_residual(A, X, Q)
    scale = np.abs(X).max()
    assert np.abs(ld - ball).max() <= 2.0 ** -60 * scale
    # the residual is 2e-15 of the terms, and in double precision it is 3e-16 of them off
    # (measured): what a refinement on it cannot see
    assert np.abs(ball).max() > 2.0 ** -52 * scale
    assert np.abs(A @ X @ A.T - X + Q - ball).max() > 2.0 ** -56 * scale
    np.testing.assert_array_equal(ball, ball.T)


def test_a_gramian_is_singular_by_its_eigenvalues_not_by_how_cholesky_fares():
    from workbench.lyapunov import gramian_factor

    # Cholesky succeeds on diag(1, 1e-300); to working precision it is singular (10 n ε = 4.4e-15)
    assert np.linalg.cholesky(np.diag([1.0, 1e-300]))[1, 1] > 0
    assert gramian_factor(np.diag([1.0, 1e-300])) is None
    assert gramian_factor(np.diag([1.0, 4e-15])) is None
    assert gramian_factor(np.diag([1.0, -1e-20])) is None
    assert gramian_factor(np.diag([1.0, np.nan])) is None
    assert gramian_factor(np.zeros((0, 0))) is None
    L = gramian_factor(np.diag([1.0, 5e-15]))  # just above the threshold: kept
    assert L is not None and L[1, 1] == pytest.approx(np.sqrt(5e-15), rel=1e-12)
    W = np.array([[4.0, 2.0], [2.0, 2.0]])
    np.testing.assert_array_equal(gramian_factor(W), np.linalg.cholesky(W))


def test_the_arbiter_decides_when_the_own_methods_disagree(paper_design, monkeypatch):
    honest = certify_h2(design_closed_loop(paper_design), sdp=False)
    _lyapunov_off_by(monkeypatch, 2e-5)  # Lyapunov value 1e-5 off, the LMI right
    cert = certify_h2(design_closed_loop(paper_design))
    assert cert.certified
    assert "LMI" in cert.basis and "40-digit" in cert.basis and "Lyapunov" not in cert.basis
    assert cert.value == cert.extended
    assert abs(cert.lmi / cert.extended - 1) < 1e-9
    # 1e-5 injected on top of the Lyapunov equation's own error (2e-9 to 3e-9 here; 0.5e-6 to
    # 3.6e-5 by platform with the former refinement):
    # the injected part is the ratio to the honest value (to 1e-8: the trace of C X Cᵀ cancels,
    # so the rounding of (1 + 2e-5)·X shows at 4e-10)
    assert cert.lyapunov / honest.lyapunov - 1 == pytest.approx(np.sqrt(1 + 2e-5) - 1, abs=1e-8)


def test_h2_without_the_lmi_is_checked_not_skipped(paper_design, monkeypatch):
    # Without the LMI only the Lyapunov value is left; 1e-5 from the arbiter is outside
    # rtol = 1e-6: the lighter check gives the weaker verdict, with the numbers in its reason.
    _lyapunov_off_by(monkeypatch, 2e-5)
    sys = design_closed_loop(paper_design)
    light = certify_h2(sys, sdp=False)
    assert not light.certified and np.isnan(light.value)
    assert "no double-precision method agrees" in light.basis
    loose = certify_h2(sys, sdp=False, rtol=1e-4)
    assert loose.certified and loose.basis.startswith("Lyapunov equation agree")


def test_design_verdict_lists_what_it_combines(design_cert, paper_design, monkeypatch):
    from workbench import stability

    assert design_cert.certified
    assert list(design_cert.checks) == ["control", "estimator", "stability", "h2",
                                        "quadratic_stability"]
    assert "with SDPs" in design_cert.scope
    real_h2 = stability.certify_h2

    def h2_with_a_wrong_lyapunov(sys, **kw):
        with monkeypatch.context() as m:
            _lyapunov_off_by(m, 2e-5)
            return real_h2(sys, **kw)

    monkeypatch.setattr(stability, "certify_h2", h2_with_a_wrong_lyapunov)
    light = certify_design(paper_design, sdp=False)
    assert light.checks["h2"] is False and not light.certified
    assert light.checks["control"] and light.checks["stability"]
    assert "no SDP" in light.scope


def test_quadratic_stability_fails_at_ten_percent_for_the_plant_itself(plant):
    # ±10 % on masses and springs: even the open-loop plant family has no common quadratic
    # Lyapunov function (the LMI's best margin is negative), so no controller that leaves the
    # plant dynamics as they are (this one feeds back nothing) can be certified that way.
    cert = certify_stability(plant.A, [p.A for p in plant_polytope(0.1)])
    assert not cert.certified
    assert cert.margin < 0
    assert all(r < 1 for r in cert.spectral_radii)  # every vertex is stable on its own


def _solver_returns(monkeypatch, make_x):
    """certify_stability's SDP 'solves' to the X that make_x(n) gives (status inaccurate)."""
    from workbench import stability

    def fake(prob, solver, **kw):
        X = next(v for v in prob.variables() if v.ndim == 2)
        t = next(v for v in prob.variables() if v.ndim == 0)
        X.value, t.value = make_x(X.shape[0]), 0.5
        return "optimal_inaccurate", 0.0

    monkeypatch.setattr(stability, "solve_problem", fake)


def test_a_wrong_sdp_x_falls_back_to_the_nominal_lyapunov_solution(monkeypatch):
    # A stable A, and a solver 'answer' X = diag(1, -1): not positive definite. The nominal
    # Lyapunov solution (X = I in the whitened basis) certifies A alone; the verdict says so.
    A = np.array([[0.9, 0.3], [0.0, 0.5]])
    _solver_returns(monkeypatch, lambda n: np.diag([1.0] + [-1.0] * (n - 1)))
    cert = certify_stability(A)
    assert cert.certified, cert.verdict
    assert "fails the independent check" in cert.verdict
    assert "nominal Lyapunov solution passes it instead" in cert.verdict
    assert cert.min_eig_X == pytest.approx(1.0) and cert.min_eig_decrease > 0
    assert np.isnan(cert.margin)  # the solver's t = 0.5 came with the X that failed


def test_a_wrong_sdp_x_is_not_rescued_where_the_nominal_solution_fails(monkeypatch):
    # Two vertices with no common quadratic Lyapunov function through the nominal one: the
    # nominal solution does not decrease along the second vertex, so the verdict is rejected.
    A = np.array([[0.5, 0.0], [0.0, 0.5]])
    V = np.array([[0.5, 4.0], [0.0, 0.5]])  # stable (ρ = 0.5) but ‖V‖ > 1 in the nominal norm
    _solver_returns(monkeypatch, lambda n: np.diag([1.0] + [-1.0] * (n - 1)))
    cert = certify_stability(A, [V])
    assert not cert.certified
    assert "does not pass it either" in cert.verdict


def test_unstable_nominal_is_rejected():
    cert = certify_stability(np.diag([1.01, 0.5]))
    assert not cert.certified and "not stable" in cert.verdict


@pytest.mark.parametrize("sys, match", [
    (control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]]), "discrete-time"),
    (control.ss([[1.1]], [[1.0]], [[1.0]], [[0.0]], 0.1), "stable system"),
])
def test_h2_bad_input(sys, match):
    with pytest.raises(wb.InputError, match=match):
        certify_h2(sys)


def test_polytope_needs_nominal_plant(paper_design):
    with pytest.raises(wb.InputError, match="nominal plant"):
        certify_design(paper_design, None, sdp=False, polytope=plant_polytope(0.01))


def test_design_certificate_summary_carries_every_part(design_cert):
    s = design_cert.summary()
    assert s["certified"] is design_cert.certified and s["scope"] == design_cert.scope
    assert s["checks"] == design_cert.checks
    # every part is its own certificate's summary (or None where that part was not run)
    assert set(s) == {"certified", "checks", "scope", "control", "estimator", "stability",
                      "claims", "h2", "quadratic_stability", "hinf", "unchecked"}
    assert s["unchecked"] == list(design_cert.unchecked)
    for part in ("control", "estimator", "h2", "quadratic_stability", "hinf"):
        got = getattr(design_cert, part)
        assert s[part] == (None if got is None else got.summary()), part
    assert s["stability"] == design_cert.stability.summary()
    assert s["claims"] == design_cert.claims
    assert s["control"] is not None and s["estimator"] is not None


def test_design_certificate_repr_lists_every_part_it_ran(design_cert):
    c = design_cert
    assert repr(c) == "\n".join([
        f"DesignCertificate(certified={c.certified}; checked: {c.scope}",
        f"  control:   {c.control.verdict}",
        f"  estimator: {c.estimator.verdict}",
        f"  stability: {c.stability.verdict}",
        f"  H2: {c.h2!r}",
        # the 16 vertex plants and the nominal one (whose Lyapunov solution fixes the basis)
        f"  quadratic stability over {len(plant_polytope(0.001)) + 1} plants: "
        f"{c.quadratic_stability.verdict}"]) + ")"
    from dataclasses import replace

    bare = replace(c, control=None, h2=None, quadratic_stability=None,
                   claims={"pole_region": True, "h2_bound": False})
    assert not bare.certified  # recomputed from its parts: a claim is rejected
    assert repr(bare) == "\n".join([  # control and estimator lines need both
        f"DesignCertificate(certified=False; checked: {bare.scope}",
        f"  stability: {c.stability.verdict}",
        "  pole_region: certified", "  h2_bound: rejected"]) + ")"


def test_lyapunov_certificate_times_its_sdp():
    cert = certify_stability(np.array([[0.9, 0.3], [0.0, 0.5]]))
    assert cert.certified and cert.sdp_status == "optimal"
    assert isinstance(cert.sdp_time_s, float) and 0.0 < cert.sdp_time_s < 60.0
    assert certify_stability(np.array([[0.9]]), sdp=False).sdp_time_s == 0.0


def test_the_sdp_memory_estimate_is_that_of_the_dense_kkt_matrix(paper_design, monkeypatch):
    # certify_design refuses SDPs that would not fit before starting them: the estimate is four
    # 8-byte copies of the KKT matrix of size(size+1)/2 unknowns, size the larger of the loop
    # order and n + m of the control LMI
    from workbench import stability

    class Stop(Exception):
        pass

    seen = []

    def record(nbytes, what, advice):
        seen.append((nbytes, what))
        raise Stop

    monkeypatch.setattr(stability, "check_memory", record)
    with pytest.raises(Stop):
        wb.certify_design(paper_design, sdp=True)
    size = max(stability.design_closed_loop(paper_design).nstates,
               paper_design.problem.A.shape[0] + paper_design.problem.B.shape[1])
    assert seen == [(8.0 * 4 * (size * (size + 1) / 2) ** 2,
                     f"the SDPs of an order-{size} closed loop")]


def test_an_unstable_nominal_still_reports_every_spectral_radius():
    # the verdict is reached before the SDP, and the radii of the nominal and of each vertex
    # are in the certificate all the same
    V = np.diag([0.3, 0.2])
    cert = certify_stability(np.diag([1.01, 0.5]), [V])
    assert cert.sdp_status == "not run" and cert.n_vertices == 2
    assert cert.spectral_radii == pytest.approx([1.01, 0.3], rel=1e-12)


def test_certify_design_certifies_the_designs_own_riccati_solutions(paper_design):
    # the control and estimator certificates are about the P and Y the design holds, not a
    # DARE solved again: a design whose P is 0.1 % off is refused on the control equation
    import dataclasses

    cert = certify_design(paper_design, sdp=False, h2=False)
    assert np.array_equal(cert.control.P, paper_design.P)
    assert np.array_equal(cert.estimator.P, paper_design.Y)
    wrong = dataclasses.replace(paper_design, P=1.001 * paper_design.P)
    bad = certify_design(wrong, sdp=False, h2=False)
    assert not bad.checks["control"] and bad.checks["estimator"] and not bad.certified


@pytest.mark.parametrize("sys", [control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]]), "a system"],
                         ids=["continuous", "not a system"])
def test_certify_h2_names_what_it_takes(sys):
    with pytest.raises(wb.InputError, match=r"^sys should be a discrete-time "
                                         r"control\.StateSpace\.$"):
        certify_h2(sys)


# -- the quadratic-stability certificate's paths, one defect each ------------------------------

A_DIAG = np.diag([0.5, 0.9])


def test_uniform_margin_is_its_closed_form_on_a_diagonal_system():
    # X − AᵀXA ⪰ t I with trace X = 2 on diag(a, b): t = 2 / (1/(1 − a²) + 1/(1 − b²))
    cert = certify_stability(A_DIAG, margin_shape="uniform")
    assert cert.certified and cert.verdict == "certified"
    assert cert.margin == pytest.approx(2 / (1 / 0.75 + 1 / 0.19), rel=1e-8)  # measured 4e-12


def test_a_malformed_vertex_is_refused_by_its_index():
    with pytest.raises(wb.InputError, match=r"vertex 1 should be a finite \(2, 2\) matrix; "
                                            r"got \(3, 3\)\."):
        certify_stability(A_DIAG, [np.eye(3)])
    with pytest.raises(wb.InputError, match=r"vertex 2 should be a finite \(2, 2\) matrix; "
                                            r"got \(2, 2\)\."):
        certify_stability(A_DIAG, [A_DIAG, np.full((2, 2), np.nan)])


def test_a_polytope_without_the_lmi_is_not_certified():
    cert = certify_stability(A_DIAG, [np.diag([0.6, 0.8])], sdp=False)
    assert not cert.certified and cert.sdp_status == "not run"
    assert cert.verdict == "rejected: quadratic stability of a polytope needs the LMI (sdp=True)"
    # one matrix needs no LMI: the Lyapunov equation certifies it
    assert certify_stability(A_DIAG, sdp=False).certified


def test_an_lmi_without_answer_falls_back_to_the_nominal_solution_only_where_it_holds(
        monkeypatch):
    from workbench import stability

    monkeypatch.setattr(stability, "solve_problem", lambda prob, solver, **kw:
                        ("solver_error", 0.125))
    cert = certify_stability(A_DIAG)
    assert cert.certified and np.isnan(cert.margin) and cert.sdp_status == "solver_error"
    assert cert.verdict == ("certified (the LMI returned no solution (solver_error); the "
                            "nominal Lyapunov solution passes it instead)")
    # X = I in the whitened basis: λmin(X) = 1 and λmin(X − AᵀXA) = 1 − 0.9²
    assert cert.min_eig_X == pytest.approx(1.0, rel=1e-12)
    assert cert.min_eig_decrease == pytest.approx(0.19, rel=1e-12)
    far = certify_stability(A_DIAG, [np.array([[0.5, 3.0], [0.0, 0.9]])])
    assert not far.certified
    assert far.verdict.startswith("rejected: the LMI returned no solution (solver_error); the "
                                  "nominal Lyapunov solution does not pass it either "
                                  "(λmin(X − AᵀXA) = -")


def test_an_h2_lmi_without_answer_leaves_the_verdict_to_the_extended_doubling(monkeypatch):
    from workbench import stability

    sys = control.ss(A_DIAG, [[1.0], [1.0]], [[1.0, 0.5]], 0, 1e-3)
    both = certify_h2(sys)
    monkeypatch.setattr(stability, "solve_problem", lambda prob, solver, **kw:
                        ("solver_error", 0.125))
    alone = certify_h2(sys)
    assert alone.certified and np.isnan(alone.lmi) and alone.lmi_status == "solver_error"
    assert alone.basis == "Lyapunov equation agree(s) with the 40-digit doubling"
    assert alone.value == pytest.approx(both.value, rel=1e-12)


@pytest.mark.parametrize("call, match", [
    (lambda: plant_polytope(1.0),
     r"spread should be in \[0, 1\) \(a relative spread\); got 1\.0"),
    (lambda: plant_polytope(0.1, plant=wb.two_mass_plant(), m1=2.0),
     r"pass either plant= or the two-mass keywords, not both; got \['m1'\]"),
    (lambda: plant_polytope(0.1, plant=wb.chain_plant([1.0] * 7, [1.0] * 7, [0.1] * 7,
                                                      ts=1e-3)),
     r"14 varying parameters give 2\^14 vertices; vary at most 12\."),
])
def test_plant_polytope_refuses_what_it_cannot_build(call, match):
    with pytest.raises(wb.InputError, match=match):
        call()


@pytest.mark.parametrize("miss, accepted", [(1.5e-8, False), (0.5e-8, True)])
def test_the_h2_lmis_answer_is_checked_against_its_spectral_norm(monkeypatch, miss, accepted):
    """A = 0, B = I: the LMI is X − I ⪰ 0 (the basis whitening W = I keeps B Bᵀ = I).  A solver
    answer X = diag(1 − miss, 1, 1, 1) misses it by `miss`; the independent check allows
    1e-8 ‖X‖₂ = 1e-8 (‖X‖_F would allow 2e-8), so 1.5e-8 is refused and 0.5e-8 taken."""
    from workbench import stability

    def answer(prob, solver, **kw):
        prob.variables()[0].value = np.diag([1.0 - miss, 1.0, 1.0, 1.0])
        return "optimal", 0.01

    monkeypatch.setattr(stability, "solve_problem", answer)
    sys = control.ss(np.zeros((4, 4)), np.eye(4), np.ones((1, 4)), 0, 1e-3)
    cert = certify_h2(sys)
    assert cert.lyapunov == pytest.approx(2.0, rel=1e-15)
    if accepted:
        assert cert.lmi_status == "optimal"
        # trace(C X Cᵀ) loses at most `miss` of 4 whatever the orthogonal basis
        assert np.sqrt(4 - miss) * (1 - 1e-14) <= cert.lmi <= 2.0
    else:
        assert cert.lmi_status == "optimal (fails the independent feasibility check)"
        assert np.isnan(cert.lmi) and cert.certified  # the doubling arbitrates


def test_an_h2_certificate_without_the_lmi_says_so_and_spends_no_time_on_it():
    sys = control.ss(A_DIAG, [[1.0], [1.0]], [[1.0, 0.5]], 0, 1e-3)
    cert = certify_h2(sys, sdp=False)
    assert (cert.lmi_status, cert.lmi_time_s) == ("not run", 0.0) and np.isnan(cert.lmi)
    assert cert.certified and cert.basis == "Lyapunov equation agree(s) with the 40-digit doubling"


def test_the_lyapunov_equation_certifies_below_a_residual_of_1e_12_only(monkeypatch):
    # The closed-form certificate holds when X₀ ≻ 0 and its Stein residual is below 1e-12: at
    # exactly 1e-12 it fails (and says so), one double below it holds.
    from workbench import stability

    A = np.array([[0.9, 0.3], [0.0, 0.5]])
    for residual, certified in ((1e-12, False), (np.nextafter(1e-12, 0.0), True)):
        monkeypatch.setattr(stability, "stein_residual", lambda *a, r=residual: r)
        cert = certify_stability(A, sdp=False)
        assert cert.equation_certified is certified and cert.certified is certified
        assert cert.equation_residual == residual
        if not certified:
            assert cert.verdict == ("rejected: the nominal Lyapunov equation certificate "
                                    "failed (residual 1.0e-12)")


@pytest.mark.parametrize("a, b", [(0.5, 0.9), (0.95, 0.2)])
def test_the_nominal_margin_is_the_largest_decrease_of_the_whitened_lyapunov_function(a, b):
    # A = diag(a, b): X₀ = diag(1/(1 − a²), 1/(1 − b²)), and in the basis where X₀ = I the
    # decrease X − AᵀXA ⪰ t N, N = X₀'s decrease I mapped there and scaled to spectral norm 1,
    # trace X = 2, is largest at X = I: t = max(1 − a², 1 − b²) (the Frobenius scaling would
    # give the root of the sum of squares).  Solver tolerance 1e-10; measured 7e-11.
    cert = certify_stability(np.diag([a, b]))
    assert cert.certified
    assert cert.margin == pytest.approx(max(1 - a * a, 1 - b * b), rel=1e-8)


def test_the_arbiter_runs_at_the_digits_asked(monkeypatch):
    # Without the LMI (sdp=False) the doubling arbitrates, at `arbiter_digits` digits, and the
    # certificate names that precision.  H2 of 1/(z − 0.5): 1/√0.75.
    import control

    from workbench import stability

    sys = control.ss(np.array([[0.5]]), np.array([[1.0]]), np.array([[1.0]]), 0.0, 1.0)
    asked = []
    real = stability.h2_extended

    def recording(s, digits=40, **kw):
        asked.append(digits)
        return real(s, digits, **kw)

    monkeypatch.setattr(stability, "h2_extended", recording)
    cert = certify_h2(sys, sdp=False, arbiter_digits=25)
    assert asked == [25]
    assert cert.certified and cert.extended == pytest.approx(1 / np.sqrt(0.75), rel=1e-15)
    assert cert.basis == "Lyapunov equation agree(s) with the 25-digit doubling"
