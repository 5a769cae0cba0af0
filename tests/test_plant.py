import numpy as np
import pytest
import scipy.linalg
from numpy.testing import assert_allclose

import workbench as wb


def test_two_mass_matrices_are_the_papers(plant):
    # (5.5) and (5.7) with m = k = 1, c = 0.1 written out by hand.
    A_ct = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [-2, 1, -0.2, 0.1], [1, -1, 0.1, -0.1]])
    B_ct = np.array([[0, 0], [0, 0], [-1, 0], [1, 1]])
    assert_allclose(plant.A_ct, A_ct, rtol=0, atol=1e-15)
    assert_allclose(plant.B_ct, B_ct, rtol=0, atol=1e-15)
    assert_allclose(plant.C_acc, A_ct[2:], rtol=0, atol=1e-15)
    assert_allclose(plant.D_acc, B_ct[2:], rtol=0, atol=1e-15)
    assert_allclose(plant.C_pos, np.eye(2, 4), rtol=0, atol=0)


def test_zoh_matches_van_loan_block_exponential(plant):
    # (5.13): A = e^{A_ct ts}, B = ∫ e^{A_ct s} ds B_ct, from one exponential of [[A, B], [0, 0]].
    n, m = plant.B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = plant.A_ct, plant.B_ct
    E = scipy.linalg.expm(M * plant.ts)
    # Both are computed by scaling-and-squaring Padé; agreement to a few ulps of |A| ~ 1.
    assert_allclose(plant.A, E[:n, :n], rtol=0, atol=1e-14)
    assert_allclose(plant.B, E[:n, n:], rtol=0, atol=1e-17)


def test_inertance_has_a_zero_at_dc(plant):
    # For force-actuated masses C_acc = C_pos A_ct², D_acc = C_pos A_ct B_ct, so G_inrt(1) = 0
    # exactly; numerically up to round-off of (I - A)^{-1} with cond ~ 1e5.
    assert np.abs(wb.dc_gain(plant.inertance)).max() < 1e-9
    assert_allclose(plant.C_acc, plant.C_pos @ plant.A_ct @ plant.A_ct, atol=1e-15)


def test_modes_inside_the_command_band(plant):
    f = plant.natural_frequencies_hz()
    assert_allclose(f, [0.0984, 0.2575], rtol=2e-3)  # NOTES §1: modes ≈ 0.10 and 0.26 Hz
    assert "Plant(n=4" in repr(plant)


@pytest.mark.parametrize("kwargs, match", [
    (dict(ts=0.0), "ts should be finite and > 0"),
    (dict(ts=-1e-3), "ts should be finite and > 0"),
    (dict(m1=-1.0), "m1 should be finite and > 0"),
    (dict(c1=0.0, c2=0.0), "asymptotically stable"),
    (dict(ts=float("nan")), "ts should be finite"),
])
def test_two_mass_rejects_bad_parameters(kwargs, match):
    with pytest.raises(wb.InputError, match=match):
        wb.two_mass_plant(**kwargs)


def test_mechanical_plant_rejects_bad_matrices():
    with pytest.raises(wb.InputError, match="Incompatible dimensions of C"):
        wb.mechanical_plant(np.eye(2), np.eye(3), np.eye(2), np.eye(2), 1e-3)
    with pytest.raises(wb.AssumptionError, match="symmetric"):
        wb.mechanical_plant([[1, 0.5], [0, 1]], np.eye(2), np.eye(2), np.eye(2), 1e-3)
    with pytest.raises(wb.AssumptionError, match="positive definite"):
        wb.mechanical_plant(-np.eye(2), np.eye(2), np.eye(2), np.eye(2), 1e-3)
    with pytest.raises(wb.InputError, match="NaN"):
        wb.mechanical_plant(np.eye(2), np.eye(2) * np.nan, np.eye(2), np.eye(2), 1e-3)
