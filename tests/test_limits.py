"""The bias–disturbance limit (workbench.limits).

The identity ``T_v P_acc = T_d − P_pos`` holds for every linear controller, so on any closed loop
it must come back at round-off (1e-8 relative: the loop's frequency response is a solve with
modes within 1e-4 of z = 1).  The frontier's cone program works on a frequency grid and a 0.25 s
time grid (its bound lowered where the 5 ms simulation overshoots between the grid's points); its
answer is checked by a state-space H2 norm and that simulation, and both checks are compared
with what the program claims here.
"""

from dataclasses import replace

import numpy as np
import pytest

import workbench as wb
from workbench import limits
from workbench.errors import InputError
from workbench.limits import (
    _laguerre_freq,
    bias_disturbance_frontier,
    bias_disturbance_identity,
    identity_residual,
    laguerre_basis,
)

TS = 1e-3


def test_laguerre_bank_is_the_closed_form_and_orthonormal():
    taus, n = (0.05, 2.0), 5
    A, B, C = laguerre_basis(TS, taus, n)
    z = np.exp(1j * np.array([1e-4, 3e-3, 0.2, 2.5]))
    direct = np.stack([C @ np.linalg.solve(zk * np.eye(A.shape[0]) - A, B)[:, 0] for zk in z])
    np.testing.assert_allclose(direct, _laguerre_freq(TS, taus, n, z), rtol=1e-9, atol=1e-12)
    # orthonormal within each set: the Gramian's diagonal blocks are the identity
    import scipy.linalg

    W = scipy.linalg.solve_discrete_lyapunov(A, B @ B.T)
    for k in range(len(taus)):
        blk = W[k * n:(k + 1) * n, k * n:(k + 1) * n]
        np.testing.assert_allclose(blk, np.eye(n), atol=1e-9)
    # and the sets are not orthogonal to each other (they are only a spanning family)
    assert abs(W[0, n]) > 1e-3


@pytest.mark.parametrize("force_noise", [0.0, 1.0])
def test_bias_disturbance_identity_holds_for_any_controller(force_noise):
    plant = wb.chain_plant([1.0, 2.0], [2.0, 1.5], [0.2, 0.1], ts=TS)
    design = wb.design_lqg(plant, E_u=1e-4, force_noise=force_noise)
    freqs = [1e-3, 0.05, 0.3, 2.0, 40.0]
    assert bias_disturbance_identity(plant, design, freqs) < 1e-8


def test_the_identity_residual_sees_a_loop_of_another_plant():
    """The check can fail: the loop of one plant against the P_acc, P_pos of another (5 % on a
    mass) leaves a residual of the size of the mismatch."""
    plant = wb.chain_plant([1.0, 2.0], [2.0, 1.5], [0.2, 0.1], ts=TS)
    other = wb.chain_plant([1.05, 2.0], [2.0, 1.5], [0.2, 0.1], ts=TS)
    cl = wb.close_loop(plant, wb.design_lqg(plant, E_u=1e-4, force_noise=1.0))
    freqs = [0.05, 0.3, 2.0]
    assert identity_residual(cl, plant, freqs) < 1e-8
    assert identity_residual(cl, other, freqs) > 1e-2


@pytest.fixture(scope="module")
def frontier():
    plant = wb.two_mass_plant()
    return bias_disturbance_frontier(plant, [20.0, 60.0], bias=[5.0, 3.0], n_functions=2,
                                     time_constants=(0.1, 1.0, 5.0), n_freq=1500,
                                     horizon_s=150.0)


def test_frontier_answer_is_what_the_state_space_check_measures(frontier):
    # Clarabel may stop at its reduced tolerances ("optimal_inaccurate"): the answer is
    # checked either way, and a grid the program was fooled by would be flagged
    assert all(st in ("optimal", "optimal_inaccurate") for st in frontier.status)
    # the program's grid H2 against the Stein equation on the realized Youla map
    np.testing.assert_allclose(frontier.ratio, frontier.program_ratio, rtol=2e-3)
    # Q(1) = 0 removes m·p = 4 of the 4 × 6 coefficients (and dependent ones would go too)
    assert frontier.settings["n_variables"] <= 4 * 6 - 4
    # the 5 ms simulation keeps the bound: the exchange added the samples that left it
    assert max(frontier.step_after_m) <= 1e-3 * (1 + limits.EXCHANGE_TOL)
    assert all(1 <= r <= limits.MAX_EXCHANGE + limits.MAX_RETRIES + 1 for r in frontier.rounds)
    # feedback helps, and a longer settling time cannot make the best worse
    assert frontier.ratio[0] < 1
    assert frontier.ratio[1] <= frontier.ratio[0] * (1 + 1e-3)
    np.testing.assert_allclose(frontier.open_loop_rms_m, [0.0946180, 0.1450773], rtol=1e-6)


