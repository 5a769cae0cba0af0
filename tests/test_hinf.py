"""The H∞ certificate (workbench.hinf): the bounded-real LMI checked in numpy, a grid that can
only reject, AB13DD as a peer; and the H∞ claim of an LMI design in certify_design."""

import dataclasses

import control
import numpy as np
import pytest
import scipy.linalg

import workbench as wb
from workbench.errors import InputError
from workbench.hinf import GRID_POINTS, _grid_peak, certify_hinf, hinf_norm
from workbench.lmi_synthesis import design_lmi
from workbench.stability import design_closed_loop


def _random_stable(seed, n=5, m=2, p=2, ts=1.0):
    rng = np.random.default_rng(seed)
    F = rng.standard_normal((n, n))
    F -= (max(np.linalg.eigvals(F).real) + 0.5) * np.eye(n)
    A = scipy.linalg.expm(F * ts) if ts < 1 else 0.9 * F / max(abs(np.linalg.eigvals(F)))
    return control.ss(A, rng.standard_normal((n, m)), rng.standard_normal((p, n)),
                      0.1 * rng.standard_normal((p, m)), ts)


@pytest.mark.parametrize("seed,ts", [(1, 1.0), (2, 1.0), (3, 1e-3), (4, 1e-3)])
def test_a_bound_above_the_norm_is_certified_and_one_below_is_not(seed, ts):
    sys = _random_stable(seed, ts=ts)
    norm = float(control.linfnorm(sys)[0])
    above = certify_hinf(sys, 1.001 * norm)
    assert above.certified and above.lmi_margin > 0, above
    assert above.peer == pytest.approx(norm, rel=1e-12)
    for factor in (0.999, 0.9):
        below = certify_hinf(sys, factor * norm)
        assert not below.certified, (factor, below)


@pytest.mark.parametrize("zeta, seen", [(1e-3, 0.05), (1e-4, 0.01), (1e-6, 1e-3)])
def test_a_resonance_between_grid_points_is_not_certified_away(zeta, seen):
    # A lightly damped mode (0.56 rad/s, ζ = 1e-3 to 1e-6: poles 5.6e-7 to 5.6e-10 inside
    # |z| = 1) between two grid frequencies: the grid sees at most `seen` of its peak, so only
    # the LMI can refuse a bound below the norm; it must, and certify one 0.1 % above it
    # (measured margins at ζ = 1e-4: -4.7e-13 and +1.1e-10, the second after the recentred
    # second solve).
    ts = 1e-3
    w = np.concatenate([[0.0], np.logspace(-4, np.log10(np.pi / ts), GRID_POINTS)])
    wn = float(np.sqrt(w[200] * w[201]))  # geometric midpoint of two grid points
    cont = control.ss([[0, 1], [-wn**2, -2 * zeta * wn]], [[0], [wn**2]], [[1, 0]], 0)
    sys = control.c2d(cont, ts)
    norm = float(control.linfnorm(sys)[0])
    A, B, C, D = (np.asarray(M) for M in (sys.A, sys.B, sys.C, sys.D))
    peak, _ = _grid_peak(A, B, C, D, ts)
    assert peak < seen * norm  # the grid misses the resonance (what makes the test bite)
    cert = certify_hinf(sys, 0.99 * norm)
    assert not cert.certified and "not verified" in cert.basis, cert
    assert certify_hinf(sys, 1.001 * norm).certified
    assert hinf_norm(A, B, C, D, ts) == pytest.approx(norm, rel=1e-9)


def test_the_grid_refutes_and_without_the_lmi_nothing_is_certified():
    sys = _random_stable(1)
    norm = float(control.linfnorm(sys)[0])
    cert = certify_hinf(sys, 0.5 * norm)
    assert not cert.certified and cert.basis.startswith("refuted")
    cert = certify_hinf(sys, 2 * norm, sdp=False)
    assert not cert.certified and cert.lmi_status == "not run"
    static = control.ss([], [], [], [[3.0, 4.0]], 1.0)
    assert certify_hinf(static, 5.001).certified and not certify_hinf(static, 4.999).certified


@pytest.mark.parametrize("sys, bound, match", [
    (control.ss([[0.5]], [[1.0]], [[1.0]], 0), 1.0, "discrete-time"),
    (control.ss([[1.5]], [[1.0]], [[1.0]], 0, 1.0), 1.0, "stable system"),
    (control.ss([[0.5]], [[1.0]], [[1.0]], 0, 1.0), -1.0, "bound"),
    ("not a system", 1.0, "discrete-time"),
])
def test_bad_inputs_get_clear_errors(sys, bound, match):
    with pytest.raises(InputError, match=match):
        certify_hinf(sys, bound)


