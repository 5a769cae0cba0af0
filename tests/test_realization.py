"""Realizations, number formats and generated C (workbench.realization, workbench.codegen)."""

import ctypes
import shutil
import subprocess
from types import SimpleNamespace

import numpy as np
import pytest

import workbench as wb
from workbench import codegen
from workbench import realization as rz
from workbench.errors import InputError

CC = shutil.which("cc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on this machine: the "
                              "generated code cannot be compiled here")


@pytest.fixture(scope="module")
def paper():
    plant = wb.two_mass_plant()
    return plant, wb.design_lqg(plant)


def test_float32_breaks_the_shift_form_and_not_the_delta_form(paper):
    plant, d = paper
    exact = rz.loop_radius(plant, rz.implement(d, "as-designed", "float64"))
    assert exact == pytest.approx(wb.close_loop(plant, d).spectral_radius, abs=1e-12)
    shift32 = rz.loop_radius(plant, rz.implement(d, "as-designed", "float32"))
    delta32 = rz.loop_radius(plant, rz.implement(d, "delta", "float32"))
    assert shift32 > 1.0  # measured 1 + 9.6e-9: float32 rounds the slow poles onto z = 1
    assert delta32 < 1.0 and delta32 == pytest.approx(exact, abs=1e-9)


@pytest.mark.parametrize("form", ["observer", "observer-delta"])
def test_observer_forms_are_the_same_controller(paper, form):
    plant, d = paper
    impl = rz.implement(d, form, "float64")
    assert impl.feedback and impl.n_y == 2 and impl.n_r == 2
    assert impl.B.shape == (impl.n_states, 2 + 2 + 2)  # [y; r; u fed back]
    # the estimator-regulator structure before the change of basis: A + B_u C is the collapsed
    # controller (with G_bp) of implementation_system, exactly up to round-off
    A, B, C = rz._observer_form(d)
    sys = rz.implementation_system(d)
    np.testing.assert_allclose(A + B[:, 4:] @ C, sys.A, rtol=0, atol=1e-12 * np.abs(sys.A).max())
    np.testing.assert_allclose(B[:, :4], sys.B, rtol=0, atol=0)
    # after the balancing basis: same transfer function (Markov parameters, measured 2.7e-11
    # of the largest: the basis has condition number 2.9e3 and the poles sit at 1 − 2.5e-9)
    Ak, Bk, Ck = impl.shift_matrices()
    M_impl = [Ck @ np.linalg.matrix_power(Ak, k) @ Bk for k in range(40)]
    M_sys = [sys.C @ np.linalg.matrix_power(sys.A, k) @ sys.B for k in range(40)]
    scale = max(np.abs(M).max() for M in M_sys)
    assert max(np.abs(a - b).max() for a, b in zip(M_impl, M_sys, strict=True)) < 1e-9 * scale
    assert rz.loop_radius(plant, impl) == pytest.approx(
        rz.loop_radius(plant, rz.implement(d, "as-designed", "float64")), abs=1e-12)


def test_observer_delta_form_tracks_in_float32_where_the_collapsed_forms_drift():
    # the paper's design on the identified model (the study's): 5 s of its commands, float32
    # against the float64 ideal. Measured: observer-delta 1.1e-6 m and 0.24 N at most;
    # delta (collapsed A_c, modal basis) 1.9e-2 m and 4.2 N. (Bounds 10x and 4x above: the
    # float32 rounding of the basis change differs with the BLAS.)
    plant = wb.two_mass_plant()
    data = wb.simulate_experiment(plant, duration=20.0, seed=1)
    model = wb.identify_inertance(data.u, data.y_acc, plant.ts, 4)
    d = wb.design_lqg(model, wb.compliance_from_inertance(model))
    n = 5000
    t = np.arange(n) * plant.ts
    r = wb.simulation.command_signal(wb.PAPER_COMMANDS, t)
    v = np.tile(wb.PAPER_BIAS, (n, 1))
    ideal = rz.simulate_implementation(plant, rz.implement(d, "as-designed", "float64"), r, v,
                                       exact_order=False)
    dev = {}
    for form in ("observer-delta", "delta"):
        run = rz.simulate_implementation(plant, rz.implement(d, form, "float32"), r, v,
                                         exact_order=False)
        dev[form] = (np.abs(run["y_pos"] - ideal["y_pos"]).max(),
                     np.abs(run["u"] - ideal["u"]).max())
    assert dev["observer-delta"][0] < 1e-5 and dev["observer-delta"][1] < 1.0
    assert dev["delta"][0] > 1000 * dev["observer-delta"][0]  # measured 1.7e4
    # (the shift observer form in float32 sits within 3e-8 of the unit circle, on one side or
    # the other depending on the BLAS's rounding: not asserted)
    radius = rz.loop_radius(plant, rz.implement(d, "observer-delta", "float32"))
    assert radius == pytest.approx(rz.loop_radius(plant, rz.implement(d, "delta", "float64")),
                                   abs=1e-10)  # measured 3e-12


