"""Integer-emulated fixed-point controllers (workbench.fixed_point)."""

import numpy as np
import pytest

import workbench as wb
from workbench import fixed_point as fx
from workbench import realization as rz


@pytest.fixture(scope="module")
def loop():
    # a well-conditioned design (force disturbance, heavier E_u) on the true plant
    plant = wb.two_mass_plant()
    d = wb.design_lqg(plant, E_u=1e-4, force_noise=1.0)
    n = 3000
    t = np.arange(n) * plant.ts
    r = wb.simulation.command_signal(wb.PAPER_COMMANDS, t)
    v = np.tile(wb.PAPER_BIAS, (n, 1))
    ideal = rz.simulate_implementation(plant, rz.implement(d, "as-designed", "float64"), r, v,
                                       exact_order=False)
    return plant, d, r, v, ideal


@pytest.mark.parametrize("a, s, expected", [
    (5, 1, 3), (-5, 1, -2), (4, 1, 2), (6, 2, 2), (-6, 2, -1), (7, 0, 7), (3, -2, 12)])
def test_rounding_shift_is_round_to_nearest_ties_up(a, s, expected):
    # 5/2 = 2.5 -> 3, -5/2 = -2.5 -> -2, 6/4 = 1.5 -> 2, -6/4 = -1.5 -> -1; s < 0 shifts left
    assert int(fx._rshift(np.array([a], dtype=np.int64), s)[0]) == expected


def test_simulation_peaks_are_the_largest_magnitudes_and_only_on_request(loop):
    plant, d, r, v, _ = loop
    impl = rz.implement(d, "delta", "float64")
    plain = rz.simulate_implementation(plant, impl, r, v, exact_order=False)
    assert set(plain) == {"y_pos", "u"}
    run = rz.simulate_implementation(plant, impl, r, v, exact_order=False, peaks=True)
    np.testing.assert_array_equal(run["u"], plain["u"])
    np.testing.assert_array_equal(run["u_peak"], np.abs(plain["u"]).max(axis=0))
    np.testing.assert_array_equal(run["in_peak"][2:], np.abs(r).max(axis=0))
    # the accelerometer inputs: the plant's accelerations plus the bias (5 and 3 m/s²)
    assert np.all(run["in_peak"][:2] >= np.array([5.0, 3.0]) - 1.0)
    assert run["x_peak"].shape == (impl.n_states,) and np.all(run["x_peak"] > 0)


def test_scaling_is_an_exact_power_of_two_similarity(loop):
    plant, d, r, v, _ = loop
    fpc = fx.fixed_point_controller(d, "delta", 28, plant, r, v)
    ideal = rz.implement(d, "delta", "float64")
    S = 2.0 ** -fpc.x_exp
    assert np.all(np.log2(S) == np.round(np.log2(S)))
    # the represented A in the controller's units: the integers, unscaled exactly
    fA = np.array(fpc.frac["A"])[:, None]  # one fraction per row
    scaled = fpc.qA * 2.0 ** -fA
    assert np.array_equal(scaled / S[:, None] * S[None, :], fpc.implementation.A)
    # and the scaled ideal rounded to half a unit of A's last fraction bit (unless saturated)
    assert np.all(np.abs(scaled - ideal.A * S[:, None] / S[None, :]) <= 0.5 * 2.0 ** -fA)
    assert np.abs(fpc.qA).max() <= 2 ** 27
    # the loop the analysis sees is the ideal one to within the rounding (measured 3e-9)
    assert abs(rz.loop_radius(plant, fpc.implementation) - rz.loop_radius(plant, ideal)) < 1e-6


def test_emulated_controller_approaches_float64_as_the_word_grows(loop):
    plant, d, r, v, ideal = loop
    dev = {}
    for w in (16, 22, 28):
        fpc = fx.fixed_point_controller(d, "delta", w, plant, r, v)
        run = fx.simulate_fixed_point(plant, fpc, r, v)
        dev[w] = np.abs(run["y_pos"] - ideal["y_pos"]).max()
        if w == 28:
            assert run["saturations"] == 0
    # measured 0.71, 5.9e-3, 5.7e-5 m: about 100x per 6 bits
    assert dev[28] < 3e-4 and dev[22] < 3e-2
    assert dev[16] > 10 * dev[22] > 100 * dev[28]


def test_integer_step_is_the_rounded_float_step(loop):
    # one step by hand from a nonzero state: the emulation's new state is round(Δ acc) added
    plant, d, r, v, _ = loop
    fpc = fx.fixed_point_controller(d, "delta", 24, plant, r, v)
    rng = np.random.default_rng(0)
    w = fpc.word
    X = rng.integers(-(1 << 20), 1 << 20, fpc.qA.shape[0]).astype(np.int64)
    IN = rng.integers(-(1 << 20), 1 << 20, fpc.qB.shape[1]).astype(np.int64)
    fA, fB = np.array(fpc.frac["A"]), np.array(fpc.frac["B"])
    k = int(round(-np.log2(fpc.implementation.delta)))
    exact = (fpc.qA @ X) * 2.0 ** -fA + (fpc.qB @ IN) * 2.0 ** -fB  # in units of 2^-(w-1)
    fmin = np.minimum(fA, fB)
    acc = fx._rshift(fpc.qA @ X, fA - fmin) + fx._rshift(fpc.qB @ IN, fB - fmin)
    inc = fx._rshift(acc, fmin + k)
    # two roundings (alignment, then the increment): within one unit of the exact increment
    assert np.all(np.abs(inc - exact * 2.0 ** -k) <= 1.0)
    assert w == 24


