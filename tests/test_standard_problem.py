"""The interconnection against the corrected (2.16)–(2.18) assembled by hand."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

import workbench as wb
from workbench.filters import diagonal_filter

P, TS, EPS, EU = 2, 1e-3, 1e-3, 1e-5


@pytest.fixture(scope="module")
def filters():
    # D_bp = 2 ≠ I exercises the D_bp factors that the printed equations drop or keep.
    return dict(G_bp=diagonal_filter([2.0, -2.0], [1.0, -0.9], P, TS),
                W_r=wb.paper_reference_filter(P, TS), W_b=wb.default_bias_filter(P, TS))


def _by_hand(plant, f, variant):
    g, r, b = f["G_bp"], f["W_r"], f["W_b"]
    A, B, Ca, Da, Cp = plant.A, plant.B, plant.C_acc, plant.D_acc, plant.C_pos
    n, m = B.shape
    nbp, nr, nb = g.nstates, r.nstates, b.nstates
    Z = np.zeros
    printed = variant == "as-printed"
    bp_b = Z((nbp, nb)) if printed else g.B @ b.C
    bp_wb = Z((nbp, P)) if printed else g.B @ b.D
    calA = np.block([[A, Z((n, nbp)), Z((n, nr)), Z((n, nb))],
                     [g.B @ Ca, g.A, Z((nbp, nr)), bp_b],
                     [Z((nr, n)), Z((nr, nbp)), r.A, Z((nr, nb))],
                     [Z((nb, n)), Z((nb, nbp)), Z((nb, nr)), b.A]])
    n_eps = 2 * P if variant == "consistent" else P
    D1 = np.block([[Z((n, P)), Z((n, P)), Z((n, n_eps))],
                   [Z((nbp, P)), bp_wb, Z((nbp, n_eps))],
                   [r.B, Z((nr, P)), Z((nr, n_eps))],
                   [Z((nb, P)), b.B, Z((nb, n_eps))]])
    calB = np.vstack([B, g.B @ Da, Z((nr, m)), Z((nb, m))])
    E1 = np.block([[Cp, Z((P, nbp)), -r.C, Z((P, nb))], [Z((m, n + nbp + nr + nb))]])
    E2 = np.vstack([Z((P, m)), EU * np.eye(m)])
    calC = np.block([[g.D @ Ca, g.C, Z((P, nr)), g.D @ b.C], [Z((P, n + nbp)), r.C, Z((P, nb))]])
    if variant == "consistent":
        D2 = np.block([[Z((P, P)), g.D @ b.D, EPS * np.eye(P), Z((P, P))],
                       [r.D, Z((P, P)), Z((P, P)), EPS * np.eye(P)]])
    else:
        D2 = np.block([[Z((P, P)), g.D @ b.D, Z((P, P))], [r.D, Z((P, P)), EPS * np.eye(P)]])
    calD = np.vstack([g.D @ Da, Z((P, m))])
    return dict(A=calA, D1=D1, B=calB, E1=E1, E2=E2, C=calC, D2=D2, D=calD)


@pytest.mark.parametrize("variant", wb.VARIANTS)
@pytest.mark.parametrize("block", ["A", "D1", "B", "E1", "E2", "C", "D2", "D"])
def test_interconnection_equals_corrected_equations(plant, filters, variant, block):
    sp = wb.standard_problem(plant.A, plant.B, plant.C_acc, plant.D_acc, plant.C_pos, TS,
                             E_u=EU, eps=EPS, variant=variant, **filters)
    # Both sides are sums of at most two products of the same float matrices: 1e-14 absolute.
    assert_allclose(getattr(sp, block), _by_hand(plant, filters, variant)[block],
                    rtol=0, atol=1e-14)


def test_blocks_and_weights(plant, filters):
    sp = wb.standard_problem(plant.A, plant.B, plant.C_acc, plant.D_acc, plant.C_pos, TS,
                             E_u=EU, eps=EPS, **filters)
    assert {k: (s.start, s.stop) for k, s in sp.blocks.items()} == {
        "plant": (0, 4), "bp": (4, 6), "r": (6, 10), "b": (10, 12)}
    assert_allclose(sp.R, EU**2 * np.eye(2), rtol=1e-15)
    assert_allclose(sp.W, sp.D2 @ sp.D2.T, rtol=0, atol=0)
    assert sp.settings["z_feedthrough"] == 0.0  # W_r strictly proper: no w → z feedthrough
    assert "StandardProblem(variant='consistent', states=12" in repr(sp)


def test_force_noise_enters_like_the_input(plant, filters):
    sp = wb.standard_problem(plant.A, plant.B, plant.C_acc, plant.D_acc, plant.C_pos, TS,
                             force_noise=0.5, **filters)
    base = wb.standard_problem(plant.A, plant.B, plant.C_acc, plant.D_acc, plant.C_pos, TS,
                               **filters)
    assert sp.D1.shape[1] == base.D1.shape[1] + 2
    assert_allclose(sp.D1[:, -2:], 0.5 * base.B, rtol=0, atol=1e-15)
    assert_allclose(sp.D2[:, -2:], 0.5 * base.D, rtol=0, atol=1e-15)


@pytest.mark.parametrize("kwargs, match", [
    (dict(variant="printed"), "variant should be one of"),
    (dict(E_u=np.array([[1.0, 1.0], [1.0, 1.0]])), "full column rank"),
    (dict(E_u=0.0), "E_u should be finite and > 0"),
    (dict(eps=0.0), "eps should be finite and > 0"),
    (dict(force_noise=-1.0), "force_noise should be finite and >= 0"),
])
def test_standard_problem_rejects_bad_options(plant, filters, kwargs, match):
    with pytest.raises(wb.InputError, match=match):
        wb.standard_problem(plant.A, plant.B, plant.C_acc, plant.D_acc, plant.C_pos, TS,
                            **{**filters, **kwargs})


def test_filters_must_match_the_sampling_time(plant, filters):
    slow = wb.paper_backward_path_filter(P, 1e-2)
    with pytest.raises(wb.InputError, match="G_bp has sampling time 0.01; expected 0.001"):
        wb.standard_problem(plant.A, plant.B, plant.C_acc, plant.D_acc, plant.C_pos, TS,
                            **{**filters, "G_bp": slow})
    with pytest.raises(wb.InputError, match="W_r should have 2 input"):
        wb.standard_problem(plant.A, plant.B, plant.C_acc, plant.D_acc, plant.C_pos, TS,
                            **{**filters, "W_r": wb.paper_reference_filter(3, TS)})