def test_observer_forms_of_a_design_whose_controller_is_unstable():
    # a force-noise LQG on a three-mass chain: the controller A + B_u K has spectral radius
    # 7.4 (measured), but the observer's own dynamics (G_bp and A - L C) are stable, and the
    # observer forms are built on those; the loop keeps the design's radius (measured to
    # 1e-15 in float64; observer-delta in float32 2e-16 from it)
    plant = wb.chain_plant([1, 2, 0.5], [2, 3, 4], [0.1, 0.2, 0.3], [[1], [0], [0]], ts=0.01)
    d = wb.design_lqg(plant, force_noise=1.0)
    assert max(abs(np.linalg.eigvals(rz.implementation_system(d).A))) > 2
    exact = wb.close_loop(plant, d).spectral_radius
    for form, dtype, tol in (("observer", "float64", 1e-12), ("observer-delta", "float64", 1e-12),
                             ("observer-delta", "float32", 1e-10)):
        impl = rz.implement(d, form, dtype)
        assert rz.loop_radius(plant, impl) == pytest.approx(exact, abs=tol), (form, dtype)
    with pytest.raises(wb.AssumptionError, match="needs a stable controller"):
        rz.implement(d, "balanced")


def test_observer_forms_need_an_lqg_design():
    plant = wb.two_mass_plant()
    d = wb.design_lqg(plant)
    with pytest.raises(wb.InputError,
                       match="the observer forms need an LQG design .*; got SimpleNamespace"):
        rz._observer_form(SimpleNamespace(problem=d.problem, K=d.K, L=d.L, G_bp=d.G_bp))


def test_implementation_keeps_the_controller_and_gbp(paper):
    plant, d = paper
    full = rz.implementation_system(d)
    for form in ("as-designed", "modal", "delta"):
        Ak, Bk, Ck = rz.implement(d, form, "float64").shift_matrices()
        # same transfer function from [y_acc; r] to u at a few frequencies
        for w in (0.5, 5.0, 50.0):  # rad/s, away from the poles within 1e-9 of z = 1
            z = np.exp(1j * w * plant.ts)
            g0 = full.C @ np.linalg.solve(z * np.eye(full.nstates) - full.A, full.B)
            g1 = Ck @ np.linalg.solve(z * np.eye(Ak.shape[0]) - Ak, Bk)
            assert np.allclose(g1, g0, rtol=1e-6, atol=1e-9 * np.abs(g0).max())


def test_fixed_point_quantization_rounds_and_saturates():
    M = np.array([[0.3, -1.7], [2.49, 1e-6]])
    q, frac = rz.quantize(M, "fixed8")
    assert frac == 8 - 1 - 2  # max |M| = 2.49 < 2^2
    assert np.all(np.abs(q - M) <= 2.0 ** -frac / 2 + 1e-15)
    assert q[1, 1] == 0.0  # below the resolution
    assert rz.quantize(np.array([[1.0 - 1e-9]]), "float32")[0][0, 0] == 1.0
    with pytest.raises(InputError, match="fixedW"):
        rz.quantize(M, "fixed2")
    with pytest.raises(InputError, match="form should be one of"):
        rz.implement(None, "companion", "float32")


def test_stability_margin_is_checked_and_favours_the_delta_form(paper):
    plant, d = paper
    m_shift = rz.stability_margin(plant, rz.implement(d, "as-designed", "float64"))
    m_delta = rz.stability_margin(plant, rz.implement(d, "delta", "float64"))
    assert m_shift["checked_stable"] and m_delta["checked_stable"]
    assert m_delta["margin"] > 100 * m_shift["margin"]  # measured 8e-7 against 2.5e-9
    assert m_delta["radius_at_10x"] > m_delta["radius_at_margin"]