def test_frontier_refuses_what_it_cannot_compute():
    one_force = wb.chain_plant([1.0, 2.0, 0.5], [2.0, 3.0, 4.0], [0.1, 0.2, 0.3],
                               [[1.0], [0.0], [0.0]], ts=0.01)
    with pytest.raises(InputError, match="as many forces as accelerometers"):
        bias_disturbance_frontier(one_force, [10.0], bias=[1.0, 1.0, 1.0])
    plant = wb.two_mass_plant()
    with pytest.raises(InputError, match=r"bias should hold 2 finite values; got \(1,\)\."):
        bias_disturbance_frontier(plant, [10.0], bias=[1.0])
    with pytest.raises(InputError, match=r"bias should hold 2 finite values; got \(2,\)\."):
        bias_disturbance_frontier(plant, [10.0], bias=[1.0, float("nan")])
    with pytest.raises(InputError, match="settle_s"):
        bias_disturbance_frontier(plant, [400.0], bias=[1.0, 1.0])
    with pytest.raises(InputError, match="plant should be a Plant"):
        bias_disturbance_frontier("two-mass", [10.0], bias=[1.0, 1.0])
    for kwargs, match in ((dict(n_functions=0), "n_functions should be a positive integer"),
                          (dict(n_freq=2.5), "n_freq should be a positive integer"),
                          (dict(time_constants=[1.0, -2.0]), "time_constants should be positive"),
                          (dict(within_m=0.0), "within_m"),
                          (dict(horizon_s=float("nan")), "horizon_s")):
        with pytest.raises(InputError, match=match):
            bias_disturbance_frontier(plant, [10.0], bias=[1.0, 1.0], **kwargs)


def test_a_bias_column_is_the_bias_vector(monkeypatch):
    # bias given as a (p, 1) column or a (1, p) row is the same p values
    from workbench import certificates

    monkeypatch.setattr(certificates, "solve_problem",
                        lambda prob, solver: ("solver_error", 0.0))
    plant = wb.two_mass_plant()
    for bias in ([[5.0], [3.0]], [[5.0, 3.0]]):
        f = bias_disturbance_frontier(plant, [20.0], bias=bias, n_functions=1,
                                      time_constants=(1.0,), n_freq=50, horizon_s=30.0)
        assert f.settings["bias"] == [5.0, 3.0]


def test_a_settling_time_the_solver_cannot_answer_is_recorded_not_dropped(monkeypatch):
    # the solver returns nothing for every settling time: each keeps its row, with its status,
    # NaN ratios and one NaN RMS per position, and no answer to check
    from workbench import certificates

    monkeypatch.setattr(certificates, "solve_problem",
                        lambda prob, solver: ("solver_error", 0.125))
    plant = wb.two_mass_plant()
    f = bias_disturbance_frontier(plant, [20.0, 60.0], bias=[5.0, 3.0], n_functions=2,
                                  time_constants=(0.1, 1.0), n_freq=300, horizon_s=100.0)
    assert f.status == ["solver_error", "solver_error"] and f.solve_s == [0.125, 0.125]
    assert np.isnan(f.ratio).all() and np.isnan(f.program_ratio).all()
    assert np.shape(f.rms_m) == (2, 2) and np.isnan(np.asarray(f.rms_m, dtype=float)).all()


def _youla_disturbance_response(plant, frontier, k, freqs_hz):
    """T_d = P_pos + P_pos Q P_acc by python-control's interconnection of state-space models:
    Q realized from the Laguerre bank's (A, B, C) and Q_k, one copy of the bank per input."""
    import control

    st = frontier.settings
    La, Lb, Lc = laguerre_basis(plant.ts, st["time_constants"], st["n_functions"])
    Qk = np.asarray(frontier.coefficients[k])
    _, m, p = Qk.shape
    CQ = np.einsum("kac,kj->acj", Qk, Lc).reshape(m, p * La.shape[0])
    Q = control.ss(np.kron(np.eye(p), La), np.kron(np.eye(p), Lb), CQ, np.zeros((m, p)),
                   plant.ts)
    Ppos = control.ss(plant.A, plant.B, plant.C_pos, np.zeros((p, m)), plant.ts)
    Pacc = control.ss(plant.A, plant.B, plant.C_acc, plant.D_acc, plant.ts)
    T = Ppos + Ppos * Q * Pacc
    return np.stack([T(z) for z in np.exp(2j * np.pi * np.asarray(freqs_hz) * plant.ts)])


