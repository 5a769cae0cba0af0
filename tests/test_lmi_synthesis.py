"""LMI synthesis (workbench.lmi_synthesis) and the robust-stability tests (workbench.robust).

Cross-validation: without a pole region or an H∞ constraint the H2 synthesis solves the problem
the LQG solves through two Riccati equations, so both must reach the same H2 cost.  Tolerance:
the LMI's optimum is degenerate (I − XY becomes singular at the H2 optimum, where strict
complementarity fails), and Clarabel stops 1e-5 to 1e-4 (relative) above it on these systems;
the bound is asked to lie within 2e-3 of the LQG cost, and the controller rebuilt from it to lie
between the LQG cost (it cannot beat the optimum) and the bound.
"""

from types import SimpleNamespace

import numpy as np
import pytest
import scipy.linalg

import workbench as wb
from workbench.errors import AssumptionError, InputError
from workbench.lmi_synthesis import LMIDesign, design_lmi, fixed_modes, h2_norm, synthesize
from workbench.riccati import solve_dare
from workbench.robust import certify_robust_stability, grid_stability

H2_AGREEMENT = 2e-3


def _loop(A, B1, B2, C1, C2, D12, D21, Ac, Bc, Cc):
    Acl = np.block([[A, B2 @ Cc], [Bc @ C2, Ac]])
    return Acl, np.vstack([B1, Bc @ D21]), np.hstack([C1, D12 @ Cc])


def _lqg(A, B1, B2, C1, C2, D12, D21):
    c = solve_dare(A, B2, C1.T @ C1, D12.T @ D12, C1.T @ D12)
    e = solve_dare(A.T, C2.T, B1 @ B1.T, D21 @ D21.T, B1 @ D21.T)
    K, L = c.K, -e.K.T
    return A + B2 @ K - L @ C2, L, K


def _random_plant(rng, n, ts):
    nu = ny = 2
    nw, nz = 3, 3
    F = rng.standard_normal((n, n))
    F -= (max(np.linalg.eigvals(F).real) + 0.5) * np.eye(n)
    A = scipy.linalg.expm(F * ts) if ts < 1 else 0.9 * F / max(abs(np.linalg.eigvals(F)))
    B1 = rng.standard_normal((n, nw))
    B2 = (ts if ts < 1 else 1.0) * rng.standard_normal((n, nu))
    C1 = np.vstack([rng.standard_normal((nz - nu, n)), np.zeros((nu, n))])
    D12 = np.vstack([np.zeros((nz - nu, nu)), np.eye(nu)])
    C2 = rng.standard_normal((ny, n))
    D21 = np.hstack([np.zeros((ny, nw - ny)), np.eye(ny)])
    return A, B1, B2, C1, C2, D12, D21


@pytest.mark.parametrize("seed,ts", [(1, 1.0), (2, 1.0), (3, 1e-3), (4, 1e-3)])
def test_unconstrained_h2_synthesis_reaches_the_lqg_optimum(seed, ts):
    rng = np.random.default_rng(seed)
    A, B1, B2, C1, C2, D12, D21 = _random_plant(rng, 5, ts)
    h_lqg = h2_norm(*_loop(A, B1, B2, C1, C2, D12, D21, *_lqg(A, B1, B2, C1, C2, D12, D21)))
    r = synthesize(A, B1, B2, C1, C2, np.zeros((3, 3)), D12, D21, np.zeros((2, 2)), ts,
                   margin=0.0, cost_scale=h_lqg)
    h_lmi = h2_norm(*_loop(A, B1, B2, C1, C2, D12, D21, r["A_c"], r["B_c"], r["C_c"]))
    assert abs(r["h2_bound"] / h_lqg - 1) < H2_AGREEMENT
    assert h_lqg * (1 - 1e-9) <= h_lmi <= r["h2_bound"] * (1 + 1e-6)
    # the LMI margins (λmin / ‖M‖ of each LMI at the solver's answer): at the optimum the
    # Lyapunov LMI is active, its margin within the solver's tolerance of 0 from either side
    # (measured: at most 3.0e-9 in magnitude on these four systems)
    assert set(r["margins"]) == {"h2_lyapunov", "h2_input"}
    assert all(isinstance(v, float) and abs(v) < 1e-7 for v in r["margins"].values())
    # of the two reconstructions (exact, observer form) the better one that passes is returned
    passing = [v["h2"] for v in r["conditioning"]["reconstructions"].values()
               if v["spectral_radius"] < 1 and v["h2"] <= r["h2_bound"] * (1 + 1e-6)]
    assert h_lmi == pytest.approx(min(passing), rel=1e-8)
    # the delta form the controller was built from, returned too (A_c = I + t_s A_δ): the
    # realizations can start from it, without the cancellation of (A_c − I) / t_s
    n = A.shape[0]
    slack = 10 * np.finfo(float).eps * np.linalg.norm(r["A_c"]) / ts
    assert np.abs(r["A_delta"] - (r["A_c"] - np.eye(n)) / ts).max() <= slack
    np.testing.assert_allclose(ts * r["B_delta"], r["B_c"], rtol=1e-15, atol=0)


def _channel_hinf(loop, ts):
    from workbench.hinf import hinf_norm

    Acl, Bcl, Ccl = (np.asarray(M) for M in loop[:3])
    return hinf_norm(Acl, Bcl[:, [0]], Ccl[[0]], np.zeros((1, 1)), ts)


@pytest.mark.parametrize("seed,ts,tight", [(1, 1.0, 0.8), (2, 1.0, 0.8), (3, 1e-3, None),
                                           (4, 1e-3, 1.0)])
def test_a_loose_hinf_bound_leaves_the_h2_optimum_and_a_tight_one_is_met(seed, ts, tight):
    # The H∞ LMI (z_0 ← w_0) shares the Lyapunov matrix of the H2 LMIs (Scherer, Gahinet &
    # Chilali 1997): a bound 10⁴ times the H∞ norm of the LQG loop must leave the H2 optimum
    # where it is (to H2_AGREEMENT, the solver's accuracy on these systems).  With C and D
    # alone divided by the bound (P asked to be the storage of T/γ, not of T), seeds 1, 3 and
    # 4 returned 'infeasible' or 'solver_error' for every bound from 1 to 100.  A bound below
    # the LQG loop's norm is met (numpy's H∞ norm of the returned loop) at a higher H2 cost;
    # for seed 3 the shared P makes bounds below 3× the LQG loop's norm infeasible (measured),
    # the conservatism of one Lyapunov matrix for both objectives.
    A, B1, B2, C1, C2, D12, D21 = _random_plant(np.random.default_rng(seed), 5, ts)
    args = (A, B1, B2, C1, C2, np.zeros((3, 3)), D12, D21, np.zeros((2, 2)), ts)
    lqg_loop = _loop(A, B1, B2, C1, C2, D12, D21, *_lqg(A, B1, B2, C1, C2, D12, D21))
    h_lqg, free = h2_norm(*lqg_loop), _channel_hinf(lqg_loop, ts)
    for factor in (1e4,) if tight is None else (1e4, tight):
        bound = factor * free
        r = synthesize(*args, margin=0.0, cost_scale=h_lqg, hinf=([0], [0], bound))
        loop = _loop(A, B1, B2, C1, C2, D12, D21, r["A_c"], r["B_c"], r["C_c"])
        assert _channel_hinf(loop, ts) <= bound * (1 + 1e-6)
        assert h2_norm(*loop) <= r["h2_bound"] * (1 + 1e-6)
        assert set(r["margins"]) == {"h2_lyapunov", "h2_input", "hinf"}
        if factor == 1e4:
            assert abs(r["h2_bound"] / h_lqg - 1) < H2_AGREEMENT
        else:
            assert r["h2_bound"] > h_lqg * 1.05  # the bound costs H2 (measured 1.4-3.1x)


def _observer_form_checked_as(radius, h2, hinf):
    """A stand-in for lmi_synthesis._loop_check: the exact reconstruction (checked first) made
    unstable, the observer form given (radius, h2, hinf) as its check's values."""
    calls: list = []

    def check(*args):
        calls.append(args)
        if len(calls) == 1:
            return 1.008, float("inf"), None
        return radius, h2, hinf

    return check


def test_a_reconstruction_is_kept_only_within_the_hinf_bound(one_mass, one_mass_design,
                                                             monkeypatch):
    # With an H∞ bound on a channel (w_d → z_pos of the one-mass problem, twice the norm of
    # the region design: feasible), a reconstruction is kept when its H∞ norm is within 1e-6
    # of the bound above (on that edge too), not a double beyond it, nor without a value.
    from workbench import lmi_synthesis
    from workbench.hinf import hinf_norm as _hinf_norm
    from workbench.lmi_synthesis import _d11, _hinf_channel, _prepare, balanced_basis
    from workbench.stability import design_closed_loop

    loop = design_closed_loop(one_mass_design)
    free = _hinf_norm(np.asarray(loop.A), np.asarray(loop.B)[:, -1:], np.asarray(loop.C)[:1],
                      np.zeros((1, 1)), 1e-3)
    prob, *_ = _prepare(one_mass, None, None, None, None, 1e-2, 1e-2, 1.0, "consistent", None)
    hinf = _hinf_channel(prob, {"bound": 2 * free, "inputs": ["w_d"], "outputs": ["z_pos"]})
    args = (prob.A, prob.D1, prob.B, prob.E1, prob.C, _d11(prob), prob.E2, prob.D2, prob.D,
            prob.ts)
    basis, _ = balanced_basis(prob.A, np.hstack([prob.D1, prob.B]), np.vstack([prob.E1, prob.C]))
    bound = synthesize(*args, hinf=hinf, margin=0.0, basis=basis)["h2_bound"]
    edge = hinf[2] * (1 + 1e-6)
    for hv, kept in ((edge, True), (np.nextafter(edge, np.inf), False), (None, False)):
        monkeypatch.setattr(lmi_synthesis, "_loop_check", _observer_form_checked_as(0.5, bound, hv))
        r = synthesize(*args, hinf=hinf, margin=0.0, basis=basis)
        assert r["reconstruction"] == ("observer" if kept else "exact"), hv


