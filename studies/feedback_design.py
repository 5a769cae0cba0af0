"""Controllers that use their accelerometers: the paper's LQG, the LQG with a force disturbance,
and LMI designs with a pole region, side by side.

Writes ``reports/feedback_design/``: ``report.md``/``report.html``, ``summary.json`` and figures.
Run with ``python -m studies.feedback_design [--out DIR] [--quick]``.

Every design is made on the model identified from the paper's record (the paper study's
experiment: 20 s, seed 1, order 4) and closed around the true two-mass plant.  Measured for
each: tracking RMS on the paper's commands with the biases [5, 3] m/s² present from t = 0;
position RMS under a white force disturbance of 1 N per sample on both inputs (seeded); the
response to the paper's biases appearing as a step (peak, and the time after which the
position stays within 1 mm); a bias ramp; the slowest closed-loop modes and where they live;
peak and RMS force; robust stability over ±1, ±5, ±9, ±10 % on m1, m2, k1, k2 (the
parameter-dependent certificate on the vertex loops, and a grid of the physical box); solve
time.
"""

from __future__ import annotations

import argparse
import string
import time
from dataclasses import asdict, dataclass, field

import matplotlib

matplotlib.use("Agg")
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
    name: str = "feedback_design"
    # identification: the paper study's experiment
    id_duration_s: float = 20.0
    id_seed: int = 1
    id_force_std: float = 1.0
    id_bias: tuple = (5.0, 3.0)
    order: int = 4
    # evaluation
    bias: tuple = (5.0, 3.0)
    track_duration_s: float = 60.0
    steady_window_s: float = 10.0
    force_std: float = 1.0
    force_seed: int = 3
    force_duration_s: float = 100.0
    force_skip_s: float = 20.0
    step_time_s: float = 10.0
    step_duration_s: float = 90.0
    within_m: float = 1e-3
    ramp_rate: float = 1e-2  # m/s² per s on both channels, on top of [5, 3]
    # designs
    paper_E_u: float = 1e-6
    lqg: tuple = ((1e-6, 1.0), (1e-6, 10.0), (1e-4, 1.0))  # (E_u, σ_d N)
    # LMI designs: (tau_max s, σ_d N, W_b gain, W_b pole, E_u, ε); the command model shared
    lmi: tuple = ((10.0, 1.0, 0.1, 0.999, 1e-6, 1e-3), (10.0, 30.0, 0.03, 0.9995, 1e-6, 1e-3),
                  (3.0, 30.0, 0.03, 0.9995, 1e-6, 1e-3), (10.0, 1.0, 0.1, 0.999, 1e-4, 0.1),
                  (10.0, 1.0, 0.1, 0.999, 1e-1, 0.1), (3.0, 1.0, 0.1, 0.999, 1e-1, 0.1))
    # multi-model synthesis (workbench.robust_synthesis): (key of the design it starts from,
    # spread on m1, m2, k1, k2, at most this many iterations, H2 budget)
    multi_model: tuple = (("lmi_tau10_sd1_Eu0.1", 0.1, 2, 4.0),
                          ("lmi_tau3_sd1_Eu0.1", 0.175, 2, 4.0))
    lmi_W_r_cutoff_hz: float = 5.0
    # the cross-check: unconstrained H2 synthesis against the LQG on the paper problem (σ_d)
    crosscheck_force_noise: float = 1.0
    # ... at these control weights too (the paper's E_u first): how far the SDP gets with
    # cheaper control
    crosscheck_E_u: tuple = (1e-6, 1e-4, 1e-3, 1e-2, 1e-1)
    # robustness
    spreads: tuple = (0.01, 0.05, 0.09, 0.1)
    grid_points: dict = field(default_factory=lambda: {0.01: 4, 0.05: 6, 0.09: 8, 0.1: 10})
    own_spread_points: int = 10  # a multi-model design is also gridded at its own spread
    issue_spread: float = 0.1  # always certified when the grid finds it stable
    certify: bool = True
    certificate_time_limit_s: float = 400.0
    # random members of the vertex loops' hull where a certificate is not found (a search for
    # an unstable member, which would show that no certificate of that hull exists)
    hull_samples: int = 4000
    hull_seed: int = 0


QUICK = dict(track_duration_s=20.0, steady_window_s=5.0, force_duration_s=30.0,
             force_skip_s=10.0, step_duration_s=40.0, lmi=((10.0, 1.0, 0.1, 0.999, 1e-6, 1e-3),),
             lqg=((1e-6, 1.0),), spreads=(0.05,), grid_points={0.05: 3}, certify=False,
             crosscheck_force_noise=None, multi_model=())


def identified_model(sc: Scenario, plant):
    data = wb.simulate_experiment(plant, duration=sc.id_duration_s, seed=sc.id_seed,
                                  force_std=sc.id_force_std, bias=sc.id_bias)
    model = wb.identify_inertance(data.u, data.y_acc, plant.ts, sc.order)
    return model, wb.compliance_from_inertance(model)


def designs(sc: Scenario, model, comp, ts) -> dict:
    """Every design of the study: key → (label, design, solve time)."""
    out = {}
    t0 = time.perf_counter()
    out["paper"] = ("paper LQG", wb.design_lqg(model, comp, E_u=sc.paper_E_u),
                    time.perf_counter() - t0)
    for E_u, sd in sc.lqg:
        t0 = time.perf_counter()
        d = wb.design_lqg(model, comp, E_u=E_u, force_noise=sd)
        key = f"lqg_sd{sd:g}" + ("" if E_u == sc.paper_E_u else f"_Eu{E_u:g}")
        out[key] = (f"LQG, σ_d = {sd:g} N" + ("" if E_u == sc.paper_E_u else f", E_u = {E_u:g}"),
                    d, time.perf_counter() - t0)
    W_r = wb.smoothed_reference_filter(2, ts, cutoff_hz=sc.lmi_W_r_cutoff_hz)
    for tau, sd, gain, pole, E_u, eps in sc.lmi:
        t0 = time.perf_counter()
        d = wb.design_lmi(model, comp, E_u=E_u, eps=eps, force_noise=sd, tau_max=tau, W_r=W_r,
                          W_b=wb.default_bias_filter(2, ts, gain=gain, pole=pole))
        extra = "" if (E_u, eps) == (1e-6, 1e-3) else f", E_u = {E_u:g}, ε = {eps:g}"
        out[f"lmi_tau{tau:g}_sd{sd:g}_Eu{E_u:g}"] = (
            f"LMI, τ_max = {tau:g} s, σ_d = {sd:g} N, W_b {gain:g}/(z − {pole:g}){extra}", d,
            time.perf_counter() - t0)
    return out


