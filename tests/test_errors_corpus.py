"""Bad input gets the workbench's own exception with a message that says what was wrong.

Each case calls the public API with one thing wrong and asserts the specific exception class and
a fragment of its message; none may surface as a bare numpy, scipy, python-control or CasADi
error.
"""

import functools
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from golden_messages import check_message

import workbench as wb
from workbench import compliance, realization

PLANT = wb.two_mass_plant()
GOOD = wb.simulate_experiment(PLANT, duration=2.0, seed=0)
U, Y = GOOD.u, GOOD.y_acc


def _nan(a):
    a = np.array(a, dtype=float)
    a[3, 0] = np.nan
    return a


def _inf(a):
    a = np.array(a, dtype=float)
    a[5, 1] = np.inf
    return a


@pytest.fixture(scope="module")
def small_model():
    d = wb.simulate_experiment(PLANT, duration=4.0, seed=1)
    return wb.identify_inertance(d.u, d.y_acc, PLANT.ts, 4, block_rows=10)


_rng = np.random.default_rng(4)
_NOISE_U, _NOISE_Y = _rng.standard_normal((5000, 1)), _rng.standard_normal((5000, 3))


def _response(plant, u):
    """The plant's biased accelerations for forces u (exact ZOH simulation, 1 % noise)."""
    x = np.zeros(plant.A.shape[0])
    y = np.empty((u.shape[0], plant.C_acc.shape[0]))
    for k, uk in enumerate(u):
        y[k] = plant.C_acc @ x + plant.D_acc @ uk
        x = plant.A @ x + plant.B @ uk
    return y + np.array([5.0, 3.0]) + 0.01 * _rng.standard_normal(y.shape)


_DUP_U = np.repeat(_rng.standard_normal((4000, 1)), 2, axis=1)  # two identical force channels
_DUP_Y = _response(PLANT, _DUP_U)


def _ss(A, B, C):
    import control

    return control.ss(A, B, C, 0, 1.0)


@functools.cache
def _one():
    """One mass on a spring (p = m = 1): not the paper's plant."""
    return wb.chain_plant([2.0], [3.0], [0.2], ts=1e-3)


@functools.cache
def _one_design():
    return wb.design_lqg(_one(), E_u=1e-2, force_noise=1.0)


@functools.cache
def _one_model():
    """The inertance identified from a short record of the paper's plant."""
    return wb.identify_inertance(U, Y, PLANT.ts, 4, block_rows=10)


def _ident(**kw):
    def call():  # a fresh dict on every call: a case may run more than once in one process
        args = dict(u=U, y_acc=Y, ts=PLANT.ts, order=4, block_rows=10)
        args.update(kw)
        return wb.identify_inertance(args.pop("u"), args.pop("y_acc"), args.pop("ts"),
                                     args.pop("order"), **args)
    return call


