"""Integral action on the biased measurement, beside the backward-path filter (Ref. [1]).

Writes ``reports/integral_action/``: ``report.md``/``report.html``, ``summary.json`` and a
figure.  Run with ``python -m studies.integral_action [--out DIR]``.

The paper's Ref. [1] shows that unknown sensor bias is not rejected by integral control.  Here
the LQG uses the accelerometers (a force disturbance σ_d in the design model, otherwise the
paper's LQG ignores them) and three controllers are compared on the true plant:

- ``G_bp``: the paper's architecture, backward-path filter with G_bp(1) = 0;
- ``integral``: no G_bp; the LQG state feedback is augmented with integrators of the estimated
  tracking error ``ẑ_pos = E₁ x̂`` (the estimate is built from the biased accelerations), with
  the gain from the control Riccati equation of the augmented model;
- ``plain``: no G_bp and no integrator.

Integral action makes the estimated error vanish at DC; the bias shifts the estimate, so it turns
into a steady offset of the true position: |G_sens,v(1)| ≠ 0, while G_bp keeps it at zero.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import control  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import workbench as wb  # noqa: E402
from workbench.reporting import environment, fmt, markdown_table, save_figure  # noqa: E402

try:
    from studies.paths import report_dir, write_outputs
except ImportError:  # pragma: no cover
    from paths import report_dir, write_outputs


@dataclass(frozen=True)
class Scenario:
    name: str = "integral_action"
    E_u: float = 1e-6
    eps: float = 1e-3
    force_noise: float = 1.0
    integral_weight: float = 1e-2
    duration_s: float = 200.0
    bias: tuple = (5.0, 3.0)


def integral_design(design: wb.LQGDesign, weight: float) -> wb.LQGDesign:
    """Augment `design`'s state feedback with integrators of the estimated tracking error.

    Control DARE of ``[x; x_i]`` with ``x_i⁺ = x_i + ℰ₁,pos x``, weight `weight` on ``x_i``; the
    estimator (L) is the design's own.  Controller states ``[x̂; x_i]``:
    ``x̂⁺ = (𝒜 + ℬK_x − L(𝒞 + 𝒟K_x)) x̂ + (ℬ − L𝒟) K_i x_i + L y``, ``x_i⁺ = x_i + ℰ₁,pos x̂``,
    ``u = K_x x̂ + K_i x_i``.
    """
    pr = design.problem
    n, m = pr.B.shape
    p = design.G_bp.noutputs
    E_pos = pr.E1[:p]
    A_i = np.block([[pr.A, np.zeros((n, p))], [E_pos, np.eye(p)]])
    B_i = np.vstack([pr.B, np.zeros((p, m))])
    Q_i = np.block([[pr.Q, np.zeros((n, p))], [np.zeros((p, n)), weight * np.eye(p)]])
    S_i = np.vstack([pr.S, np.zeros((p, m))])
    sol = wb.solve_dare(A_i, B_i, Q_i, pr.R, S_i, name="integral control")
    Kx, Ki = sol.K[:, :n], sol.K[:, n:]
    L = design.L
    A_c = np.block([[pr.A + pr.B @ Kx - L @ (pr.C + pr.D @ Kx), (pr.B - L @ pr.D) @ Ki],
                    [E_pos, np.eye(p)]])
    B_c = np.vstack([L, np.zeros((p, L.shape[1]))])
    C_c = np.hstack([Kx, Ki])
    ctrl = control.ss(A_c, B_c, C_c, np.zeros((m, L.shape[1])), pr.ts)
    return replace(design, controller=ctrl, K=sol.K,
                   settings={**design.settings, "integral_weight": weight})


def _dc_offset(plant, loop, sc, bias):
    run = wb.simulate_tracking(plant, loop, duration=sc.duration_s, bias=bias,
                               steady_window_s=40.0)  # 40 s: whole periods of both commands
    return run


def run(sc: Scenario) -> dict:
    plant = wb.two_mass_plant()
    ident = wb.identity_filter(2, plant.ts)
    with_gbp = wb.design_lqg(plant, E_u=sc.E_u, eps=sc.eps, force_noise=sc.force_noise)
    plain = wb.design_lqg(plant, G_bp=ident, E_u=sc.E_u, eps=sc.eps,
                          force_noise=sc.force_noise, require_gbp_zero_dc=False)
    integ = integral_design(plain, sc.integral_weight)
    rows = {}
    for key, d in (("G_bp", with_gbp), ("integral", integ), ("plain", plain)):
        loop = wb.close_loop(plant, d)
        biased = _dc_offset(plant, loop, sc, sc.bias)
        clean = _dc_offset(plant, loop, sc, (0.0, 0.0))
        g_r, g_v = loop.sensitivity_dc_gains()
        rows[key] = {"stable": loop.stable, "rho": loop.spectral_radius,
                     "G_sens_v_dc": np.abs(g_v).tolist(),
                     "G_sens_v_dc_max": float(np.abs(g_v).max()),
                     "predicted_offset_m": (g_v @ np.asarray(sc.bias)).tolist(),
                     "mean_error_with_bias_m": biased.steady_mean_error.tolist(),
                     "mean_error_without_bias_m": clean.steady_mean_error.tolist(),
                     "offset_from_bias_m": (biased.steady_mean_error
                                            - clean.steady_mean_error).tolist(),
                     "steady_rms_relative": biased.steady_rms_relative.tolist(),
                     "error_trace": (biased.y_pos - biased.r)[::200].tolist()}
    return {"scenario": asdict(sc), "designs": rows, "environment": environment()}


def _figure(out, sc, s):
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), layout="constrained", sharex=True)
    for key, color in (("G_bp", "C0"), ("integral", "C3"), ("plain", "C7")):
        e = np.asarray(s["designs"][key]["error_trace"])
        t = np.arange(e.shape[0]) * 0.2
        for i, ax in enumerate(axes):
            ax.plot(t, 1e3 * e[:, i], color=color, lw=0.8, label=key)
    for i, ax in enumerate(axes):
        ax.set_ylabel(f"m{i + 1}: y_pos − r (mm)")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[0].set_title("Tracking error with biases [5, 3] m/s², accelerometer feedback")
    axes[-1].set_xlabel("time (s)")
    save_figure(fig, out / "fig_integral.png")


def _report(sc, s) -> str:
    d = s["designs"]
    rows = [[key, "yes" if d[key]["stable"] else "no", fmt(d[key]["G_sens_v_dc_max"]),
             " / ".join(f"{1e3 * v:.3f}" for v in d[key]["offset_from_bias_m"]),
             " / ".join(f"{1e3 * v:.3f}" for v in d[key]["predicted_offset_m"]),
             " / ".join(f"{1e3 * v:.3f}" for v in d[key]["mean_error_without_bias_m"]),
             " / ".join(f"{100 * v:.2f} %" for v in d[key]["steady_rms_relative"])]
            for key in ("G_bp", "integral", "plain")]
    return "\n".join([
        "# Integral action against the backward-path filter", "",
        "Generated by `studies/integral_action.py`; every number is in `summary.json`. True "
        f"plant, E_u = {sc.E_u:g}, ε = {sc.eps:g}, force disturbance σ_d = {sc.force_noise:g} N "
        f"in the design model (so the LQG uses the accelerometers), integral weight "
        f"{sc.integral_weight:g}. Offsets: mean position error over the last 40 s (five periods "
        f"of both commands) of a {sc.duration_s:g} s run with the biases, minus the same without "
        "them; predicted: G_sens,v(1) times the bias.", "",
        markdown_table(["controller", "stable", "max |G_sens,v(1)|",
                        "offset from the bias m1 / m2 (mm)", "predicted (mm)",
                        "mean error without bias (mm)", "steady RMS error"], rows), "",
        "![integral](fig_integral.png)", "",
        "*Tracking error of the three controllers with both biases present from t = 0; the G_bp "
        "and plain curves coincide within the run (blue under grey).*", "",
        "Integral action on the estimated error reduces the mean error without bias (m1 / m2: "
        + " / ".join(f"{1e3 * v:.2f}" for v in d["integral"]["mean_error_without_bias_m"])
        + " mm against "
        + " / ".join(f"{1e3 * v:.2f}" for v in d["plain"]["mean_error_without_bias_m"])
        + " mm without it), but the bias shifts the estimate and becomes a steady offset of the "
        "true position, equal to its DC prediction G_sens,v(1) v: the conclusion of Ref. [1]. "
        "The backward-path filter makes the DC gain zero to round-off "
        f"({fmt(d['G_bp']['G_sens_v_dc_max'])}), yet within this {sc.duration_s:g} s run its "
        "measured offset is as large as without it: the LQG nearly cancels G_bp's zero with a "
        "controller pole of time constant ~1e4 s (paper study), so with accelerometer feedback "
        "Proposition 2.1 holds only asymptotically, over hours.", "",
        "## Reproducibility", "", "No random numbers. Python "
        f"{s['environment']['python']}; "
        + ", ".join(f"{k} {v}" for k, v in s["environment"]["packages"].items()) + ".", ""])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    sc = Scenario()
    out = args.out if args.out is not None else report_dir(sc.name)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    s = run(sc)
    _figure(out, sc, s)
    write_outputs(out, s, _report(sc, s))
    print(f"wrote {out} in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