@pytest.fixture(scope="module")
def hinf_design():
    """A one-mass LMI design with its force-disturbance → position channel bounded at 0.7 of
    the unconstrained design's (p = m = 1, not the paper's plant)."""
    one = wb.chain_plant([2.0], [3.0], [0.2], ts=1e-3)
    free = design_lmi(one, E_u=1e-2, eps=1e-2, force_noise=1.0, tau_max=5.0)
    loop = design_closed_loop(free)
    norm = hinf_norm(np.asarray(loop.A), np.asarray(loop.B)[:, -1:], np.asarray(loop.C)[:1],
                     np.zeros((1, 1)), 1e-3)
    return one, design_lmi(one, E_u=1e-2, eps=1e-2, force_noise=1.0, tau_max=5.0,
                           hinf={"bound": 0.7 * norm, "inputs": ["w_d"], "outputs": ["z_pos"]})


def test_certify_design_certifies_the_hinf_claim_and_rejects_a_false_one(hinf_design):
    one, d = hinf_design
    cert = wb.certify_design(d, one)
    assert cert.claims["hinf_bound"] is True and cert.certified, cert
    assert cert.hinf.peer == pytest.approx(d.hinf, rel=1e-9)
    # the same controller claiming a bound 0.1 % below its norm: refused
    false = dataclasses.replace(d, hinf_bound=d.hinf * (1 - 1e-3))
    cert = wb.certify_design(false, one)
    assert cert.claims["hinf_bound"] is False and not cert.certified
    # without the SDP the claim is not checked, and the scope says so
    light = wb.certify_design(d, one, sdp=False)
    assert "hinf_bound" not in light.claims and light.hinf is None
    assert "not checked: hinf_bound" in light.scope and "not checked: hinf_bound" in repr(light)


def test_an_hinf_bound_is_met_on_a_loop_with_poles_near_the_unit_circle():
    # Without a pole region the one-mass loop has a pole 6e-9 inside |z| = 1 (its command model
    # at 1 ms).  control.norm(sys, "inf") returns inf there (np.isclose to the circle), which
    # made every H∞ bound on such a loop unmeetable; AB13DD through control.linfnorm does not.
    one = wb.chain_plant([2.0], [3.0], [0.2], ts=1e-3)
    free = design_lmi(one, E_u=1e-2, eps=1e-2, force_noise=1.0)
    loop = design_closed_loop(free)
    assert 1 - max(abs(np.linalg.eigvals(np.asarray(loop.A)))) < 1e-7
    channel = control.ss(np.asarray(loop.A), np.asarray(loop.B)[:, -1:], np.asarray(loop.C)[:1],
                         0, 1e-3)
    assert control.norm(channel, "inf", print_warning=False) == np.inf  # the peer's guard
    norm = hinf_norm(channel.A, channel.B, channel.C, channel.D, 1e-3)
    assert np.isfinite(norm) and certify_hinf(channel, norm).certified  # (γ = norm (1 + 1e-6))
    assert not certify_hinf(channel, 0.999 * norm).certified
    d = design_lmi(one, E_u=1e-2, eps=1e-2, force_noise=1.0,
                   hinf={"bound": 1.5 * norm, "inputs": ["w_d"], "outputs": ["z_pos"]})
    assert d.hinf <= 1.5 * norm * (1 + 1e-6)
    assert wb.certify_design(d, one).claims["hinf_bound"] is True


def test_known_answer_of_a_first_order_system():
    # G(z) = 1/(z − a): ‖G‖∞ = 1/(1 − a) at z = 1 (a > 0), exactly on the grid's first point.
    for a in (0.5, 0.999):
        sys = control.ss([[a]], [[1.0]], [[1.0]], 0, 1.0)
        assert certify_hinf(sys, (1 + 1e-4) / (1 - a)).certified
        cert = certify_hinf(sys, (1 - 1e-4) / (1 - a))
        assert not cert.certified and cert.basis.startswith("refuted")
        assert cert.grid_peak == pytest.approx(1 / (1 - a), rel=1e-12)