CASES = [
    # --- plant -----------------------------------------------------------------------------
    ("mass zero", lambda: wb.two_mass_plant(m1=0.0), wb.InputError, "m1 should be finite"),
    ("mass negative", lambda: wb.two_mass_plant(m2=-1.0), wb.InputError, "m2"),
    ("spring NaN", lambda: wb.two_mass_plant(k1=float("nan")), wb.InputError, "k1"),
    ("ts zero", lambda: wb.two_mass_plant(ts=0.0), wb.InputError, "ts should be finite"),
    ("ts negative", lambda: wb.two_mass_plant(ts=-1e-3), wb.InputError, "ts"),
    ("ts string", lambda: wb.two_mass_plant(ts="1ms"), wb.InputError, "real number"),
    ("damping negative", lambda: wb.two_mass_plant(c1=-0.1), wb.InputError, "c1"),
    ("mechanical M not square",
     lambda: wb.mechanical_plant(np.ones((2, 3)), np.eye(2), np.eye(2), np.eye(2), 1e-3),
     wb.InputError, "square"),
    ("mechanical F wrong rows",
     lambda: wb.mechanical_plant(np.eye(2), np.eye(2), np.eye(2), np.eye(3), 1e-3),
     wb.InputError, "F"),
    ("mechanical plant without degrees of freedom",
     lambda: wb.mechanical_plant(*[np.zeros((0, 0))] * 3, np.zeros((0, 1)), 1e-3),
     wb.InputError, "at least one degree of freedom"),
    ("mechanical plant without forces",
     lambda: wb.mechanical_plant(np.eye(2), 0.1 * np.eye(2), np.eye(2), np.zeros((2, 0)), 1e-3),
     wb.InputError, "F of shape (2, 0)"),
    # --- experiment ------------------------------------------------------------------------
    ("duration zero", lambda: wb.simulate_experiment(PLANT, duration=0.0), wb.InputError,
     "duration"),
    ("duration too short for hold", lambda: wb.simulate_experiment(PLANT, duration=0.01,
                                                                   hold=100),
     wb.InputError, "samples"),
    ("noise negative", lambda: wb.simulate_experiment(PLANT, duration=1.0, noise_std=-0.1),
     wb.InputError, "noise_std"),
    ("force std zero", lambda: wb.simulate_experiment(PLANT, duration=1.0, force_std=0.0),
     wb.InputError, "force_std"),
    ("hold zero", lambda: wb.simulate_experiment(PLANT, duration=1.0, hold=0),
     wb.InputError, "hold"),
    ("unstable mechanical plant",
     lambda: wb.mechanical_plant(np.eye(2), np.zeros((2, 2)), np.diag([-1.0, 1.0]), np.eye(2),
                                 1e-3), wb.AssumptionError, "asymptotically stable"),
    ("experiment on an unstable plant",
     lambda: wb.simulate_experiment(__import__("dataclasses").replace(PLANT, A=1.001 * PLANT.A),
                                    duration=1.0), wb.AssumptionError, "not stable"),
    # --- identification --------------------------------------------------------------------
    ("u NaN", _ident(u=_nan(U)), wb.InputError, "NaN or Inf"),
    ("y Inf", _ident(y_acc=_inf(Y)), wb.InputError, "NaN or Inf"),
    ("length mismatch", _ident(y_acc=Y[:-5]), wb.InputError, "same number of samples"),
    ("u 3-D", _ident(u=U[:, :, None]), wb.InputError, "(N, channels)"),
    ("y without channels", _ident(y_acc=Y[:, :0]), wb.InputError, "y_acc has no channels"),
    ("u without channels", _ident(u=U[:, :0]), wb.InputError, "u has no channels"),
    ("u strings", _ident(u=[["a", "b"]] * 10), wb.InputError, "numeric"),
    ("ts zero in identify", _ident(ts=0.0), wb.InputError, "ts"),
    ("order zero", _ident(order=0), wb.InputError, "order"),
    ("order float", _ident(order=4.5), wb.InputError, "order"),
    ("order the data cannot support", _ident(order=30, block_rows=10), wb.InputError,
     "block_rows"),
    ("too few samples", _ident(u=U[:50], y_acc=Y[:50]), wb.InputError, "too few"),
    ("constant input", _ident(u=np.ones_like(U)), wb.InputError, "constant channel"),
    # two identical force channels: B's and D's columns for them are not separable
    ("two identical input channels", _ident(u=_DUP_U, y_acc=_DUP_Y),
     wb.NumericalError, "rank-deficient (rank 12 of 18)"),
    # std of 0.1 repeated is 2.8e-17, not 0: the check compares the samples themselves
    ("constant input of 0.1", _ident(u=np.column_stack([U[:, 0], np.full(len(U), 0.1)])),
     wb.InputError, "u[:, 1] = 0.1 throughout"),
    ("block rows one", _ident(block_rows=1), wb.InputError, "block_rows"),
    ("order above the data rank", _ident(order=18, block_rows=10), wb.NumericalError,
     "support fewer"),
    # white noise in, unrelated white noise out: no system in the record; at order 6 the
    # subspace step returns ρ(A) = 1.016, whose free response over 5000 samples overflowed the
    # output least squares into numpy's LinAlgError on other seeds
    ("record with no system in it", _ident(u=_NOISE_U, y_acc=_NOISE_Y, order=6, block_rows=7),
     wb.AssumptionError, "free response grows by"),
    # --- compliance ------------------------------------------------------------------------
    ("compliance of a system without outputs",
     lambda: wb.compliance_from_inertance(__import__("control").ss(
         np.diag([0.5, 0.6]), np.eye(2), np.zeros((0, 2)), np.zeros((0, 2)), 1e-3)),
     wb.InputError, "0 acceleration output(s)"),
    ("compliance of a system without inputs",
     lambda: wb.compliance_from_inertance(__import__("control").ss(
         np.diag([0.5, 0.6]), np.zeros((2, 0)), np.eye(2), np.zeros((2, 0)), 1e-3)),
     wb.InputError, "0 force input(s)"),
    ("unknown compliance method",
     lambda: wb.compliance_from_inertance(PLANT, method="magic"), wb.InputError,
     "method should be one of"),
    ("horizon too short", lambda: wb.compliance_from_inertance(PLANT, horizon=1),
     wb.InputError, "horizon"),
    ("casadi bad weights",
     lambda: wb.compliance_from_inertance(PLANT, method="casadi", weights=[1.0]),
     wb.InputError, "weights"),
    # --- filters and design ----------------------------------------------------------------
    ("G_bp(1) not zero", lambda: wb.design_lqg(PLANT, G_bp=wb.identity_filter(2, PLANT.ts)),
     wb.AssumptionError, "G_bp(1) should be 0"),
    ("E_u zero", lambda: wb.design_lqg(PLANT, E_u=0.0), wb.InputError, "E_u"),
    ("eps negative", lambda: wb.design_lqg(PLANT, eps=-1.0), wb.InputError, "eps"),
    ("unknown variant", lambda: wb.design_lqg(PLANT, variant="typo"), wb.InputError,
     "variant"),
    ("continuous-time G_bp",
     lambda: wb.design_lqg(PLANT, G_bp=__import__("control").ss([[-1.0]], [[1.0]], [[1.0]],
                                                                  [[0.0]])),
     wb.InputError, "discrete"),
    ("non-stabilizable design",
     lambda: wb.design_lqg(wb.InertanceModel(
         A=np.diag([1.001, 0.9, 0.8, 0.7]), B=np.vstack([np.zeros((1, 2)), np.eye(2),
                                                         np.zeros((1, 2))]),
         C_acc=np.ones((2, 4)), D_acc=np.zeros((2, 2)), v=np.zeros(2), x0=np.zeros(4),
         ts=1e-3, singular_values=np.zeros(0)), np.ones((2, 4))), wb.AssumptionError,
     "stabilizable"),
    # a "model" whose force also reaches position directly (C_pos B_ct ≠ 0): no mass system
    ("continuous compliance of a model that is no mass system",
     lambda: wb.compliance_from_inertance(wb.InertanceModel(
         A=np.array([[0.9, 0.1], [-0.1, 0.8]]), B=np.array([[1.0], [0.5]]),
         C_acc=np.array([[1.0, 2.0]]), D_acc=np.array([[0.3]]), v=np.zeros(1), x0=np.zeros(2),
         ts=0.01, singular_values=np.zeros(0)), method="continuous"), wb.AssumptionError,
     "C_pos B_ct = 0 fails"),
    # --- Riccati and certificates ----------------------------------------------------------
    ("DARE not stabilizable",
     lambda: wb.solve_dare(np.diag([1.5, 0.5]), np.array([[0.0], [1.0]]), np.eye(2),
                           np.eye(1)), wb.NumericalError, "not stabilizable"),
    ("DARE Q asymmetric",
     lambda: wb.solve_dare(np.eye(2) * 0.5, np.ones((2, 1)), np.array([[1.0, 2.0], [0.0, 1.0]]),
                           np.eye(1)), wb.InputError, "symmetric"),
    ("DARE R indefinite",
     lambda: wb.solve_dare(np.eye(2) * 0.5, np.ones((2, 1)), np.eye(2), -np.eye(1)),
     wb.InputError, "positive semidefinite"),
    ("DARE B wrong rows",
     lambda: wb.solve_dare(np.eye(2) * 0.5, np.ones((3, 1)), np.eye(2), np.eye(1)),
     wb.InputError, "Incompatible dimensions of B"),
    ("DARE absurd magnitude",
     lambda: wb.solve_dare(np.eye(2) * 0.5, np.ones((2, 1)), np.diag([1e400, 1.0]), np.eye(1)),
     wb.InputError, "NaN or Inf"),
    ("certificate unknown tolerance",
     lambda: wb.certify_dare(np.eye(2) * 0.5, np.ones((2, 1)), np.eye(2), np.eye(1), sdp=False,
                             tolerances={"gapp": 1.0}), wb.InputError, "unknown tolerance"),
    ("H2 of unstable system",
     lambda: wb.certify_h2(__import__("control").ss([[1.2]], [[1.0]], [[1.0]], [[0.0]], 0.1)),
     wb.InputError, "stable system"),
    # --- simulation and frequency ----------------------------------------------------------
    ("frequency above Nyquist",
     lambda: wb.frequency_response(PLANT.inertance, [600.0]), wb.InputError, "Nyquist"),
    ("frequency of continuous system",
     lambda: wb.frequency_response(__import__("control").ss([[-1.0]], [[1.0]], [[1.0]],
                                                            [[0.0]]), [1.0]),
     wb.InputError, "discrete-time"),
    ("double integration NaN",
     lambda: wb.double_integration_estimate(_nan(Y), PLANT.ts), wb.InputError, "NaN"),
    # --- values numpy would silently change (hostile-input issue) -------------------------
    ("complex force", _ident(u=U * (1 + 1j)), wb.InputError, "complex values"),
    ("boolean force", _ident(u=U > 0), wb.InputError, "booleans"),
    ("object force", _ident(u=np.array([[None, 1.0]] * len(U))), wb.InputError, "dtype object"),
    ("force of 1e306", _ident(u=U * 1e306), wb.InputError, "overflow"),
    ("complex mass matrix",
     lambda: wb.mechanical_plant(np.eye(2) * (1 + 0j), np.eye(2), np.eye(2), np.eye(2), 1e-3),
     wb.InputError, "complex"),
    ("ts True", lambda: wb.two_mass_plant(ts=True), wb.InputError, "real number"),
    ("complex bias", lambda: wb.simulate_experiment(PLANT, duration=1.0, bias=[1j, 2.0]),
     wb.InputError, "complex"),
    ("NaN bias", lambda: wb.simulate_experiment(PLANT, duration=1.0, bias=[np.nan, 2.0]),
     wb.InputError, "NaN"),
    # --- stability by round-off ---------------------------------------------------------------
    ("undamped plant", lambda: wb.mechanical_plant(np.eye(2), np.zeros((2, 2)),
                                                   np.diag([1.0, 2.0]), np.eye(2), 1e-3),
     wb.AssumptionError, "undamped mode"),
    ("free-free plant",
     lambda: wb.mechanical_plant(np.eye(2), 0.1 * np.array([[1.0, -1.0], [-1.0, 1.0]]),
                                 np.array([[1.0, -1.0], [-1.0, 1.0]]), np.eye(2), 1e-3),
     wb.AssumptionError, "rigid-body mode"),
    # --- resources: refused before the allocation -----------------------------------------
    ("a billion Markov parameters", lambda: wb.markov_parameters(PLANT, 10**9),
     wb.ResourceError, "would need about"),
    ("a billion-sample record", lambda: wb.simulate_experiment(PLANT, duration=1e6),
     wb.ResourceError, "would need about"),
    ("simulation of 1e306 s", lambda: wb.simulate_experiment(PLANT, duration=1e306),
     wb.ResourceError, "would need about"),
    ("G_bp with a pole at 1",
     lambda: wb.design_lqg(PLANT, G_bp=__import__("control").ss(np.eye(2), np.eye(2),
                                                                  np.eye(2), np.zeros((2, 2)),
                                                                  PLANT.ts)),
     wb.AssumptionError, "pole at z = 1"),
    # --- robust analysis, synthesis options, implementations (whole messages: issue 15) -----
    ("robust certificate of a non-matrix",
     lambda: wb.certify_robust_stability(["abc"], ts=1.0), wb.InputError, "square real"),
    ("hull sample of a non-matrix", lambda: wb.sample_hull(["abc"]), wb.InputError,
     "of one size"),
    ("hull sample of NaN vertices", lambda: wb.sample_hull([np.full((2, 2), np.nan)]),
     wb.InputError, "should be finite"),
    ("polytope certificate without the plant",
     lambda: wb.certify_design(_one_design(), polytope=[_one()]), wb.InputError,
     "needs the nominal plant"),
    ("hinf not a dict", lambda: wb.design_lmi(_one(), hinf=5.0), wb.InputError,
     "should be a dict"),
    ("hinf bound a string", lambda: wb.design_lmi(_one(), hinf={"bound": "big"}),
     wb.InputError, "hinf['bound']"),
    ("tau_max negative", lambda: wb.design_lmi(_one(), tau_max=-1.0), wb.InputError,
     "tau_max (s)"),
    ("H-infinity certificate of a NaN system",
     lambda: wb.certify_hinf(_ss([[np.nan]], [[1.0]], [[1.0]]), 1.0), wb.InputError,
     "sys.A contains NaN or Inf entries"),
    ("H-infinity certificate of a system too large to square",
     lambda: wb.certify_hinf(_ss([[0.5]], [[1e200]], [[1.0]]), 1.0), wb.InputError,
     "sys.B has entries of magnitude up to 1e+200"),
    ("H-infinity certificate with a negative rtol",
     lambda: wb.certify_hinf(_ss([[0.5]], [[1.0]], [[1.0]]), 3.0, rtol=-1.0), wb.InputError,
     "rtol should be finite and >= 0"),
    ("H-infinity certificate of an unstable system",
     lambda: wb.certify_hinf(_ss([[1.5]], [[1.0]], [[1.0]]), 3.0), wb.InputError,
     "needs a stable system"),
    ("H2 certificate of a NaN system",
     lambda: wb.certify_h2(_ss([[0.5]], [[np.inf]], [[1.0]])), wb.InputError,
     "sys.B contains NaN or Inf entries"),
    ("fixed-point implementation stepped as floating point",
     lambda: realization.run_controller(realization.implement(_one_design(), "delta",
                                                              "fixed16"),
                                        np.zeros((5, 1)), np.zeros((5, 1))),
     wb.InputError, "fixed_point_controller"),
    ("balanced form of a non-minimal controller",
     lambda: realization.implement(wb.design_lqg(_one(), E_u=1e-2), "balanced"),
     wb.AssumptionError, "minimal controller"),
    ("pole error against a discrete-time truth",
     lambda: wb.pole_error(_one(), _one().inertance), wb.InputError, "continuous-time"),
    # --- every validated argument of the robust, synthesis and certificate entry points,
    # named as the user wrote it (the golden message is the whole text)
    ("grid spread negative", lambda: wb.grid_stability(_one_design(), _one(), -0.1),
     wb.InputError, "spread"),
    ("grid spread of 100 %", lambda: wb.grid_stability(_one_design(), _one(), 1.0),
     wb.InputError, "spread should be in [0, 1)"),
    ("grid of one point a side",
     lambda: wb.grid_stability(_one_design(), _one(), 0.1, points=1), wb.InputError, "points"),
    ("hull sample count negative", lambda: wb.sample_hull([0.5 * np.eye(2)], samples=-1),
     wb.InputError, "samples"),
    ("hull sample seed negative", lambda: wb.sample_hull([0.5 * np.eye(2)], seed=-1),
     wb.InputError, "seed"),
    ("hull sample batch zero", lambda: wb.sample_hull([0.5 * np.eye(2)], batch=0),
     wb.InputError, "batch"),
    ("multi-model spread zero", lambda: wb.design_multi_model(_one_design(), _one(), 0.0),
     wb.InputError, "spread"),
    ("multi-model spread of 100 %",
     lambda: wb.design_multi_model(_one_design(), _one(), 1.0), wb.InputError,
     "spread should be in (0, 1)"),
    ("multi-model without iterations",
     lambda: wb.design_multi_model(_one_design(), _one(), 0.1, iterations=0), wb.InputError,
     "iterations"),
    ("multi-model H2 slack negative",
     lambda: wb.design_multi_model(_one_design(), _one(), 0.1, h2_slack=-1.0), wb.InputError,
     "h2_slack"),
    ("fixed-point word of 3 bits",
     lambda: wb.fixed_point.fixed_point_controller(_one_design(), "delta", 3, _one(),
                                                   np.zeros((5, 1)), np.zeros((5, 1))),
     wb.InputError, "word"),
    ("bias limit band negative",
     lambda: wb.bias_disturbance_frontier(_one(), [30.0], bias=[1.0], within_m=-1e-3),
     wb.InputError, "within_m (m)"),
    ("bias limit horizon zero",
     lambda: wb.bias_disturbance_frontier(_one(), [30.0], bias=[1.0], horizon_s=0.0),
     wb.InputError, "horizon_s (s)"),
    ("certificate time limit negative",
     lambda: wb.certify_design(_one_design(), time_limit=-1.0), wb.InputError, "time_limit"),
    ("DARE certificate tolerance negative",
     lambda: wb.certify_dare(0.5 * np.eye(2), np.ones((2, 1)), np.eye(2), np.eye(1),
                             tolerances={"gap": -1e-9}), wb.InputError, "tolerances['gap']"),
    ("DARE certificate of a P of the wrong size",
     lambda: wb.certify_dare(0.5 * np.eye(2), np.ones((2, 1)), np.eye(2), np.eye(1),
                             P=np.eye(3)), wb.InputError, "P"),
    ("DARE reference from an X0 of the wrong size",
     lambda: wb.riccati.dare_reference(0.5 * np.eye(2), np.ones((2, 1)), np.eye(2),
                                       np.eye(1), X0=np.eye(3)), wb.InputError, "X0"),
    ("compliance horizon zero",
     lambda: wb.compliance_from_inertance(_one_model(), horizon=0), wb.InputError, "horizon"),
    ("continuous model of a negative eigenvalue",
     lambda: compliance.continuous_model(SimpleNamespace(A=np.diag([-0.5, 0.5]),
                                                         B=np.ones((2, 1)), ts=1e-3)),
     wb.AssumptionError, "[-0.5]"),
]