@pytest.mark.parametrize("rho", [None, 0.99])
def test_a_reconstruction_is_kept_only_within_the_bound_and_the_region(rho, monkeypatch):
    # The rule that picks the controller among the reconstructions (exact, observer form), at
    # its edges: stable (radius < 1), inside the region (radius ≤ ρ), H2 within 1e-6 of the
    # bound above; none passing → the exact form is returned (and the design's check says so).
    from workbench import lmi_synthesis

    A, B1, B2, C1, C2, D12, D21 = _random_plant(np.random.default_rng(1), 5, 1.0)
    args = (A, B1, B2, C1, C2, np.zeros((3, 3)), D12, D21, np.zeros((2, 2)), 1.0)
    bound = synthesize(*args, rho=rho, margin=0.0)["h2_bound"]
    edge = 1.0 if rho is None else rho
    for radius, factor, kept in ((0.5, 1 + 0.5e-6, True), (0.5, 1 + 2e-6, False),
                                 (edge, 1.0, rho is not None), (edge + 1e-9, 1.0, False)):
        monkeypatch.setattr(lmi_synthesis, "_loop_check",
                            _observer_form_checked_as(radius, bound * factor, None))
        r = synthesize(*args, rho=rho, margin=0.0)
        assert r["h2_bound"] == pytest.approx(bound, rel=1e-12)
        assert r["reconstruction"] == ("observer" if kept else "exact"), (radius, factor)


def test_a_pole_region_costs_h2_and_is_respected():
    rng = np.random.default_rng(5)
    ts = 1e-3
    A, B1, B2, C1, C2, D12, D21 = _random_plant(rng, 4, ts)
    free = synthesize(A, B1, B2, C1, C2, np.zeros((3, 3)), D12, D21, np.zeros((2, 2)), ts,
                      margin=0.0)
    Acl, *_ = _loop(A, B1, B2, C1, C2, D12, D21, free["A_c"], free["B_c"], free["C_c"])
    slow = max(abs(np.linalg.eigvals(Acl)))
    rho = 1 - (1 - slow) * 3  # three times faster decay than the unconstrained design
    reg = synthesize(A, B1, B2, C1, C2, np.zeros((3, 3)), D12, D21, np.zeros((2, 2)), ts,
                     margin=0.0, rho=rho)
    Acl, B, C = _loop(A, B1, B2, C1, C2, D12, D21, reg["A_c"], reg["B_c"], reg["C_c"])
    assert max(abs(np.linalg.eigvals(Acl))) <= rho * (1 + 1e-12)
    assert reg["h2_bound"] > free["h2_bound"] * (1 - 1e-6)
    assert h2_norm(Acl, B, C) <= reg["h2_bound"] * (1 + 1e-6)


@pytest.fixture(scope="module")
def one_mass():
    """One mass on a spring (p = m = 1): not the paper's plant."""
    return wb.chain_plant([2.0], [3.0], [0.2], ts=1e-3)


@pytest.fixture(scope="module")
def one_mass_design(one_mass):
    # E_u = 1e-2: with E_u = 1e-3 this loop loses stability at −5 % on the mass (measured:
    # spectral radius 1.0011), with 1e-2 the ±10 % box is certified.
    return design_lmi(one_mass, E_u=1e-2, eps=1e-2, force_noise=1.0, tau_max=5.0)


# The designs below are solved once per module and shared (each LMI solve takes seconds); the
# tests only read them.
@pytest.fixture(scope="module")
def model_design(one_mass):
    """The one-mass LMI design from its inertance model and C_pos (no compliance check), with
    the region τ_max = 5 s: what a design file stores and verifies again."""
    model = wb.as_inertance_model(one_mass.inertance)
    return design_lmi(model, one_mass.C_pos, E_u=1e-2, eps=1e-2, force_noise=1.0, tau_max=5.0,
                      compliance_tol=None), model


@pytest.fixture(scope="module")
def model_design_free(one_mass):
    """As :func:`model_design`, without a pole region."""
    model = wb.as_inertance_model(one_mass.inertance)
    return design_lmi(model, one_mass.C_pos, E_u=1e-2, eps=1e-2, force_noise=1.0,
                      compliance_tol=None), model


@pytest.fixture(scope="module")
def one_mass_design_free(one_mass):
    """The one-mass LMI design from the plant, without a pole region."""
    return design_lmi(one_mass, E_u=1e-2, eps=1e-2, force_noise=1.0)


def test_lmi_design_on_another_plant_is_checked_and_closes_the_loop(one_mass, one_mass_design):
    d = one_mass_design
    assert isinstance(d, LMIDesign) and d.in_region and d.stabilizing
    # a Plant is its own exact compliance: nothing to check (an identified model is checked)
    assert d.settings["compliance_check"] is None
    assert d.h2 <= d.h2_bound * (1 + 1e-6)
    assert d.controller.ninputs == 2 and d.controller.noutputs == 1
    # every system of the design at the plant's sampling time (python-control's dt=True would
    # be "discrete, unspecified")
    for sys in (d.controller, d.G_bp, d.W_r, d.W_b):
        assert sys.dt == one_mass.ts and type(sys.dt) is float
    cl = wb.close_loop(one_mass, d)
    assert cl.spectral_radius <= d.region_radius * (1 + 1e-12)  # true plant = design model
    g1 = np.asarray(cl.G_sens_v(1.0), dtype=complex)
    assert np.abs(g1).max() < 1e-10  # Proposition 2.1 holds by structure
    run = wb.simulate_tracking(one_mass, cl, duration=4.0, bias=[2.0],
                               force=np.ones((4000, 1)), steady_window_s=1.0)
    assert np.all(np.isfinite(run.y_pos))


def test_force_disturbance_input_of_the_loop(one_mass, one_mass_design):
    cl = wb.close_loop(one_mass, one_mass_design)
    n = 2000
    zero = wb.simulate_tracking(one_mass, cl, duration=2.0, bias=[0.0], steady_window_s=1.0)
    push = wb.simulate_tracking(one_mass, cl, duration=2.0, bias=[0.0], steady_window_s=1.0,
                                force=np.ones((n, 1)))
    assert np.abs(push.y_pos - zero.y_pos).max() > 1e-4  # a 1 N push moves the mass
    with pytest.raises(InputError, match="force should be"):
        wb.simulate_tracking(one_mass, cl, duration=2.0, force=np.ones((n, 2)),
                             steady_window_s=1.0)


def test_a_region_slower_than_a_fixed_mode_is_refused_before_solving(one_mass):
    # W_r (5.14) has a pole at 0.9995: a 2 s mode no controller moves.
    with pytest.raises(AssumptionError, match="no controller can move") as err:
        design_lmi(one_mass, tau_max=1.0)
    assert "tau_max above 1.99" in str(err.value)
    pr = wb.standard_problem(one_mass.A, one_mass.B, one_mass.C_acc, one_mass.D_acc,
                             one_mass.C_pos, one_mass.ts,
                             G_bp=wb.paper_backward_path_filter(1, 1e-3),
                             W_r=wb.paper_reference_filter(1, 1e-3),
                             W_b=wb.default_bias_filter(1, 1e-3))
    fm = np.sort(np.abs(fixed_modes(pr)))
    assert np.allclose(fm, [0.995, 0.999, 0.9995], atol=1e-9)


def test_the_fixed_modes_too_slow_for_the_region_are_named_with_their_time_constants(one_mass):
    # W_r's poles 0.9995 and 0.995 and a bias filter pole 0.97: time constants
    # −t_s/ln|z| = 1.99950, 0.19950 and 0.03283 s, listed slowest first to 4 decimals.
    with pytest.raises(AssumptionError) as err:
        design_lmi(one_mass, W_b=wb.default_bias_filter(1, 1e-3, pole=0.97), tau_max=0.01)
    assert str(err.value) == (
        "the generalized plant has modes no controller can move (the command, bias or G_bp "
        "filters, or an uncontrollable/unobservable plant mode) with time constants "
        "[1.9995, 0.1995, 0.0328] s, slower than tau_max = 0.01 s; choose tau_max above "
        "1.999 s or faster filters.")
    assert err.value.assumption == "fixed modes inside the pole region"


def test_bad_design_inputs_get_clear_errors(one_mass):
    with pytest.raises(InputError, match="tau_max"):
        design_lmi(one_mass, tau_max=-1.0)
    with pytest.raises(InputError, match="hinf"):
        design_lmi(one_mass, hinf={"outputs": ["z_pos"]})
    with pytest.raises(InputError, match="not one of"):
        design_lmi(one_mass, hinf={"bound": 1.0, "inputs": ["w_nothing"]})
    for bad, match in (({"bound": 1.0, "outputs": 5}, r"hinf\['outputs'\] should be a non-e"),
                       ({"bound": 1.0, "inputs": "w_d"}, r"hinf\['inputs'\] should be a non-e"),
                       ({"bound": 1.0, "outputs": []}, r"hinf\['outputs'\] should be a non-e"),
                       ({"bound": float("nan")}, r"hinf\['bound'\] should be finite"),
                       ({"bound": True}, r"hinf\['bound'\] should be a real number"),
                       ({"bound": 1.0, "channel": "z"}, "hinf should be a dict"),
                       ([1.0], "hinf should be a dict")):
        with pytest.raises(InputError, match=match):
            design_lmi(one_mass, hinf=bad)