def crosscheck(sc: Scenario, model, comp) -> dict | None:
    """Unconstrained H2 synthesis against the LQG on the paper problem with σ_d, at the paper's
    E_u (the top-level entries) and at each E_u of ``crosscheck_E_u`` (``sweep``)."""
    if sc.crosscheck_force_noise is None:
        return None
    from workbench.lmi_synthesis import h2_norm
    from workbench.stability import design_closed_loop

    sweep = []
    for E_u in dict.fromkeys((sc.paper_E_u, *sc.crosscheck_E_u)):
        lqg = wb.design_lqg(model, comp, E_u=E_u, force_noise=sc.crosscheck_force_noise)
        loop = design_closed_loop(lqg)
        h_lqg = h2_norm(loop.A, loop.B, loop.C)
        row = {"E_u": E_u, "force_noise": sc.crosscheck_force_noise, "lqg_h2": h_lqg,
               "lqg_spectral_radius": float(max(abs(np.linalg.eigvals(np.asarray(loop.A))))),
               "lqg_C_c_norm": float(np.linalg.norm(lqg.C_c, 2))}
        try:
            t0 = time.perf_counter()
            d = wb.design_lmi(model, comp, E_u=E_u, force_noise=sc.crosscheck_force_noise,
                              reconstruction_margin=0.0)
            row.update(lmi_h2=d.h2, lmi_bound=d.h2_bound, status=d.status,
                       reconstruction=d.settings["reconstruction"],
                       reconstructions=d.conditioning["reconstructions"],
                       solve_s=time.perf_counter() - t0,
                       h2_relative_gap=d.h2 / h_lqg - 1,
                       bound_relative_gap=d.h2_bound / h_lqg - 1)
        except wb.WorkbenchError as err:
            row.update(error=str(err))
        sweep.append(row)
    return {**sweep[0], "sweep": sweep}


def _crosscheck_table(sweep: list) -> str:
    head = ["E_u", "LQG H2", "LQG loop: 1 − radius", "LQG ‖C_c‖", "LMI bound", "LMI controller",
            "solver", "solve (s)"]
    rows = []
    for r in sweep:
        lmi = (["failed: " + r["error"], "", "", ""] if "error" in r else
               [f"{r['lmi_bound']:.8g} ({r['bound_relative_gap']:+.2e})",
                f"{r['lmi_h2']:.8g} ({r['h2_relative_gap']:+.2e})", r["status"],
                f"{r['solve_s']:.0f}"])
        rows.append([f"{r['E_u']:g}", f"{r['lqg_h2']:.8g}",
                     f"{1 - r['lqg_spectral_radius']:.2e}", f"{r['lqg_C_c_norm']:.3g}", *lmi])
    return markdown_table(head, rows) if rows else ""


def _reconstructions(checks: dict) -> str:
    """How each controller reconstruction of the cross-check closed the design loop."""
    names = {"exact": "the exact one, through (I − XY)⁻¹", "observer": "the observer form"}
    # (summary.json stores a non-finite number as a string)
    return "; ".join(f"{names.get(k, k)}: spectral radius {float(v['spectral_radius']):.10f}"
                     + (f", H2 {float(v['h2']):.6g}" if np.isfinite(float(v["h2"])) else "")
                     for k, v in checks.items())


def _time_within(dy, t, t0, bound):
    """Seconds after t0 from which |dy| stays below bound (None: not within the run)."""
    outside = np.where(np.abs(dy).max(axis=1) > bound)[0]
    if not outside.size:
        return 0.0
    if outside[-1] >= dy.shape[0] - 1:
        return None
    return float(max(t[outside[-1] + 1] - t0, 0.0))


def exact_disturbance_rms(cl, plant, force_std: float) -> list:
    """Steady-state position RMS under the white force, exactly: σ times the H2 norm of each
    position's row of the loop's force input (the simulation above only estimates it: over its
    80 s the paper design's comes out 5 % high, the modes' correlation times being tens of
    seconds)."""
    from workbench.lmi_synthesis import h2_norm

    S = cl.system
    p, m = plant.n_outputs, plant.n_inputs
    A, B, C, D = (np.asarray(M, dtype=float) for M in (S.A, S.B, S.C, S.D))
    d = slice(2 * p, 2 * p + m)  # inputs [r; v; d], outputs [z_pos; y_pos; ...]
    return [float(force_std * h2_norm(A, B[:, d], C[p + i:p + i + 1], D[p + i:p + i + 1, d]))
            for i in range(p)]


def rejection(paper: dict, r: dict) -> float:
    """Worse position's force rejection against the paper design (exact RMS)."""
    return min(a / b for a, b in zip(paper["disturbance_position_exact"],
                                      r["disturbance_position_exact"], strict=True))


def evaluate(sc: Scenario, plant, design) -> dict:
    ts, p, m = plant.ts, plant.n_outputs, plant.n_inputs
    cl = wb.close_loop(plant, design)
    out: dict = {"spectral_radius": cl.spectral_radius,
           "slow_modes": [{"time_constant_s": s.time_constant_s, "where": s.dominant_block}
                          for s in cl.slow_modes[:3]]}
    # The controller's one-step reaction to its own force through the accelerometers'
    # feedthrough: a mass error δ leaves about δ times this in the loop at every sample.
    c = design.controller
    one_step = (np.asarray(c.C) @ np.asarray(c.B)[:, :p] @ np.asarray(design.G_bp.D)
                @ plant.D_acc)
    out["one_step_gain"] = float(max(abs(np.linalg.eigvals(one_step))))
    dc = wb.closed_loop.bias_dc_gain(plant, design)
    out["G_sens_v_dc"] = dc["structural"]
    out["G_sens_v_dc_loop"] = dc["loop"]
    if cl.spectral_radius >= 1:
        out["stable"] = False
        return out
    out["stable"] = True
    trk = wb.simulate_tracking(plant, cl, duration=sc.track_duration_s, bias=sc.bias,
                               steady_window_s=sc.steady_window_s)
    out["tracking_rms_relative"] = trk.steady_rms_relative.tolist()
    out["force_peak"] = float(np.abs(trk.u).max())
    out["force_rms"] = np.sqrt(np.mean(trk.u ** 2, axis=0)).tolist()
    quiet = [wb.Sinusoid(0.0, 0.1)] * p
    n = int(round(sc.force_duration_s / ts))
    f = sc.force_std * np.random.default_rng(sc.force_seed).standard_normal((n, m))
    dist = wb.simulate_tracking(plant, cl, duration=sc.force_duration_s, bias=np.zeros(p),
                                force=f, commands=quiet, steady_window_s=1.0)
    keep = dist.t >= sc.force_skip_s
    out["disturbance_position_rms"] = np.sqrt(np.mean(dist.y_pos[keep] ** 2, axis=0)).tolist()
    out["disturbance_position_exact"] = exact_disturbance_rms(cl, plant, sc.force_std)
    out["disturbance_force_rms"] = np.sqrt(np.mean(dist.u[keep] ** 2, axis=0)).tolist()
    ns = int(round(sc.step_duration_s / ts))
    t = np.arange(ns) * ts
    step = np.where(t[:, None] >= sc.step_time_s, np.asarray(sc.bias)[None, :], 0.0)
    run = wb.simulate_tracking(plant, cl, duration=sc.step_duration_s, bias=step,
                               commands=quiet, steady_window_s=1.0)
    dy = run.y_pos
    out["step_peak_m"] = float(np.abs(dy).max())
    out["step_within_s"] = _time_within(dy, t, sc.step_time_s, sc.within_m)
    out["step_final_m"] = float(np.abs(dy[-1]).max())
    out["step_trace"] = dy[::100].tolist()
    out["disturbance_trace"] = dist.y_pos[::100].tolist()
    ramp = wb.bias_signal(ns, ts, sc.bias, ramp=(sc.ramp_rate,) * p)
    rr = wb.simulate_tracking(plant, cl, duration=sc.step_duration_s, bias=ramp,
                              steady_window_s=sc.steady_window_s)
    out["ramp_tracking_rms_relative"] = rr.steady_rms_relative.tolist()
    out["ramp_mean_error_m"] = rr.steady_mean_error.tolist()
    return out


