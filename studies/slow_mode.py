"""The closed loop's slowest mode: where it comes from, what it does, and how to move it.

Writes ``reports/slow_mode/``: ``report.md``/``report.html``, ``summary.json`` and two figures.
Run with ``python -m studies.slow_mode [--out DIR]``.  Designs on the true plant (so that the
effect of the design choices is not mixed with identification error), E_u = 1e-6.

1. Origin.  The estimator sees the command only as ``r + ε w`` with ``r = W_r w_r`` and
   ``W_r(z) = (z − 1)/((z − a)(z − b))``.  Near z = 1, ``|W_r| ≈ |z − 1| / ((1 − a)(1 − b))``;
   the Kalman filter places a pole where the model's output is as small as the noise, so the
   pole sits at ``1 − ε (1 − a)(1 − b)`` (= 1 − 2.5e-9 for ε = 1e-3).  The ε sweep checks it.
2. Effect.  A command with a small constant part is tracked only as fast as that mode: a 1 cm
   offset on top of the paper's sinusoids.
3. Moving it.  A grid over the W_r zero, ε, the G_bp pole and the force-disturbance intensity of
   the design model (``force_noise``), each loop checked for |G_sens,v(1)| ≤ 1e-10 and for its
   tracking of the paper's commands; the fastest admissible design is reported.
"""

from __future__ import annotations

import argparse
import itertools
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import workbench as wb  # noqa: E402
from workbench.filters import diagonal_filter  # noqa: E402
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


@dataclass(frozen=True)
class Scenario:
    name: str = "slow_mode"
    E_u: float = 1e-6
    wr_poles: tuple = (0.995, 0.9995)
    eps_sweep: tuple = (1e-3, 1e-2, 1e-1, 1.0)
    offset_m: float = 0.01
    offset_duration_s: float = 120.0
    grid_wr_zero: tuple = (1.0, 0.999)
    grid_eps: tuple = (1e-3, 1e-1, 1.0)
    grid_gbp_pole: tuple = (0.99, 0.9)
    grid_force_noise: tuple = (0.0, 10.0, 100.0, 1000.0)
    sim_duration_s: float = 60.0
    gsv_bound: float = 1e-10
    tracking_bound: float = 0.03


def _wr(zero, sc, ts):
    return diagonal_filter(np.poly([zero]), np.poly(list(sc.wr_poles)), 2, ts)


def _loop(plant, sc, *, wr_zero=1.0, eps=1e-3, gbp_pole=0.99, force_noise=0.0):
    design = wb.design_lqg(plant, W_r=_wr(wr_zero, sc, plant.ts), E_u=sc.E_u, eps=eps,
                           G_bp=wb.paper_backward_path_filter(2, plant.ts, pole=gbp_pole),
                           force_noise=force_noise)
    return design, wb.close_loop(plant, design)