def test_a_loop_unstable_as_stored_tolerates_no_perturbation(paper):
    # float32 rounds the shift form's slow poles onto z = 1 (radius 1 + 9.6e-9, above)
    plant, d = paper
    m = rz.stability_margin(plant, rz.implement(d, "as-designed", "float32"))
    assert m["margin"] == 0.0 and m["bits"] == float("inf")
    assert not m["checked_stable"]
    assert np.isnan(m["radius_at_margin"]) and np.isnan(m["radius_at_10x"])


def _compile(source, tmp_path):
    so = tmp_path / "libctrl.so"
    subprocess.run([CC, "-O2", "-std=c99", "-Wall", "-Werror", "-shared", "-fPIC", "-o",
                    str(so), str(source)], check=True, capture_output=True)
    return ctypes.CDLL(str(so))


def _c_step(lib, ctype, p, m, name="wb_controller"):
    Y, R, U = (ctype * p)(), (ctype * p)(), (ctype * m)()
    getattr(lib, f"{name}_init")()
    step_fn = getattr(lib, f"{name}_step")

    def step(y, r):
        for i in range(p):
            Y[i], R[i] = float(y[i]), float(r[i])
        step_fn(Y, R, U)
        return [U[i] for i in range(m)]

    return step


@pytest.mark.parametrize("dtype, suffix", [("float32", "f"), ("float64", "")])
def test_float_source_keeps_every_literal_in_float(paper, tmp_path, dtype, suffix):
    """In C a literal without the f suffix is a double: in a float controller it would promote
    the update x + Δ·acc to double arithmetic (software emulation on a processor with a
    single-precision FPU only).  Every coefficient and the step Δ carry the suffix in float
    sources, and none does in double ones."""
    import re

    _, d = paper
    source = codegen.export_c(d, tmp_path, form="delta-compensated", dtype=dtype,
                              provenance="test")["source"].read_text()
    literals = re.findall(r"-?0x[0-9a-f]+(?:\.[0-9a-f]*)?p[-+]\d+f?", source)
    assert len(literals) > 100  # A, B, C and Δ
    assert all(lit.endswith("f") == (suffix == "f") for lit in literals)
    assert re.search(r"= 0x1\.0+p-10" + suffix + r" \* acc - c\[i\]", source)  # Δ = 2⁻¹⁰


@needs_cc
@pytest.mark.parametrize("form, dtype, ctype", [
    ("delta", "float64", ctypes.c_double), ("delta", "float32", ctypes.c_float),
    ("as-designed", "float32", ctypes.c_float),
    ("delta-compensated", "float32", ctypes.c_float),
    ("observer-delta", "float32", ctypes.c_float), ("observer", "float64", ctypes.c_double)])
def test_generated_c_equals_the_python_implementation(paper, tmp_path, form, dtype, ctype):
    plant, d = paper
    res = codegen.export_c(d, tmp_path, form=form, dtype=dtype, provenance="test")
    assert "malloc" not in res["source"].read_text()
    lib = _compile(res["source"], tmp_path)
    n = 3000
    t = np.arange(n) * plant.ts
    r = np.column_stack([0.5 * np.sin(2 * np.pi * 0.25 * t), np.sin(2 * np.pi * 0.125 * t)])
    v = np.tile([5.0, 3.0], (n, 1))
    impl = res["implementation"]
    c = rz.simulate_implementation(plant, impl, r, v, step=_c_step(lib, ctype, 2, 2))
    py = rz.simulate_implementation(plant, impl, r, v)
    # same operations in the same order: bit-for-bit equal (the bound asked is 1e-12 / ulps)
    assert np.array_equal(c["u"], py["u"])


