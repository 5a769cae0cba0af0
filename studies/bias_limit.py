"""The bias–disturbance limit: how far any linear controller can reject a force with biased
accelerometers, for a given bias-step settling time.

Writes ``reports/bias_limit/``: ``report.md``/``report.html``, ``summary.json`` and a figure.
Run with ``python -m studies.bias_limit [--out DIR] [--quick]``.

Issue 13 asks one controller for two things on the paper's two-mass plant: a position RMS under
a 1 N white force at least 10× below the paper design's (which does not feed back, so: 10×
below the open loop), and positions back within 1 mm 30 s after the biases [5, 3] m/s² appear
as a step.  For every linear controller ``T_v P_acc = T_d − P_pos``
(:func:`workbench.limits.bias_disturbance_identity`): rejecting a force passes a bias as a
double integral.  The study measures (1) the identity on the study's designs, (2) where the
open loop's position RMS lies in frequency, and (3) the best force rejection for each settling
time over every stabilizing linear controller (:func:`workbench.limits.bias_disturbance_frontier`,
a cone program over the Youla parameter on several Laguerre bases), and (4) what no linear
controller can do: proved lower bounds of the same ratio
(:func:`workbench.limit_bound.bias_disturbance_lower_bound`, a Lagrange dual evaluated in ball
arithmetic).
"""

from __future__ import annotations

import argparse
import itertools
import string
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import workbench as wb  # noqa: E402
from workbench.limit_bound import bias_disturbance_lower_bound  # noqa: E402
from workbench.limits import _freq, bias_disturbance_frontier, bias_disturbance_identity  # noqa: E402
from workbench.reporting import environment, fmt, markdown_table, save_figure  # noqa: E402

try:
    from studies.paths import report_dir, write_outputs
except ImportError:  # pragma: no cover
    from paths import report_dir, write_outputs


@dataclass(frozen=True)
class Scenario:
    name: str = "bias_limit"
    bias: tuple = (5.0, 3.0)
    within_m: float = 1e-3
    horizon_s: float = 300.0
    target_ratio: float = 0.1
    target_settle_s: float = 30.0
    settle_s: tuple = (10.0, 20.0, 30.0, 60.0, 120.0)
    # Laguerre bases of Q: (time constants, functions per set, settling times to solve)
    bases: tuple = (((0.02, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0), 4, None),
                    ((0.02, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0), 8, None),
                    ((0.01, 0.03, 0.1, 0.3, 1.0, 2.0, 4.0, 8.0, 16.0, 30.0), 8, (30.0,)),
                    ((0.01, 0.03, 0.1, 0.3, 1.0, 2.0, 4.0, 8.0, 16.0, 30.0), 16, (30.0,)))
    n_freq: int = 3000
    # the proved lower bound: settling times and the spacing of the constraint's times
    bound_settle_s: tuple = (10.0, 20.0, 30.0, 60.0, 120.0)
    bound_grid_s: float = 0.25
    # the settling time from which the bound stops excluding the target, to this resolution
    crossing_tol_s: float = 0.5
    band_edges_hz: tuple = (0.005, 0.01, 0.02, 0.05, 0.1, 0.2)
    identity_freqs_hz: tuple = (1e-3, 0.01, 0.1, 0.26, 1.0, 10.0, 100.0)
    # designs whose identity residual is measured (E_u, σ_d), on the paper's identified model
    lqg: tuple = ((1e-6, 0.0), (1e-6, 1.0), (1e-6, 10.0))
    id_duration_s: float = 20.0
    id_seed: int = 1


QUICK = dict(settle_s=(30.0,), horizon_s=150.0, n_freq=1500,
             bases=(((0.1, 1.0, 5.0), 2, None),), lqg=((1e-6, 1.0),),
             bound_settle_s=(30.0,), bound_grid_s=1.0, crossing_tol_s=0.0)


