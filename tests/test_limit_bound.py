"""The proved lower bound of the bias–disturbance limit (workbench.limit_bound).

The bound is the Lagrange dual of a minimum-norm problem; the tests solve that problem's primal
directly, in other variables (the Markov parameters of the bias-to-position row T_v,i, mapped to
the force-to-position row through P_acc itself, not its inverse), and check that the two meet
(strong duality: the dual is not loose, and its formula and signs are right), that the bound
stays below what real controllers reach, and that it moves the way the constraint says.
"""

import numpy as np
import pytest

import workbench as wb
from workbench import limit_bound
from workbench.errors import AssumptionError, InputError
from workbench.limit_bound import bias_disturbance_lower_bound
from workbench.limits import bias_disturbance_frontier

TS = 0.05  # a coarse sampling keeps the primal small (600 samples for 30 s)


def _markov(A, B, C, D, n):
    """Markov parameters 0 … n − 1 of (A, B, C, D): (n, p, m)."""
    out = np.empty((n, C.shape[0], B.shape[1]))
    X = B.copy()
    out[0] = D
    for k in range(1, n):
        out[k] = C @ X
        X = A @ X
    return out


def _primal(plant, i, settle, horizon, grid, bias, within):
    """min ‖e‖² over the row e = h + v * P_acc with v the Markov parameters of T_v,i (free,
    causal) and |Σ_{k ≤ t} v(k)·b| ≤ within at the grid's times: the relaxed problem itself,
    built from P_acc's Markov parameters (not from the state-space inverse the bound uses)."""
    import cvxpy as cp

    n = int(round(horizon / plant.ts)) + 1
    p, m = plant.n_outputs, plant.n_inputs
    Pacc = _markov(plant.A, plant.B, plant.C_acc, plant.D_acc, n)  # (n, p, m)
    h = _markov(plant.A, plant.B, plant.C_pos, np.zeros((p, m)), n)[:, i, :]  # (n, m)
    # e(j) = h(j) + Σ_{k ≤ j} v(k) Pacc(j − k): lower block-Toeplitz in v = (v(0), v(1), ...)
    lag = np.arange(n)[:, None] - np.arange(n)[None, :]  # j − k
    blocks = np.where((lag >= 0)[..., None, None], Pacc.transpose(0, 2, 1)[np.clip(lag, 0, None)],
                      0.0)  # (j, k, m, p)
    Tm = blocks.transpose(0, 2, 1, 3).reshape(n * m, n * p)
    S = np.arange(int(round(settle / plant.ts)), n, int(round(grid / plant.ts)))
    Cs = np.zeros((len(S), n * p))
    for r, s in enumerate(S):
        Cs[r, :(s + 1) * p] = np.tile(bias, s + 1)
    v = cp.Variable(n * p)
    scale = 1.0 / np.sum(h ** 2)
    prob = cp.Problem(cp.Minimize(scale * cp.sum_squares(h.reshape(-1) + Tm @ v)),
                      [cp.abs(Cs @ v) <= within])
    prob.solve(solver="CLARABEL")
    assert prob.status == "optimal"
    return prob.value / scale, float(np.sum(h ** 2))


@pytest.mark.parametrize("plant", [
    wb.two_mass_plant(ts=TS),
    wb.chain_plant([1.0, 2.0, 0.5], [2.0, 3.0, 4.0], [0.1, 0.2, 0.3], ts=2 * TS),
], ids=["two-mass", "three-mass chain"])
def test_the_bound_is_the_relaxed_problem_solved_directly(plant):
    bias = np.linspace(5.0, 2.0, plant.n_outputs)
    kw = dict(bias=bias, within_m=1e-3, horizon_s=30.0, grid_s=1.0)
    r = bias_disturbance_lower_bound(plant, [10.0], **kw)
    for i in range(plant.n_outputs):
        best, open_sq = _primal(plant, i, 10.0, 30.0, 1.0, bias, 1e-3)
        # not a trivial case: the constraint keeps part of the open loop (the bound is not 0)
        # and the rest can be rejected (it is not the open loop itself)
        assert 1e-4 < best / open_sq < 1
        # weak duality (the proved value is below the primal) and strong duality (it meets it:
        # the two solvers' tolerances, 1e-6 of the open loop's energy)
        lower = r.rms_lower_m[0][i] ** 2
        assert lower <= best * (1 + 1e-9)
        assert best - lower <= 1e-6 * open_sq
        # the ball evaluation encloses the float64 dual value it proves
        assert abs(r.dual_value[0][i] - lower) <= r.radius[0][i] + 1e-12 * open_sq
        assert r.radius[0][i] < 1e-12 * open_sq
    np.testing.assert_allclose(r.open_loop_rms_m, [
        wb.lmi_synthesis.h2_norm(plant.A, plant.B, plant.C_pos[i:i + 1])
        for i in range(plant.n_outputs)], rtol=1e-3)
    assert r.worse_lower[0] == max(r.ratio_lower[0])