@needs_cc
def test_export_c_round_trip_from_the_command_line(tmp_path, capsys):
    # identify → design → export-c → compile → the forces of the Python controller, on a plant
    # that is not the paper's (one mass, one accelerometer).
    from workbench import cli, files

    (tmp_path / "one.toml").write_text("[plant]\nM = [[2.0]]\nC = [[0.2]]\nK = [[3.0]]\n"
                                       "F = [[1.0]]\nts = 0.001\n")
    spec = str(tmp_path / "one.toml")
    for argv in (["record", spec, "--duration", "20", "--out", str(tmp_path / "r.csv")],
                 ["identify", str(tmp_path / "r.csv"), "--order", "2", "--out",
                  str(tmp_path / "m.npz")],
                 ["design", str(tmp_path / "m.npz"), "--out", str(tmp_path / "d.npz")],
                 ["export-c", str(tmp_path / "d.npz"), "--dtype", "float64", "--plant", spec,
                  "--out", str(tmp_path / "c")]):
        assert cli.main(argv) == 0, capsys.readouterr()
    out = capsys.readouterr().out
    assert "spectral radius" in out and "UNSTABLE" not in out
    header = (tmp_path / "c" / "wb_controller.h").read_text()
    assert "content_sha256" in header and "#define WB_CONTROLLER_N_Y 1" in header
    lib = _compile(tmp_path / "c" / "wb_controller.c", tmp_path)
    design, *_ = files.load_design(tmp_path / "d.npz")
    plant = cli.read_plant(spec)
    impl = rz.implement(design, "delta", "float64")
    n = 2000
    r = 0.1 * np.sin(np.arange(n) * 1e-3)[:, None]
    v = np.full((n, 1), 2.0)
    c = rz.simulate_implementation(plant, impl, r, v, step=_c_step(lib, ctypes.c_double, 1, 1))
    py = rz.simulate_implementation(plant, impl, r, v)
    assert np.array_equal(c["u"], py["u"])
    # and the float64 implementation is the design's own loop
    run = wb.simulate_tracking(plant, design, duration=2.0, commands=[wb.Sinusoid(0.0, 0.1)],
                               bias=[0.0], steady_window_s=1.0)
    quiet = rz.simulate_implementation(plant, impl, np.zeros((2000, 1)), np.zeros((2000, 1)))
    assert np.allclose(quiet["u"], run.u, atol=1e-9)


def test_c_export_refuses_fixed_point_and_bad_names(paper, tmp_path):
    _, d = paper
    with pytest.raises(InputError, match="fixed point is analysed"):
        codegen.export_c(d, tmp_path, dtype="fixed16")
    with pytest.raises(InputError, match="C identifier"):
        codegen.export_c(d, tmp_path, name="1 bad")


@pytest.mark.parametrize("value, word, stored, frac", [
    (1 - 2**-20, 8, 127 / 128, 7),      # rounds up to 2^(W-1): saturates at the largest word
    (-(1 - 2**-20), 8, -1.0, 7),        # rounds to -2^(W-1): the most negative word, kept
    (-1.0, 8, -1.0, 6),                 # |M| = 1 is not < 2^0: one integer bit (rule above)
    (0.3, 16, round(0.3 * 2**15) / 2**15, 15),
    (5.0, 8, 5.0, 4),                   # |M| < 2^3: three integer bits, four fraction bits
    (0.0, 8, 0.0, 7),                   # a zero matrix: no integer bit, all fraction bits
])
def test_fixed_point_quantization_known_answers(value, word, stored, frac):
    q, f = rz.quantize(np.array([[value, 0.0]]), f"fixed{word}")
    assert f == frac and q[0, 0] == stored and q[0, 1] == 0.0
    assert -(2 ** (word - 1)) <= q[0, 0] * 2**f <= 2 ** (word - 1) - 1


def test_balanced_basis_equalizes_and_diagonalizes_the_gramians():
    from workbench.errors import AssumptionError
    from workbench.lyapunov import solve_stein

    rng = np.random.default_rng(3)
    A = rng.standard_normal((4, 4))
    A *= 0.9 / max(abs(np.linalg.eigvals(A)))
    B, C = rng.standard_normal((4, 2)), rng.standard_normal((1, 4))
    T = rz._balanced_basis(A, B, C)
    Ti = np.linalg.inv(T)
    Ab, Bb, Cb = Ti @ A @ T, Ti @ B, C @ T
    Wc, Wo = solve_stein(Ab, Bb @ Bb.T), solve_stein(Ab.T, Cb.T @ Cb)
    hsv = np.sqrt(np.linalg.eigvals(solve_stein(A, B @ B.T) @ solve_stein(A.T, C.T @ C)).real)
    np.testing.assert_allclose(Wc, Wo, atol=1e-10 * np.abs(Wc).max())
    np.testing.assert_allclose(np.diag(Wc), np.sort(hsv)[::-1], rtol=1e-9)
    np.testing.assert_allclose(Wc - np.diag(np.diag(Wc)), 0, atol=1e-10 * np.abs(Wc).max())
    with pytest.raises(AssumptionError, match="needs a stable controller") as err:
        rz._balanced_basis(1.1 * A / 0.9, B, C)
    assert err.value.assumption == "stable controller"
    with pytest.raises(AssumptionError, match=r"^the controller's Gramians are not positive "
                                              r"definite \(a mode is uncontrollable or "
                                              r"unobservable\); the balanced form needs a "
                                              r"minimal controller\.$") as err:
        rz._balanced_basis(np.diag([0.5, 0.2]), np.array([[1.0], [0.0]]), np.ones((1, 2)))
    assert err.value.assumption == "minimal controller"