def band_budget(plant, edges_hz, target_ratio: float, n_freq: int = 20000) -> dict:
    """Open-loop position RMS under the white force (σ = 1 per sample) below each edge, and the
    frequency below which the open loop alone holds `target_ratio` of the total RMS."""
    f = np.concatenate([[0.0], np.logspace(-5, np.log10(0.5 / plant.ts), n_freq)])
    theta = 2 * np.pi * f * plant.ts
    w = np.gradient(theta) / np.pi
    P = _freq(plant.A, plant.B, plant.C_pos, np.zeros((plant.n_outputs, plant.n_inputs)),
              np.exp(1j * theta))
    cum = np.cumsum(w[:, None] * np.sum(np.abs(P) ** 2, axis=2), axis=0)
    rms = np.sqrt(cum)
    fill = [float(f[np.searchsorted(rms[:, i], target_ratio * rms[-1, i])])
            for i in range(rms.shape[1])]
    return {"edges_hz": list(edges_hz), "total_m": rms[-1].tolist(),
            "below_m": [rms[np.searchsorted(f, e)].tolist() for e in edges_hz],
            "fill_hz": fill}


def residual_budget(result, k, plant, edges_hz, n_freq: int = 8000) -> dict:
    """The same budget for answer `k` of a frontier: RMS of T_d below each edge."""
    f = np.concatenate([[0.0], np.logspace(-5, np.log10(0.5 / plant.ts), n_freq)])
    theta = 2 * np.pi * f * plant.ts
    w = np.gradient(theta) / np.pi
    Td = result.disturbance_response(k, f, plant)
    cum = np.cumsum(w[:, None] * np.sum(np.abs(Td) ** 2, axis=2), axis=0)
    return {"total_m": np.sqrt(cum[-1]).tolist(),
            "below_m": [np.sqrt(cum[np.searchsorted(f, e)]).tolist() for e in edges_hz]}


def run(sc: Scenario) -> dict:
    t0 = time.perf_counter()
    plant = wb.two_mass_plant()
    data = wb.simulate_experiment(plant, duration=sc.id_duration_s, seed=sc.id_seed,
                                  force_std=1.0, bias=sc.bias)
    model = wb.identify_inertance(data.u, data.y_acc, plant.ts, 4)
    comp = wb.compliance_from_inertance(model)
    identity = []
    for E_u, sd in sc.lqg:
        d = wb.design_lqg(model, comp, E_u=E_u, force_noise=sd)
        identity.append({"label": f"LQG, E_u = {E_u:g}, σ_d = {sd:g} N",
                         "residual": bias_disturbance_identity(plant, d, sc.identity_freqs_hz)})
    frontiers = []
    for taus, nf, only in sc.bases:
        settle = sc.settle_s if only is None else tuple(s for s in only)
        r = bias_disturbance_frontier(plant, list(settle), bias=sc.bias, within_m=sc.within_m,
                                      horizon_s=sc.horizon_s, time_constants=taus,
                                      n_functions=nf, n_freq=sc.n_freq)
        row = {"time_constants": list(taus), "n_functions": nf,
               "n_basis": len(taus) * nf, **{k: getattr(r, k) for k in (
                   "settle_s", "ratio", "program_ratio", "rms_m", "step_after_m", "status",
                   "solve_s", "rounds", "step_traces", "open_loop_rms_m")}}
        row["residual_budget"] = [
            residual_budget(r, k, plant, sc.band_edges_hz) if r.coefficients[k] else None
            for k in range(len(r.settle_s))]
        f = np.logspace(-3, 1, 400)
        row["Td_curves"] = [
            np.linalg.norm(r.disturbance_response(k, f, plant), axis=2).tolist()
            if r.coefficients[k] else None for k in range(len(r.settle_s))]
        row["curve_freqs_hz"] = f.tolist()
        frontiers.append(row)
    lb = bias_disturbance_lower_bound(plant, list(sc.bound_settle_s), bias=sc.bias,
                                      within_m=sc.within_m, horizon_s=sc.horizon_s,
                                      grid_s=sc.bound_grid_s)
    lower = {k: getattr(lb, k) for k in ("settle_s", "ratio_lower", "worse_lower", "rms_lower_m",
                                          "open_loop_rms_m", "dual_value", "radius", "status",
                                          "solve_s")}
    lower["crossing"] = crossing(plant, sc, lb) if sc.crossing_tol_s > 0 else None
    f = np.logspace(-3, 1, 400)
    P = _freq(plant.A, plant.B, plant.C_pos, np.zeros((2, 2)),
              np.exp(2j * np.pi * f * plant.ts))
    return {"scenario": asdict(sc), "identity": identity, "lower_bound": lower,
            "budget": band_budget(plant, sc.band_edges_hz, sc.target_ratio),
            "open_loop_curve": np.linalg.norm(P, axis=2).tolist(), "frontiers": frontiers,
            "feedback_design": feedback_design_points(),
            "elapsed_s": time.perf_counter() - t0, "environment": environment()}