@pytest.mark.parametrize("name, call, exc, fragment", CASES, ids=[c[0] for c in CASES])
def test_bad_input(name, call, exc, fragment):
    with pytest.raises(exc) as info:
        call()
    assert fragment in str(info.value), str(info.value)
    text = str(info.value)
    if isinstance(info.value, wb.AssumptionError):  # the failed assumption's name too
        text = f"[{info.value.assumption}] {text}"
    check_message(MESSAGES, name, text)


MESSAGES = Path(__file__).with_name("golden") / "api_messages.json"


def test_corpus_is_large_enough():
    assert len(CASES) >= 40


@pytest.mark.parametrize("u, y, kwargs, exc, fragment", [
    (np.hstack([U, U]), Y, {}, wb.InputError, "the model has 2 inputs and 2 outputs; the "
                                              "record has 4 and 2"),
    (U, Y[:, :1], {}, wb.InputError, "the record has 2 and 1"),
    (U[:-5], Y, {}, wb.InputError, "same number of samples"),
    (U[:20], Y[:20], {}, wb.InputError, "y_acc"),  # fewer samples than max_lag + 2
    (U, np.where(np.arange(len(Y))[:, None] == 7, np.nan, Y), {}, wb.InputError, "y_acc"),
    (U, Y, dict(max_lag=0), wb.InputError, "max_lag"),
    (U, Y, dict(max_lag=2.5), wb.InputError, "max_lag"),
])
def test_validation_bad_input(small_model, u, y, kwargs, exc, fragment):
    with pytest.raises(exc, match=fragment):
        wb.validate_model(small_model, u, y, **kwargs)