def robustness(sc: Scenario, plant, design) -> list:
    rows = []
    nominal = wb.robust.loop_matrix(plant, design)
    spreads = sorted(set(sc.spreads) | ({design.spread} if isinstance(design, wb.RobustDesign)
                                        else set()))
    for spread in spreads:
        points = sc.grid_points.get(spread, sc.own_spread_points)
        grid = wb.grid_stability(design, plant, spread, points=points)
        rows.append(dict(spread=spread, grid_stable=grid.stable, grid_points=grid.n_points,
                         grid_max_radius=grid.max_radius, grid_unstable=grid.n_unstable,
                         grid_worst=grid.worst,
                         grid_worst_eigenvalue=[grid.worst_eigenvalue.real,
                                                grid.worst_eigenvalue.imag],
                         grid_s=grid.elapsed_s))
    stable = [row for row in rows if row["grid_stable"]]
    # Certificates (16 vertex loops of 18-20 states: minutes each with Clarabel, under a time
    # limit) from the largest spread the grid found stable down, until one is certified: the
    # largest certified spread of the design (at most two tried), and the issue's ±10 % when
    # the grid finds it stable and a larger spread was certified (a multi-model design's own).
    if not sc.certify:
        return rows
    for row in reversed(stable[-2:]):
        _certify(sc, plant, design, nominal, row)
        if row["certified"]:
            break
    for row in stable:
        if abs(row["spread"] - sc.issue_spread) < 1e-12 and "certified" not in row:
            _certify(sc, plant, design, nominal, row)
    return rows


def _certify(sc: Scenario, plant, design, nominal, row: dict) -> None:
    """The parameter-dependent certificate at `row`'s spread (under the time limit) and, where
    it is not found, a sample of the vertex loops' hull; written into `row`."""
    verts = [wb.robust.loop_matrix(pl, design)
             for pl in wb.plant_polytope(row["spread"], plant=plant)]
    t0 = time.perf_counter()
    try:
        with wb.certificates.time_limit(sc.certificate_time_limit_s):
            cert = wb.certify_robust_stability(verts, nominal=nominal, ts=plant.ts)
        row.update(certified=cert.certified, verdict=cert.verdict, margin=cert.margin,
                   min_eig=cert.min_eig, certificate_s=cert.solve_s,
                   common_states=cert.common_states)
    except wb.TimeLimitError:
        row.update(certified=False, verdict=f"time limit ({sc.certificate_time_limit_s:g} s)"
                   " reached", certificate_s=time.perf_counter() - t0)
    if not row["certified"]:
        # is the matrix polytope itself unstable somewhere?
        hull = wb.sample_hull(verts, samples=sc.hull_samples, seed=sc.hull_seed)
        row.update(hull_stable=hull.stable, hull_max_radius=hull.max_radius,
                   hull_samples=hull.n_samples, hull_unstable=hull.n_unstable)


def run(sc: Scenario) -> tuple[dict, dict]:
    """The summary and the designs (key → (label, design, solve time))."""
    plant = wb.two_mass_plant()
    model, comp = identified_model(sc, plant)
    ds = designs(sc, model, comp, plant.ts)
    for start_key, spread, iterations, budget in sc.multi_model:
        label0, d0, _ = ds[start_key]
        t0 = time.perf_counter()
        r = wb.design_multi_model(d0, plant, spread, iterations=iterations, h2_slack=budget)
        ds[f"mm_{start_key}_{spread:g}"] = (f"multi-model ±{100 * spread:g} % from {label0}", r,
                                            time.perf_counter() - t0)
    out = {}
    for key, (label, d, solve_s) in ds.items():
        row = {"label": label, "solve_s": solve_s, **evaluate(sc, plant, d)}
        if isinstance(d, wb.LMIDesign):
            row.update(h2=d.h2, h2_bound=d.h2_bound, status=d.status, lmi_solve_s=d.solve_s,
                       region_radius=d.region_radius, design_radius=d.spectral_radius,
                       in_region=d.in_region, lmi_margins=d.lmi_margins,
                       conditioning=d.conditioning)
        if isinstance(d, wb.RobustDesign):
            row.update(h2=d.h2, h2_start=d.h2_start, multi_model_certified=d.certified,
                       multi_model_verdict=d.certificate.verdict, spread=d.spread,
                       history=d.history, design_radius=d.spectral_radius)
        row["robustness"] = robustness(sc, plant, d) if row["stable"] else []
        out[key] = row
    summary = {"scenario": asdict(sc) | {"grid_points": {str(k): v for k, v in
                                                         sc.grid_points.items()}},
               "designs": out, "crosscheck": crosscheck(sc, model, comp),
               "open_loop": open_loop_polytope(sc, plant), "environment": environment()}
    return summary, ds


def open_loop_polytope(sc: Scenario, plant) -> dict:
    """The same certificate and hull sample on the plant alone (its vertex A matrices, no
    controller): how far lightly damped modes whose frequency moves with the parameters are
    from what a Lyapunov function affine in the vertex weights can certify."""
    modes = sorted({(round(float(abs(v.imag)) / (2 * np.pi), 6), round(float(-1 / v.real), 6))
                    for v in plant.continuous_poles()})
    rows = []
    for spread in sc.spreads:
        verts = [pl.A for pl in wb.plant_polytope(spread, plant=plant)]
        cert = wb.certify_robust_stability(verts, nominal=plant.A, ts=plant.ts)
        hull = wb.sample_hull(verts, samples=sc.hull_samples, seed=sc.hull_seed)
        rows.append(dict(spread=spread, certified=cert.certified, margin=cert.margin,
                         min_eig=cert.min_eig, hull_stable=hull.stable,
                         hull_max_radius=hull.max_radius))
    return {"modes": [{"frequency_hz": f, "time_constant_s": t} for f, t in modes],
            "spreads": rows}


