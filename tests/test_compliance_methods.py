"""The exact continuous compliance and the CasADi constrained fit."""

import types

import numpy as np
import pytest
from numpy.testing import assert_allclose

import workbench as wb

N_MARKOV = 10_000


def _err(c, plant):
    return wb.relative_markov_error(c.compliance, plant.compliance, N_MARKOV)


def test_continuous_method_on_the_true_plant_recovers_C_pos(plant):
    # On the exact ZOH samples the relation C_pos = C_acc A_ct^-2 holds to round-off
    # (logm of A = I + O(1e-3) loses ~1e-13 relative).
    c = wb.compliance_from_inertance(plant, method="continuous")
    assert_allclose(c.C_pos, plant.C_pos, rtol=0, atol=1e-10 * np.abs(plant.C_pos).max())
    assert c.settings["structure_residual"] < 1e-10


def test_continuous_method_on_identified_model(plant, model, compliance):
    # Measured 9.8e-11 against 5.3e-5 for the ZOH fit; the floor is the identified model's own
    # accuracy (continuous-time pole error 1.6e-11 rad/s), so 1e-9 leaves room for BLAS changes.
    c = wb.compliance_from_inertance(model, method="continuous")
    assert _err(c, plant) < 1e-9
    assert _err(c, plant) < 0.1 * _err(compliance, plant)


def test_casadi_unconstrained_equals_closed_form(model, compliance):
    # The QR-scaled QP has an identity Hessian: the fit equals lstsq to round-off
    # (measured 9e-16 relative).
    c = wb.compliance_from_inertance(model, method="casadi", continuous=None)
    assert_allclose(c.C_pos, compliance.C_pos, rtol=1e-10,
                    atol=1e-10 * np.abs(compliance.C_pos).max())


def test_casadi_hard_continuous_constraint(plant, model, compliance):
    c = wb.compliance_from_inertance(model, method="casadi")  # continuous="hard" by default
    assert _err(c, plant) < 0.1 * _err(compliance, plant)
    ref = wb.compliance_from_inertance(model, method="continuous")
    assert_allclose(c.C_pos, ref.C_pos, rtol=1e-8, atol=1e-8 * np.abs(ref.C_pos).max())


def test_casadi_exact_markov_constraint_holds(model):
    c = wb.compliance_from_inertance(model, method="casadi", continuous=None, exact_markov=2)
    from workbench.compliance import _markov_data

    F, G = _markov_data(model, "zoh", c.horizon)
    k = 2 * model.B.shape[1]
    assert_allclose(c.C_pos @ G[:, :k], F[:, :k], rtol=1e-9, atol=1e-9 * np.abs(F[:, :k]).max())


def _static_compliance_bound(model):
    """(free fit, M, N, value, target): the static compliance of channel (1, 1) of the
    unconstrained fit, M C_pos N, and a bound 1 % above it."""
    free = wb.compliance_from_inertance(model, method="casadi", continuous=None)
    N = np.linalg.solve(np.eye(model.A.shape[0]) - model.A, model.B)[:, :1]
    M = np.array([[1.0, 0.0]])
    value = (M @ free.C_pos @ N).item()
    return free, M, N, value, value + 0.01 * abs(value)


def test_casadi_user_inequality_is_active(model):
    # Require the static compliance of channel (1,1) to exceed its unconstrained value by 1 %.
    free, M, N, value, target = _static_compliance_bound(model)
    c = wb.compliance_from_inertance(model, method="casadi", continuous=None,
                                     linear_constraints=[(M, N, ">=", [[target]])])
    assert (M @ c.C_pos @ N).item() >= target - 1e-9 * abs(value)
    assert c.fit_residual > free.fit_residual


@pytest.mark.parametrize("units", [1e-4, 1e-8])
def test_a_user_inequality_holds_whatever_its_units(model, units):
    # the same constraint written in other units (M and b times `units`): each row is scaled
    # by its own size before the QP, so it binds the same way (measured: the same C_pos to
    # 1e-15, the constraint met to 1e-12 of the value at every scale)
    _, M, N, value, target = _static_compliance_bound(model)
    ref = wb.compliance_from_inertance(model, method="casadi", continuous=None,
                                       linear_constraints=[(M, N, ">=", [[target]])])
    c = wb.compliance_from_inertance(model, method="casadi", continuous=None,
                                     linear_constraints=[(units * M, N, ">=", [[units * target]])])
    assert (M @ c.C_pos @ N).item() >= target - 1e-9 * abs(value)
    assert_allclose(c.C_pos, ref.C_pos, rtol=1e-9, atol=1e-12 * np.abs(ref.C_pos).max())


