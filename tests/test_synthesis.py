import numpy as np
import pytest
from numpy.testing import assert_allclose

import workbench as wb
from workbench.filters import diagonal_filter


def test_paper_design_is_stabilizing(paper_design):
    d = paper_design
    assert d.stabilizing
    # Both Riccati equations solved to round-off (measured 1e-13 and 1e-16).
    assert d.control_riccati.relative_residual < 1e-12
    assert d.estimator_riccati.relative_residual < 1e-12
    # NOTES §2 item 3: the estimator's slowest pole sits at 1 - 2.5e-9 (ε = 1e-3 on r).
    assert 1 - d.estimator_riccati.spectral_radius == pytest.approx(2.5e-9, rel=1e-3)
    assert "LQGDesign(variant='consistent'" in repr(d)


def test_controller_is_the_one_step_predictor(paper_design):
    """The controller, run as a state-space system, is the one-step Kalman predictor written out
    step by step: x̂⁺ = A x̂ + B u + L (y − C x̂ − D u), u = K x̂ (not the matrix expression of
    synthesis.py: the predictor is stepped in a loop from the problem's A, B, C, D, K, L)."""
    d, prob = paper_design, paper_design.problem
    rng = np.random.default_rng(7)
    y = rng.standard_normal((200, d.B_c.shape[1]))
    x_hat = np.zeros(prob.A.shape[0])
    x_c = np.zeros(d.A_c.shape[0])
    for k in range(len(y)):
        u = d.K @ x_hat
        innovation = y[k] - (prob.C @ x_hat + prob.D @ u)
        x_hat = prob.A @ x_hat + prob.B @ u + d.L @ innovation
        u_c = d.controller.C @ x_c + d.controller.D @ y[k]
        x_c = d.controller.A @ x_c + d.controller.B @ y[k]
        assert_allclose(u_c, u, rtol=0, atol=1e-9 * max(1.0, np.abs(u).max()))
    assert_allclose(x_c, x_hat, rtol=0, atol=1e-9 * max(1.0, np.abs(x_hat).max()))
    # separation: the loop of the design model and the controller has the eigenvalues of
    # A + B K and A − L C (a clustered spectrum near z = 1: compared as spectral radii)
    A_cl = np.block([[prob.A, prob.B @ d.C_c],
                     [d.B_c @ prob.C, d.A_c + d.B_c @ prob.D @ d.C_c]])
    rho = np.abs(np.linalg.eigvals(A_cl)).max()
    rho_sep = max(np.abs(np.linalg.eigvals(prob.A + prob.B @ d.K)).max(),
                  np.abs(np.linalg.eigvals(prob.A - d.L @ prob.C)).max())
    assert rho == pytest.approx(rho_sep, abs=1e-9)
    assert d.controller.input_labels[:2] == ["y_acc_tilde[0]", "y_acc_tilde[1]"]
    assert d.controller.input_labels[2:] == ["r[0]", "r[1]"]
    assert d.B_cy.shape == (12, 2) and d.B_cr.shape == (12, 2)


def test_paper_controller_ignores_the_accelerometers(paper_design):
    """No noise drives the plant states in (2.15)-(2.17), so the Kalman gain on the plant-state
    estimate vanishes and K does not use the G_bp and W_b states: G_c,y ≡ 0."""
    d = paper_design
    b = d.problem.blocks
    assert np.abs(d.L[b["plant"]]).max() < 1e-15 * np.abs(d.L).max()
    assert np.abs(d.K[:, b["bp"]]).max() < 1e-15 * np.abs(d.K).max()
    assert np.abs(d.K[:, b["b"]]).max() < 1e-15 * np.abs(d.K).max()


def test_force_noise_makes_the_estimator_use_the_accelerometers(model, compliance):
    d = wb.design_lqg(model, compliance, E_u=1e-6, force_noise=1.0)
    b = d.problem.blocks
    assert np.abs(d.L[b["plant"]]).max() > 1e-6
    assert d.stabilizing


def test_as_printed_and_printed_eps(model, compliance):
    printed = wb.design_lqg(model, compliance, E_u=1e-6, variant="as-printed")
    eps_r = wb.design_lqg(model, compliance, E_u=1e-6, variant="printed-eps")
    # The literal print keeps the ỹ_acc channel noisy at z = 1 (its bias bypasses G_bp):
    assert printed.stabilizing
    # The consistent interconnection with ε on r only: estimator pole on the unit circle
    # (NOTES §2 item 2), returned rather than hidden. Which side of the circle the computed
    # eigenvalue lands on is round-off (measured 1 + 1.8e-14 with one BLAS thread, 1 − 4.4e-11
    # with threaded BLAS), so the test asserts the distance only: 1e-9 is 20x the largest
    # measured and 2.5x below the consistent design's 2.5e-9.
    assert abs(eps_r.estimator_riccati.spectral_radius - 1) < 1e-9


def test_true_and_identified_designs_agree(plant, paper_design):
    true = wb.design_lqg(plant, E_u=1e-6)
    # The controllers live in different bases; their r-to-u responses at a command frequency
    # agree to the accuracy of the identified compliance (the (3.13) fit is 5e-5 off; measured
    # 7e-5 here), so 5e-4 relative.
    z = np.exp(2j * np.pi * 0.25 * plant.ts)
    assert_allclose(paper_design.controller(z)[:, 2:], true.controller(z)[:, 2:], rtol=5e-4)


@pytest.mark.parametrize("kwargs, assumption", [
    (dict(G_bp=wb.identity_filter(2, 1e-3)), "G_bp(1) = 0"),
    (dict(W_r=diagonal_filter([1.0, -1.0], [1.0, -1.01], 2, 1e-3)), "stabilizable"),
    (dict(variant="as-printed",
          G_bp=diagonal_filter([1.0, -1.0], np.poly([0.9, 0.8]), 2, 1e-3)), "W > 0"),
])
def test_standing_assumptions_are_checked(plant, kwargs, assumption):
    with pytest.raises(wb.AssumptionError) as info:
        wb.design_lqg(plant, **kwargs)
    assert info.value.assumption == assumption
    assert assumption.split()[0] in str(info.value)


def test_detectability_is_checked():
    # A mode at 1.1 that neither accelerometer nor position sees.
    ts = 1e-3
    A = np.diag([0.5, 1.1])
    B = np.array([[1.0], [1.0]])
    inertance = wb.InertanceModel(A=A, B=B, C_acc=np.array([[1.0, 0.0]]), D_acc=np.zeros((1, 1)),
                                  v=np.zeros(1), x0=np.zeros(2), ts=ts,
                                  singular_values=np.ones(2))
    with pytest.raises(wb.AssumptionError) as info:
        wb.design_lqg(inertance, np.array([[1.0, 0.0]]))
    assert info.value.assumption == "detectable"


def test_model_inputs_are_checked(plant, model):
    with pytest.raises(wb.InputError, match="compliance is required"):
        wb.design_lqg(model)
    with pytest.raises(wb.InputError, match="share the inertance's realization"):
        wb.design_lqg(model, plant)
    with pytest.raises(wb.InputError, match="inertance should be a Plant"):
        wb.design_lqg(np.eye(4))


def test_state_space_models_are_accepted(plant):
    d = wb.design_lqg(plant.inertance, plant.compliance, E_u=1e-6)
    ref = wb.design_lqg(plant, E_u=1e-6)
    assert_allclose(d.K, ref.K, rtol=1e-12, atol=1e-12 * np.abs(ref.K).max())
