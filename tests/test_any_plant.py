"""The public API end to end on plants that are not the paper's (issue 10).

Three plants with different numbers of forces m, accelerometers p, states n and sampling times
t_s, each identified from a record of its own, designed, certified, closed around the true
plant, simulated and shown in frequency.  Nothing here may raise a bare numpy or python-control
exception: every failure would be a workbench error or an assertion.
"""

import numpy as np
import pytest

import workbench as wb

PLANTS = {
    # m = 2 forces on the outer masses of a 3-mass chain, p = 3, n = 6, 2 ms
    "chain3_m2": lambda: wb.chain_plant([1.0, 2.0, 1.5], [3.0, 1.0, 1.5], [0.15, 0.05, 0.075],
                                        [[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]], ts=2e-3),
    # one mass on a spring: m = p = 1, n = 2, 10 ms
    "single_mass": lambda: wb.mechanical_plant([[2.0]], [[0.3]], [[5.0]], [[1.0]], 0.01),
    # two masses, one force on the first: m = 1, p = 2, n = 4, 5 ms
    "two_mass_m1": lambda: wb.chain_plant([1.0, 0.5], [2.0, 1.0], [0.2, 0.1], [[1.0], [0.0]],
                                          ts=5e-3),
}


@pytest.fixture(scope="module", params=sorted(PLANTS))
def pipeline(request):
    plant = PLANTS[request.param]()
    data = wb.simulate_experiment(plant, duration=30.0, seed=7)
    model = wb.identify_inertance(data.u, data.y_acc, plant.ts, plant.n_states, block_rows=15)
    comp = wb.compliance_from_inertance(model)
    design = wb.design_lqg(model, comp)
    loop = wb.close_loop(plant, design)
    return request.param, plant, data, model, comp, design, loop


def test_identification_recovers_the_plant(pipeline):
    _, plant, data, model, *_ = pipeline
    assert data.y_acc.shape[1] == plant.n_outputs
    # The default bias repeats the paper's (5, 3) over the channels.
    np.testing.assert_allclose(data.bias[0], np.resize([5.0, 3.0], plant.n_outputs))
    # Noise-free records: round-off level (measured 1e-12 to 1e-9 across the three plants).
    assert wb.pole_error(model.A, plant.A_ct, plant.ts) < 1e-6
    assert np.abs(model.v - data.bias[0]).max() < 1e-7
    assert wb.relative_markov_error(model, plant.inertance, 200) < 1e-7


def test_every_compliance_method_works(pipeline):
    _, plant, _, model, *_ = pipeline
    for method in ("zoh", "printed", "continuous", "casadi"):
        comp = wb.compliance_from_inertance(model, method=method)
        assert comp.C_pos.shape == (plant.n_outputs, plant.n_states)
    # The default CasADi formulation (hard continuous relation) is the continuous method's
    # answer, exactly determined by its equalities.
    exact = wb.compliance_from_inertance(model, method="continuous")
    fit = wb.compliance_from_inertance(model, method="casadi")
    np.testing.assert_allclose(fit.C_pos, exact.C_pos, rtol=1e-8,
                               atol=1e-10 * np.abs(exact.C_pos).max())


def test_design_rejects_a_constant_bias_and_is_certified(pipeline):
    _, plant, _, _, _, design, loop = pipeline
    assert design.controller.ninputs == 2 * plant.n_outputs
    assert design.controller.noutputs == plant.n_inputs
    assert loop.stable
    _, G_v = loop.sensitivity_dc_gains()
    assert np.abs(G_v).max() < 1e-9  # Proposition 2.1, whatever the plant
    cert = wb.certify_design(design, plant)
    assert cert.certified, cert