def crossing(plant, sc, lb) -> dict | None:
    """Bisection on the settling time between two of `lb`'s points that bracket the target
    ratio: the last time at which the proved bound still excludes it and the first at which
    it does not, `sc.crossing_tol_s` apart."""
    pts = list(zip(lb.settle_s, lb.worse_lower, strict=True))
    pairs = [(a, b) for a, b in itertools.pairwise(pts) if a[1] > sc.target_ratio >= b[1]]
    if not pairs:
        return None
    (lo, r_lo), (hi, r_hi) = pairs[0]
    steps = []
    while hi - lo > sc.crossing_tol_s:
        mid = 0.5 * (lo + hi)
        r = bias_disturbance_lower_bound(plant, [mid], bias=sc.bias, within_m=sc.within_m,
                                         horizon_s=sc.horizon_s,
                                         grid_s=sc.bound_grid_s).worse_lower[0]
        steps.append([mid, r])
        if r > sc.target_ratio:
            lo, r_lo = mid, r
        else:
            hi, r_hi = mid, r
    return {"excluded_up_to_s": lo, "ratio_there": r_lo, "not_excluded_from_s": hi,
            "ratio_from": r_hi, "steps": steps}


def settled(s, row, k) -> bool:
    """Whether answer k of a frontier row keeps the bound in the 5 ms simulation."""
    from workbench.limits import EXCHANGE_TOL

    # (float(): summary.json writes a NaN as the string "nan")
    return bool(float(row["step_after_m"][k]) <= s["scenario"]["within_m"] * (1 + EXCHANGE_TOL))


def best_at(s, settle) -> tuple[dict, int] | tuple[None, None]:
    """The frontier row and index with the lowest checked ratio at `settle`, among the
    answers whose simulated step response keeps the bound."""
    best = (None, None, np.inf)
    for row in s["frontiers"]:
        for k, st in enumerate(row["settle_s"]):
            r = float(row["ratio"][k])
            if st == settle and np.isfinite(r) and settled(s, row, k) and r < best[2]:
                best = (row, k, r)
    return best[0], best[1]


def _first_reaching(s, target) -> float | None:
    """The shortest settling time at which a frontier answer keeps the bound with a ratio at
    most `target`."""
    times = [row["settle_s"][k] for row in s["frontiers"] for k in range(len(row["settle_s"]))
             if np.isfinite(float(row["ratio"][k])) and settled(s, row, k)
             and float(row["ratio"][k]) <= target]
    return min(times) if times else None


def _both_positions(lb, j) -> float:
    """The bound of both positions' RMS together at settling time j: each mass's bound holds
    for every controller at once."""
    return float(np.sqrt(np.sum(np.square(lb["rms_lower_m"][j]))
                         / np.sum(np.square(lb["open_loop_rms_m"]))))


def bound_at(s, settle) -> float | None:
    """The proved lower bound of the worse mass's ratio at `settle`, if it was computed."""
    lb = s.get("lower_bound")
    if not lb or settle not in lb["settle_s"]:
        return None
    return float(lb["worse_lower"][lb["settle_s"].index(settle)])


