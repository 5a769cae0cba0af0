import control
import numpy as np
import pytest
import scipy.linalg
from numpy.testing import assert_allclose

import workbench as wb
from workbench.filters import diagonal_filter


def _corrected_4_5(plant, design):
    """(4.5)-(4.6) with NOTES §2 item 6: the v column carries B_c,y D_bp."""
    g = design.G_bp
    A, B, Ca, Da = plant.A, plant.B, plant.C_acc, plant.D_acc
    Ac, Cc, Bcy, Bcr = design.A_c, design.C_c, design.B_cy, design.B_cr
    n, nc, nbp = A.shape[0], Ac.shape[0], g.nstates
    A_cl = np.block([[A, B @ Cc, np.zeros((n, nbp))],
                     [Bcy @ g.D @ Ca, Ac + Bcy @ g.D @ Da @ Cc, Bcy @ g.C],
                     [g.B @ Ca, g.B @ Da @ Cc, g.A]])
    B_cl = np.vstack([np.zeros((n, 2)), Bcr, np.zeros((nbp, 2))])
    D1_cl = np.vstack([np.zeros((n, 2)), Bcy @ g.D, g.B])
    C_cl = np.hstack([plant.C_pos, np.zeros((2, nc + nbp))])
    return A_cl, B_cl, D1_cl, C_cl


@pytest.fixture(scope="module")
def loop_dbp2(plant):
    """A design whose G_bp has D_bp = 2, where the printed (4.5) v column would be wrong."""
    g = diagonal_filter([2.0, -2.0], [1.0, -0.9], 2, plant.ts)
    d = wb.design_lqg(plant, E_u=1e-6, G_bp=g, force_noise=1.0)
    return d, wb.close_loop(plant, d)


def test_interconnection_is_corrected_4_5(plant, loop_dbp2):
    d, cl = loop_dbp2
    A_cl, B_cl, D1_cl, C_cl = _corrected_4_5(plant, d)
    scale = np.abs(A_cl).max()
    # Same products of the same matrices, summed in another order: round-off of |A_cl|.
    assert_allclose(cl.G_sens_r.A, A_cl, rtol=0, atol=1e-13 * scale)
    assert_allclose(cl.G_sens_r.B, B_cl, rtol=0, atol=1e-13 * np.abs(B_cl).max())
    assert_allclose(cl.G_sens_v.B, D1_cl, rtol=0, atol=1e-13 * np.abs(D1_cl).max())
    assert_allclose(cl.G_sens_r.C, C_cl, rtol=0, atol=0)
    assert_allclose(cl.G_sens_r.D, -np.eye(2), rtol=0, atol=0)  # D_cl = -I (4.6)
    assert_allclose(cl.G_sens_v.D, 0.0, rtol=0, atol=0)  # D_2,cl = 0


def test_proposition_2_1(paper_loop, loop_dbp2):
    # Issue target |G_sens,v(1)| <= 1e-10, both for the paper design and for one that feeds the
    # accelerometers back (force_noise) with D_bp ≠ I.
    for cl in (paper_loop, loop_dbp2[1]):
        assert cl.stable
        _, gv1 = cl.sensitivity_dc_gains()
        assert np.abs(gv1).max() <= 1e-10


def test_slowest_mode_lives_in_the_W_r_estimate(paper_loop):
    slow = paper_loop.slow_modes[0]
    # NOTES §2 item 3: 1 - 2.5e-9 in the controller's estimate of the W_r states.
    assert 1 - abs(slow.eigenvalue) == pytest.approx(2.5e-9, rel=1e-3)
    assert slow.dominant_block == "controller: W_r estimate"
    assert slow.shares[slow.dominant_block] > 0.99  # measured 0.9999 (invariant subspace)
    # the two channels' modes are 1e-16 apart: one cluster, one subspace, the same shares
    # (their computed eigenvectors mixed the W_r and G_bp estimates 65/35 with one BLAS)
    pair = paper_loop.slow_modes[1]
    assert abs(pair.eigenvalue - slow.eigenvalue) < 1e-12 and pair.shares == slow.shares
    assert sum(slow.shares.values()) == pytest.approx(1.0, abs=1e-12)
    assert slow.time_constant_s == pytest.approx(1e-3 / 2.5e-9, rel=1e-3)
    assert "slowest mode" in repr(paper_loop)