def test_casadi_inconsistent_constraints_raise_solver_error(model):
    with pytest.raises(wb.SolverError, match="over-determine") as info:
        wb.compliance_from_inertance(model, method="casadi", continuous="hard", exact_markov=1)
    # The equalities are eliminated before the QP (compliance_fit._eliminate), so the
    # inconsistency is found there, with its residual, not by the QP solver.
    assert info.value.solver == "elimination" and "inconsistent" in str(info.value)


@pytest.mark.parametrize("kwargs, match", [
    (dict(weights=[1.0, 2.0]), "weights should be"),
    (dict(continuous="soft"), "continuous should be"),
    (dict(exact_markov=99), "exact_markov should be"),
    (dict(linear_constraints=[(np.ones((1, 3)), np.ones((4, 1)), ">=", [[0.0]])]),
     "linear_constraints\\[0\\]"),
    (dict(linear_constraints=[(np.ones((1, 2)), np.ones((4, 1)), "!=", [[0.0]])]),
     "sense in"),
])
def test_casadi_bad_input(model, kwargs, match):
    with pytest.raises(wb.InputError, match=match):
        wb.compliance_from_inertance(model, method="casadi", **kwargs)


def test_continuous_rejects_negative_real_eigenvalue(model):
    bad = types.SimpleNamespace(A=np.diag([0.5, -0.3]), B=np.ones((2, 1)), C_acc=np.ones((1, 2)),
                                D_acc=np.zeros((1, 1)), ts=0.1)
    with pytest.raises(wb.AssumptionError, match="negative real axis") as info:
        wb.compliance_from_inertance(bad, method="continuous")
    assert "negative real axis" in info.value.assumption


def test_continuous_rejects_non_mechanical_structure():
    # A generic system: its output is not the second derivative of a force-free position.
    rng = np.random.default_rng(0)
    sysc = types.SimpleNamespace(A=np.diag([0.9, 0.8]), B=rng.standard_normal((2, 1)),
                                 C_acc=rng.standard_normal((1, 2)), D_acc=np.zeros((1, 1)),
                                 ts=0.1)
    with pytest.raises(wb.AssumptionError, match="C_pos B_ct = 0"):
        wb.compliance_from_inertance(sysc, method="continuous")


def test_every_casadi_option_reaches_the_fit(monkeypatch, model):
    # compliance_from_inertance passes each of its CasADi options on unchanged; the answer is
    # the fit's.
    from workbench import compliance_fit

    seen = {}
    real = compliance_fit.casadi_fit

    def spy(model, F, G, **kw):
        seen.update(kw)
        return real(model, F, G, **kw)

    monkeypatch.setattr(compliance_fit, "casadi_fit", spy)
    options = dict(exact_markov=1, continuous="weighted", continuous_weight=30.0,
                   weights=np.linspace(2.0, 1.0, 5), linear_constraints=(), qp_solver="qpoases")
    comp = wb.compliance_from_inertance(model, method="casadi", horizon=5, **options)
    assert set(seen) == set(options)
    for key, value in options.items():
        assert np.array_equal(seen[key], value) if key == "weights" else seen[key] == value
    assert comp.settings["continuous"] == "weighted" and comp.settings["exact_markov"] == 1
    # the settings say which method and horizon built the model, as its fields do
    assert (comp.settings["method"], comp.settings["horizon"]) == ("casadi", 5)
    assert (comp.method, comp.horizon) == ("casadi", 5)


@pytest.mark.parametrize("stats, status", [({"return_status": "odd"}, "odd"),
                                           ({"success": False}, "unknown")])
def test_a_qp_the_solver_does_not_report_solved_is_refused(monkeypatch, model, stats, status):
    """Only a solver that says success is believed: no "success" entry (a plugin that does not
    report it) is a failure too, with the solver's return status or "unknown"."""
    import casadi

    monkeypatch.setattr(casadi.Opti, "stats", lambda self: dict(stats))
    N = np.linalg.solve(np.eye(model.A.shape[0]) - model.A, model.B)[:, :1]
    with pytest.raises(wb.SolverError, match=f"did not solve the compliance fit \\(return "
                                             f"status '{status}'\\)") as info:
        wb.compliance_from_inertance(model, method="casadi", continuous=None,
                                     linear_constraints=[(np.array([[1.0, 0.0]]), N, ">=",
                                                          [[-1e9]])])
    assert info.value.status == status