def test_hinf_bound_is_met_when_asked(one_mass, one_mass_design):
    d0 = one_mass_design
    from workbench.hinf import hinf_norm
    from workbench.stability import design_closed_loop

    loop = design_closed_loop(d0)
    B = np.asarray(loop.B)[:, -1:]  # w_d: the force disturbance
    C = np.asarray(loop.C)[:1]  # z_pos
    free = hinf_norm(np.asarray(loop.A), B, C, np.zeros((1, 1)), 1e-3)
    d = design_lmi(one_mass, E_u=1e-2, eps=1e-2, force_noise=1.0, tau_max=5.0,
                   hinf={"bound": 0.7 * free, "inputs": ["w_d"], "outputs": ["z_pos"]})
    assert d.hinf <= 0.7 * free * (1 + 1e-6)
    assert d.h2_bound >= d0.h2_bound * (1 - 1e-6)  # a constraint cannot lower the H2 bound
    # the constraint is part of the design's settings (a design file re-checks it on load)
    assert d.settings["hinf"] == {"bound": 0.7 * free, "inputs": ["w_d"], "outputs": ["z_pos"]}


def test_parameter_dependent_certificate_is_not_fooled_by_stable_vertices():
    # Both vertices nilpotent (stable), their midpoint [[0, 1.5], [1.5, 0]] is not.
    A1 = np.array([[0.0, 3.0], [0.0, 0.0]])
    A2 = A1.T
    cert = certify_robust_stability([A1, A2], ts=1.0)
    assert not cert.certified
    # A contraction family is certified.
    rng = np.random.default_rng(0)
    base = rng.standard_normal((4, 4))
    base *= 0.5 / max(abs(np.linalg.eigvals(base)))
    verts = [base + 0.05 * rng.standard_normal((4, 4)) for _ in range(4)]
    cert = certify_robust_stability(verts, nominal=base, ts=1.0)
    assert cert.certified and cert.min_eig > 0 and cert.verdict == "certified"
    radii = [max(abs(np.linalg.eigvals(M))) for M in verts]
    assert cert.vertex_radii == pytest.approx(radii, rel=1e-12)
    # An unstable vertex is rejected before any LMI.
    cert = certify_robust_stability([base, 1.5 * np.eye(4)], ts=1.0)
    assert not cert.certified and "vertex 1" in cert.verdict


def test_the_hull_sample_finds_the_unstable_member_between_stable_vertices():
    # Nilpotent vertices; the member λ A1 + (1 − λ) A2 has eigenvalues ±3√(λ(1 − λ)): unstable
    # for λ in [0.127, 0.873], worst at λ = 1/2 (radius 1.5).
    A1 = np.array([[0.0, 3.0], [0.0, 0.0]])
    hull = wb.sample_hull([A1, A1.T], samples=400, seed=2)
    assert not hull.stable and hull.n_samples == 402
    lam = np.array(hull.worst_weights)
    assert lam.sum() == pytest.approx(1.0, abs=1e-12) and lam.min() >= 0
    assert hull.max_radius == pytest.approx(3 * np.sqrt(lam[0] * lam[1]), rel=1e-9)
    assert hull.max_radius > 1.49  # 400 members land within 1 % of λ = 1/2
    # expected unstable fraction (0.745 + 0.389) / 2 = 0.567: λ uniform on the edge half,
    # Beta(0.3, 0.3) (Dirichlet on two vertices) on the other; measured 0.592 (seed 2)
    assert 0.5 < hull.n_unstable / hull.n_samples < 0.65
    # A contraction family: every member stable, the largest radius at most the vertices'
    # bound (a convex combination of matrices of norm ≤ 0.9 has norm ≤ 0.9).
    rng = np.random.default_rng(0)
    verts = []
    for _ in range(5):
        M = rng.standard_normal((4, 4))
        verts.append(0.9 * M / np.linalg.norm(M, 2))
    hull = wb.sample_hull(verts, samples=200, seed=0)
    radii = [max(abs(np.linalg.eigvals(M))) for M in verts]
    assert hull.stable and hull.n_unstable == 0
    assert max(radii) <= hull.max_radius <= 0.9  # the vertices are members
    # the same seed gives the same members
    assert wb.sample_hull(verts, samples=200, seed=0).max_radius == hull.max_radius


@pytest.mark.parametrize("bad,match", [
    ([np.eye(2), np.eye(3)], "one size"),
    ([np.array([[np.nan]])], "finite"),
    ([], "one size"),
    ("not matrices", "square real matrices|one size"),
])
def test_the_hull_sample_refuses_bad_vertices(bad, match):
    with pytest.raises(InputError, match=match):
        wb.sample_hull(bad)


def test_a_robust_lmi_without_solution_is_rejected_with_the_vertex_radii(monkeypatch):
    # the solver returns nothing: rejected, and the vertex radii (computed before) still there
    from workbench import certificates

    seen = {}

    def no_solution(prob, solver, **opts):
        seen.update(opts, solver=solver)
        return "solver_error", 0.25

    monkeypatch.setattr(certificates, "solve_problem", no_solution)
    verts = [0.5 * np.eye(3), np.diag([0.4, 0.6, 0.2])]
    cert = certify_robust_stability(verts, ts=1.0)
    assert not cert.certified
    assert cert.verdict == "rejected: the LMI returned no solution (solver_error)"
    assert cert.vertex_radii == pytest.approx([0.5, 0.6], rel=1e-15)
    assert cert.solve_s == 0.25  # the time the solver took, reported with the rejection
    # Clarabel with the tolerances asked for and 400 iterations (its default stops at 200)
    assert seen == dict(solver="CLARABEL", tol_gap_abs=1e-9, tol_gap_rel=1e-9, tol_feas=1e-9,
                        max_iter=400)


def test_parameter_dependent_certificate_on_a_fast_sampled_loop(one_mass, one_mass_design):
    verts = [wb.robust.loop_matrix(pl, one_mass_design)
             for pl in wb.plant_polytope(0.1, plant=one_mass)]
    cert = certify_robust_stability(verts, nominal=wb.robust.loop_matrix(one_mass,
                                                                         one_mass_design))
    grid = grid_stability(one_mass_design, one_mass, 0.1, points=5)
    assert grid.n_points == 25 and grid.stable
    assert cert.certified, cert.verdict


