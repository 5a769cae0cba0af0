"""The ball-arithmetic layer (workbench._arb) behind every extended-precision evaluation."""

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

import workbench as wb
from workbench import _arb
from workbench.riccati import _residual_balls, dare_reference
from workbench.stability import h2_extended


def test_excess_measures_a_radius_against_double_or_digits_of_the_scale():
    value = np.array([1.0, 0.0, 1e-30])
    scale = np.array([1.0, 1.0, 1.0])
    # allowed = 2^-53 |value| + 1e-20 scale: 1.11e-16 + 1e-20, 1e-20, 1e-20
    radius = np.array([1.11e-16, 0.5e-20, 0.0])
    assert _arb.excess(value, radius, scale, 20) == pytest.approx(1.11e-16 / (2 ** -53 + 1e-20))
    assert _arb.excess(value, np.array([0.0, 2e-20, 0.0]), scale, 20) == pytest.approx(2.0)
    # a zero radius is exact whatever the allowance; a nan radius is never accepted
    assert _arb.excess(np.zeros(2), np.zeros(2), np.zeros(2), 20) == 0.0
    assert _arb.excess(np.ones(1), np.array([np.nan]), np.ones(1), 20) == np.inf


@pytest.mark.filterwarnings("error")  # 0/0 of an exact zero's allowance is not a warning
def test_excess_scales_the_digits_by_the_terms_and_handles_the_edges():
    # the digits part of the allowance is 10^-digits times the scale, not divided by it
    assert _arb.excess(np.zeros(1), np.array([1e-17]), np.array([1e3]), 20) == pytest.approx(1.0)
    # a value and scale of zero allow nothing: any radius is rejected, a zero one is exact
    assert _arb.excess(np.zeros(2), np.array([0.0, 1e-300]), np.zeros(2), 20) == np.inf
    assert _arb.excess(np.zeros(0), np.zeros(0), np.zeros(0), 20) == 0.0


def test_ball_entries_convert_with_their_bounds():
    import flint

    wide = flint.arb_mat([[flint.arb(1, 0.5), flint.arb(-3, 1)]])  # [1 ± 0.5], [−3 ± 1]
    # upper bounds of |x| and of the radius (Arb rounds a radius up, to 30 bits: rtol 1e-8)
    for got, bound in ((_arb.magnitudes(wide), [[1.5, 4.0]]), (_arb.radii(wide), [[0.5, 1.0]])):
        assert np.all(got >= bound)
        assert_allclose(got, bound, rtol=1e-8)
    nan = flint.acb_mat([[1, 1], [1, 1]]).solve(flint.acb_mat([[1], [2]]), nonstop=True)
    assert np.all(_arb.radii(nan) == np.inf) and np.all(_arb.magnitudes(nan) == np.inf)
    # an infinite midpoint has radius 0 in Arb: it is not exact
    assert _arb.radii(flint.arb_mat([[flint.arb(float("inf"))]]))[0, 0] == np.inf
    assert _arb.midpoints(flint.acb_mat([[flint.acb(1, 2)]]), complex)[0, 0] == 1 + 2j
    for empty in (_arb.arb_matrix(np.zeros((0, 2))), _arb.acb_matrix(np.zeros((3, 0)))):
        assert (empty.nrows(), empty.ncols()) in ((0, 2), (3, 0))


def test_evaluate_doubles_the_precision_until_the_bound_holds():
    seen = []

    def compute(dps):
        seen.append(dps)
        return "answer", (2.0 if dps < 80 else 0.5)

    assert _arb.evaluate(compute, 20, "a test quantity") == "answer"
    assert seen == [20, 40, 80]


def test_evaluate_raises_when_even_four_times_the_digits_fall_short():
    def compute(dps):
        return None, 3.0

    with pytest.raises(wb.NumericalError, match=r"a test quantity: not accurate to 20 digits "
                       r"even at 80 working digits \(the error bound is 3 times the one asked\); "
                       r"it is hopeless"):
        _arb.evaluate(compute, 20, "a test quantity", "it is hopeless")
    with pytest.raises(wb.NumericalError, match=r"\(no finite error bound\); the matrices are "
                       r"singular or too ill-conditioned\.$"):
        _arb.evaluate(lambda dps: (None, np.inf), 20, "a test quantity")


def test_evaluate_accepts_a_bound_met_exactly():
    assert _arb.evaluate(lambda dps: ("met", 1.0), 20, "a test quantity") == "met"


def test_float64_matrices_enter_exactly_and_come_back_unchanged():
    import flint

    rng = np.random.default_rng(11)
    M = rng.standard_normal((3, 4)) * 10.0 ** rng.integers(-200, 200, (3, 4))
    with flint.ctx.workdps(20):
        back = _arb.midpoints(_arb.arb_matrix(M))
        assert back.dtype == np.float64 and np.array_equal(back, M)  # real stays real, exactly
        assert not _arb.radii(_arb.acb_matrix(M)).any()