def run(sc: Scenario) -> dict:
    plant = wb.two_mass_plant()
    a, b = sc.wr_poles
    origin = []
    for eps in sc.eps_sweep:
        _, cl = _loop(plant, sc, eps=eps)
        m = cl.slow_modes[0]
        origin.append({"eps": eps, "one_minus_rho": 1 - cl.spectral_radius,
                       "predicted": eps * (1 - a) * (1 - b), "block": m.dominant_block,
                       "time_constant_s": m.time_constant_s})
    # Effect: the paper's commands plus a constant offset on m1.
    _, cl = _loop(plant, sc)
    t = np.arange(int(round(sc.offset_duration_s / plant.ts))) * plant.ts
    r = np.column_stack([0.5 * np.sin(2 * np.pi * 0.25 * t) + sc.offset_m,
                         np.sin(2 * np.pi * 0.125 * t)])
    import control

    resp = control.forced_response(cl.system, T=t, U=np.hstack([r, np.tile([5.0, 3.0],
                                                                           (t.size, 1)),
                                                         np.zeros((t.size, plant.n_inputs))]).T)
    y = np.asarray(resp.outputs)[2:4].T  # y_pos
    err = y - r
    # 8 s windows hold whole periods of both sinusoids (4 s and 8 s), so the mean is the DC part.
    window = int(round(8.0 / plant.ts))
    offset_err = [float(np.mean(err[k:k + window, 0])) for k in range(0, t.size - window + 1,
                                                                      window)]
    effect = {"mean_error_m1_per_8s": offset_err, "offset_m": sc.offset_m}
    # Design grid.
    grid = []
    for wz, eps, gp, fn in itertools.product(sc.grid_wr_zero, sc.grid_eps, sc.grid_gbp_pole,
                                             sc.grid_force_noise):
        try:
            _, cl = _loop(plant, sc, wr_zero=wz, eps=eps, gbp_pole=gp, force_noise=fn)
        except wb.WorkbenchError as err:
            grid.append({"wr_zero": wz, "eps": eps, "gbp_pole": gp, "force_noise": fn,
                         "error": str(err)[:120]})
            continue
        m = cl.slow_modes[0]
        grid.append({"wr_zero": wz, "eps": eps, "gbp_pole": gp, "force_noise": fn,
                     "rho": cl.spectral_radius, "time_constant_s": m.time_constant_s,
                     "block": m.dominant_block,
                     "G_sens_v_dc": float(np.abs(cl.sensitivity_dc_gains()[1]).max()),
                     "error": None})
    ok = [g for g in grid if not g["error"] and g["G_sens_v_dc"] <= sc.gsv_bound]
    ok.sort(key=lambda g: g["time_constant_s"])
    for g in ok[:6]:
        _, cl = _loop(plant, sc, wr_zero=g["wr_zero"], eps=g["eps"], gbp_pole=g["gbp_pole"],
                      force_noise=g["force_noise"])
        run_ = wb.simulate_tracking(plant, cl, duration=sc.sim_duration_s)
        g["steady_rms_relative"] = run_.steady_rms_relative.tolist()
    best = next((g for g in ok if "steady_rms_relative" in g
                 and max(g["steady_rms_relative"]) <= sc.tracking_bound), None)
    return {"scenario": asdict(sc), "origin": origin, "effect": effect, "grid": grid,
            "best": best, "plant_slowest_time_constant_s":
                float(-plant.ts / np.log(max(abs(np.linalg.eigvals(plant.A))))),
            "environment": environment()}


def _figures(out, sc, s):
    o = s["origin"]
    fig, ax = plt.subplots(figsize=(6, 3.6), layout="constrained")
    eps = [r["eps"] for r in o]
    ax.loglog(eps, [r["one_minus_rho"] for r in o], "o", label="measured 1 − ρ(closed loop)")
    ax.loglog(eps, [r["predicted"] for r in o], "k--", label="ε (1 − a)(1 − b)")
    ax.set_xlabel("ε (measurement-noise weight)")
    ax.set_ylabel("1 − |λ_slowest|")
    ax.set_title("The slowest closed-loop pole against ε (W_r zero at z = 1)")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    save_figure(fig, out / "fig_origin.png")
    e = s["effect"]["mean_error_m1_per_8s"]
    fig, ax = plt.subplots(figsize=(6, 3.4), layout="constrained")
    ax.plot(8 * np.arange(len(e)) + 4, 100 * np.asarray(e), "o-")
    ax.axhline(-100 * sc.offset_m, color="k", ls=":", lw=1, label="−offset (nothing tracked)")
    ax.set_xlabel("time (s), 8 s windows (whole periods of both commands)")
    ax.set_ylabel("mean error of m1 (cm)")
    ax.set_title(f"A {100 * sc.offset_m:g} cm constant in the command: the error drifts")
    ax.legend(fontsize=8)
    save_figure(fig, out / "fig_offset.png")