def test_grid_agrees_with_close_loop_and_finds_instability(one_mass, one_mass_design):
    import dataclasses

    import control

    c = one_mass_design.controller
    bad = dataclasses.replace(one_mass_design, controller=control.ss(c.A, c.B, -40 * c.C, c.D,
                                                                     c.dt))
    g = grid_stability(bad, one_mass, 0.3, points=3)
    radii = [wb.close_loop(wb.perturbed_plant(one_mass, {"m1": fm, "k1": fk}), bad)
             .spectral_radius for fm in (0.7, 1.0, 1.3) for fk in (0.7, 1.0, 1.3)]
    assert g.n_points == 9
    assert g.max_radius == pytest.approx(max(radii), rel=1e-9)
    worst = int(np.argmax(radii))  # the grid's worst point and its eigenvalue, reported
    assert g.worst == pytest.approx({"m1": (0.7, 1.0, 1.3)[worst // 3],
                                     "k1": (0.7, 1.0, 1.3)[worst % 3]}, rel=1e-12)
    assert abs(g.worst_eigenvalue) == pytest.approx(max(radii), rel=1e-9)
    assert g.n_unstable == sum(r >= 1 for r in radii)
    assert g.n_unstable > 0 and not g.stable
    with pytest.raises(InputError, match="spread"):
        grid_stability(one_mass_design, one_mass, 1.5)


def test_lmi_design_file_round_trip_is_verified_not_trusted(one_mass, model_design, tmp_path):
    import json
    import zipfile

    from workbench import files
    from workbench.errors import FileFormatError

    d, model = model_design
    comp = wb.compliance.ComplianceModel(A=model.A, B=model.B, C_pos=one_mass.C_pos,
                                         ts=model.ts, method="exact", horizon=0,
                                         fit_residual=0.0)
    path = files.save_design(tmp_path / "lmi.npz", d, model, comp)
    back, *_ = files.load_design(path)
    assert isinstance(back, LMIDesign)
    assert np.array_equal(np.asarray(back.controller.A), np.asarray(d.controller.A))
    assert back.h2 == pytest.approx(d.h2, rel=1e-12) and back.in_region
    # A controller edited in the file (hash recomputed) is caught by the check, not trusted.
    with zipfile.ZipFile(path) as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    import io

    A = np.load(io.BytesIO(members["controller_A.npy"]))
    A[0, 0] += 0.5
    buf = io.BytesIO()
    np.save(buf, A)
    members["controller_A.npy"] = buf.getvalue()
    meta = json.loads(np.load(io.BytesIO(members["__meta__.npy"])).item())
    arrays = {n[:-4]: np.load(io.BytesIO(b)) for n, b in members.items()
              if n != "__meta__.npy"}
    meta.pop("content_sha256")
    meta.pop("format_version", None)
    files._write_npz(tmp_path / "edited.npz", arrays, meta)
    with pytest.raises(FileFormatError, match="fails the design's own check"):
        files.load_design(tmp_path / "edited.npz")
    # A malformed H∞ setting (hash recomputed) is refused by the schema, not iterated over.
    with zipfile.ZipFile(path) as zf:
        arrays["controller_A"] = np.load(io.BytesIO(zf.read("controller_A.npy")))
    for bad in ({"bound": 1.0, "outputs": 5}, {"bound": -1.0}):
        meta["settings"]["hinf"] = bad
        files._write_npz(tmp_path / "hinf.npz", arrays, meta)
        with pytest.raises(FileFormatError, match="hinf"):
            files.load_design(tmp_path / "hinf.npz")


def test_a_stored_enforced_compliance_tolerance_is_enforced_again(one_mass, model_design):
    # verified_design recomputes the compliance check with the tolerance the design enforced:
    # a stored design whose settings say "enforced, tol 1e-30" is refused (the exact one-mass
    # compliance is 3.1e-12 off in band), the same settings not enforced are verified
    from workbench.lmi_synthesis import verified_design

    d, model = model_design
    cc = d.settings["compliance_check"]
    assert cc["enforced"] is False and 0 < cc["band_error"] < 1e-10

    def verify(enforced):
        s = {**d.settings, "compliance_check": {**cc, "enforced": enforced, "tol": 1e-30}}
        return verified_design(model, one_mass.C_pos, d.controller, G_bp=d.G_bp, W_r=d.W_r,
                               W_b=d.W_b, settings=s)

    assert verify(False).h2 == pytest.approx(d.h2, rel=1e-12)
    with pytest.raises(wb.AssumptionError, match="the compliance cannot be trusted"):
        verify(True)


def test_a_loop_exactly_on_the_unit_circle_counts_as_unstable_on_the_grid(
        one_mass, one_mass_design, monkeypatch):
    # grid_stability's verdict at the boundary: a spectral radius of exactly 1 is not stable
    from workbench import robust

    eigvals = np.linalg.eigvals
    n_plant = one_mass.A.shape[0]  # the grid's plants are built (and checked) as they are

    def on_the_circle(A):
        return np.ones(A.shape[0]) if A.shape[0] > n_plant else eigvals(A)

    monkeypatch.setattr(robust.np.linalg, "eigvals", on_the_circle)
    g = grid_stability(one_mass_design, one_mass, 0.1, points=2)
    assert g.n_points == 4 and g.n_unstable == 4 and not g.stable and g.max_radius == 1.0


def test_bias_dc_gain_is_zero_by_structure_and_not_without_gbp(one_mass, one_mass_design):
    dc = wb.closed_loop.bias_dc_gain(one_mass, one_mass_design)
    assert dc["G_bp"] == 0.0 and dc["structural"] == 0.0
    assert dc["loop"] < 1e-6  # the whole loop at z = 1: round-off only
    d = wb.design_lqg(one_mass, G_bp=wb.identity_filter(1, 1e-3), require_gbp_zero_dc=False,
                      force_noise=1.0)
    dc = wb.closed_loop.bias_dc_gain(one_mass, d)
    assert dc["structural"] > 1e-5  # no zero at z = 1: a constant bias moves the mass (1.2e-4)
    assert dc["structural"] == pytest.approx(dc["loop"], rel=1e-6)


def test_certify_design_checks_an_lmi_designs_claims(one_mass, one_mass_design):
    cert = wb.certify_design(one_mass_design, one_mass)
    assert cert.control is None and cert.estimator is None
    assert cert.checks == {"stability": True, "h2": True, "region": True, "h2_bound": True}
    assert cert.certified


def test_certify_design_checks_the_claims_at_their_edges(one_mass, one_mass_design):
    # The region claim holds on its edge (radius = region radius) and not a double inside it;
    # the H2 claim within 1e-6 of the bound above, not 2e-6 above.
    import dataclasses

    from workbench.stability import design_closed_loop

    d = one_mass_design
    first = wb.certify_design(d, sdp=False)
    value = first.h2.value
    radius = float(max(abs(np.linalg.eigvals(np.asarray(design_closed_loop(d).A)))))
    for changes, region, h2_ok in (
            (dict(region_radius=radius, h2_bound=value / (1 + 0.5e-6)), True, True),
            (dict(region_radius=np.nextafter(radius, 0.0), h2_bound=value / (1 + 2e-6)),
             False, False)):
        cert = wb.certify_design(dataclasses.replace(d, **changes), sdp=False)
        assert cert.claims == {"region": region, "h2_bound": h2_ok}, changes
        assert cert.h2.value == value


def test_an_lmi_design_without_a_region_has_no_region_to_miss(one_mass, one_mass_design):
    import dataclasses

    # The same controller, claimed without a pole region: nothing to check, so it holds.
    free = dataclasses.replace(one_mass_design, region_radius=None)
    cert = wb.certify_design(free, one_mass, sdp=False)
    assert cert.checks["region"] is True and cert.checks["stability"] is True


def _with_direct_term(design):
    import dataclasses

    import control

    c = design.controller
    return dataclasses.replace(design, controller=control.ss(
        c.A, c.B, c.C, np.full(np.shape(c.D), 1e-3), c.dt))


@pytest.mark.parametrize("call, match", [
    (lambda m, d: design_lmi(m, tau_max="ten"), "tau_max"),
    (lambda m, d: design_lmi(m, tau_max=float("nan")), "tau_max"),
    (lambda m, d: design_lmi(m, hinf={"bound": "big"}), "hinf\\['bound'\\]"),
    (lambda m, d: design_lmi(m, hinf={"bound": 1.0, "inputs": ["w_x"]}),
     r"^hinf input 'w_x' is not one of \['w_r"),
    (lambda m, d: design_lmi(m, hinf={"bound": 1.0, "outputs": ["z_x"]}),
     r"^hinf output 'z_x' is not one of \['z_"),
    (lambda m, d: grid_stability(d, m, 0.1, points="many"), "points"),
    (lambda m, d: grid_stability(d, m, "wide"), "spread"),
    (lambda m, d: grid_stability("a design", m, 0.1), "LQGDesign or an LMIDesign; got str"),
    (lambda m, d: certify_robust_stability([[1, 2], "x"]), "vertex"),
    (lambda m, d: certify_robust_stability([np.eye(2), np.eye(3)]), "vertex loop 1"),
    (lambda m, d: wb.realization.implement("design.npz"), "LQGDesign or an LMIDesign"),
    (lambda m, d: wb.export_c(42, "out"), "LQGDesign or an LMIDesign"),
    (lambda m, d: grid_stability(d, m, 0.1, points=1001),
     r"^1001\^2 grid points are too many \(at most 10⁶\)\.$"),
    (lambda m, d: wb.realization.implementation_system(_with_direct_term(d)),
     r"^the controller should be strictly proper \(D_c = 0\), as \(4\.1\)\.$"),
])
def test_hostile_arguments_get_workbench_errors(one_mass, one_mass_design, call, match):
    with pytest.raises(InputError, match=match):
        call(one_mass, one_mass_design)


def test_default_cost_scale_is_the_lqg_optimum_with_its_direct_term():
    # z is scaled by the LQG optimum, D11's share ‖D11‖²_F included (a strictly proper
    # controller cannot change it); with the direct term the synthesis still reaches it.
    rng = np.random.default_rng(6)
    A, B1, B2, C1, C2, D12, D21 = _random_plant(rng, 4, 1.0)
    D11 = 0.3 * rng.standard_normal((3, 3))
    r = synthesize(A, B1, B2, C1, C2, D11, D12, D21, np.zeros((2, 2)), 1.0, margin=0.0)
    h_loop = h2_norm(*_loop(A, B1, B2, C1, C2, D12, D21, *_lqg(A, B1, B2, C1, C2, D12, D21)))
    h_lqg = float(np.sqrt(h_loop**2 + np.sum(D11**2)))
    assert r["cost_scale"] == pytest.approx(h_lqg, rel=1e-9)
    assert abs(r["h2_bound"] / h_lqg - 1) < H2_AGREEMENT
    # the numpy check of the returned controller counts D11 too: its H2 against scipy's
    # Lyapunov solver on the rebuilt loop plus ‖D11‖²_F (measured: equal to 2e-15; without
    # the direct term it would be 0.18 lower here)
    Acl, Bcl, Ccl = _loop(A, B1, B2, C1, C2, D12, D21, r["A_c"], r["B_c"], r["C_c"])
    W = scipy.linalg.solve_discrete_lyapunov(Acl, Bcl @ Bcl.T)
    h_ref = float(np.sqrt(np.trace(Ccl @ W @ Ccl.T) + np.sum(D11**2)))
    checked = r["conditioning"]["reconstructions"][r["reconstruction"]]["h2"]
    assert checked == pytest.approx(h_ref, rel=1e-10)
    # the conditioning numbers are what the docstring says they are
    cond = r["conditioning"]
    assert set(cond) == {"cond_X", "cond_Y", "cond_I_minus_XY", "z_scale", "reconstructions"}
    assert set(cond["reconstructions"]) == {"exact", "observer"}
    X, Y = r["X"], r["Y"]
    assert cond["cond_X"] == pytest.approx(np.linalg.cond(X), rel=1e-9)
    assert cond["cond_Y"] == pytest.approx(np.linalg.cond(Y), rel=1e-9)
    assert cond["cond_I_minus_XY"] == pytest.approx(np.linalg.cond(np.eye(4) - X @ Y), rel=1e-9)
    assert cond["z_scale"] == pytest.approx(1 / r["cost_scale"], rel=1e-15)


@pytest.mark.parametrize("vertices, ts", [((0.5, 0.4), 1.0), ((0.9, 0.5), 1.0),
                                          ((0.5, 0.3), 0.1)])
def test_robust_certificate_margin_is_the_lmis_own_optimum_on_scalar_loops(vertices, ts):
    """Known answer: for scalar loops a_i the normalization tr(G + Gᵀ) = 2n fixes G = 1, the
    P_i are free, and the margin is min_i max_P λmin([[P, (1 − P)/√h + √h f], [·, −2f]]) with
    f = (a_i − 1)/h, maximized here by scipy over P (measured: agreement to 1e-11)."""
    from scipy.optimize import minimize_scalar

    def best(a):
        f, sq = (a - 1) / ts, np.sqrt(ts)

        def minus_lmin(P):
            off = (1 - P) / sq + sq * f
            return -np.linalg.eigvalsh(np.array([[P, off], [off, -2 * f]]))[0]
        return -minimize_scalar(minus_lmin, bounds=(0.0, 100.0), method="bounded",
                                options={"xatol": 1e-12}).fun

    cert = certify_robust_stability([np.array([[a]]) for a in vertices], ts=ts)
    assert cert.certified
    assert cert.margin == pytest.approx(min(best(a) for a in vertices), rel=1e-8)


def test_robust_certificate_margin_does_not_depend_on_the_dimension():
    # G is normalized by tr(G + Gᵀ) = 2n: copies of the same vertex loops in a larger block
    # diagonal give the same margin (measured 0.72482 for 0.5 I, n = 2 and 4).
    small = certify_robust_stability([0.5 * np.eye(2), 0.45 * np.eye(2)])
    large = certify_robust_stability([0.5 * np.eye(4), 0.45 * np.eye(4)])
    assert small.certified and large.certified
    assert large.margin == pytest.approx(small.margin, rel=1e-5)


def test_cost_scale_falls_back_to_the_open_loop_h2_norm(monkeypatch):
    # the LMI's cost is divided by the LQG optimum; when that cannot be computed, by the open
    # loop's H2 norm (a stable A), else 1
    from workbench import lmi_synthesis as ls

    def fail(*args):
        raise ValueError("no LQG")

    monkeypatch.setattr(ls, "lqg_h2", fail)
    rng = np.random.default_rng(3)
    A, B1, B2, C1, C2, D12, D21 = _random_plant(rng, 4, 1.0)
    D11 = np.zeros((C1.shape[0], B1.shape[1]))
    W = scipy.linalg.solve_discrete_lyapunov(A, B1 @ B1.T)
    expected = np.sqrt(np.trace(C1 @ W @ C1.T))
    got = ls._cost_scale(A, B1, B2, C1, C2, D11, D12, D21, np.zeros((2, 2)))
    assert got == pytest.approx(expected, rel=1e-10)
    assert ls._cost_scale(1.5 * np.eye(4), B1, B2, C1, C2, D11, D12, D21,
                          np.zeros((2, 2))) == 1.0


def test_an_unreachable_hinf_bound_is_a_solver_error_that_says_so(one_mass, one_mass_design):
    """A strictly proper controller cannot act on the force disturbance within a sample, so an
    H∞ bound 1e-6 of the free loop's is infeasible: the error names the LMIs and the likely
    cause, not only the solver's status."""
    from workbench.errors import SolverError
    from workbench.hinf import hinf_norm as _hinf_norm
    from workbench.stability import design_closed_loop

    loop = design_closed_loop(one_mass_design)
    free = _hinf_norm(np.asarray(loop.A), np.asarray(loop.B)[:, -1:], np.asarray(loop.C)[:1],
                      np.zeros((1, 1)), 1e-3)
    with pytest.raises(SolverError, match="the LMIs returned no solution") as err:
        design_lmi(one_mass, E_u=1e-2, eps=1e-2, force_noise=1.0,
                   hinf={"bound": 1e-6 * free, "inputs": ["w_d"], "outputs": ["z_pos"]})
    assert "infeasible together" in str(err.value)


def test_the_hinf_norm_is_never_below_its_frequency_grid_dc_included(monkeypatch):
    """AB13DD's answer is floored by σ_max on a grid that starts at DC: with the library's
    value replaced by 0, a low-pass 1/(z − 0.5) has its peak, 2 exactly, at z = 1 (the grid's
    next point, 1e-4 rad/s, gives 2(1 − 1e-8))."""
    import control

    from workbench.hinf import hinf_norm
    A, B, C, D = np.array([[0.5]]), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1))
    assert hinf_norm(A, B, C, D, 1.0) == pytest.approx(2.0, rel=1e-12)
    monkeypatch.setattr(control, "linfnorm", lambda *a, **k: (0.0, 0.0))
    assert hinf_norm(A, B, C, D, 1.0) == pytest.approx(2.0, rel=1e-12)