def test_wide_words_and_fixed_dtypes_are_refused_where_they_cannot_be_computed(loop):
    plant, d, r, v, _ = loop
    with pytest.raises(wb.InputError, match="cannot be emulated in int64"):
        fx.fixed_point_controller(d, "delta", 40, plant, r, v)
    with pytest.raises(wb.InputError, match="fixed_point_controller"):
        rz.simulate_implementation(plant, rz.implement(d, "delta", "fixed16"), r, v)
    with pytest.raises(wb.InputError, match="fixed_point_controller"):  # the same stepper
        rz.run_controller(rz.implement(d, "delta", "fixed16"), v, r)
    with pytest.raises(wb.InputError, match="headroom"):
        fx.fixed_point_controller(d, "delta", 16, plant, r, v, headroom=0.5)


@pytest.mark.parametrize("call, match", [
    (lambda p, d, r, v: fx.fixed_point_controller(d, "delta", True, p, r, v),
     "word should be an integer; got True"),
    (lambda p, d, r, v: fx.fixed_point_controller(d, "delta", 16, p, r[:, :1], v),
     r"r should have 2 channel\(s\)"),
    (lambda p, d, r, v: fx.fixed_point_controller(d, "delta", 16, p, r, v[:-1]),
     "r and v should have the same number of samples; got 3000 and 2999"),
    (lambda p, d, r, v: rz.simulate_implementation(None, rz.implement(d), r, v),
     "plant should be a Plant"),
    (lambda p, d, r, v: rz.run_controller(rz.implement(d), v, r[:10]),
     "y_acc and r should have the same number of samples"),
])
def test_loop_signals_are_checked(loop, call, match):
    plant, d, r, v, _ = loop
    with pytest.raises(wb.InputError, match=match):
        call(plant, d, r, v)


@pytest.mark.parametrize("form", ["delta-compensated", "observer", "observer-delta", "modal"])
def test_every_form_approaches_its_float64_twin_as_the_word_grows(loop, form):
    # measured max |Δy_pos| at 22 / 28 bits: delta-compensated 9.9e-3 / 1.6e-4, observer
    # 8.4e-4 / 5.0e-6, observer-delta 1.9e-5 / 3.9e-7, modal 9.3e-3 / 1.6e-4 m (x50-170 per
    # 6 bits); the bounds leave a factor 5-6 for round-off differences between platforms
    plant, d, r, v, _ = loop
    ideal = rz.simulate_implementation(plant, rz.implement(d, form, "float64"), r, v,
                                       exact_order=False)
    dev = {}
    for w in (22, 28):
        fpc = fx.fixed_point_controller(d, form, w, plant, r, v)
        run = fx.simulate_fixed_point(plant, fpc, r, v)
        assert run["saturations"] == 0
        dev[w] = np.abs(run["y_pos"] - ideal["y_pos"]).max()
    assert dev[28] < 1e-3 and dev[28] < dev[22] / 20


def test_error_feedback_carries_what_the_plain_delta_form_drops(loop):
    # the same integers and scalings; only the remainder carried to the next sum differs, so
    # the two runs part (by 1e-2 m at 16 bits) while each stays near the float64 loop
    plant, d, r, v, _ = loop
    runs = {form: fx.simulate_fixed_point(plant, fx.fixed_point_controller(d, form, 16, plant,
                                                                           r, v), r, v)
            for form in ("delta", "delta-compensated")}
    plain, comp = runs["delta"]["y_pos"], runs["delta-compensated"]["y_pos"]
    assert 1e-4 < np.abs(plain - comp).max() < 0.1


def test_fixed_point_controller_repr_names_form_word_order_and_fractions(loop):
    plant, d, r, v, _ = loop
    fpc = fx.fixed_point_controller(d, "observer", 16, plant, r, v)
    assert repr(fpc) == (f"FixedPointController(form='observer', word=16, n=14, "
                         f"frac={fpc.frac})")
    assert fpc.implementation.feedback and len(fpc.frac["C"]) == 2


def test_the_widest_word_the_refusal_names_is_emulated():
    """A 4-mass chain: 36 terms per state.  40 bits are refused with "at most 29 bits", and 29
    bits work: 36 · 2^(2·29 − 2) = 2^61.2 < 2^62 (no left shift is needed, every fraction is
    non-negative; a shift of one more bit would not fit)."""
    import re

    plant = wb.chain_plant([1.0, 1.5, 1.0, 2.0], [2.0, 1.5, 1.0, 1.0], [0.2, 0.1, 0.1, 0.2],
                           ts=1e-3)
    d = wb.design_lqg(plant, E_u=1e-4, force_noise=1.0)
    n = 2000
    r = np.zeros((n, 4))
    r[:, 0] = 0.01 * np.sin(np.arange(n) * 1e-3)
    v = np.ones((n, 4))
    with pytest.raises(wb.InputError, match=r"^a 40-bit word cannot be emulated in int64 for 36 "
                                            r"terms per state \(products of two words summed\); "
                                            r"at most (\d+) bits\.$") as err:
        fx.fixed_point_controller(d, "delta", 40, plant, r, v)
    widest = int(re.search(r"at most (\d+) bits", str(err.value)).group(1))
    assert widest == 29
    fpc = fx.fixed_point_controller(d, "delta", widest, plant, r, v)
    assert fpc.word == 29 and min(min(fpc.frac["A"]), min(fpc.frac["B"])) >= 0
    with pytest.raises(wb.InputError, match="a 30-bit word cannot be emulated"):
        fx.fixed_point_controller(d, "delta", widest + 1, plant, r, v)
