import numpy as np
import pytest
from numpy.testing import assert_allclose

import workbench as wb


def _tf(sys, z):
    return sys.C @ np.linalg.solve(z * np.eye(sys.nstates) - sys.A, sys.B) + sys.D


@pytest.mark.parametrize("z", [0.3 + 0.4j, -0.5, 2.0, np.exp(0.7j)])
def test_double_integrators_are_the_printed_transfer_functions(z):
    ts = 1e-3
    zoh = wb.double_integrator(1, ts, "zoh")
    printed = wb.double_integrator(1, ts, "printed")
    # Exact rational functions evaluated in double precision: agreement to ~1e-15 relative.
    assert_allclose(_tf(zoh, z)[0, 0], ts**2 * (z + 1) / (2 * (z - 1) ** 2), rtol=1e-12)
    assert_allclose(_tf(printed, z)[0, 0], ts**2 / (z - 1) ** 2, rtol=1e-12)


def test_fit_is_the_least_squares_solution(model, compliance):
    # C = F G† satisfies the normal equations (C G - F) Gᵀ = 0. Rebuild F and G from (3.23).
    n, m = model.B.shape
    dint = wb.double_integrator(2, model.ts, "zoh")
    A_c = np.block([[model.A, np.zeros((n, 4))], [dint.B @ model.C_acc, dint.A]])
    B_c = np.vstack([model.B, dint.B @ model.D_acc])
    C_c = np.hstack([np.zeros((2, n)), dint.C])
    h = compliance.horizon
    F = np.hstack([C_c @ np.linalg.matrix_power(A_c, i) @ B_c for i in range(h)])
    G = np.hstack([np.linalg.matrix_power(model.A, i) @ model.B for i in range(h)])
    normal = (compliance.C_pos @ G - F) @ G.T
    assert np.linalg.norm(normal) <= 1e-10 * np.linalg.norm(F) * np.linalg.norm(G)
    assert compliance.horizon == n + 1  # the paper's n + 1 Markov parameters


def test_zoh_compliance_accuracy(plant, compliance):
    # Issue target: (3.13) within 2e-4 relative impulse-response error (measured 5.3e-5).
    assert wb.relative_markov_error(compliance.compliance, plant.compliance, 10_000) <= 2e-4


def test_printed_double_integrator_is_worse(plant, model, compliance):
    printed = wb.compliance_from_inertance(model, method="printed")
    e_zoh = wb.relative_markov_error(compliance.compliance, plant.compliance, 10_000)
    e_printed = wb.relative_markov_error(printed.compliance, plant.compliance, 10_000)
    # NOTES §2 item 4: about an order of magnitude apart (5.3e-5 against 4.2e-4 here).
    assert e_printed > 4 * e_zoh


def test_fit_is_basis_independent(plant, model):
    # The fit is equivariant: in a basis T⁻¹ x the fitted C_pos is C_pos T.
    rng = np.random.default_rng(5)
    T = rng.standard_normal((4, 4)) + 4 * np.eye(4)
    Ti = np.linalg.inv(T)
    moved = wb.InertanceModel(A=Ti @ model.A @ T, B=Ti @ model.B, C_acc=model.C_acc @ T,
                              D_acc=model.D_acc, v=model.v, x0=model.x0, ts=model.ts,
                              singular_values=model.singular_values)
    a = wb.compliance_from_inertance(model)
    b = wb.compliance_from_inertance(moved)
    # cond(T) ~ 10 and a least-squares solve with cond(G) ~ 1e6: 1e-8 relative.
    assert_allclose(b.C_pos, a.C_pos @ T, rtol=1e-8, atol=1e-8 * np.abs(a.C_pos).max())


def test_compliance_rejects_bad_options(model):
    with pytest.raises(wb.InputError, match="method should be one of"):
        wb.compliance_from_inertance(model, method="trapezoid")
    with pytest.raises(wb.InputError, match="horizon should be >= 1"):
        wb.compliance_from_inertance(model, horizon=0)
    with pytest.raises(wb.InputError, match="C_pos is not determined"):
        wb.compliance_from_inertance(model, horizon=1)


def test_continuous_model_refuses_an_eigenvalue_at_one():
    # A pole at z = 1 (an integrator in the sampled model): B = A_ct⁻¹(A − I) B_ct cannot be
    # inverted, and the error says so instead of returning a logm with a zero eigenvalue.
    from types import SimpleNamespace

    from workbench.compliance import continuous_model
    from workbench.errors import AssumptionError

    model = SimpleNamespace(A=np.diag([1.0, 0.9]), B=np.ones((2, 1)), ts=0.01)
    with pytest.raises(AssumptionError, match="A has an eigenvalue at 1: the zero-order-hold"):
        continuous_model(model)
    ok = SimpleNamespace(A=np.diag([0.99, 0.9]), B=np.ones((2, 1)), ts=0.01)
    A_ct, B_ct = continuous_model(ok)
    np.testing.assert_allclose(np.diag(A_ct), np.log([0.99, 0.9]) / 0.01, rtol=1e-12)


def test_continuous_model_refuses_a_logarithm_that_comes_back_complex(monkeypatch):
    # The guard behind the eigenvalue checks: a logm (here scipy's, shifted) whose imaginary
    # part exceeds 1e-9 of its size is refused; one at 1e-12 of it is round-off, and its real
    # part is used.
    from types import SimpleNamespace

    import scipy.linalg

    from workbench.compliance import continuous_model
    from workbench.errors import AssumptionError

    model = SimpleNamespace(A=np.diag([0.99, 0.9]), B=np.ones((2, 1)), ts=0.01)
    real_logm = scipy.linalg.logm
    size = float(np.abs(real_logm(model.A)).max())  # 0.105 (log 0.9)
    for imag, refused in ((2e-9, True), (0.5e-9, False)):
        monkeypatch.setattr(scipy.linalg, "logm",
                            lambda A, imag=imag: real_logm(A) + 1j * imag * max(1.0, size))
        if refused:
            with pytest.raises(AssumptionError, match=r"^logm\(A\) is not real\.$") as err:
                continuous_model(model)
            assert err.value.assumption == "real matrix logarithm"
        else:
            A_ct, _ = continuous_model(model)
            np.testing.assert_allclose(np.diag(A_ct), np.log([0.99, 0.9]) / 0.01, rtol=1e-12)


def test_double_integrator_names_the_methods_it_knows():
    with pytest.raises(wb.InputError, match=r"method should be one of \('zoh', 'printed'\); "
                                            r"got 'tustin'\."):
        wb.double_integrator(2, 1e-3, "tustin")