def test_an_lmi_design_without_a_region_round_trips(one_mass, model_design_free, tmp_path):
    """No τ_max: the stored design is checked without a region (and says so)."""
    from workbench import files

    d, model = model_design_free
    assert d.region_radius is None
    comp = wb.compliance.ComplianceModel(A=model.A, B=model.B, C_pos=one_mass.C_pos,
                                         ts=model.ts, method="exact", horizon=0,
                                         fit_residual=0.0)
    back, *_ = files.load_design(files.save_design(tmp_path / "lmi.npz", d, model, comp))
    assert back.region_radius is None and back.in_region
    assert back.h2 == pytest.approx(d.h2, rel=1e-12)


def test_a_reconstruction_that_fails_the_check_gives_way_to_the_observer_form(
        model, compliance, monkeypatch):
    # The paper problem with σ_d = 1 N, no region and no reconstruction margin: the solver stops
    # with I − XY of condition ~1e12, and the controller rebuilt through (I − XY)⁻¹ sits on the
    # edge of stability: measured spectral radius 1.008 of the design loop on one identification
    # record, 0.99999999 on the same record simulated with a different round-off.  Which side
    # it falls on is round-off, so the check's verdict on it is set here (the first candidate
    # checked is the exact one) and the fallback is what is tested: the observer form of the
    # same LMI variables (state feedback Ĉ X⁻¹, predictor gain −Y⁻¹B̂) inverts X and Y only,
    # and is kept because it passes the same check.
    from workbench import lmi_synthesis
    from workbench.lmi_synthesis import _d11, _prepare, balanced_basis

    real_check, verdicts = lmi_synthesis._loop_check, []

    def check_with_an_unstable_exact_form(*args):
        radius, h2v, hv = real_check(*args)
        verdicts.append(radius)
        return (1.008 if len(verdicts) == 1 else radius), h2v, hv

    monkeypatch.setattr(lmi_synthesis, "_loop_check", check_with_an_unstable_exact_form)
    prob, *_ = _prepare(model, compliance, None, None, None, 1e-6, 1e-3, 1.0, "consistent", None)
    basis, _ = balanced_basis(prob.A, np.hstack([prob.D1, prob.B]), np.vstack([prob.E1, prob.C]))
    r = synthesize(prob.A, prob.D1, prob.B, prob.E1, prob.C, _d11(prob), prob.E2, prob.D2,
                   prob.D, prob.ts, margin=0.0, basis=basis)
    checks = r["conditioning"]["reconstructions"]
    assert len(verdicts) == 2 and checks["exact"]["spectral_radius"] == 1.008
    assert r["conditioning"]["cond_I_minus_XY"] > 1e9  # why the exact form is fragile here
    assert r["reconstruction"] == "observer"
    # the returned controller, closed around the generalized plant here, independently
    Ac, Bc, Cc = r["A_c"], r["B_c"], r["C_c"]
    Acl = np.block([[prob.A, prob.B @ Cc], [Bc @ prob.C, Ac + Bc @ prob.D @ Cc]])
    radius = max(abs(np.linalg.eigvals(Acl)))
    assert radius < 1
    h2 = h2_norm(Acl, np.vstack([prob.D1, Bc @ prob.D2]), np.hstack([prob.E1, prob.E2 @ Cc]),
                 _d11(prob))
    # rel 1e-5: the loop has a mode within 3e-9 of |z| = 1, and the Stein equation of the H2
    # norm is solved in two different bases (the synthesis's and this one): measured 4.0e-7
    assert h2 == pytest.approx(checks["observer"]["h2"], rel=1e-5)
    assert h2 <= r["h2_bound"] * (1 + 1e-6)


@pytest.mark.parametrize("E_u,bound_tol,h2_tol", [(0.1, 5e-3, 2e-3)])
def test_unconstrained_h2_synthesis_reaches_the_lqg_optimum_on_the_paper_problem(
        model, compliance, E_u, bound_tol, h2_tol):
    # The paper problem (its W_r, G_bp, W_b, ε = 1e-3) with σ_d = 1 N on the identified model,
    # no region, no reconstruction margin: the same problem as design_lqg, so the same cost.
    # E_u = 0.1: with cheaper control the optimum moves out of Clarabel's reach (the paper
    # study's sweep: +3.7 % at E_u = 1e-2, +204 % at the paper's 1e-6; reports/feedback_design).
    # Tolerances: Clarabel ends 'optimal_inaccurate' on this loop (a mode within 3e-9 of
    # |z| = 1); measured gaps on this model are in the comments of the asserts.
    from workbench.lmi_synthesis import _d11, _prepare, balanced_basis, lqg_h2

    prob, *_ = _prepare(model, compliance, None, None, None, E_u, 1e-3, 1.0, "consistent", None)
    args = (prob.A, prob.D1, prob.B, prob.E1, prob.C, _d11(prob), prob.E2, prob.D2, prob.D)
    h_lqg = lqg_h2(*args)
    lqg = wb.design_lqg(model, compliance, E_u=E_u, eps=1e-3, force_noise=1.0)
    # lqg_h2 is the Riccati path of design_lqg: the same cost, closed independently here
    Ak, Bk, Ck = lqg.A_c, lqg.B_c, lqg.C_c
    Acl = np.block([[prob.A, prob.B @ Ck], [Bk @ prob.C, Ak + Bk @ prob.D @ Ck]])
    h_design = h2_norm(Acl, np.vstack([prob.D1, Bk @ prob.D2]), np.hstack([prob.E1, prob.E2 @ Ck]),
                       _d11(prob))
    assert h_design == pytest.approx(h_lqg, rel=1e-6)
    basis, _ = balanced_basis(prob.A, np.hstack([prob.D1, prob.B]), np.vstack([prob.E1, prob.C]))
    r = synthesize(*args, prob.ts, margin=0.0, basis=basis)
    Ac, Bc, Cc = r["A_c"], r["B_c"], r["C_c"]
    Acl = np.block([[prob.A, prob.B @ Cc], [Bc @ prob.C, Ac + Bc @ prob.D @ Cc]])
    assert max(abs(np.linalg.eigvals(Acl))) < 1
    h_lmi = h2_norm(Acl, np.vstack([prob.D1, Bc @ prob.D2]), np.hstack([prob.E1, prob.E2 @ Cc]),
                    _d11(prob))
    print(f"E_u={E_u:g}: LQG {h_lqg:.9g}, LMI bound {r['h2_bound']:.9g} "
          f"({r['h2_bound'] / h_lqg - 1:+.2e}), controller {h_lmi:.9g} ({h_lmi / h_lqg - 1:+.2e})")
    assert abs(r["h2_bound"] / h_lqg - 1) < bound_tol
    assert h_lqg * (1 - 1e-6) <= h_lmi <= r["h2_bound"] * (1 + 1e-6)
    assert h_lmi / h_lqg - 1 < h2_tol