def _report(sc, s) -> str:
    o, grid, best = s["origin"], s["grid"], s["best"]
    rows = [[fmt(r["eps"]), fmt(r["one_minus_rho"]), fmt(r["predicted"]),
             fmt(r["time_constant_s"]), r["block"]] for r in o]
    ok = sorted([g for g in grid if not g["error"] and g["G_sens_v_dc"] <= sc.gsv_bound],
                key=lambda g: g["time_constant_s"])
    grows = [[g["wr_zero"], fmt(g["eps"]), g["gbp_pole"], fmt(g["force_noise"]),
              fmt(g["time_constant_s"]), g["block"], fmt(g["G_sens_v_dc"]),
              " / ".join(f"{100 * v:.2f} %" for v in g["steady_rms_relative"])
              if "steady_rms_relative" in g else "—"] for g in ok[:10]]
    e = s["effect"]["mean_error_m1_per_8s"]
    lines = [
        "# The slowest closed-loop mode", "",
        "Generated by `studies/slow_mode.py`; every number is in `summary.json`. Designs on the "
        f"true plant, E_u = {sc.E_u:g}.", "",
        "## Where it comes from", "",
        "The estimator sees the command only through r + ε w with W_r(z) = (z − 1)/((z − a)(z − "
        "b)). Near z = 1 the model's output is |z − 1|/((1 − a)(1 − b)) times its input, and the "
        "Kalman filter places a pole where that is as small as the noise weight ε: at "
        "1 − ε (1 − a)(1 − b). Measured against that prediction:", "",
        markdown_table(["ε", "1 − ρ measured", "ε (1 − a)(1 − b)", "time constant (s)",
                        "mode lives in"], rows), "",
        "![origin](fig_origin.png)", "",
        "*The slowest pole's distance from the unit circle against ε (dots) and the prediction "
        "(dashed).*", "",
        "## What it does", "",
        f"The paper's commands plus a {100 * sc.offset_m:g} cm constant on m1, "
        f"{sc.offset_duration_s:g} s, both biases: the mean error of m1 over successive 8 s "
        f"windows (whole periods of both sinusoids) goes from {100 * e[0]:.2f} cm to "
        f"{100 * e[-1]:.2f} cm, a steady drift rather than a settling error. W_r has a zero at "
        "z = 1, so a constant command is impossible for the design model; the controller's "
        "estimate of the W_r state, whose pole is within 2.5e-9 of z = 1, acts as an integrator "
        "of that unexplained constant, and the force it commands ramps with it.", "",
        "![offset](fig_offset.png)", "",
        "*Mean tracking error of m1 over 8 s windows; dotted: the error if the offset were "
        "ignored completely.*", "",
        "## Moving it", "",
        f"Grid: W_r zero {list(sc.grid_wr_zero)}, ε {list(sc.grid_eps)}, G_bp pole "
        f"{list(sc.grid_gbp_pole)}, force_noise {list(sc.grid_force_noise)} "
        f"({len(grid)} designs). The fastest designs with |G_sens,v(1)| ≤ {sc.gsv_bound:g}:", "",
        markdown_table(["W_r zero", "ε", "G_bp pole", "force_noise", "slowest τ (s)",
                        "lives in", "|G_sens,v(1)|", f"tracking, {sc.sim_duration_s:g} s"],
                       grows), "",
        "The plant's own slowest mode has τ = "
        f"{fmt(s['plant_slowest_time_constant_s'])} s. Without a force disturbance in the design "
        "model the controller does not feed back the accelerometers (see the paper study), so "
        "the loop cannot be faster than the plant: moving W_r's zero to 0.999 removes the 4e5 s "
        "mode, the next one (the controller's estimate of the G_bp state) gets faster with a "
        "larger ε and a faster G_bp pole until it reaches the plant's time constant (table), "
        "and only feedback (force_noise > 0) goes below it. Too much of it breaks the tracking "
        "(the rows near 77 %).", "",
    ]
    if best:
        lines += [f"Fastest admissible design that also tracks within "
                  f"{100 * sc.tracking_bound:g} %: W_r zero {best['wr_zero']}, ε = "
                  f"{fmt(best['eps'])}, G_bp pole {best['gbp_pole']}, force_noise = "
                  f"{fmt(best['force_noise'])}: slowest τ = {fmt(best['time_constant_s'])} s, "
                  f"|G_sens,v(1)| = {fmt(best['G_sens_v_dc'])}.", ""]
    else:
        lines += ["No design on the grid meets both the bias bound and the tracking bound.", ""]
    lines += ["## Reproducibility", "", "No random numbers. Python "
              f"{s['environment']['python']}; "
              + ", ".join(f"{k} {v}" for k, v in s["environment"]["packages"].items()) + ".", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    sc = Scenario()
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