def test_the_bound_stays_below_the_controllers_the_frontier_finds():
    """Each frontier answer is a controller whose bias step response keeps the bound: its
    ratio on every mass is at least the proved one (on the coarse plant, same grid)."""
    plant = wb.two_mass_plant(ts=TS)
    settle = [10.0, 20.0]
    kw = dict(bias=[5.0, 3.0], within_m=1e-3, horizon_s=60.0)
    found = bias_disturbance_frontier(plant, settle, time_constants=(1.0, 5.0),
                                      n_functions=2, n_freq=1500, **kw)
    bound = bias_disturbance_lower_bound(plant, settle, grid_s=0.25, **kw)
    for k in range(len(settle)):
        assert found.status[k] in ("optimal", "optimal_inaccurate")
        reached = np.asarray(found.rms_m[k]) / np.asarray(found.open_loop_rms_m)
        assert np.all(np.asarray(bound.ratio_lower[k]) <= reached)
        assert bound.worse_lower[k] <= found.ratio[k]
    # more settling time allows more rejection: the bound comes down with it
    assert bound.worse_lower[1] < bound.worse_lower[0]
    assert "10 s: ≥" in repr(bound)


def test_a_tighter_or_longer_constraint_only_raises_the_bound():
    plant = wb.two_mass_plant(ts=TS)
    kw = dict(bias=[5.0, 3.0], horizon_s=40.0, grid_s=1.0)
    base = bias_disturbance_lower_bound(plant, [10.0], within_m=1e-3, **kw)
    tighter = bias_disturbance_lower_bound(plant, [10.0], within_m=1e-4, **kw)
    longer = bias_disturbance_lower_bound(plant, [10.0], within_m=1e-3,
                                          **{**kw, "horizon_s": 60.0})
    assert np.all(np.asarray(tighter.rms_lower_m[0]) > np.asarray(base.rms_lower_m[0]))
    assert np.all(np.asarray(longer.rms_lower_m[0]) >= np.asarray(base.rms_lower_m[0]) * (1 - 1e-6))
    # no bias, nothing to reject: the bound vanishes
    zero = bias_disturbance_lower_bound(plant, [10.0], within_m=1e-3,
                                        **{**kw, "bias": [0.0, 0.0]})
    assert max(zero.worse_lower) < 1e-6


def test_multipliers_of_the_wrong_sign_prove_nothing(monkeypatch):
    """The ball evaluation proves the value of whatever multipliers it is given: turned over,
    the dual of the paper's constraint is negative and nothing is claimed."""
    real = limit_bound._solve_dual
    monkeypatch.setattr(limit_bound, "_solve_dual",
                        lambda *a: (lambda st, lam: (st, -lam))(*real(*a)))
    r = bias_disturbance_lower_bound(wb.two_mass_plant(ts=TS), [10.0], bias=[5.0, 3.0],
                                     horizon_s=40.0, grid_s=1.0)
    assert r.worse_lower == [0.0] and max(r.dual_value[0]) < 0


def test_the_bound_refuses_what_it_cannot_prove():
    plant = wb.two_mass_plant(ts=TS)
    kw = dict(bias=[5.0, 3.0], horizon_s=40.0)
    with pytest.raises(InputError, match=r"bias should hold 2 finite values; got \(3,\)"):
        bias_disturbance_lower_bound(plant, [10.0], **{**kw, "bias": [1.0, 2.0, 3.0]})
    with pytest.raises(InputError, match="settle_s should lie in"):
        bias_disturbance_lower_bound(plant, [50.0], **kw)
    # hostile values get the workbench's errors, not numpy's (the frontier shares the checks)
    for settle, match in ((float("nan"), r"settle_s should lie in .*got \[nan\]"),
                          ("thirty", "settle_s should be settling times"),
                          ([], "settle_s should lie in")):
        for fn in (bias_disturbance_lower_bound, bias_disturbance_frontier):
            with pytest.raises(InputError, match=match):
                fn(plant, settle, **kw)
    with pytest.raises(InputError, match="bias should be one number per accelerometer; got a "
                                         "string"):
        bias_disturbance_lower_bound(plant, [10.0], **{**kw, "bias": "5, 3"})
    with pytest.raises(InputError, match="grid_s"):
        bias_disturbance_lower_bound(plant, [10.0], grid_s=-1.0, **kw)
    with pytest.raises(InputError, match="plant should be a Plant"):
        bias_disturbance_lower_bound("two-mass", [10.0], **kw)
    one_force = wb.chain_plant([1.0, 2.0], [2.0, 3.0], [0.1, 0.2], [[1.0], [0.0]], ts=TS)
    with pytest.raises(InputError, match="as many forces as accelerometers"):
        bias_disturbance_lower_bound(one_force, [10.0], **kw)
    # both forces on the first mass: D_acc singular, P_acc has no causal inverse
    same = wb.chain_plant([1.0, 2.0], [2.0, 3.0], [0.1, 0.2], [[1.0, 1.0], [0.0, 0.0]], ts=TS)
    with pytest.raises(AssumptionError, match="causal only when D_acc is invertible.*singular"):
        bias_disturbance_lower_bound(same, [10.0], **kw)


def test_a_ball_evaluation_that_does_not_close_claims_nothing(monkeypatch):
    """Where the eigenvector basis cannot be inverted in ball arithmetic (a defective matrix),
    the bound is 0 and the status says why, whatever the float64 dual says."""
    def singular(*args):
        raise ZeroDivisionError

    monkeypatch.setattr(limit_bound, "_ball_basis", singular)
    r = bias_disturbance_lower_bound(wb.two_mass_plant(ts=TS), [10.0], bias=[5.0, 3.0],
                                     horizon_s=40.0, grid_s=1.0)
    assert r.worse_lower == [0.0] and r.rms_lower_m == [[0.0, 0.0]]
    assert all("not proved" in st for st in r.status[0])