def test_disturbance_response_is_the_youla_loop_built_by_python_control(frontier):
    # measured relative differences 9.2e-10 and 1.3e-9 (resolvents of modes within 1e-5 of
    # z = 1, evaluated two ways); with Q = 0 the response is P_pos itself (2.4e-10 absolute)
    plant = wb.two_mass_plant()
    freqs = [1e-3, 0.05, 0.0983, 0.3, 2.0, 40.0]
    for k in range(2):
        ref = _youla_disturbance_response(plant, frontier, k, freqs)
        got = frontier.disturbance_response(k, freqs, plant)
        assert got.shape == (6, 2, 2)
        assert np.abs(got - ref).max() <= 1e-7 * np.abs(ref).max()
    zero = replace(frontier, coefficients=[np.zeros_like(frontier.coefficients[0]).tolist()] * 2)
    ref = _youla_disturbance_response(plant, zero, 0, freqs)
    np.testing.assert_allclose(zero.disturbance_response(1, freqs, plant), ref, rtol=1e-7)
    assert repr(frontier) == (f"BiasDisturbanceLimit(ratio by settling time: 20 s: "
                              f"{frontier.ratio[0]:.3g}, 60 s: {frontier.ratio[1]:.3g})")


def test_an_unstable_plant_is_refused_by_name():
    plant = wb.two_mass_plant()
    unstable = replace(plant, A=1.001 * plant.A)
    rho = max(abs(np.linalg.eigvals(unstable.A)))
    with pytest.raises(wb.AssumptionError, match=f"stable plant; its spectral radius is "
                                                 f"{rho:.12g}".replace(".", r"\.")) as err:
        bias_disturbance_frontier(unstable, [20.0], bias=[5.0, 3.0])
    assert err.value.assumption == "stable plant"


def test_a_round_the_solver_fails_keeps_the_last_answer_and_says_so(monkeypatch, frontier):
    # the fixture's 20 s answer takes two rounds (the simulation left the first round's bound);
    # here every later solve fails: the round is tried again MAX_RETRIES times halfway from the
    # level solved, then the first round's answer is kept, with both statuses
    from workbench import certificates

    assert frontier.rounds[0] == 2
    real, calls = certificates.solve_problem, []

    def first_only(prob, solver):
        calls.append(solver)
        return real(prob, solver) if len(calls) == 1 else ("solver_error", 0.25)

    monkeypatch.setattr(certificates, "solve_problem", first_only)
    plant = wb.two_mass_plant()
    f = bias_disturbance_frontier(plant, [20.0], bias=[5.0, 3.0], n_functions=2,
                                  time_constants=(0.1, 1.0, 5.0), n_freq=1500, horizon_s=150.0)
    tries = 2 + limits.MAX_RETRIES
    assert len(calls) == tries and f.rounds == [tries]
    assert f.status[0] in (f"optimal (round {tries}: solver_error)",
                           f"optimal_inaccurate (round {tries}: solver_error)")
    # the kept answer left the bound between the grid's points: "after" says by how much
    assert f.step_after_m[0] > 1e-3 * (1 + limits.EXCHANGE_TOL)
    assert f.solve_s[0] >= 0.25 * (tries - 1) and np.isfinite(f.ratio[0])
    unanswered = replace(f, coefficients=[[]], status=["solver_error"])
    with pytest.raises(InputError, match=r"settling time 20 s has no answer \(solver_error\)"):
        unanswered.disturbance_response(0, [1.0], plant)


def test_a_round_the_solver_fails_is_tried_again_halfway_and_then_keeps_the_bound(monkeypatch,
                                                                                   frontier):
    # only the second solve fails (as Clarabel 0.11 did on the 60 s point of this fixture): the
    # retry at the geometric mean of the two levels solves, and the exchange goes on to an
    # answer whose simulation keeps the bound, as the fixture's own 20 s answer does
    from workbench import certificates

    real, calls = certificates.solve_problem, []

    def second_fails(prob, solver):
        calls.append(solver)
        return ("solver_error", 0.25) if len(calls) == 2 else real(prob, solver)

    monkeypatch.setattr(certificates, "solve_problem", second_fails)
    f = bias_disturbance_frontier(wb.two_mass_plant(), [20.0], bias=[5.0, 3.0], n_functions=2,
                                  time_constants=(0.1, 1.0, 5.0), n_freq=1500, horizon_s=150.0)
    assert len(calls) >= 3 and f.rounds == [len(calls)]
    assert f.status[0] in ("optimal", "optimal_inaccurate")
    assert f.step_after_m[0] <= 1e-3 * (1 + limits.EXCHANGE_TOL)
    assert f.ratio[0] == pytest.approx(frontier.ratio[0], rel=1e-2)