def _figure(out, sc, s):
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.4), layout="constrained")
    ax = axes[0]
    for row in s["frontiers"]:
        ok = [k for k, r in enumerate(row["ratio"]) if np.isfinite(r) and settled(s, row, k)]
        ax.plot([row["settle_s"][k] for k in ok], [1 / row["ratio"][k] for k in ok], "o-",
                label=f"{row['n_basis']} Laguerre functions "
                      f"({len(row['time_constants'])} sets × {row['n_functions']})")
    pts = [x for x in s.get("feedback_design", []) if x["within_s"] is not None]
    if pts:
        ax.plot([x["within_s"] for x in pts], [x["rejection"] for x in pts], "kx", ms=8,
                label="LMI designs (feedback-design study)")
    lb = s.get("lower_bound")
    if lb and any(x > 0 for x in lb["worse_lower"]):
        proved = sorted([(t, x) for t, x in zip(lb["settle_s"], lb["worse_lower"], strict=True)]
                        + [tuple(p) for p in (lb.get("crossing") or {}).get("steps", [])])
        ts_ = [t for t, x in proved if x > 0]
        top = [1 / x for t, x in proved if x > 0]
        ax.plot(ts_, top, "k--", lw=1.2, label="proved: no linear controller above")
        ax.fill_between(ts_, top, 10 / sc.target_ratio, color="0.6", alpha=0.25, lw=0)
    ax.plot([sc.target_settle_s], [1 / sc.target_ratio], "r*", ms=14, label="issue 13's target")
    ax.set_xlabel("bias step: within 1 mm from (s after the step)")
    ax.set_xlim(0, max(130.0, *[x["within_s"] + 10 for x in pts]) if pts else 130.0)
    ax.set_ylabel("best rejection: open-loop / closed-loop RMS")
    ax.set_ylim(0, 1.2 / sc.target_ratio)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("Best rejection found and proved limit")
    row, k = best_at(s, sc.target_settle_s)
    f = np.asarray(s["frontiers"][0]["curve_freqs_hz"])
    ax = axes[1]
    P = np.asarray(s["open_loop_curve"])
    ax.loglog(f, P[:, 1], color="0.4", label="open loop (paper design)")
    if row is not None:
        ax.loglog(f, np.asarray(row["Td_curves"][k])[:, 1], color="C3",
                  label=f"best with settling {sc.target_settle_s:g} s")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("‖row of m2 in T_d‖ (m/N)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("Force to position of m2")
    ax = axes[2]
    if row is not None:
        x = np.asarray(row["step_traces"][k])
        t = np.arange(x.shape[0]) * 0.1
        ax.plot(t, 1e3 * x[:, 0], label="m1")
        ax.plot(t, 1e3 * x[:, 1], label="m2")
        ax.axvline(sc.target_settle_s, color="k", ls=":", lw=1)
        ax.axhspan(-1, 1, color="0.85", zorder=0)
        ax.set_yscale("symlog", linthresh=1.0)
        ax.set_xlim(0, 120)
    ax.set_xlabel("time after the bias step (s)")
    ax.set_ylabel("position (mm)")
    ax.legend(fontsize=7)
    ax.set_title("Its bias step response (grey: ±1 mm)")
    save_figure(fig, out / "fig_limit.png")


TEMPLATE = string.Template("""\
# The bias–disturbance limit: how far a linear controller can go

Generated by `studies/bias_limit.py`; every number is in `summary.json`. True two-mass
plant (t_s = 1 ms); white force of 1 N per sample on both inputs; the bias step
$bias m/s²; "settling" is the time after the step from which both positions stay within
$within mm.

## Why there is a trade-off

For the loop of Fig. 2 with any linear controller u = F y_acc + C_r r (F = C_y G_bp), the
force-to-position map T_d and the bias-to-position map T_v satisfy T_v P_acc = T_d − P_pos:
the accelerometers cannot tell a bias from the acceleration P_acc d of a force d, so wherever
a controller rejects a force (T_d ≪ P_pos) it passes the bias as −P_pos P_acc⁻¹ ≈ −1/s², a
double integral. Rejecting the force down to a frequency f makes a bias step look like a drift
lasting about 1/(2πf). On the study's designs (the paper's identified model, closed around the
true plant) the identity holds to round-off:

$identity_table

## Where the force moves the masses

Open-loop position RMS under the white force below each frequency (the paper design does not
feed back, so this is the paper design's; issue 13 asks 10× less: $target_rms mm):

$budget_table

## The best rejection for each settling time

Every stabilizing controller of this stable plant is a Youla parameter Q (T_d = P_pos(I +
Q P_acc), T_v = P_pos Q, G_bp(1) = 0 being Q(1) = 0). With Q on a basis of discrete Laguerre
functions, the lowest worse-mass ratio RMS(T_d)/RMS(P_pos) with the bias step response within
$within mm after the settling time (constrained every 0.25 s up to $horizon s; where the 5 ms
simulation of an answer leaves the bound between those points, the grid's bound is lowered by
the overshoot and the program solved again: "rounds") is a
second-order cone program (`workbench.limits.bias_disturbance_frontier`, Clarabel). Every
answer is a controller that exists: its ratio is recomputed by the Stein equation on the
realized loop, its step response simulated every 5 ms ("after", below).

$frontier_table

An answer whose simulated step response still leaves the bound by more than 0.1 % (a later
round failed) is listed but not counted as settled in the figure and the conclusions; where the
program's own ratio differs from the checked one by more than 1 % the status says so (the
frequency grid was fooled), and the checked value is the one reported.

![limit](fig_limit.png)

*Left: the best rejection found against the settling time, for each basis (crosses: the LMI
designs of the feedback-design study); the dashed line is the proved limit of the next section
(shaded: what no linear controller reaches); the star is issue 13's target. Middle: the m2 row of
T_d for the best controller that settles in $target_settle s, against the open loop (in this
run it moves the masses more than the open loop above about 0.5 Hz, where little of the RMS
lies). Right: its bias step response.*

$residual_text

## What no linear controller can do

The answers above are controllers, so they bound the best rejection from one side only. From
the other side: with D_acc invertible, the identity gives the bias-to-position row of mass i
as T_v,i = (T_d,i − P_pos,i) P_acc⁻¹, so the bias step response of mass i is a linear function
of the impulse response of the row T_d,i alone. Keeping only what that says (mass i within
$within mm at the times of a $grid s grid from the settling time to $horizon s; nothing about
the other mass, the controller's stability, Q(1) = 0, or the times between and after) leaves
a minimum-norm problem whose Lagrange dual bounds RMS_i(T_d) from below for **every linear
time-invariant controller**, of any order, designed with any knowledge of the plant
(`workbench.limit_bound.bias_disturbance_lower_bound`: multipliers from a cone program, the
bound then evaluated in 128-bit ball arithmetic on the plant's float64 matrices, the open
loop's RMS enclosed the same way). On a coarse-sampled plant the tests solve the relaxed
problem's primal directly and meet the bound to 1e-6.

$bound_table

$both_text

$crossing_text

## What this shows

$conclusion

## Reproducibility

Identification seed $id_seed (the feedback-design study's model); no other random numbers.
Run time $elapsed s. $env
""")


def _report(sc, s) -> str:
    bud = s["budget"]
    target = [1e3 * sc.target_ratio * v for v in bud["total_m"]]
    budget_rows = [[f"{e:g} Hz", " / ".join(f"{1e3 * v:.1f}" for v in below),
                    " / ".join(f"{100 * v / t:.0f} %" for v, t in zip(below, bud["total_m"],
                                                                       strict=True))]
                   for e, below in zip(bud["edges_hz"], bud["below_m"], strict=True)]
    budget_rows.append(["all", " / ".join(f"{1e3 * v:.1f}" for v in bud["total_m"]), "100 %"])
    frontier_rows = []
    for row in s["frontiers"]:
        for k, st in enumerate(row["settle_s"]):
            ok = np.isfinite(row["ratio"][k])
            frontier_rows.append([
                f"{row['n_basis']} ({len(row['time_constants'])} × {row['n_functions']})",
                f"{st:g}", fmt(row["ratio"][k]) if ok else "—",
                f"{1 / row['ratio'][k]:.2f}×" if ok else "—",
                fmt(row["program_ratio"][k]) if ok else "—",
                " / ".join(f"{1e3 * v:.1f}" for v in row["rms_m"][k]) if ok else "—",
                f"{1e3 * row['step_after_m'][k]:.3f}" if ok else "—",
                row["status"][k], str(row["rounds"][k]), f"{row['solve_s'][k]:.0f}"])
    row, k = best_at(s, sc.target_settle_s)
    residual_text = ""
    if row is not None:
        rb = row["residual_budget"][k]
        residual_text = (
            f"Where the best controller that settles in {sc.target_settle_s:g} s leaves its "
            "RMS (m1 / m2, mm, below each frequency): " + "; ".join(
                f"{e:g} Hz: " + " / ".join(f"{1e3 * v:.1f}" for v in below)
                for e, below in zip(bud["edges_hz"], rb["below_m"], strict=True))
            + "; all: " + " / ".join(f"{1e3 * v:.1f}" for v in rb["total_m"]) + " mm.")
    bound_rows = []
    lb = s.get("lower_bound")
    for j, st in enumerate(lb["settle_s"] if lb else []):
        found = best_at(s, st)
        rb = (float(found[0]["ratio"][found[1]]) if found[0] is not None else None)
        worse = lb["worse_lower"][j]
        both = _both_positions(lb, j)
        bound_rows.append([
            f"{st:g}", " / ".join(f"{x:.4f}" for x in lb["ratio_lower"][j]), f"{both:.4f}",
            f"{1 / worse:.2f}×" if worse > 0 else "—",
            f"{rb:.3f} ({1 / rb:.2f}×)" if rb is not None else "—",
            " / ".join(f"{v:.4g} ± {r:.1g}" for v, r in zip(lb["dual_value"][j],
                                                          lb["radius"][j], strict=True)),
            ", ".join(sorted(set(lb["status"][j]))), f"{lb['solve_s'][j]:.0f}"])
    bound_table = markdown_table(
        ["settling (s)", "proved: ratio ≥ (m1 / m2)", "both positions' RMS together ≥",
         "so rejection (worse mass) at most",
         "best found: ratio (rejection)", "dual value ± ball radius (m², m1 / m2)",
         "dual status", "time (s)"], bound_rows) if bound_rows else "(not computed)"
    both_text = ""
    if lb and sc.target_settle_s in lb["settle_s"]:
        j = lb["settle_s"].index(sc.target_settle_s)
        worst = int(np.argmax(lb["ratio_lower"][j]))
        both = _both_positions(lb, j)
        weaker = max(min(lb["ratio_lower"][j]), both)
        both_text = (
            "Each mass's bound holds for every controller at once, so the RMS of both positions "
            f"together is bounded by them too (third column). At {sc.target_settle_s:g} s it "
            f"is m{worst + 1}'s bound ({lb['ratio_lower'][j][worst]:.4f}) that decides: issue "
            f"13 asks {1 / sc.target_ratio:g}× on each position; the other mass alone "
            f"({min(lb['ratio_lower'][j]):.4f}) and both together ({both:.4f}) have weaker "
            "bounds" + (f", which do not exclude {1 / sc.target_ratio:g}×."
                        if weaker <= sc.target_ratio else "."))
    cr = lb.get("crossing") if lb else None
    crossing_text = (
        f"Where the bound stops excluding {1 / sc.target_ratio:g}× (bisection on the settling "
        f"time to {sc.crossing_tol_s:g} s): at {cr['excluded_up_to_s']:.3f} s it is still a ratio "
        f"of at least {cr['ratio_there']:.4f}, at {cr['not_excluded_from_s']:.3f} s "
        f"{cr['ratio_from']:.4f}. So no linear controller rejects the force "
        f"{1 / sc.target_ratio:g}× unless the bias step may take more than "
        f"{cr['excluded_up_to_s']:.3f} s to settle within {1e3 * sc.within_m:g} mm; the bound "
        "being a relaxation, the time actually needed may be longer" + (
            f" (of the settling times tried, the controllers found reach it from {reach:g} s)."
            if (reach := _first_reaching(s, sc.target_ratio)) is not None else
            " (no controller found reaches it at the settling times tried).")
        if cr else "")
    best = [r for r in s["frontiers"] for x in r["ratio"] if np.isfinite(x)]
    conclusion = _conclusion(sc, s, row, k, target) if best else "No answer was found."
    env = s["environment"]
    return TEMPLATE.substitute(
        bias=list(sc.bias), within=f"{1e3 * sc.within_m:g}", horizon=f"{sc.horizon_s:g}",
        target_settle=f"{sc.target_settle_s:g}",
        target_rms=" / ".join(f"{v:.1f}" for v in target),
        identity_table=markdown_table(
            ["design", "max ‖T_v P_acc − (T_d − P_pos)‖ / ‖P_pos‖ over "
             + ", ".join(f"{f:g}" for f in sc.identity_freqs_hz) + " Hz"],
            [[r["label"], fmt(r["residual"])] for r in s["identity"]]),
        budget_table=markdown_table(["below", "RMS m1 / m2 (mm)", "share of the total"],
                                    budget_rows),
        frontier_table=markdown_table(
            ["basis (sets × functions)", "settling (s)", "ratio (checked)", "rejection",
             "ratio (program)", "RMS m1 / m2 (mm)", "after: max |x| (mm)", "status",
             "rounds", "solve (s)"], frontier_rows),
        residual_text=residual_text, conclusion=conclusion, id_seed=sc.id_seed,
        bound_table=bound_table, grid=f"{sc.bound_grid_s:g}", crossing_text=crossing_text,
        both_text=both_text,
        elapsed=f"{s['elapsed_s']:.0f}",
        env=f"Python {env['python']}; " + ", ".join(
            f"{a} {b}" for a, b in env["packages"].items()) + ".")


def _conclusion(sc, s, row, k, target) -> str:
    bud = s["budget"]
    parts = []
    if row is not None:
        ratio = row["ratio"][k]
        peak = float(np.abs(np.asarray(row["step_traces"][k])).max())
        at = [(r["n_basis"], r["ratio"][r["settle_s"].index(sc.target_settle_s)])
              for r in s["frontiers"] if sc.target_settle_s in r["settle_s"]]
        at = [(n, x) for n, x in at if np.isfinite(x)]  # (shown whether settled or not)
        reached = ratio <= sc.target_ratio
        proved = bound_at(s, sc.target_settle_s)
        if reached:
            verdict = "the pair of targets is reachable by a linear controller on this plant."
        elif proved is not None and proved > sc.target_ratio:
            verdict = (f"{100 * (1 / ratio) / (1 / sc.target_ratio):.0f} % of the way, and no "
                       f"linear controller gets further than {1 / proved:.2f}×: the proved "
                       f"bound is a ratio of at least {proved:.4f}, so "
                       f"{1 / sc.target_ratio:g}× with {sc.target_settle_s:g} s of settling is "
                       "impossible on this plant, whatever the design method.")
        else:
            verdict = (f"{100 * (1 / ratio) / (1 / sc.target_ratio):.0f} % of the way. The "
                       "numbers are achievable (each is a controller, checked), not the "
                       f"infimum, and the proved bound ({proved:.4f}) does not exclude "
                       f"{1 / sc.target_ratio:g}×." if proved is not None else
                       f"{100 * (1 / ratio) / (1 / sc.target_ratio):.0f} % of the way (no "
                       "proved bound at this settling time).")
        parts.append(
            f"With the bias step settled within {1e3 * sc.within_m:g} mm from "
            f"{sc.target_settle_s:g} s, the best controller found rejects the force "
            f"{1 / ratio:.2f}× (ratio {ratio:.3f}, worse mass, {row['n_basis']} Laguerre "
            f"functions); issue 13 asks {1 / sc.target_ratio:g}×: " + verdict
            + f" Its bias step response peaks at {peak:.1f} m before it settles.")
        if len(at) > 1:
            parts.append("By basis at this settling time: " + ", ".join(
                f"{x:.3f} ({n} functions)" for n, x in sorted(at)) + ".")
    longest = max(sc.settle_s)
    vals = [r["ratio"][k] for r in s["frontiers"] if longest in r["settle_s"]
            for k in [r["settle_s"].index(longest)]
            if np.isfinite(r["ratio"][k]) and settled(s, r, k)]
    if vals and longest != sc.target_settle_s:
        parts.append(f"With {longest:g} s of settling: {1 / min(vals):.2f}×.")
    fills = bud["fill_hz"]
    parts.append(
        "Why it is hard: the open loop alone puts the whole "
        f"{1 / sc.target_ratio:g}× budget (" + " / ".join(f"{t:.1f}" for t in target)
        + " mm) below " + " / ".join(f"{f:.3f}" for f in fills) + " Hz (m1 / m2), so a "
        "controller that meets it rejects the force, without amplifying it, from about there "
        "up; by the identity it then passes a bias step as a double integral over that band, "
        "a drift with time constants of order 1/(2πf) = "
        + " / ".join(f"{1 / (2 * np.pi * f):.0f}" for f in fills) + " s, and the settling "
        "constraint has to shape that drift.")
    fd = s.get("feedback_design")
    if fd:
        parts.append(
            "The LMI designs of `reports/feedback_design/` (H2 with a pole region; its "
            "committed run) reach " + ", ".join(
                f"{x['rejection']:.2f}× with {x['within_s']:.0f} s" if x["within_s"] is not None
                else f"{x['rejection']:.2f}× without settling in the run" for x in fd)
            + "." + ((" The best controller found here does better at "
                      f"{sc.target_settle_s:g} s ({1 / row['ratio'][k]:.2f}×): an H2 cost with "
                      "a pole region does not ask for the bias step's settling, a constraint on "
                      "the step response in time does.")
                     if row is not None and 1 / row["ratio"][k] > max(x["rejection"]
                                                                     for x in fd) else ""))
    return " ".join(parts)


def feedback_design_points() -> list:
    """The LMI designs' (rejection, settling) in the feedback-design study's summary, if any."""
    import json

    path = report_dir("feedback_design") / "summary.json"
    if not path.exists():
        return []
    ds = json.loads(path.read_text())["designs"]
    try:
        from studies.feedback_design import rejection
    except ImportError:  # pragma: no cover
        from feedback_design import rejection
    paper = ds.get("paper", {})
    out = []
    for key, r in sorted(ds.items()):
        if key.startswith("lmi") and r.get("stable") and paper.get("disturbance_position_rms"):
            rej = rejection(paper, r)
            out.append({"label": r["label"], "rejection": rej, "within_s": r["step_within_s"]})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--from-summary", action="store_true",
                    help="re-render the report and figure from the folder's summary.json, with "
                         "the LMI designs' points read again from reports/feedback_design/ "
                         "(no frontier is computed)")
    args = ap.parse_args(argv)
    sc = Scenario() if not args.quick else replace(Scenario(), **QUICK)
    out = args.out if args.out is not None else report_dir(sc.name)
    out.mkdir(parents=True, exist_ok=True)
    if args.from_summary:
        from workbench.reporting import read_json

        s = read_json(out / "summary.json")
        s["feedback_design"] = feedback_design_points()
    else:
        s = run(sc)
    _figure(out, sc, s)
    write_outputs(out, s, _report(sc, s))
    print(f"re-rendered {out} from its summary" if args.from_summary else
          f"wrote {out} in {s['elapsed_s']:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