def _with_common_block(lower_left: float):
    """Two vertex loops [[A11_i, A12], [E, a22]] in a rotated basis: a22 = 1 − 1e-10 is shared
    by both and, with E = 0, driven by nothing else."""
    rng = np.random.default_rng(7)
    Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    A12 = rng.standard_normal((2, 1))
    base = np.array([[0.5, 0.1], [0.0, 0.6]])
    slow = np.array([[1 - 1e-10]])
    return [Q @ np.block([[f * base, A12], [lower_left * np.ones((1, 2)), slow]]) @ Q.T
            for f in (0.9, 1.1)]


def test_a_block_common_to_every_vertex_is_split_off_before_the_lmi():
    from workbench.robust import COMMON_BLOCK_TOL, common_block

    mats = _with_common_block(0.0)
    Q1, Q2, dropped = common_block(mats, np.mean(mats, axis=0))
    assert (Q1.shape[1], Q2.shape[1]) == (2, 1)
    assert np.allclose(np.hstack([Q1, Q2]).T @ np.hstack([Q1, Q2]), np.eye(3), atol=1e-14)
    assert dropped <= COMMON_BLOCK_TOL
    cert = certify_robust_stability(mats, ts=1.0)
    assert cert.certified and cert.common_states == 1
    assert cert.common_radius == pytest.approx(1 - 1e-10, abs=1e-14)
    assert "common to every vertex" in cert.verdict
    # what is left is the hull of 0.9 and 1.1 times the upper block: certified on its own too
    sub = certify_robust_stability([Q1.T @ M @ Q1 for M in mats], ts=1.0)
    assert sub.certified and sub.common_states == 0


def test_the_dropped_coupling_is_relative_to_the_largest_spectral_norm():
    # A coupling E = 5e-13 [1, 1] into the shared block is round-off to common_block (below
    # 1e-12 of the loops' norm): split off, and reported as ‖E‖₂ / max ‖A_i‖₂ (known answer:
    # the blocks are written in an orthonormal basis, which keeps both norms).
    from workbench.robust import common_block

    mats = _with_common_block(5e-13)
    Q1, Q2, dropped = common_block(mats, np.mean(mats, axis=0))
    assert Q2.shape[1] == 1
    expected = 5e-13 * np.sqrt(2) / max(np.linalg.norm(M, 2) for M in mats)
    # rel 1e-3: round-off of 1e-16 on 7e-13 (measured 1.7e-4); abs=0, or pytest's default
    # abs=1e-12 would pass anything of this size
    assert dropped == pytest.approx(expected, rel=1e-3, abs=0)
    assert certify_robust_stability(mats, ts=1.0).dropped_coupling == pytest.approx(
        expected, rel=1e-3, abs=0)


@pytest.mark.parametrize("scale", [1e-2, 1.0, 1e2])
def test_the_round_off_threshold_scales_with_the_loops(scale):
    # the same loops and couplings, all times `scale`: a coupling of 5e-13 of the loops' norm
    # is round-off (split off), one of 1e-10 is not, whatever the units
    from workbench.robust import common_block

    for coupling, common in ((5e-13, 1), (1e-10, 0)):
        mats = [scale * M for M in _with_common_block(coupling)]
        _, Q2, _ = common_block(mats, np.mean(mats, axis=0))
        assert Q2.shape[1] == common, (scale, coupling)


def test_a_reconstruction_outside_the_region_is_not_kept_for_its_lower_h2(monkeypatch):
    # The choice between the exact and the observer-form controller: a candidate that is
    # stable but outside the pole region must not be returned, however low its H2 norm.
    import workbench.lmi_synthesis as ls

    rng = np.random.default_rng(5)
    ts = 1e-3
    A, B1, B2, C1, C2, D12, D21 = _random_plant(rng, 4, ts)
    args = (A, B1, B2, C1, C2, np.zeros((3, 3)), D12, D21, np.zeros((2, 2)), ts)
    free = synthesize(*args, margin=0.0)
    Acl, *_ = _loop(A, B1, B2, C1, C2, D12, D21, free["A_c"], free["B_c"], free["C_c"])
    rho = 1 - (1 - max(abs(np.linalg.eigvals(Acl)))) * 3
    real = ls._loop_check

    def exact_outside(A_, B1_, B2_, C1_, C2_, D11_, D12_, D21_, D22_, Ac, Bc, Cc, hinf, h):
        radius, h2v, hv = real(A_, B1_, B2_, C1_, C2_, D11_, D12_, D21_, D22_, Ac, Bc, Cc,
                               hinf, h)
        calls.append(radius)
        if len(calls) == 1:  # the exact reconstruction comes first: made to miss the region
            return (1 + rho) / 2, 0.0, hv
        return radius, h2v, hv

    calls: list = []
    monkeypatch.setattr(ls, "_loop_check", exact_outside)
    reg = synthesize(*args, margin=0.0, rho=rho)
    assert len(calls) == 2
    assert reg["reconstruction"] == "observer"
    assert reg["conditioning"]["reconstructions"]["exact"]["spectral_radius"] > rho


def test_the_lqg_optimum_says_which_riccati_equation_has_no_solution():
    # a mode at 1.5 that the measurement does not see: the control equation is solvable, the
    # estimator's has no stabilizing solution, and the error says it is the estimator's
    from workbench.errors import WorkbenchError
    from workbench.lmi_synthesis import lqg_h2

    A = np.diag([1.5, 0.5])
    B1, B2 = np.eye(2), np.ones((2, 1))
    C1, D12 = np.vstack([np.eye(2), np.zeros((1, 2))]), np.vstack([np.zeros((2, 1)), [[1.0]]])
    C2, D21 = np.array([[0.0, 1.0]]), np.array([[0.0, 1.0]])
    with pytest.raises(WorkbenchError, match="^estimator: no DARE solution"):
        lqg_h2(A, B1, B2, C1, C2, np.zeros((3, 2)), D12, D21, np.zeros((1, 1)))


def test_a_coupled_block_is_not_split_off():
    # E = 1e-6 (far above round-off) makes the slow state driven by the others: no split
    from workbench.robust import common_block

    mats = _with_common_block(1e-6)
    _, Q2, _ = common_block(mats, np.mean(mats, axis=0))
    assert Q2.shape[1] == 0
    cert = certify_robust_stability(mats, ts=1.0)
    assert cert.common_states == 0 and cert.common_radius is None
    off = certify_robust_stability(_with_common_block(0.0), ts=1.0, split_common=False)
    assert off.common_states == 0


@pytest.fixture(scope="module")
def fragile_one_mass_design(one_mass):
    # E_u = 1e-3: unstable at −5 % on the mass (measured: grid radius 1.0135 over ±10 %)
    return design_lmi(one_mass, E_u=1e-3, eps=1e-2, force_noise=1.0, tau_max=5.0)


def test_multi_model_synthesis_makes_a_fragile_design_robust(one_mass, fragile_one_mass_design):
    from workbench.robust_synthesis import RobustDesign, design_multi_model

    start = fragile_one_mass_design
    assert not grid_stability(start, one_mass, 0.1, points=20).stable  # the case of this test
    r = design_multi_model(start, one_mass, 0.1, iterations=20, h2_slack=20.0)
    assert isinstance(r, RobustDesign) and r.certified
    assert r.certificate.margin > 0 and r.certificate.min_eig > 0
    assert r.vary == ["m1", "k1"] and len(r.history) <= 20
    # each step is a convex combination of the old controller and the LMI's new one, the
    # whole step (λ = 1) tried first and halved until the H2 budget holds
    steps = [rec[k] for rec in r.history for k in ("lambda_B", "lambda_C") if k in rec]
    assert steps and all(lam in (0.0, 1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125) for lam in steps)
    assert 1.0 in steps
    # the certificate is about the vertex hull; the grid of the physical box agrees
    assert grid_stability(r, one_mass, 0.1, points=20).stable
    # the command path and G_bp are kept: Proposition 2.1 still holds by structure
    np.testing.assert_array_equal(r.B_cr, start.B_cr)
    cl = wb.close_loop(one_mass, r)
    assert np.abs(np.asarray(cl.G_sens_v(1.0), dtype=complex)).max() < 1e-10
    # the H2 cost it paid, recomputed here, within the budget it was given
    h2 = h2_norm(*_design_loop(r))
    assert h2 == pytest.approx(r.h2, rel=1e-9)
    assert start.h2 * (1 - 1e-9) <= r.h2_start <= start.h2 * (1 + 1e-9)
    assert r.h2 <= r.h2_start * (1 + 20.0)