@pytest.mark.parametrize("y_shape,r_shape,match", [
    ((5, 2), (5, 3), r"^r should have 2 channel\(s\)"),
    ((5, 3), (5, 2), r"^y_acc should have 2 channel\(s\)"),
    ((5, 2), (4, 2), "y_acc and r should have the same number of samples; got 5 and 4"),
])
def test_run_controller_names_the_signal_that_is_wrong(paper, y_shape, r_shape, match):
    _, d = paper
    impl = rz.implement(d, "delta", "float64")
    with pytest.raises(InputError, match=match):
        rz.run_controller(impl, np.zeros(y_shape), np.zeros(r_shape))


def test_an_implementation_for_another_plant_is_refused_with_both_sizes(paper):
    # the paper's 2 × 2 controller around a one-mass plant: the message gives the plant's
    # forces and accelerometers and what the controller drives and reads
    _, d = paper
    impl = rz.implement(d, "delta", "float64")
    one = wb.chain_plant([2.0], [3.0], [0.2], ts=1e-3)
    with pytest.raises(InputError, match=r"^the plant has 1 force\(s\) and 1 accelerometer\(s\); "
                                         r"the controller drives 2 and reads 2\.$"):
        rz.simulate_implementation(one, impl, np.zeros((5, 2)), np.zeros((5, 2)))


@pytest.mark.parametrize("r_shape, v_shape, message", [
    ((5, 2), (5, 3), "v should have 2 channel(s) (columns); got shape (5, 3). Signals are "
                     "(N, channels), samples along the first axis."),
    ((5, 1), (5, 2), "r should have 2 channel(s) (columns); got shape (5, 1). Signals are "
                     "(N, channels), samples along the first axis."),
    ((5, 2), (4, 2), "r and v should have the same number of samples; got 5 and 4."),
])
def test_the_loop_s_signals_are_checked_against_the_controller(paper, r_shape, v_shape,
                                                               message):
    plant, d = paper
    impl = rz.implement(d, "delta", "float64")
    with pytest.raises(InputError) as err:
        rz.simulate_implementation(plant, impl, np.zeros(r_shape), np.zeros(v_shape))
    assert str(err.value) == message


def test_a_step_in_the_loop_gets_its_inputs_in_the_controller_s_type(paper):
    # An external step (the generated C code through ctypes) is handed y_acc + v and r already
    # rounded to the controller's type, as its ADC and command interface would deliver them.
    plant, d = paper
    impl = rz.implement(d, "delta", "float32")
    inner = rz._Stepper(impl)
    seen = []

    def step(y_acc, r):
        seen.append((y_acc.dtype, r.dtype))
        inner.update(np.concatenate([y_acc, r]))
        return inner.output()

    n = 50
    r = np.tile([0.01, -0.02], (n, 1))
    v = np.tile([5.0, 3.0], (n, 1))
    ext = rz.simulate_implementation(plant, impl, r, v, step=step)
    assert seen == [(np.float32, np.float32)] * n
    own = rz.simulate_implementation(plant, impl, r, v)  # the same arithmetic, inside
    np.testing.assert_array_equal(ext["u"], own["u"])


def test_run_controller_is_the_controller_s_state_space_response(paper):
    # out[k] = C x(k + 1) with x(k + 1) = A x(k) + B [y_acc(k); r(k)] (the step of the
    # generated C code), against the controller with G_bp as a state-space system, simulated
    # by scipy; the delta form in float64 has other coordinates, the same input-output map
    import scipy.signal

    _, d = paper
    rng = np.random.default_rng(4)
    y, r = rng.standard_normal((400, 2)), rng.standard_normal((400, 2))
    out = rz.run_controller(rz.implement(d, "delta", "float64"), y, r)
    k = rz.implementation_system(d)
    A, B, C = (np.asarray(M, dtype=float) for M in (k.A, k.B, k.C))
    _, ref, _ = scipy.signal.dlsim((A, B, C, np.zeros((C.shape[0], B.shape[1])), 1.0),
                                   np.vstack([np.hstack([y, r]), np.zeros((1, 4))]))
    assert out.shape == (400, 2)
    # measured 2.5e-14 of the largest force (round-off of two bases)
    np.testing.assert_allclose(out, ref[1:], rtol=0, atol=1e-12 * np.abs(ref).max())