def test_a_repeated_eigenvalue_is_reported_by_its_eigenspace():
    from workbench.closed_loop import slowest_modes

    # 0.9 twice, its eigenspace spanned by columns 0 and 1 of T, which reach into both
    # blocks: any basis of it is an eigenvector pair, so the shares must be the subspace's
    T = np.array([[1.0, 0.0, 0.3], [0.5, 1.0, 0.0], [0.0, 2.0, 1.0]])
    A = T @ np.diag([0.9, 0.9, 0.5]) @ np.linalg.inv(T)
    modes = slowest_modes(A, {"a": slice(0, 2), "b": slice(2, 3)}, ts=1.0, count=2)
    basis = scipy.linalg.null_space(A - 0.9 * np.eye(3))  # orthonormal, another way
    expected_b = float(np.sum(basis[2] ** 2) / basis.shape[1])
    assert len(modes) == 2
    for mode in modes:
        assert mode.eigenvalue == pytest.approx(0.9, abs=1e-12)
        assert mode.shares["b"] == pytest.approx(expected_b, abs=1e-12)
        assert mode.shares["a"] + mode.shares["b"] == pytest.approx(1.0, abs=1e-12)


def test_true_plant_is_used(plant, paper_loop):
    # The plant block of A_cl is the true A, not the identified one.
    assert_allclose(paper_loop.A_cl[:4, :4], plant.A, rtol=0, atol=0)


def test_printed_eps_loop_keeps_a_mode_on_the_unit_circle(plant, model, compliance):
    d = wb.design_lqg(model, compliance, E_u=1e-6, variant="printed-eps")
    cl = wb.close_loop(plant, d)
    # Its estimator Riccati equation has a unit-circle eigenvalue: in exact arithmetic the loop
    # keeps a mode on |z| = 1. The float64 design puts it within 1e-10 of the circle, on either
    # side by platform (1 - 4.4e-11 with threaded BLAS on one machine, 1 + 1e-12 single-threaded
    # there, 1 - 8.6e-13 on an AMD EPYC one): so no verdict of "stable" by more than that.
    assert abs(cl.spectral_radius - 1) < 1e-10
    assert cl.margin < 1e-10
    if cl.stability == "undecided":  # within the eigenvalue round-off of this float64 matrix
        assert "undecided" in repr(cl) and abs(cl.spectral_radius - 1) < cl.roundoff
    assert cl.slow_modes[0].dominant_block == "controller: G_bp estimate"


def test_the_consistent_design_is_stable_by_far_more_than_round_off(plant, model, compliance):
    cl = wb.close_loop(plant, wb.design_lqg(model, compliance))
    # slowest mode 1 - 2.5e-9 (the W_r estimate); the round-off bound on its position is
    # 5e-14 to 1.6e-12 by BLAS threading and the model's last digits (the eigenvalue's
    # condition number is large and itself computed): the margin exceeds it by 1500x or more
    assert cl.stable and cl.stability == "stable"
    assert cl.roundoff < 1e-2 * cl.margin
    assert cl.margin == pytest.approx(2.5e-9, rel=1e-2)


@pytest.mark.parametrize("lam, verdict", [
    (0.99, "stable"), (1 - 1e-13, "stable"), (1 - 2e-16, "undecided"), (1.0, "undecided"),
    (1 + 2e-16, "undecided"), (1 + 1e-13, "unstable"), (-1.01, "unstable")])
def test_stability_verdict_on_a_known_spectrum(lam, verdict):
    from workbench.closed_loop import ClosedLoop

    # A normal matrix (κ = 1): δ = n ε ‖A‖₂ exactly.
    A = np.diag([lam, 0.5, -0.25])
    Q = np.linalg.qr(np.random.default_rng(0).standard_normal((3, 3)))[0]
    sys = control.ss(Q @ A @ Q.T, np.zeros((3, 1)), np.zeros((1, 3)), 0, 1.0)
    cl = ClosedLoop(sys, sys, sys, max(abs(lam), 0.5), [], {})
    assert cl.stability == verdict
    # abs=0: the value is 6.7e-16 (pytest's default abs=1e-12 would pass anything this size)
    assert cl.roundoff == pytest.approx(3 * np.finfo(float).eps * max(abs(lam), 0.5), rel=1e-6,
                                        abs=0)