def test_tracking_and_frequency_response(pipeline):
    name, plant, _, _, _, design, loop = pipeline
    p = plant.n_outputs
    commands = [wb.Sinusoid(0.1 * (i + 1), 0.05) for i in range(p)]
    run = wb.simulate_tracking(plant, loop, duration=20.0, commands=commands, bias=2.0)
    assert run.y_pos.shape == (run.t.size, p) and run.u.shape == (run.t.size, plant.n_inputs)
    assert np.all(np.isfinite(run.steady_rms))
    if plant.n_inputs == p:
        # Square plants track a slow command closely (measured below 5 % on both).
        assert np.all(run.steady_rms_relative < 0.05)
    default = wb.simulate_tracking(plant, loop, duration=5.0, steady_window_s=1.0)
    assert len(default.settings["commands"]) == p
    H = wb.frequency_response(loop.G_sens_v, [0.0, 0.1, 1.0])
    assert H.shape == (p, p, 3)  # python-control's axes: output, input, frequency
    # At DC the double-precision evaluation is round-off amplified by poles within 1e-9 of
    # z = 1 (measured up to 2.4e-7 on the chain); in 30 digits the zero of G_bp shows.
    H0 = wb.frequency_response(loop.G_sens_v, [0.0], digits=30)
    assert np.abs(H0).max() < 1e-12


def test_polytope_over_the_plants_own_parameters(pipeline):
    _, plant, _, _, _, design, _ = pipeline
    # A plant of mechanical_plant has no named springs: its stiffness matrix K scales whole.
    vary = ["m1", "k1"] if "k1" in plant.parameters else ["m1", "K"]
    vertices = wb.plant_polytope(0.01, plant=plant, vary=vary)
    assert len(vertices) == 4
    assert all(v.n_outputs == plant.n_outputs for v in vertices)
    for v in vertices:
        assert wb.close_loop(v, design).stable


def test_a_design_for_other_dimensions_or_rate_is_refused(pipeline):
    _, plant, _, _, _, design, _ = pipeline
    other = wb.two_mass_plant(ts=plant.ts)
    if (other.n_inputs, other.n_outputs) != (plant.n_inputs, plant.n_outputs):
        with pytest.raises(wb.InputError, match="the design is for"):
            wb.close_loop(other, design)
    slow = wb.mechanical_plant(plant.M, plant.C, plant.K, plant.F, plant.ts * 10)
    with pytest.raises(wb.InputError, match="cannot be re-timed"):
        wb.close_loop(slow, design)
    assert wb.perturbed_plant(plant, {}) == plant  # rebuilt from its own parameters


def test_pole_error_takes_systems_or_matrices_and_knows_its_answer():
    # Move one continuous pole by exactly 0.01 rad/s: the error is 0.01 (worst matched pair),
    # whichever argument kinds carry the matrices.
    plant = wb.two_mass_plant()
    w, V = np.linalg.eig(plant.A_ct)
    w2 = w.copy()
    w2[0] += 0.01
    w2[1] = np.conj(w2[0]) if np.iscomplex(w[0]) and np.isclose(w[1], np.conj(w[0])) else w2[1]
    A_ct2 = np.real(V @ np.diag(w2) @ np.linalg.inv(V))
    import scipy.linalg

    A2 = scipy.linalg.expm(A_ct2 * plant.ts)
    model = wb.InertanceModel(A=A2, B=plant.B, C_acc=plant.C_acc, D_acc=plant.D_acc,
                              v=np.zeros(2), x0=np.zeros(4), ts=plant.ts,
                              singular_values=np.zeros(0))
    expected = 0.01
    assert wb.pole_error(model, plant) == pytest.approx(expected, rel=1e-6)
    assert wb.pole_error(A2, plant.A_ct, plant.ts) == pytest.approx(expected, rel=1e-6)
    assert wb.pole_error(model.inertance, plant) == pytest.approx(expected, rel=1e-6)
    with pytest.raises(wb.InputError, match="needs ts"):
        wb.pole_error(A2, plant.A_ct)
    with pytest.raises(wb.InputError, match="contradicts"):
        wb.pole_error(model, plant, 0.002)