def _design_loop(design):
    from workbench.lmi_synthesis import _d11

    pr, Ac, Bc, Cc = design.problem, design.A_c, design.B_c, design.C_c
    return (np.block([[pr.A, pr.B @ Cc], [Bc @ pr.C, Ac + Bc @ pr.D @ Cc]]),
            np.vstack([pr.D1, Bc @ pr.D2]), np.hstack([pr.E1, pr.E2 @ Cc]), _d11(pr))


def test_multi_model_synthesis_refuses_bad_arguments(one_mass, one_mass_design):
    from workbench.robust_synthesis import design_multi_model

    with pytest.raises(InputError, match="design should be"):
        design_multi_model("lqg", one_mass, 0.1)
    with pytest.raises(InputError, match="plant should be a Plant"):
        design_multi_model(one_mass_design, "plant", 0.1)
    with pytest.raises(InputError, match="spread"):
        design_multi_model(one_mass_design, one_mass, 1.5)
    with pytest.raises(InputError, match="iterations"):
        design_multi_model(one_mass_design, one_mass, 0.1, iterations=0)


def test_multi_model_synthesis_stops_at_once_on_a_certified_start(one_mass, one_mass_design,
                                                                   monkeypatch):
    from workbench import robust_synthesis
    from workbench.robust_synthesis import design_multi_model

    solvers = []
    real = robust_synthesis._step

    def spy(loops, S, Si, h, G, variables, solver, tol, extra=()):
        solvers.append(solver)
        return real(loops, S, Si, h, G, variables, solver, tol, extra)

    monkeypatch.setattr(robust_synthesis, "_step", spy)
    r = design_multi_model(one_mass_design, one_mass, 0.1, solver="CLARABEL")
    assert r.certified and len(r.history) == 1 and r.history[0]["t_analysis"] > 0
    assert solvers == ["CLARABEL"]  # the solver asked for is the one the analysis step used
    np.testing.assert_array_equal(r.A_c, one_mass_design.A_c)


def test_a_multi_model_design_is_refused_by_the_design_file_with_a_reason(
        one_mass, one_mass_design, tmp_path):
    from workbench.robust_synthesis import design_multi_model

    r = design_multi_model(one_mass_design, one_mass, 0.1)
    with pytest.raises(InputError, match="RobustDesign of design_multi_model has no file"):
        wb.files.save_design(tmp_path / "d.npz", r, one_mass, one_mass)
    assert not (tmp_path / "d.npz").exists()


def test_certify_design_checks_a_multi_model_design_and_its_claim(one_mass, one_mass_design):
    from workbench.robust_synthesis import design_multi_model

    r = design_multi_model(one_mass_design, one_mass, 0.1)
    cert = wb.certify_design(r, one_mass, sdp=False)
    assert cert.certified and cert.claims == {"robust_stability": True}
    assert cert.control is None and cert.estimator is None  # no Riccati solutions
    # without the nominal plant there is no family to check the claim on
    assert wb.certify_design(r, sdp=False).claims is None


def test_the_robust_claim_is_certified_around_the_nominal_loop(one_mass, one_mass_design,
                                                                monkeypatch):
    # the claim's certificate gets the nominal closed loop (its basis and common block are
    # taken there), not only the vertices
    from workbench import robust
    from workbench.robust_synthesis import design_multi_model

    r = design_multi_model(one_mass_design, one_mass, 0.1)
    seen = []
    real = robust.certify_robust_stability

    def spy(verts, **kw):
        seen.append(kw.get("nominal"))
        return real(verts, **kw)

    monkeypatch.setattr(robust, "certify_robust_stability", spy)
    assert wb.certify_design(r, one_mass, sdp=False).claims == {"robust_stability": True}
    assert len(seen) == 1 and seen[0] is not None
    np.testing.assert_array_equal(seen[0], wb.close_loop(one_mass, r).A_cl)


def test_vertex_loops_that_are_one_matrix_need_no_lmi():
    A = np.array([[0.5, 0.2], [0.0, 0.7]])
    cert = certify_robust_stability([A, A.copy()], ts=1.0)
    assert cert.certified and cert.common_states == 2 and cert.status == "not run"
    assert cert.common_radius == pytest.approx(0.7, abs=1e-15)
    unstable = certify_robust_stability([1.5 * A, 1.5 * A], ts=1.0)  # radius 1.05
    assert not unstable.certified and "not stable" in unstable.verdict


def test_a_stored_controller_of_the_wrong_size_is_refused_with_its_sizes(one_mass,
                                                                         model_design):
    from workbench.lmi_synthesis import verified_design

    d, model = model_design
    c = d.controller
    A, B, C = (np.asarray(M, dtype=float) for M in (c.A, c.B, c.C))
    n = A.shape[0]
    for bad, got in (((A, np.hstack([B, B[:, :1]]), C), f"B_c ({n}, 3)"),  # an input too many
                     ((A, B, np.vstack([C, C])), f"C_c (2, {n})"),  # an output too many
                     ((A[:, :-1], B, C), f"A_c ({n}, {n - 1})"),  # not square
                     ((A, B[:-1], C), f"B_c ({n - 1}, 2)")):  # not of the controller's order
        stored = SimpleNamespace(A=bad[0], B=bad[1], C=bad[2])
        with pytest.raises(InputError, match=r"should take 2 inputs and give 1 outputs") as err:
            verified_design(model, one_mass.C_pos, stored, G_bp=d.G_bp, W_r=d.W_r, W_b=d.W_b,
                            settings=d.settings)
        assert got in str(err.value)


def test_the_grid_has_ten_points_a_side_by_default(one_mass, one_mass_design):
    # (the study's 10⁴ points over m1, m2, k1, k2 of the paper's plant)
    g = grid_stability(one_mass_design, one_mass, 0.1)
    assert g.n_points == 10 ** len(g.vary) and list(g.vary) == ["m1", "k1"]


def test_a_stored_design_is_verified_with_its_own_backward_path_filter(one_mass,
                                                                      one_mass_design_free):
    # G_bp = (z − 1)/(z − 0.9), not the paper's 0.99: the check rebuilds the problem with the
    # design's filter; the paper's filter would give another loop and another H2 cost
    from workbench.lmi_synthesis import verified_design

    gbp = wb.paper_backward_path_filter(1, 1e-3, pole=0.9)
    d = design_lmi(one_mass, E_u=1e-2, eps=1e-2, force_noise=1.0, G_bp=gbp)
    model = wb.as_inertance_model(one_mass.inertance)
    v = verified_design(model, one_mass.C_pos, d.controller, G_bp=d.G_bp, W_r=d.W_r,
                        W_b=d.W_b, settings=d.settings)
    assert v.h2 == pytest.approx(d.h2, rel=1e-9)
    assert np.allclose(np.asarray(v.G_bp.A), 0.9, rtol=0, atol=1e-15)
    paper = one_mass_design_free
    assert abs(paper.h2 - d.h2) > 1e-3 * d.h2  # the filter matters to the cost


def test_multi_model_repr_and_an_analysis_step_without_solution(one_mass, one_mass_design,
                                                                monkeypatch):
    """The analysis step returning nothing ends the iterations with its status recorded; the
    controller is the starting one and the verdict is the final certificate's own (here
    certified: this start is robust over ±10 %)."""
    from workbench import robust_synthesis
    from workbench.robust_synthesis import design_multi_model

    r = design_multi_model(one_mass_design, one_mass, 0.1)
    assert repr(r) == (f"RobustDesign(±10 % on m1, k1: certified; h2={r.h2:.6g} "
                       f"(start {r.h2_start:.6g}), 1 iterations, {r.elapsed_s:.0f} s)")
    monkeypatch.setattr(robust_synthesis, "_step", lambda *a, **k: (None, "infeasible"))
    r2 = design_multi_model(one_mass_design, one_mass, 0.1)
    assert r2.history == [{"iteration": 0, "status": "infeasible"}]
    np.testing.assert_array_equal(r2.A_c, one_mass_design.A_c)
    assert r2.certified == r.certified and r2.certificate.margin == pytest.approx(
        r.certificate.margin, rel=1e-6)


def test_synthesis_steps_without_solution_stall_at_the_largest_budget(
        one_mass, fragile_one_mass_design, monkeypatch, capsys):
    """Both synthesis steps of an iteration returning nothing: the controller is kept, the
    step statuses are recorded, the H2 budget doubles (10 % to the h2_slack of 20 %) and the
    iterations stop at the largest budget; verbose prints each record that does not end
    them."""
    from types import SimpleNamespace

    from workbench import robust_synthesis
    from workbench.robust_synthesis import design_multi_model

    real = robust_synthesis.extended_lmi

    def no_synthesis(loops, S, Si, h, G, extra, **kwargs):
        if not extra:  # the analysis step (G free, no trust region): solved
            return real(loops, S, Si, h, G, extra, **kwargs)
        return {"t": SimpleNamespace(value=None), "status": "infeasible (injected)"}

    monkeypatch.setattr(robust_synthesis, "extended_lmi", no_synthesis)
    start = fragile_one_mass_design
    r = design_multi_model(start, one_mass, 0.1, iterations=5, h2_slack=0.2, verbose=True)
    assert [rec["h2_budget"] for rec in r.history] == [0.1, 0.2]
    for rec in r.history:
        assert rec["status_B"] == rec["status_C"] == "infeasible (injected)"
        assert "lambda_B" not in rec and "lambda_C" not in rec and rec["t_analysis"] <= 0
    np.testing.assert_array_equal(r.A_c, start.A_c)
    assert r.h2 == pytest.approx(r.h2_start, rel=1e-12) and not r.certified
    printed = capsys.readouterr().out.splitlines()
    assert len(printed) == 1 and printed[0].startswith("{'iteration': 0, ")