def _figures(out, sc, s):
    ds = _ordered(s["designs"])
    fig, axes = plt.subplots(1, 2, figsize=(10, 5.2), layout="constrained")
    for row in ds.values():
        if "step_trace" not in row:
            continue
        dy = np.asarray(row["step_trace"])
        tt = np.arange(dy.shape[0]) * 0.1
        axes[0].plot(tt, 1e3 * dy[:, 0], label=row["label"])
        axes[1].plot(tt, 1e3 * dy[:, 1], label=row["label"])
    for ax, mass in zip(axes, ("m1", "m2"), strict=True):
        ax.axvline(sc.step_time_s, color="k", ls=":", lw=1)
        ax.axhspan(-1, 1, color="0.85", zorder=0)
        ax.set_xlabel(f"time (s); dotted: bias step {list(sc.bias)} m/s²")
        ax.set_ylabel(f"position of {mass} (mm)")
        ax.set_yscale("symlog", linthresh=1.0)
    fig.legend(*axes[0].get_legend_handles_labels(), fontsize=7, loc="outside lower center",
               ncol=2)
    axes[0].set_title("Bias step (grey: ±1 mm)")
    save_figure(fig, out / "fig_bias_step.png")

    fig, axes = plt.subplots(1, 2, figsize=(10, 5.2), layout="constrained")
    for row in ds.values():
        if "disturbance_trace" not in row:
            continue
        y = np.asarray(row["disturbance_trace"])
        tt = np.arange(y.shape[0]) * 0.1
        for i, ax in enumerate(axes):
            ax.plot(tt, 1e3 * y[:, i], lw=0.8, label=row["label"])
    for ax, mass in zip(axes, ("m1", "m2"), strict=True):
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"position of {mass} (mm)")
    fig.legend(*axes[0].get_legend_handles_labels(), fontsize=7, loc="outside lower center",
               ncol=2)
    axes[0].set_title(f"White force disturbance, {sc.force_std:g} N per sample (seed "
                      f"{sc.force_seed})")
    save_figure(fig, out / "fig_disturbance.png")

    fig, ax = plt.subplots(figsize=(9.5, 7.2), layout="constrained")
    from matplotlib.ticker import FormatStrFormatter, LogLocator, NullFormatter

    for i, row in enumerate(r for r in ds.values() if r.get("stable")):
        x = 100 * max(row["tracking_rms_relative"])
        y = 1e3 * max(row["disturbance_position_exact"])
        w = row["step_within_s"]
        settle = f"{w:.0f} s" if w is not None else "not settled"
        ax.scatter(x, y, s=60, marker="os^"[i // 10 % 3],
                   label=f"{i + 1}: {row['label']} (bias step: {settle})")
        ax.annotate(str(i + 1), (x, y), fontsize=8, xytext=(5, 3), textcoords="offset points")
    ax.set_xscale("log")
    ax.set_yscale("log")
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        axis.set_major_formatter(FormatStrFormatter("%g"))
        axis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("worse tracking RMS with biases [5, 3] (% of amplitude)")
    ax.set_ylabel("worse position RMS, force disturbance (exact, mm)")
    ax.set_title("Trade-off: tracking, disturbance rejection, bias settling")
    # below the axes, one column: the labels are long, and beside the axes they squeeze
    # the plot until its title and axis labels are cut off
    fig.legend(fontsize=7, loc="outside lower center", ncols=1)
    save_figure(fig, out / "fig_tradeoff.png")


def sensitivity_figure(out, plant, ds):
    freq = np.logspace(-3, np.log10(400), 400)
    fig, axes = plt.subplots(1, 2, figsize=(10, 5.2), layout="constrained")
    for label, d, _ in ds.values():
        cl = wb.close_loop(plant, d)
        if cl.spectral_radius >= 1:
            continue
        for ax, G in zip(axes, (cl.G_sens_r, cl.G_sens_v), strict=True):
            mag = np.abs(wb.frequency_response(G[0, 0], freq)[0, 0])
            ax.loglog(freq, np.maximum(mag, 1e-20), label=label)
    axes[0].set_title("|G_sens,r| (r1 → tracking error of m1)")
    axes[1].set_title("|G_sens,v| (bias 1 → position of m1)")
    for ax in axes:
        ax.set_xlabel("frequency (Hz)")
        ax.grid(True, which="both", alpha=0.3)
    fig.legend(*axes[0].get_legend_handles_labels(), fontsize=7, loc="outside lower center",
               ncol=2)
    save_figure(fig, out / "fig_sensitivities.png")


TEMPLATE = string.Template("""\
# Feedback that uses the accelerometers: LQG against LMI synthesis

Generated by `studies/feedback_design.py`; every number is in `summary.json`. Every design is
made on the model identified from the paper's record (20 s, seed $id_seed, order $order) and
closed around the true two-mass plant. Tracking: the paper's commands with the biases
[5, 3] m/s² from t = 0, RMS error over the last $steady s of $track s, m1 / m2, % of each
amplitude. Disturbance: white force of $force_std N per sample on both inputs (seed
$force_seed), position RMS after $skip s, m1 / m2, and in parentheses the exact steady-state
RMS (σ times the H2 norm of the loop's force-to-position rows), which the 10× target is checked
on (the simulation estimates it with a sampling error of several per cent). Bias step: the
paper's biases appear at t = $step_t s with no command; "within 1 mm" is the time after the
step from which both positions stay within 1 mm. Ramp: $ramp m/s² per s on top of [5, 3],
tracking RMS.

## Designs

- **paper LQG**: the paper's standard problem (E_u = $paper_E_u, ε = 1e-3, no force
  disturbance): it runs the model open loop from r.
- **LQG, σ_d**: the same with a force disturbance σ_d in the design model, so that the
  estimator uses the accelerometers (E_u = $paper_E_u unless the label says otherwise).
- **LMI**: `design_lmi`: H2 from (command, force disturbance σ_d, sensor noise ε) to (tracking
  error, E_u-weighted force), every mode of the design loop inside |z| ≤ exp(−t_s/τ_max);
  E_u = 1e-6 and ε = 1e-3 unless the label says otherwise, the bias model W_b = 1 + g/(z − a)
  of each label, the default `reconstruction_margin` (X − Y⁻¹ ⪰ 1e-3 X), and a command
  model with a $cutoff Hz low-pass after (5.14) (`smoothed_reference_filter`: the per-sample
  innovation of (5.14), which no controller can follow, otherwise dominates the H2 cost and
  drowns the in-band tracking; with it the LQG tracks the paper's commands to 0.1 %).

$design_table

## Against the targets of the issue (the LMI designs with τ_max = 10 s)

$target_table

$limit

$crosscheck

## Bias step, disturbance, sensitivities

![bias step](fig_bias_step.png)

*Position after the paper's biases appear as a step at t = $step_t s (no command); symmetric
log scale, grey band ±1 mm.*

![disturbance](fig_disturbance.png)

*Positions under the white force disturbance (no command).*

![sensitivities](fig_sensitivities.png)

*|G_sens,r| and |G_sens,v| of each loop (first channel, double precision). G_sens,v(1) = 0
for every design, but the LQGs nearly cancel G_bp's zero (a controller pole within 1e-7 of
z = 1), so their |G_sens,v| falls only far below the plotted band; the LMI designs, whose poles
the region keeps away from z = 1, fall towards DC inside it.*

![trade-off](fig_tradeoff.png)

*Tracking against disturbance rejection; labels give the bias-step settling time.*

## Robust stability

$robust_table

$robust_text

## What this shows

$conclusion

## Reproducibility

Identification seed $id_seed, disturbance seed $force_seed; run time $elapsed s. $env
""")


def _pct(v):
    return " / ".join(f"{100 * x:.2f} %" for x in v)


def _mm(v):
    return " / ".join(f"{1e3 * x:.3g}" for x in v)


def _yes(ok) -> str:
    return "met" if ok else "**not met**"


def _targets(sc, ds, alone=None) -> tuple[list, list]:
    paper = ds["paper"]
    rows, missed = [], []
    proved = _proved_limit()
    tau, sd, _, _, E_u, _ = sc.lmi[0]
    first_lmi = ds.get(f"lmi_tau{tau:g}_sd{sd:g}_Eu{E_u:g}")
    for r in ds.values():
        if "h2_bound" not in r or r["region_radius"] is None:
            continue
        tau = -1e-3 / np.log(r["region_radius"])
        if abs(tau - 10.0) > 1e-6 or not r["stable"]:
            continue
        ratio = rejection(paper, r)
        w = r["step_within_s"]
        checks = [
            ("max |G_sens,v(1)| ≤ 1e-10", f"{r['G_sens_v_dc']:.1e} by its factors (the whole "
             f"loop evaluated at z = 1: {r['G_sens_v_dc_loop']:.1e}, round-off)",
             r["G_sens_v_dc"] <= 1e-10),
            ("design-loop poles in the region", f"ρ(loop) {r['design_radius']:.9f} ≤ "
             f"{r['region_radius']:.9f}", r["in_region"]),
            ("within 1 mm from 30 s after the bias step",
             f"{w:.1f} s" if w is not None else "not within the run",
             w is not None and w <= 30.0),
            ("position RMS under 1 N ≥ 10× below the paper design's", f"{ratio:.3g}×" + (
                f" (with the bias step within 1 mm from {proved[0]:g} s no linear controller "
                f"exceeds {1 / proved[1]:.2f}×: proved, `reports/bias_limit/`)"
                if proved and proved[1] > 0.1 else ""), ratio >= 10),
            ("tracking RMS ≤ 2 % with biases [5, 3]",
             _pct(r["tracking_rms_relative"]), max(r["tracking_rms_relative"]) <= 0.02),
            ("recomputed H2 ≤ bound × (1 + 1e-6)", f"{r['h2']:.6g} ≤ {r['h2_bound']:.6g}",
             r["h2"] <= r["h2_bound"] * (1 + 1e-6)),
            ("solve time < 30 s", f"{r['lmi_solve_s']:.1f} s in this run" + (
                f"; alone: {min(alone['solver_s']):.1f} s (best of {len(alone['solver_s'])})"
                if alone and list(alone["design"]) == list(sc.lmi[0][:len(alone["design"])])
                and r is first_lmi else ""),
             (min(alone["solver_s"]) if alone and r is first_lmi else r["lmi_solve_s"]) < 30),
        ]
        for name, value, ok in checks:
            rows.append([r["label"], name, value, _yes(ok)])
            if not ok:
                missed.append(name)
    # robust stability over ±10 %: any design, and the multi-model ones
    for name, pick in (("certified over ±10 % and grid-stable on ≥ 10⁴ points (any design)",
                        lambda r: True),
                       ("multi-model design certified over ±10 %",
                        lambda r: "multi_model_certified" in r)):
        hits, tried = [], []
        for r in ds.values():
            if not pick(r):
                continue
            for row in r.get("robustness", []):
                if abs(row["spread"] - 0.1) < 1e-12:
                    tried.append(r["label"])
                    if (row.get("certified") and row["grid_stable"]
                            and row["grid_points"] >= 10 ** 4):
                        hits.append(r["label"])
        value = ("; ".join(hits) if hits else "none certified at ±10 % (" + (
            ", ".join(tried) if tried else "no design tried") + ")")
        rows.append(["—", name, value, _yes(bool(hits))])
        if not hits:
            missed.append(name)
    return rows, missed


def _bias_limit():
    """The bias-limit study's module and its committed summary (None if it has not run)."""
    import json

    try:
        from studies import bias_limit
    except ImportError:  # pragma: no cover
        import bias_limit
    path = report_dir("bias_limit") / "summary.json"
    return bias_limit, (json.loads(path.read_text()) if path.exists() else None)


def _proved_limit() -> tuple[float, float] | None:
    """(settling time, proved lower bound of the worse mass's ratio) from the bias-limit
    study's summary, if it has one at its target settling time."""
    bias_limit, lim = _bias_limit()
    if lim is None:
        return None
    settle = lim["scenario"]["target_settle_s"]
    proved = bias_limit.bound_at(lim, settle)
    return None if proved is None else (settle, proved)


def _limit_text(ds: dict) -> str:
    """What the bias-limit study found for issue 13's pair of targets (its summary.json),
    against this run's LMI designs `ds`."""
    bias_limit, lim = _bias_limit()
    if lim is None:
        return ("(The bias-limit study, `python -m studies.bias_limit`, has not been run: it "
                "measures how much force rejection any linear controller can have with the bias "
                "step settled in 30 s.)")
    settle = lim["scenario"]["target_settle_s"]
    row, k = bias_limit.best_at(lim, settle)
    if row is None:
        return "(The bias-limit study found no answer at the target settling time.)"
    longest = max(lim["scenario"]["settle_s"])
    at_longest = [float(r["ratio"][j]) for r in lim["frontiers"] if longest in r["settle_s"]
                  for j in [r["settle_s"].index(longest)]
                  if np.isfinite(float(r["ratio"][j])) and bias_limit.settled(lim, r, j)]
    even = (f" ({1 / min(at_longest):.2f}× with {longest:g} s)"
            if at_longest and longest > settle else "")
    reached = row["ratio"][k] <= lim["scenario"]["target_ratio"]
    proved = bias_limit.bound_at(lim, settle)
    proof = (f" No linear controller can reach it: every one that keeps the bias step within "
             f"1 mm from {settle:g} s has a ratio of at least {proved:.4f} (so at most "
             f"{1 / proved:.2f}×), a lower bound proved there (Lagrange dual, ball "
             "arithmetic)." if proved is not None and proved > lim["scenario"]["target_ratio"]
             else "")
    lmi = [rejection(ds["paper"], r) for key, r in ds.items()
           if key.startswith("lmi") and r.get("stable")]
    inside = bool(lmi) and max(lmi) < 1 / row["ratio"][k]
    return (f"**What is possible.** Over every stabilizing linear controller of the true plant "
            f"(Youla parameter on {row['n_basis']} Laguerre functions, "
            f"[`reports/bias_limit/`](../bias_limit/report.md)), the best force rejection "
            f"found with the bias step within 1 mm from {settle:g} s is "
            f"{1 / row['ratio'][k]:.2f}× (worse mass){even}"
            + (": the pair of targets is reachable." if reached else
               ", against the 10× asked." + proof)
            + (f" The LMI designs above reach at most {max(lmi):.2f}×: an H2 cost with a pole "
               "region does not ask for the bias step's settling" if inside else
               " An H2 cost with a pole region does not ask for the bias step's settling")
            + ", and the accelerometers cannot "
            "tell a bias from a force's acceleration (T_v P_acc = T_d − P_pos), so rejecting the "
            "force down to the 0.02 Hz that m2's 10× needs makes a bias step drift unless the "
            "synthesis constrains it in time.")


def _ordered(ds: dict) -> dict:
    """Paper, then the LQGs, then the LMI designs (summary.json sorts its keys)."""
    rank = {"paper": 0, "lqg": 1, "lmi": 2, "mm": 3}
    return dict(sorted(ds.items(), key=lambda kv: (rank.get(kv[0].split("_")[0], 3),
                                                   kv[1]["label"])))


def _report(sc, s) -> str:
    ds = _ordered(s["designs"])
    head = ["design", "tracking RMS", "position RMS, force (mm)", "bias step peak (mm)",
            "within 1 mm after (s)", "ramp: tracking RMS", "slowest τ (s), where",
            "peak force (N)", "ρ(C_c B_c,y D_bp D_acc)", "solve (s)"]
    rows = []
    for r in ds.values():
        if not r["stable"]:
            rows.append([r["label"], "unstable loop", "", "", "", "", "", "",
                         f"{r['one_step_gain']:.3g}", fmt(r["solve_s"])])
            continue
        slow = r["slow_modes"][0]
        w = r["step_within_s"]
        rows.append([r["label"], _pct(r["tracking_rms_relative"]),
                     f"{_mm(r['disturbance_position_rms'])} "
                     f"({_mm(r['disturbance_position_exact'])})",
                     f"{1e3 * r['step_peak_m']:.3g}",
                     f"{w:.1f}" if w is not None else f"> {sc.step_duration_s - sc.step_time_s:g}",
                     _pct(r["ramp_tracking_rms_relative"]),
                     f"{slow['time_constant_s']:.3g}, {slow['where']}",
                     f"{r['force_peak']:.3g}", f"{r['one_step_gain']:.3g}",
                     f"{r['solve_s']:.2f}"])
    trows, missed = _targets(sc, ds, s.get("solve_alone"))
    cc = s.get("crosscheck")
    if cc is None:
        crosscheck = "(The cross-check against the LQG was not run.)"
    elif "error" in cc:
        crosscheck = (f"**Cross-check on the paper problem (σ_d = {cc['force_noise']:g} N, "
                      f"no region):** the LQG's H2 cost is {cc['lqg_h2']:.8g}; the "
                      f"unconstrained LMI synthesis failed: {cc['error']}")
    else:
        crosscheck = (
            f"**Cross-check on the paper problem (σ_d = {cc['force_noise']:g} N, no region):** "
            f"LQG H2 cost {cc['lqg_h2']:.8g} (its loop has spectral radius "
            f"{cc['lqg_spectral_radius']:.12f}); the unconstrained LMI synthesis returns a "
            f"controller with H2 {cc['lmi_h2']:.8g} ({100 * cc['h2_relative_gap']:+.3g} %) and "
            f"the bound {cc['lmi_bound']:.8g} ({100 * cc['bound_relative_gap']:+.3g} %), solver "
            f"{cc['status']!r}, {cc['solve_s']:.0f} s, rebuilt in the "
            f"{cc['reconstruction']} form ({_reconstructions(cc['reconstructions'])}). On "
            f"random systems the two agree to {100 * 2e-3:g} % (tests/test_lmi_synthesis.py); "
            "on this problem they do not at the paper's E_u. The same problem at other control "
            "weights (below) says where they part: the gap grows as the control gets cheaper, "
            "with the LQG's gain, while the LQG's loop keeps its mode within 3e-9 of z = 1 at "
            "every E_u (so that mode alone is not the cause). Clarabel stops 'optimal_inaccurate' "
            "above the optimum; CVXOPT, tried outside this run, stops without a solution. "
            "The agreement at E_u = 0.1 is a test "
            "(tests/test_lmi_synthesis.py, on the test suite's identified model).\n\n"
            + _crosscheck_table(cc.get("sweep", [])))
    rhead = ["design", "spread", "grid points", "grid: stable", "grid: max radius",
             "certificate", "certificate (s)", "hull sample: max radius"]
    rrows = []
    for r in ds.values():
        for row in r["robustness"]:
            cert = ("not run (the grid found an unstable plant)" if not row["grid_stable"]
                    else "certified" if row.get("certified") else
                    row.get("verdict", "not run (certificates from the largest stable spread "
                                       "down, until one is certified, and at "
                                       f"±{100 * sc.issue_spread:g} % when the grid is "
                                       "stable there)"))
            rrows.append([r["label"], f"±{100 * row['spread']:g} %", str(row["grid_points"]),
                          "yes" if row["grid_stable"] else f"no ({row['grid_unstable']})",
                          f"{row['grid_max_radius']:.9f}", cert,
                          fmt(row.get("certificate_s", float("nan"))),
                          f"{row['hull_max_radius']:.9f} ({row['hull_samples']} members, "
                          f"{row['hull_unstable']} unstable)" if "hull_max_radius" in row
                          else ""])
    robust_text = (
        "The certificate is the parameter-dependent Lyapunov test of de Oliveira, Bernussou & "
        "Geromel (1999) on the 16 vertex loops (every combination of m1, m2, k1, k2 at its "
        "bound): it proves stability of every matrix in their convex hull. The loop depends on "
        "the masses and springs nonlinearly, so that hull is not the physical family; the grid "
        "closes the loop for every point of a regular grid of the physical box, which can find "
        "an unstable member but proves nothing between its points. Before the LMI, a block that "
        "every vertex loop shares and that nothing else drives (an LQG's estimate of the command "
        "model) is split off and checked on its own (exact up to couplings below 1e-12 of the "
        "loops' norm, round-off, which the verdicts give): it removes the LQGs' modes within "
        "3e-9 of z = 1 from the SDP." + _certified_spread_text(ds) + _hull_text(ds)
        + _open_loop_text(s.get("open_loop"))
        + _multi_model_text(ds))
    conclusion = _conclusion(ds, missed)
    return TEMPLATE.substitute(
        id_seed=sc.id_seed, order=sc.order, steady=f"{sc.steady_window_s:g}",
        track=f"{sc.track_duration_s:g}", force_std=f"{sc.force_std:g}",
        force_seed=sc.force_seed, skip=f"{sc.force_skip_s:g}", step_t=f"{sc.step_time_s:g}",
        ramp=f"{sc.ramp_rate:g}", paper_E_u=f"{sc.paper_E_u:g}",
        cutoff=f"{sc.lmi_W_r_cutoff_hz:g}",
        design_table=markdown_table(head, rows),
        target_table=markdown_table(["design", "target", "measured", ""], trows)
        if trows else "(no LMI design with τ_max = 10 s in this run)",
        limit=_limit_text(ds),
        crosscheck=crosscheck,
        robust_table=markdown_table(rhead, rrows) if rrows else "(not run)",
        robust_text=robust_text, conclusion=conclusion, elapsed=f"{s['elapsed_s']:.0f}",
        env=_env_line(s["environment"]))


def _certified_spread_text(ds: dict) -> str:
    """The largest spread certified in this run, by which designs, and what the grid says."""
    best: dict = {}
    for r in ds.values():
        for row in r.get("robustness", []):
            if row.get("certified"):
                best.setdefault(row["spread"], []).append(r)
    if not best:
        return " No design is certified at any spread in this run."
    sp = max(best)
    names = "; ".join(
        r["label"] + " (grid-stable up to ±"
        + f"{100 * max(x['spread'] for x in r['robustness'] if x['grid_stable']):g} %)"
        for r in best[sp])
    each = sorted(((max(x["spread"] for x in r["robustness"] if x.get("certified")),
                    r["slow_modes"][0]["time_constant_s"], r["one_step_gain"], r["label"])
                   for r in ds.values()
                   if any(x.get("certified") for x in r.get("robustness", []))),
                  key=lambda e: (-e[0], e[1]))
    return (f" Largest spread certified in this run: ±{100 * sp:g} %, for {names}. "
            "Where the grid is stable beyond it, the certificate at the next spread was "
            "rejected or ran out of time (table). Largest certified spread of each design, with "
            "its slowest closed-loop time constant and one-step gain: "
            + "; ".join(f"{lab}: ±{100 * c:g} % ({tau:.3g} s, {g:.3g})"
                        for c, tau, g, lab in each) + ".")


def _open_loop_text(ol: dict | None) -> str:
    """The plant-alone certificate, in words (from the summary)."""
    if not ol:
        return ""
    modes = ", ".join(f"{m['frequency_hz']:.3g} Hz (decay time {m['time_constant_s']:.3g} s)"
                      for m in ol["modes"])
    rows = ", ".join(f"±{100 * r['spread']:g} %: "
                     + ("certified" if r["certified"] else f"margin {r['margin']:.2e}")
                     + (", hull sample stable" if r["hull_stable"] else
                        ", hull sample unstable")
                     for r in ol["spreads"])
    slow = max(ol["modes"], key=lambda m: m["time_constant_s"])
    w = 2 * np.pi * slow["frequency_hz"]
    shifts = ", ".join(f"{w * r['spread']:.3g} rad/s at ±{100 * r['spread']:g} % ("
                       + ("certified" if r["certified"] else "rejected") + ")"
                       for r in ol["spreads"])
    return (f" The same test on the plant alone (its 16 vertex A matrices, modes at {modes}): "
            f"{rows}. A Lyapunov function affine in the vertex weights follows a lightly "
            "damped mode whose frequency moves with the parameters only while the mode's decay "
            "rate is of the order of the frequency change or larger: the "
            f"{slow['frequency_hz']:.3g} Hz mode decays at {1 / slow['time_constant_s']:.3g} "
            f"s⁻¹, and its frequency moves by up to about ω·x = {shifts}. In the loop that "
            "damping has to come from the controller (compare, among the designs with a small "
            "one-step gain, the certified spreads above with their slowest time constants).")


def _hull_text(ds: dict) -> str:
    """What the hull samples say where a certificate was not found (from the summary)."""
    rows = [(r["label"], row) for r in ds.values() for row in r.get("robustness", [])
            if "hull_max_radius" in row]
    if not rows:
        return ""
    bad = [f"{lab} at ±{100 * row['spread']:g} % ({row['hull_unstable']} of "
           f"{row['hull_samples']} members unstable, radius up to {row['hull_max_radius']:.6f})"
           for lab, row in rows if not row["hull_stable"]]
    good = [f"{lab} at ±{100 * row['spread']:g} % (largest radius {row['hull_max_radius']:.9f})"
            for lab, row in rows if row["hull_stable"]]
    n = rows[0][1]["hull_samples"]
    out = (f" Where no certificate was found, {n} members of the vertex loops' hull (the "
           "vertices, half the rest on edges, half with Dirichlet(0.3) weights) were searched "
           "for an unstable one.")
    if bad:
        out += (" The hull holds an unstable member, so that no certificate of it can exist, "
                "for " + "; ".join(bad) + ".")
    if good:
        out += (" None was found for " + "; ".join(good) + ": there the rejection is the "
                "test's (one affine P(α) with one slack G is only sufficient) or the solver's, "
                "and a finer test (or a parameter-dependent slack) might certify it; the sample "
                "proves nothing either way.")
    return out


def _multi_model_text(ds: dict) -> str:
    """The multi-model rows, in words (from the summary)."""
    rows = [r for r in ds.values() if "multi_model_certified" in r]
    if not rows:
        return " (No multi-model synthesis in this run.)"
    parts = []
    for r in rows:
        h = r["history"]
        parts.append(
            f"**{r['label']}** (`design_multi_model`: the extended LMI over the 16 vertices, "
            f"alternating the slack, (A_c, B_c,y) and (A_c, C_c); {len(h)} iteration(s)): "
            + ("certified by construction" if r["multi_model_certified"] else
               f"not certified ({r['multi_model_verdict']})")
            + f"; its design-loop H2 cost went from {r['h2_start']:.4g} to {r['h2']:.4g}; "
            "the analysis margin t at the start of each iteration (the controller it starts "
            "from; negative: not yet certified) "
            + ", ".join(f"{x['t_analysis']:.2e}" for x in h if "t_analysis" in x)
            + "; largest vertex radius after each iteration "
            + ", ".join(f"{x['max_vertex_radius']:.9f}" for x in h if "max_vertex_radius" in x)
            + "".join(f"; the certificate of the final controller at ±{100 * x['spread']:g} % "
                      f"(table): margin {x['margin']:.2e}"
                      for x in r.get("robustness", [])
                      if abs(x["spread"] - r["spread"]) < 1e-12 and "margin" in x)
            + ".")
    return (" Multi-model synthesis (`workbench.robust_synthesis`; a local method: the "
            "change of variables is not linear over an uncertain plant, so it alternates convex "
            "steps from a starting design): " + " ".join(parts))


def _env_line(env) -> str:
    return (f"Python {env['python']} ({env['machine']}); "
            + ", ".join(f"{k} {v}" for k, v in env["packages"].items()) + ".")


def _conclusion(ds, missed) -> str:
    paper = ds["paper"]
    lmis = [r for r in ds.values() if "h2_bound" in r and r["stable"]]
    lqgs = [r for k, r in ds.items() if k.startswith("lqg") and r["stable"]]
    parts = []
    if lqgs:
        w = [r["step_within_s"] for r in lqgs]
        parts.append(
            "The LQG designs that use the accelerometers never settle after a bias step within "
            "the run (" + ", ".join("not settled" if x is None else f"{x:.0f} s" for x in w)
            + "): their slowest modes are " + ", ".join(
                f"{r['slow_modes'][0]['time_constant_s']:.3g} s" for r in lqgs) + ".")
    if lmis:
        best = max(lmis, key=lambda r: rejection(paper, r))
        ratio = rejection(paper, best)
        fastest = min((r for r in lmis if r["step_within_s"] is not None),
                      key=lambda r: r["step_within_s"], default=None)
        parts.append(
            f"The pole region does what the LQG cannot: every LMI design forgets the bias step "
            f"(slowest mode at most τ_max); the best disturbance rejection here is "
            f"{ratio:.3g}× below the paper design's ({best['label']})"
            + (f", the fastest return to within 1 mm {fastest['step_within_s']:.0f} s after "
               f"the step ({fastest['label']})" if fastest else "") + ".")
        parts.append(
            "The price is the bias step's transient: feedback strong enough to damp the modes "
            "at 0.1–0.26 Hz also acts on the pulse G_bp passes when a bias appears (5 m/s² for "
            "about 0.1 s looks like a 0.5 N·s force impulse), so the peak reaches metres before "
            "the region's decay removes it; stronger rejection costs a larger peak (the "
            "trade-off figure).")
    fragile = [(r["label"], r["one_step_gain"], r["robustness"][0]["spread"],
                complex(*r["robustness"][0]["grid_worst_eigenvalue"]))
               for r in ds.values()
               if r.get("robustness") and not r["robustness"][0]["grid_stable"]]
    robust = [(r["label"], r["one_step_gain"], max(x["spread"] for x in r["robustness"]
                                                   if x["grid_stable"]))
              for r in ds.values() if r.get("robustness") and r["robustness"][0]["grid_stable"]]
    if fragile:
        parts.append(
            "Robustness is where these designs fail: "
            + "; ".join(f"{lab} loses stability on the ±{100 * sp:g} % grid (one-step gain "
                        f"{g:.3g}; worst eigenvalue {ev.real:.3g}{ev.imag:+.3g}j)"
                        for lab, g, sp, ev in fragile)
            + (". Stable on every grid point up to the spread shown: "
               + "; ".join(f"{lab} (±{100 * sp:g} %, one-step gain {g:.3g})"
                           for lab, g, sp in robust) if robust else "")
            + ". The accelerometers see the force directly (D_acc = M⁻¹F), and the controller "
              "subtracts the acceleration it predicts from its own force; a mass error δ leaves "
              "δ of it in the loop, multiplied at every sample by the controller's one-step gain "
              "ρ(C_c B_c,y D_bp D_acc). With a gain of tens, a few per cent on a mass is enough; "
              "the worst eigenvalues above are mostly real and far outside the unit circle, a "
              "fast instability rather than a slow mode drifting across it. One-step gain and "
              "largest spread stable on the grid, every design, by gain: "
            + "; ".join(f"{lab} {g:.3g} → " + (f"±{100 * sp:g} %" if sp else "none")
                        for lab, g, sp in sorted([(lab, g, None) for lab, g, _, _ in fragile]
                                                 + list(robust), key=lambda x: x[1]))
            + ".")
    if missed:
        parts.append("Targets not met in this run: " + "; ".join(sorted(set(missed))) + ".")
    return "\n\n".join(parts)


def time_alone(sc: Scenario, repeats: int = 2) -> dict:
    """Solve time of the first LMI design, measured with nothing else in the process."""
    plant = wb.two_mass_plant()
    model, comp = identified_model(sc, plant)
    tau, sd, gain, pole, E_u, eps = sc.lmi[0]
    times, solver = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        d = wb.design_lmi(model, comp, E_u=E_u, eps=eps, force_noise=sd, tau_max=tau,
                          W_r=wb.smoothed_reference_filter(2, plant.ts),
                          W_b=wb.default_bias_filter(2, plant.ts, gain=gain, pole=pole))
        times.append(time.perf_counter() - t0)
        solver.append(d.solve_s)
    return {"design": list(sc.lmi[0]), "total_s": times, "solver_s": solver}


def _style():
    """Ten colours, then the same ten dashed: a distinct line for each of up to 20 designs (the
    default cycle repeats after ten)."""
    from cycler import cycler

    tab10 = plt.get_cmap("tab10").colors
    return plt.rc_context({"axes.prop_cycle": cycler(linestyle=["-", "--"]) * cycler(color=tab10)})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="output folder (default reports/feedback_design)")
    ap.add_argument("--quick", action="store_true", help="short runs, one LMI design, no "
                    "certificates (for the tests)")
    ap.add_argument("--from-summary", action="store_true", help="re-render the report and "
                    "figures from the folder's summary.json (no designs, no runs)")
    ap.add_argument("--time-alone", action="store_true", help="time the first LMI design "
                    "alone (nothing else should run), add it to summary.json, re-render")
    args = ap.parse_args(argv)
    sc = Scenario(**QUICK) if args.quick else Scenario()
    from pathlib import Path

    out = Path(args.out) if args.out else report_dir(sc.name)
    out.mkdir(parents=True, exist_ok=True)
    ap_timing = args.time_alone
    if args.from_summary or ap_timing:
        import json

        s = json.loads((out / "summary.json").read_text())
        if ap_timing:
            s["solve_alone"] = time_alone(sc)
        with _style():
            _figures(out, sc, s)
        write_outputs(out, s, _report(sc, s))
        return 0
    t0 = time.perf_counter()
    s, ds = run(sc)
    s["elapsed_s"] = time.perf_counter() - t0
    from workbench.reporting import write_json

    write_json(out / "summary.json", s)  # first, so that --from-summary can re-render
    with _style():
        _figures(out, sc, s)
        sensitivity_figure(out, wb.two_mass_plant(), ds)
    write_outputs(out, s, _report(sc, s))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