def test_frequency_response_at_a_pole_says_which_frequency():
    integrator = control.ss([[1.0]], [[1.0]], [[1.0]], [[0.0]], 0.1)
    with pytest.raises(wb.NumericalError, match=r"20-digit frequency response at 0 Hz.*no finite "
                       r"error bound.*a pole on the unit circle"):
        wb.frequency_response(integrator, [0.0, 1.0], digits=20)


def test_frequency_response_is_right_beyond_double_near_a_pole():
    # 1 / (z - a) with a = 1 - 2^-52 at a frequency where theta = 2 pi f ts = 1e-8: in double
    # precision cos(theta) rounds to 1, so Re(z - a) = 2^-52 instead of 2^-52 - 2 sin^2(theta/2),
    # 29 % off.  The closed form from 1 - a (exact) and sin (accurate) keeps every digit.
    a, ts, theta = 1.0 - 2.0 ** -52, 0.1, 1e-8
    f = theta / (2 * np.pi * ts)
    theta = 2 * np.pi * f * ts  # the angle of the frequency as given, to double precision
    sys = control.ss([[a]], [[1.0]], [[1.0]], [[0.0]], ts)
    re, im = 2.0 ** -52 - 2 * np.sin(theta / 2) ** 2, np.sin(theta)
    exact = complex(re, -im) / (re * re + im * im)
    H = wb.frequency_response(sys, [f], digits=20)[0, 0, 0]
    assert abs(H.real / exact.real - 1) < 1e-12 and abs(H.imag / exact.imag - 1) < 1e-12
    H_double = wb.frequency_response(sys, [f])[0, 0, 0]
    assert abs(H_double.real / exact.real - 1) > 0.1  # the premise: double precision cannot


def test_an_exact_cancellation_is_resolved_to_the_digits_asked():
    # Two identical modes subtracted: C (zI - A)^-1 B is zero in exact arithmetic.  Double
    # precision leaves round-off of the size of the terms times eps; 40 digits leave 1e-40 of them.
    A = np.diag([0.999999, 0.999999])
    A[0, 1] = A[1, 0] = 1e-7
    sys = control.ss(A, [[1.0], [1.0]], [[1.0, -1.0]], [[0.0]], 0.01)
    f = [1e-3, 0.1]
    terms = np.abs(wb.frequency_response(control.ss(A, [[1.0], [1.0]], [[1.0, 0.0]], [[0.0]],
                                                    0.01), f)).max()
    assert terms > 1e4
    H = wb.frequency_response(sys, f, digits=40)
    assert np.abs(H).max() <= 1e-40 * terms


def test_h2_of_an_unstable_system_is_refused_with_its_cause():
    with pytest.raises(wb.NumericalError, match="unstable, or a pole is too close"):
        h2_extended(control.ss([[1.5]], [[1.0]], [[1.0]], [[0.0]], 0.1))


def test_h2_extended_matches_a_closed_form_beyond_double():
    # G(z) = b / (z - a): H2^2 = b^2 / (1 - a^2); with a = 1 - 2^-30 a float64 Stein solve keeps
    # about 7 digits, the doubling all of them
    a, b = 1.0 - 2.0 ** -30, 1.0
    sys = control.ss([[a]], [[b]], [[1.0]], [[0.0]], 0.1)
    exact = b / np.sqrt(float(np.longdouble(1) - np.longdouble(a) ** 2))
    assert h2_extended(sys, 40, doublings=60) == pytest.approx(exact, rel=1e-15)


def test_dare_reference_with_a_singular_R_plus_BXB_says_so():
    A, B, Q, R, X0 = np.array([[0.5]]), np.array([[0.0]]), np.eye(1), np.zeros((1, 1)), np.eye(1)
    with pytest.raises(wb.NumericalError, match=r"R \+ BᵀXB is singular at the starting point"):
        dare_reference(A, B, Q, R, X0=X0, steps=0)
    # the residual itself, in ball arithmetic, has no finite bound there
    with pytest.raises(wb.NumericalError, match=r"DARE residual.*no finite error bound.*R \+ BᵀXB "
                       r"is singular"):
        _arb.evaluate(lambda dps: _residual_balls(A, B, Q, R, np.zeros((1, 1)), X0, 20, dps), 20,
                      "the 20-digit DARE residual", "R + BᵀXB is singular")


def test_dare_reference_names_a_misshapen_start():
    with pytest.raises(wb.InputError, match="X0"):
        dare_reference(np.eye(2) * 0.5, np.ones((2, 1)), np.eye(2), np.eye(1), X0=np.eye(3))