def test_multi_model_synthesis_refuses_a_controller_with_a_feedthrough(one_mass,
                                                                         one_mass_design):
    from dataclasses import replace

    import control

    from workbench.robust_synthesis import design_multi_model

    k = one_mass_design.controller
    D = np.zeros_like(np.asarray(k.D, dtype=float))
    D[0, 0] = 1e-3
    proper = replace(one_mass_design, controller=control.ss(k.A, k.B, k.C, D, k.dt))
    with pytest.raises(InputError, match=r"strictly proper \(D_c = 0\), as \(4\.1\)"):
        design_multi_model(proper, one_mass, 0.1)


@pytest.mark.parametrize("change, reason", [
    (dict(spectral_radius=1.0), r"the design loop is not stable \(spectral radius "
                                r"1\.000000000000\)"),
    (dict(spectral_radius=0.9998001), r"a closed-loop eigenvalue lies outside the region "
                                      r"\(\|λ\| = 0\.999800100000 > ρ = 0\.999800019999\)"),
    ("h2 above", r"the recomputed H2 norm 9\.2758\d+ exceeds the bound 9\.2758\d+"),
    (dict(hinf=2.0, hinf_bound=1.0), "the H∞ norm 2 exceeds the bound 1 "),
])
def test_each_independent_check_of_an_lmi_design_can_reject_it(one_mass_design, change,
                                                               reason):
    """_verify is the numpy check behind every returned LMI design: each of its rejections,
    fed exactly its defect, is a SolverError naming the defect, the solver and its status."""
    from dataclasses import replace

    from workbench.lmi_synthesis import _verify

    d = one_mass_design
    if change == "h2 above":
        change = dict(h2=d.h2_bound * (1 + 2e-6))
    with pytest.raises(wb.SolverError, match="fails the independent check: " + reason) as err:
        _verify(replace(d, **change))
    assert (err.value.solver, err.value.status) == ("CLARABEL", "optimal")
    assert f"(solver status 'optimal', conditioning {d.conditioning})" in str(err.value)


def test_the_independent_checks_accept_a_design_on_their_bounds(one_mass_design):
    # the region's edge and the H2/H∞ bounds × (1 + 1e-6) are inside (the checks are strict)
    from dataclasses import replace

    from workbench.lmi_synthesis import _verify

    d = one_mass_design
    _verify(d)
    _verify(replace(d, spectral_radius=d.region_radius))
    _verify(replace(d, h2=d.h2_bound * (1 + 1e-6)))
    _verify(replace(d, hinf=1.0 + 1e-6, hinf_bound=1.0))
    _verify(replace(d, hinf=5.0, hinf_bound=None))  # no bound asked: nothing to exceed
    with pytest.raises(wb.SolverError, match="H2 norm"):
        _verify(replace(d, h2=d.h2_bound * (1 + 1.01e-6)))


def test_lmi_design_repr_shows_the_region_only_when_asked(one_mass_design,
                                                         one_mass_design_free):
    d = one_mass_design
    assert repr(d) == (f"LMIDesign(n_c=6, h2={d.h2:.6g} <= bound {d.h2_bound:.6g}, "
                       f"rho={d.spectral_radius:.9f}, tau_max=5 s, in_region=True,\n"
                       f"  status='optimal', solve {d.solve_s:.2f} s)")
    assert "tau_max" not in repr(one_mass_design_free)


def test_balanced_basis_refuses_an_uncontrollable_triple():
    from workbench.lmi_synthesis import balanced_basis

    A, B, C = np.diag([0.5, 0.6]), np.array([[1.0], [0.0]]), np.array([[1.0, 1.0]])
    with pytest.raises(wb.AssumptionError, match=r"controllable from \[w; u\] and observable "
                                                 r"from \[z; y\] \(a Gramian is not positive "
                                                 r"definite\)\.") as err:
        balanced_basis(A, B, C)
    assert err.value.assumption == "stabilizable"
    T, hsv = balanced_basis(A, np.eye(2), C.T @ C + np.eye(2))
    assert T.shape == (2, 2) and np.all(hsv > 0)


def _forged_lmi_file(one_mass, designed, tmp_path, edit):
    """An LMI design (`designed`: design and model) saved, then its arrays edited by `edit` and
    the hash recomputed (so only the content checks can see the change)."""
    import io
    import json
    import zipfile

    from workbench import files

    d, model = designed
    comp = wb.compliance.ComplianceModel(A=model.A, B=model.B, C_pos=one_mass.C_pos,
                                         ts=model.ts, method="exact", horizon=0,
                                         fit_residual=0.0)
    path = files.save_design(tmp_path / "lmi.npz", d, model, comp)
    with zipfile.ZipFile(path) as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    meta = json.loads(np.load(io.BytesIO(members["__meta__.npy"])).item())
    arrays = {n[:-4]: np.load(io.BytesIO(b)) for n, b in members.items()
              if n != "__meta__.npy"}
    edit(arrays)
    meta.pop("content_sha256")
    meta.pop("format_version", None)
    return files._write_npz(tmp_path / "edited.npz", arrays, meta), (d, model, comp)


@pytest.mark.parametrize("edit, reason", [
    (lambda a: a.update(K=np.zeros((1, 4)), Y=np.eye(4)),
     r"edited\.npz: an LMI design holds no LQG gains; found \['K', 'Y'\]\."),
    (lambda a: a.update(controller_A=np.eye(3)),
     r"edited\.npz: the stored controller is not a state-space system \(.*\)\.$"),
    # a strictly proper controller (D_c = 0) is what the LMI synthesis returns
    (lambda a: a.update(controller_D=a["controller_D"] + 1e-3),
     "the stored controller has a feedthrough D_c; an LMI design's controller is strictly "
     "proper"),
])
def test_a_forged_lmi_design_file_is_refused_with_its_reason(one_mass, model_design_free,
                                                             tmp_path, edit, reason):
    from workbench import files
    from workbench.errors import FileFormatError

    path, _ = _forged_lmi_file(one_mass, model_design_free, tmp_path, edit)
    with pytest.raises(FileFormatError, match=reason):
        files.load_design(path)


def test_a_design_file_path_without_the_npz_suffix_is_not_written(one_mass, model_design_free,
                                                                  tmp_path):
    from workbench import files

    path, (d, model, comp) = _forged_lmi_file(one_mass, model_design_free, tmp_path,
                                              lambda a: None)
    assert files.load_design(path) is not None  # the unedited round trip reads
    with pytest.raises(InputError, match=r"d\.txt: model and design files end in \.npz\."):
        files.save_design(tmp_path / "d.txt", d, model, comp)
    assert not (tmp_path / "d.txt").exists()


def test_robust_results_repr_their_verdicts(one_mass, one_mass_design):
    A1, A2 = np.array([[0.5, 0.2], [0.0, 0.7]]), np.array([[0.6, 0.0], [0.1, 0.4]])
    cert = certify_robust_stability([A1, A2], ts=1.0)
    assert repr(cert) == (f"RobustStabilityCertificate({cert.verdict}; 2 vertices, "
                          f"margin={cert.margin:.3g}, min_eig={cert.min_eig:.3g}, "
                          f"max vertex radius=0.700000000)")
    grid = grid_stability(one_mass_design, one_mass, 0.1, points=3)
    assert repr(grid) == (f"GridCheck(stable=True, 9 points of ±10% on ['m1', 'k1'], "
                          f"max radius={grid.max_radius:.9f}, unstable=0)")
    hull = wb.sample_hull([A1, A2], samples=50, seed=3)
    assert repr(hull) == (f"HullSample(stable=True, {hull.n_samples} members, "
                          f"max radius={hull.max_radius:.9f}, unstable=0)")
    with pytest.raises(InputError, match=r"vertex_loops should hold at least one closed-loop "
                                         r"matrix\."):
        certify_robust_stability([], ts=1.0)
    for points, match in ((1, r"^points should be >= 2; got 1\.$"),
                          (2.5, r"^points should be an integer; got 2\.5\.$")):
        with pytest.raises(InputError, match=match):
            grid_stability(one_mass_design, one_mass, 0.1, points=points)


def test_the_grid_plant_cache_is_emptied_past_200000_entries(one_mass):
    # A long study closes many designs around many grids: the cache of perturbed plants is
    # emptied when it holds more than 200 000 of them (not at 200 000), then filled again.
    from workbench import robust

    factors = {"m1": 1.05}
    want = wb.perturbed_plant(one_mass, factors)
    saved = dict(robust._GRID_CACHE)
    try:
        for size, after in ((200_000, 200_001), (200_001, 1)):
            robust._GRID_CACHE.clear()
            robust._GRID_CACHE.update({("filler", i): None for i in range(size)})
            A, B, C_acc, D_acc = robust._grid_plant(one_mass, factors)
            assert len(robust._GRID_CACHE) == after
            for got, exp in ((A, want.A), (B, want.B), (C_acc, want.C_acc), (D_acc, want.D_acc)):
                np.testing.assert_array_equal(got, exp)
    finally:
        robust._GRID_CACHE.clear()
        robust._GRID_CACHE.update(saved)
