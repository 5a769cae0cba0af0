"""Drifting bias: where Proposition 2.1's constant-bias guarantee stops protecting the position.

Writes ``reports/bias_drift/``: ``report.md``/``report.html``, ``summary.json`` and figures.
Run with ``python -m studies.bias_drift [--out DIR] [--seed N]``.

Designs on the true plant (E_u = 1e-6), so that only the bias acts:

- ``paper``: the paper's standard problem (ε = 1e-3, no force disturbance).  It does not feed
  back the accelerometers (see the paper study), so no bias of any shape reaches the position.
- ``feedback``: the same with a force disturbance σ_d = 1 N in the design model, so the
  estimator uses the accelerometers, and G_bp protects the position from a constant bias.
- ``feedback, no G_bp``: as ``feedback`` with G_bp = I: the baseline Proposition 2.1 improves on.

Biases: the paper's constant [5, 3] m/s² plus a ramp of increasing rate, or plus a random walk of
increasing intensity (seeded); and a bias step at t = 20 s.  G_bp has one zero at z = 1: it blocks
a constant but turns a ramp into a constant, so a drifting bias leaves an error proportional to
the drift rate.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import workbench as wb  # noqa: E402
from workbench.reporting import (  # noqa: E402
    environment,
    fmt,
    markdown_table,
    save_figure,
)

try:
    from studies.paths import report_dir, write_outputs
except ImportError:  # pragma: no cover
    from paths import report_dir, write_outputs

DESIGNS = (("paper", "paper (no accelerometer feedback)", 0.0, True),
           ("feedback", "feedback (σ_d = 1 N), G_bp", 1.0, True),
           ("feedback_no_gbp", "feedback (σ_d = 1 N), no G_bp", 1.0, False))


@dataclass(frozen=True)
class Scenario:
    name: str = "bias_drift"
    seed: int = 7
    E_u: float = 1e-6
    eps: float = 1e-3
    duration_s: float = 60.0
    steady_window_s: float = 10.0
    bias: tuple = (5.0, 3.0)
    ramp_rates: tuple = (0.0, 1e-4, 1e-3, 1e-2, 1e-1, 1.0)  # m/s² per s, both channels
    walk_stds: tuple = (0.0, 1e-3, 1e-2, 1e-1, 1.0)  # m/s² per sqrt(s)
    step_time_s: float = 20.0
    step_duration_s: float = 120.0


def _loops(sc, plant):
    out = {}
    for key, _, fn, gbp in DESIGNS:
        g = wb.paper_backward_path_filter(2, plant.ts) if gbp else wb.identity_filter(2,
                                                                                      plant.ts)
        d = wb.design_lqg(plant, G_bp=g, E_u=sc.E_u, eps=sc.eps, force_noise=fn,
                          require_gbp_zero_dc=gbp)
        out[key] = wb.close_loop(plant, d)
    return out


def _err(plant, loop, sc, bias, duration=None):
    run = wb.simulate_tracking(plant, loop, duration=duration or sc.duration_s, bias=bias,
                               steady_window_s=sc.steady_window_s)
    return run


def run(sc: Scenario) -> dict:
    plant = wb.two_mass_plant()
    loops = _loops(sc, plant)
    n = int(round(sc.duration_s / plant.ts))
    ramp_rows, walk_rows = [], []
    for rate in sc.ramp_rates:
        bias = wb.bias_signal(n, plant.ts, sc.bias, ramp=(rate, rate))
        row = {"rate": rate}
        for key in loops:
            r = _err(plant, loops[key], sc, bias)
            row[key] = {"steady_rms_relative": r.steady_rms_relative.tolist(),
                        "steady_mean_error": r.steady_mean_error.tolist()}
        ramp_rows.append(row)
    for std in sc.walk_stds:
        rng = np.random.default_rng(sc.seed)
        bias = wb.bias_signal(n, plant.ts, sc.bias, walk_std=std, rng=rng)
        row = {"walk_std": std}
        for key in loops:
            r = _err(plant, loops[key], sc, bias)
            row[key] = {"steady_rms_relative": r.steady_rms_relative.tolist()}
        walk_rows.append(row)
    # Drift rate at which the worse tracking error doubles (log interpolation).
    doubling = {}
    for key in loops:
        base = max(ramp_rows[0][key]["steady_rms_relative"])
        errs = [max(r[key]["steady_rms_relative"]) for r in ramp_rows]
        rate = None
        for k in range(1, len(errs)):
            if errs[k] >= 2 * base:
                r0, r1 = max(sc.ramp_rates[k - 1], sc.ramp_rates[1] / 10), sc.ramp_rates[k]
                e0, e1 = max(errs[k - 1], 1e-300), errs[k]
                w = (np.log(2 * base) - np.log(e0)) / (np.log(e1) - np.log(e0))
                rate = float(np.exp(np.log(r0) + w * (np.log(r1) - np.log(r0))))
                break
        doubling[key] = rate
    # Bias step: difference between the runs with and without the step.
    ns = int(round(sc.step_duration_s / plant.ts))
    t = np.arange(ns) * plant.ts
    step = np.where(t[:, None] >= sc.step_time_s, np.asarray(sc.bias)[None, :], 0.0)
    steps = {}
    for key in loops:
        a = _err(plant, loops[key], sc, step, duration=sc.step_duration_s)
        b = _err(plant, loops[key], sc, np.zeros_like(step), duration=sc.step_duration_s)
        dy = a.y_pos - b.y_pos
        peak = float(np.abs(dy).max())
        settle = None
        if peak > 0:
            outside = np.where(np.abs(dy).max(axis=1) > 0.02 * peak)[0]
            settle = (float(t[outside[-1]] - sc.step_time_s) if outside.size
                      and outside[-1] < ns - 1 else None)
        steps[key] = {"peak_m": peak, "final_m": np.abs(dy[-1]).tolist(),
                      "settling_time_s": settle, "dy": dy[::100].tolist()}
    return {"scenario": asdict(sc), "ramp": ramp_rows, "walk": walk_rows,
            "doubling_rate": doubling, "step": steps, "environment": environment()}


def _figures(out, sc, s):
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), layout="constrained")
    rates = np.asarray(sc.ramp_rates)
    stds = np.asarray(sc.walk_stds)
    for key, label, *_ in DESIGNS:
        axes[0].loglog(np.maximum(rates, rates[1] / 10),
                       [100 * max(r[key]["steady_rms_relative"]) for r in s["ramp"]], "o-",
                       label=label)
        axes[1].semilogx(np.maximum(stds, stds[1] / 10),
                       [100 * max(r[key]["steady_rms_relative"]) for r in s["walk"]], "o-",
                       label=label)
    axes[0].set_xlabel("bias ramp rate (m/s² per s; leftmost point: no ramp)")
    axes[1].set_xlabel("random-walk intensity (m/s²/√s; leftmost point: none)")
    for ax in axes:
        ax.set_ylabel("worse steady RMS error (%)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[0].set_title("Ramp bias on top of [5, 3] m/s²")
    axes[1].set_title(f"Random-walk bias (seed {sc.seed})")
    save_figure(fig, out / "fig_drift.png")
    fig, ax = plt.subplots(figsize=(7, 3.6), layout="constrained")
    for key, label, *_ in DESIGNS:
        dy = np.asarray(s["step"][key]["dy"])
        tt = np.arange(dy.shape[0]) * 0.1
        ax.plot(tt, 1e3 * dy[:, 0], label=f"{label}, m1")
    ax.axvline(sc.step_time_s, color="k", ls=":", lw=1)
    ax.set_xlabel("time (s); dotted: bias step [5, 3] m/s²")
    ax.set_ylabel("position change of m1 (mm)")
    ax.set_title("Response of the position to a bias step")
    ax.legend(fontsize=7)
    save_figure(fig, out / "fig_step.png")


def _gbp_gap(s) -> float:
    rows = s["ramp"] + s["walk"]
    return max(abs(a - b) for r in rows for a, b in zip(
        r["feedback"]["steady_rms_relative"], r["feedback_no_gbp"]["steady_rms_relative"],
        strict=True))


def _report(sc, s) -> str:
    def pct(r):
        return " / ".join(f"{100 * v:.2f} %" for v in r["steady_rms_relative"])

    head = ["ramp rate (m/s² per s)"] + [label for _, label, *_ in DESIGNS]
    ramp = [[fmt(r["rate"])] + [pct(r[k]) for k, *_ in DESIGNS] for r in s["ramp"]]
    walk = [[fmt(r["walk_std"])] + [pct(r[k]) for k, *_ in DESIGNS] for r in s["walk"]]
    dbl = [[label, fmt(s["doubling_rate"][k]) if s["doubling_rate"][k] else
            f"not within {fmt(max(sc.ramp_rates))}"] for k, label, *_ in DESIGNS]
    st = [[label, fmt(s["step"][k]["peak_m"] * 1e3), fmt(max(s["step"][k]["final_m"]) * 1e3),
           fmt(s["step"][k]["settling_time_s"]) if s["step"][k]["settling_time_s"] is not None
           else f"> {sc.step_duration_s - sc.step_time_s:g}"] for k, label, *_ in DESIGNS]
    return "\n".join([
        "# Drifting bias", "",
        "Generated by `studies/bias_drift.py`; every number is in `summary.json`. Steady RMS "
        f"error over the last {sc.steady_window_s:g} s of {sc.duration_s:g} s, paper commands, "
        "m1 / m2, in % of each amplitude; designs on the true plant.", "",
        "## Ramp", "", markdown_table(head, ramp), "",
        "## Random walk", "", markdown_table(["walk intensity (m/s²/√s)"] + head[1:], walk), "",
        "![drift](fig_drift.png)", "",
        "*Worse of the two steady RMS errors against the drift rate (left) and the random-walk "
        "intensity (right), log scales.*", "",
        "## Drift rate at which the tracking error doubles", "",
        markdown_table(["design", "ramp rate (m/s² per s)"], dbl), "",
        "The paper's design is immune to every drift because it never uses the accelerometers. "
        "With accelerometer feedback the bias reaches the position, and the error grows with "
        "the drift rate. G_bp makes no visible difference within these runs (largest difference "
        f"between the two feedback columns: {fmt(_gbp_gap(s))} of an amplitude): its "
        "protection is asymptotic, because the LQG nearly cancels its zero at z = 1 with a "
        "controller pole (time constant ~1e4 s, paper study), and a ramp passes its single zero "
        "as a constant anyway.", "",
        "## Bias step", "",
        markdown_table(["design", "peak position change (mm)", "final change (mm)",
                        "settling time to 2 % of the peak (s)"], st), "",
        "![step](fig_step.png)", "",
        "*Change of m1's position caused by a bias step at t = "
        f"{sc.step_time_s:g} s (difference of runs with and without it).*", "",
        "A bias step moves the feedback designs by "
        f"{fmt(s['step']['feedback']['peak_m'] * 1e3)} mm and has not settled "
        f"{sc.step_duration_s - sc.step_time_s:g} s later "
        f"({fmt(max(s['step']['feedback']['final_m']) * 1e3)} mm left): it rings at the plant's "
        "first mode (0.1 Hz, barely damped by this feedback) around a mean offset that G_bp "
        "removes only over hours. The "
        f"paper's design moves by {fmt(s['step']['paper']['peak_m'] * 1e3)} mm, round-off of its "
        "accelerometer gain.", "",
        "## Reproducibility", "",
        f"Seed of the random walks: {sc.seed}. Python {s['environment']['python']}; "
        + ", ".join(f"{k} {v}" for k, v in s["environment"]["packages"].items()) + ".", ""])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--seed", type=int, default=Scenario.seed)
    args = parser.parse_args(argv)
    sc = Scenario(seed=args.seed)
    out = args.out if args.out is not None else report_dir(sc.name)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    s = run(sc)
    _figures(out, sc, s)
    write_outputs(out, s, _report(sc, s))
    print(f"wrote {out} in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
