"""Double and extended-precision frequency responses."""

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

import workbench as wb


@pytest.fixture(scope="module")
def well_conditioned():
    rng = np.random.default_rng(7)
    A = np.diag([0.5, -0.3, 0.8]) + 0.05 * rng.standard_normal((3, 3))
    return control.ss(A, rng.standard_normal((3, 2)), rng.standard_normal((2, 3)),
                      rng.standard_normal((2, 2)), 0.01)


def test_double_matches_extended_on_a_well_conditioned_system(well_conditioned):
    # The poles are 0.2 or more inside the unit circle: double precision is accurate to ~1e-14
    # relative; the 30-digit ball arithmetic must agree to that level.
    f = np.linspace(0.0, 49.0, 7)
    H_double = wb.frequency_response(well_conditioned, f)
    H_mp = wb.frequency_response(well_conditioned, f, digits=30)
    assert H_double.shape == (2, 2, 7)  # python-control's axes: output, input, frequency
    assert_allclose(H_mp, H_double, rtol=1e-12, atol=1e-14)


def test_extended_precision_matches_a_closed_form():
    # G(z) = 1 / (z - a): at f the response is 1 / (exp(j w ts) - a) exactly.
    a, ts = 0.9, 0.1
    sys = control.ss([[a]], [[1.0]], [[1.0]], [[0.0]], ts)
    f = np.array([0.0, 1.0, 3.3])
    expected = 1.0 / (np.exp(2j * np.pi * f * ts) - a)
    assert_allclose(wb.frequency_response(sys, f, digits=40)[0, 0], expected, rtol=1e-14)


def test_paper_controller_has_no_accelerometer_path(paper_design):
    # NOTES §2 / synthesis: the Kalman gain on the plant-state estimate is ~1e-19, so the
    # controller's accelerometer channel is zero to the digits the matrices carry. In double
    # precision round-off amplified by poles within 1e-9 of z = 1 gives ~1e-7; at 40 digits the
    # magnitude is below 1e-12 while the command channel is O(1).
    Gc = paper_design.controller
    f = [0.125, 0.25]
    H = wb.frequency_response(Gc, f, digits=40)
    n_acc = paper_design.B_cy.shape[1]
    assert np.abs(H[:, :n_acc]).max() < 1e-12
    assert np.abs(H[:, n_acc:]).max() > 0.1


def test_magnitude_db_floors_an_exact_zero():
    sys = control.ss([[0.5]], [[0.0]], [[1.0]], [[0.0]], 0.1)
    assert_allclose(wb.magnitude_db(sys, [0.1, 1.0]), [-1000.0, -1000.0])


@pytest.mark.parametrize("freq, match", [
    ([-1.0], "Nyquist"),
    ([50.0], "Nyquist"),  # ts = 0.01 s: Nyquist is 50 Hz, excluded
])
def test_frequency_rejects_out_of_band(well_conditioned, freq, match):
    with pytest.raises(wb.InputError, match=match):
        wb.frequency_response(well_conditioned, freq)


def test_frequency_rejects_a_continuous_system():
    with pytest.raises(wb.InputError, match="discrete-time"):
        wb.frequency_response(control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]]), [1.0])