def test_the_ball_check_refuses_a_p_that_does_not_satisfy_the_lmi():
    # The check, not the solver, decides.  G = 1/(z − 0.5) at γ = 3 (‖G‖∞ = 2): with C and D
    # divided by γ the matrix at P = p is [[−0.75 p + 1/9, 0.5 p], [0.5 p, p − 1]]; p = 1 and
    # p = 2 leave it indefinite (refused), p = 0.5 makes it negative definite (margin −λ_max).
    from workbench.hinf import _ball_margin

    A, B, C, D = (np.array([[v]]) for v in (0.5, 1.0, 1.0, 0.0))
    eye = np.eye(1)
    assert _ball_margin(A, B, C, D, 3.0, eye, eye, eye) < 0
    assert _ball_margin(A, B, C, D, 3.0, eye, eye, 2 * eye) < 0
    M = np.array([[-0.375 + 1 / 9, 0.25], [0.25, -0.5]])
    lam = np.linalg.eigvalsh(M)[-1]
    assert lam < 0
    assert _ball_margin(A, B, C, D, 3.0, eye, eye, 0.5 * eye) == pytest.approx(-lam, rel=1e-9)
    # through a congruence: T = 4, Ti = 1/4, Pt = 16 · 0.5 gives the same P = Tiᵀ Pt Ti = 0.5
    # and the matrix scaled by T² in its first block (still negative definite)
    assert _ball_margin(A, B, C, D, 3.0, 4 * eye, eye / 4, 8 * eye) > 0


def test_a_bounded_real_lmi_too_large_for_memory_is_refused_before_it_is_built(monkeypatch):
    # order 400: 80 200 unknowns, a dense KKT matrix of ~2e11 bytes; with a 1 GB budget the
    # certificate refuses at once (ResourceError names the LMI and what to do instead)
    monkeypatch.setenv("WORKBENCH_MEMORY_LIMIT", "1G")
    n = 400
    A = np.diag(np.linspace(0.1, 0.9, n))
    sys = control.ss(A, np.ones((n, 1)), np.ones((1, n)), 0, 1.0)
    with pytest.raises(wb.ResourceError, match="bounded-real LMI of order 400"):
        certify_hinf(sys, 1e6)


def test_the_design_loop_keeps_the_direct_term_of_a_static_command_model():
    # W_r = I (a static command model) puts r on z_pos at once: D11 = 1.  The design's own H2
    # and H∞ values count it; the certificates must see the same loop (without the direct
    # term the certified H2 was sqrt(h2² − 1) and an H∞ claim on z_pos ← w_r was checked on
    # a system whose norm lacks the feedthrough, so a false claim could pass)
    from workbench.lmi_synthesis import _d11

    one = wb.chain_plant([2.0], [3.0], [0.2], ts=1e-3)
    kw = dict(E_u=1e-2, eps=1e-2, force_noise=1.0, tau_max=5.0,
              W_r=wb.identity_filter(1, 1e-3))
    free = design_lmi(one, **kw)
    assert np.abs(_d11(free.problem)).max() == 1.0
    loop = design_closed_loop(free)
    assert np.asarray(loop.D)[0, 0] == -1.0  # z_pos = y_pos − W_r r
    cert = wb.certify_design(free, one)
    assert cert.h2.value == pytest.approx(free.h2, rel=1e-6) and cert.certified
    ch = {"inputs": ["w_r"], "outputs": ["z_pos"]}
    from workbench.stability import _hinf_channel_of

    channel = _hinf_channel_of(free, loop, {"bound": 1.0, **ch})
    norm = hinf_norm(channel.A, channel.B, channel.C, channel.D, 1e-3)
    assert norm >= 1.0  # the feedthrough alone is 1
    d = design_lmi(one, hinf={"bound": 1.5 * norm, **ch}, **kw)
    cert = wb.certify_design(d, one)
    assert cert.claims["hinf_bound"] is True and cert.hinf.peer == pytest.approx(d.hinf, rel=1e-6)
    # the same controller claiming a bound below the feedthrough is refused
    import dataclasses

    false = wb.certify_design(dataclasses.replace(d, hinf_bound=0.99), one)
    assert false.claims["hinf_bound"] is False


def test_channel_hinf_of_an_lqg_design_is_its_loops_channel_norm():
    one = wb.chain_plant([2.0], [3.0], [0.2], ts=1e-3)
    d = wb.design_lqg(one, E_u=1e-2, eps=1e-2, force_noise=1.0)
    loop = design_closed_loop(d)
    labels = list(d.problem.system.input_labels)
    col = labels.index("w_d[0]")
    A, B, C = np.asarray(loop.A), np.asarray(loop.B)[:, [col]], np.asarray(loop.C)[:1]
    assert d.channel_hinf(["z_pos"], ["w_d"]) == pytest.approx(
        hinf_norm(A, B, C, np.zeros((1, 1)), 1e-3), rel=1e-12)
    assert d.channel_hinf() >= d.channel_hinf(["z_pos"], ["w_d"])  # a sub-channel's is smaller
    with pytest.raises(InputError, match="hinf output 'z_vel' is not one of"):
        d.channel_hinf(["z_vel"])
