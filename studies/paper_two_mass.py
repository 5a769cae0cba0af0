"""Reproduce the paper's two-mass example (Sec. 5, Figs. 5–12) with its baselines.

Writes ``reports/paper_two_mass/``: the figures as PNG files, ``report.md`` and ``summary.json``
(every number the report quotes).  Run with ``make reproduce`` or
``python -m studies.paper_two_mass [--out DIR]``.

Pipeline: noise-free identification record (white force, constant bias) → PO-MOESP inertance and
bias → compliance by the ZOH double integrator (3.13) and, for comparison, the printed (3.11) →
LQG design on the identified model (consistent variant; the printed variants beside it) → closed
loop with the true plant → Figs. 9–12.  Baselines: double integration of the biased acceleration,
the same LQG without G_bp, and the LQG designed on the true model.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import control  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import workbench as wb  # noqa: E402
from workbench.frequency import frequency_response  # noqa: E402
from workbench.reporting import (  # noqa: E402
    environment,
    fmt,
    markdown_table,
    save_figure,
    write_html_report,
    write_json,
    write_text,
)

try:  # run as `python -m studies.paper_two_mass` or as a script
    from studies.paths import report_dir
except ImportError:  # pragma: no cover
    from paths import report_dir


@dataclass(frozen=True)
class Scenario:
    """Every setting of the study; its `name` is also the output folder."""

    name: str = "paper_two_mass"
    # plant (NOTES §1 defaults; the paper gives no values)
    plant: dict = field(default_factory=lambda: dict(m1=1.0, m2=1.0, k1=1.0, k2=1.0, c1=0.1,
                                                     c2=0.1, ts=1e-3))
    # identification experiment
    id_duration_s: float = 20.0
    id_seed: int = 1
    id_force_std: float = 1.0
    id_bias: tuple = (5.0, 3.0)
    order: int = 4
    block_rows: int = 20
    # compliance
    compliance_method: str = "zoh"
    compliance_horizon: int | None = None  # n + 1, as in the paper
    # design
    E_u: float = 1e-6
    eps: float = 1e-3
    G_bp_pole: float = 0.99
    W_r_poles: tuple = (0.995, 0.9995)
    W_b_pole: float = 0.999
    W_b_gain: float = 0.1
    # simulation (Figs. 9-10)
    sim_duration_s: float = 40.0
    steady_window_s: float = 10.0
    bias: tuple = wb.PAPER_BIAS
    # evaluation
    markov_horizon: int = 10_000
    long_horizon: int = 300_000
    E_u_sweep: tuple = (1e-4, 1e-5, 1e-6, 1e-7)
    # extension: force-disturbance intensities that make the LQG feed back the accelerometers
    force_noise_sweep: tuple = (0.0, 0.1, 1.0, 10.0)
    # quadratic-stability polytopes: ±spread on m1, m2, k1, k2 around the true plant
    polytope_spreads: tuple = (0.001, 0.01, 0.1)


BAND_HZ = (0.1, 1.0)
FREQ_HZ = np.logspace(-3, np.log10(499.0), 600)
# extended-precision grid: 30 points up to 10 Hz, 40 over the resonances above
FREQ_EXT_HZ = np.concatenate([np.logspace(-3, 1, 30, endpoint=False),
                              np.logspace(1, np.log10(499.0), 40)])
DIGITS = 40  # significant digits of the extended-precision evaluations


def _filters(sc: Scenario, p: int, ts: float):
    return dict(G_bp=wb.paper_backward_path_filter(p, ts, pole=sc.G_bp_pole),
                W_r=wb.paper_reference_filter(p, ts, poles=sc.W_r_poles),
                W_b=wb.default_bias_filter(p, ts, pole=sc.W_b_pole, gain=sc.W_b_gain))


def _magnitude(sys: control.StateSpace, i: int, j: int, freq_hz=FREQ_HZ, digits=None
               ) -> np.ndarray:
    return np.abs(frequency_response(sys[i, j], freq_hz, digits=digits)[0, 0])


def _diag_magnitudes(sys: control.StateSpace, freq_hz, digits=None) -> np.ndarray:
    """|G_ii| for every i, shape (n_freq, p), from one evaluation of the whole system."""
    H = frequency_response(sys, freq_hz, digits=digits)
    return np.abs(np.diagonal(H, axis1=0, axis2=1))


def _db(x):
    return 20 * np.log10(np.maximum(x, 1e-300))


def _band_stats(sys, p):
    """Peak and command-frequency magnitudes (dB) of the diagonal entries inside 0.1–1 Hz."""
    f = np.logspace(np.log10(BAND_HZ[0]), np.log10(BAND_HZ[1]), 15)
    peak = _db(_diag_magnitudes(sys, f, DIGITS)).max(axis=0).tolist()
    f_cmd = np.array([c.frequency_hz for c in wb.PAPER_COMMANDS])
    at_cmd = _db(np.diagonal(_diag_magnitudes(sys, f_cmd, DIGITS))).tolist()
    return peak, at_cmd


def _feedback_gains(design: wb.LQGDesign, p: int, ts: float):
    """max |G_c,y| and max |G_c,r| over the command frequencies: how much the controller uses
    the accelerometers against the command."""
    f_cmd = np.array([c.frequency_hz for c in wb.PAPER_COMMANDS])
    H = frequency_response(design.controller, f_cmd, digits=DIGITS)
    H_double = frequency_response(design.controller, f_cmd)
    return (float(np.abs(H[:, :p]).max()), float(np.abs(H[:, p:]).max()),
            float(np.abs(H_double[:, :p]).max()))


def _design_summary(design: wb.LQGDesign, cl: wb.ClosedLoop, run: wb.TrackingRun, p: int, *,
                    band: bool = False):
    gr1, gv1 = cl.sensitivity_dc_gains()
    peak, at_cmd = _band_stats(cl.G_sens_r, p) if band else (None, None)
    gy, gr, gy_double = _feedback_gains(design, p, design.problem.ts)
    plant_rows = design.problem.blocks["plant"]
    return {
        "controller_gain_acc_max": gy,
        "controller_gain_r_max": gr,
        "controller_gain_acc_max_double_precision": gy_double,
        "L_plant_block_max_abs": float(np.abs(design.L[plant_rows]).max()),
        "control_residual": design.control_riccati.relative_residual,
        "estimator_residual": design.estimator_riccati.relative_residual,
        "control_rho": design.control_riccati.spectral_radius,
        "estimator_rho": design.estimator_riccati.spectral_radius,
        "control_method": design.control_riccati.method,
        "estimator_method": design.estimator_riccati.method,
        "stabilizing": design.stabilizing,
        "closed_loop_rho": cl.spectral_radius,
        "closed_loop_stable": cl.stable,
        "G_sens_v_dc_max_abs": float(np.abs(gv1).max()),
        "G_sens_r_dc_max_abs": float(np.abs(gr1).max()),
        "G_sens_r_band_peak_db": peak,
        "G_sens_r_at_command_db": at_cmd,
        "steady_rms_relative": run.steady_rms_relative.tolist(),
        "steady_rms_m": run.steady_rms.tolist(),
        "steady_mean_error_m": run.steady_mean_error.tolist(),
        "peak_force_N": float(np.abs(run.u).max()),
        "peak_force_time_s": float(run.t[np.abs(run.u).max(axis=1).argmax()]),
        "rms_force_N": np.sqrt(np.mean(run.u**2, axis=0)).tolist(),
        "slow_modes": [{"eigenvalue": m.eigenvalue, "one_minus_abs": 1 - abs(m.eigenvalue),
                        "time_constant_s": m.time_constant_s, "block": m.dominant_block,
                        "share": m.shares[m.dominant_block]} for m in cl.slow_modes[:3]],
    }


_TIMING_KEYS = ("closed_form_time_s", "sdp_solve_time_s", "sdp_wall_time_s", "lmi_time_s",
                "sdp_time_s")


def _strip_times(d: dict, prefix: str, times: dict) -> dict:
    """Move wall-clock times out of a certificate summary (they go to timings.json)."""
    out = {}
    for k, v in d.items():
        if k in _TIMING_KEYS:
            times[f"{prefix}.{k}"] = v
        else:
            out[k] = v
    return out


def _h2_double_residual(sys) -> float:
    """The Stein H2 refined once on a double-precision residual (the workbench's value before
    the extended refinement), for the report's comparison."""
    from workbench.lmi_synthesis import h2_norm

    return h2_norm(sys.A, sys.B, sys.C, sys.D, extended=False)


def _certificates(sc: Scenario, plant: wb.Plant, design: wb.LQGDesign):
    """Convex certificates of the study's design (issue: DARE vs SDP; workbench.stability)."""
    times = {}
    cert = wb.certify_design(design, plant, h2=False)
    loop_sys = wb.stability.design_closed_loop(design)
    h2 = wb.certify_h2(loop_sys, digits=DIGITS)
    qs = {}
    for spread in sc.polytope_spreads:
        q = wb.certify_stability(wb.close_loop(plant, design).A_cl,
                                 [wb.close_loop(pl, design).A_cl
                                  for pl in wb.plant_polytope(spread)])
        qs[f"{spread:g}"] = _strip_times(q.summary(), f"quadratic_stability_{spread:g}", times)
    open_loop = wb.certify_stability(plant.A, [pl.A for pl in wb.plant_polytope(0.1)])
    out = {"control": _strip_times(cert.control.summary(), "control", times),
           "estimator": _strip_times(cert.estimator.summary(), "estimator", times),
           "stability": _strip_times(cert.stability.summary(), "stability", times),
           "h2": {**_strip_times(h2.summary(), "h2", times),
                  "lyapunov_double_residual": _h2_double_residual(loop_sys)},
           "quadratic_stability": qs,
           "open_loop_plant_quadratic_stability_0.1": _strip_times(open_loop.summary(),
                                                                   "open_loop", times)}
    return out, times


def run(sc: Scenario, out: Path) -> dict:
    timings = {}
    t0 = time.perf_counter()
    plant = wb.two_mass_plant(**sc.plant)
    p, ts = plant.n_outputs, plant.ts
    filt = _filters(sc, p, ts)

    # --- identification (3.1)-(3.6) -------------------------------------------------------
    data = wb.simulate_experiment(plant, duration=sc.id_duration_s, seed=sc.id_seed,
                                  force_std=sc.id_force_std, bias=sc.id_bias)
    model = wb.identify_inertance(data.u, data.y_acc, ts, sc.order, block_rows=sc.block_rows)
    timings["identification_s"] = model.elapsed_s
    ident = {
        "markov_rel_error": wb.relative_markov_error(model, plant.inertance, sc.markov_horizon),
        "markov_horizon": sc.markov_horizon,
        "bias_estimate": model.v.tolist(),
        "bias_error_max_abs": float(np.abs(model.v - np.asarray(sc.id_bias)).max()),
        "pole_error_rad_s": wb.pole_error(model.A, plant.A_ct, ts),
        "singular_values_relative": (model.singular_values[:8] / model.singular_values[0]).tolist(),
        "fit_percent": model.fit_percent.tolist(),
        "residual_rms": model.residual_rms.tolist(),
        "n_samples": data.n_samples,
    }

    # --- compliance (3.11)-(3.24), both double integrators --------------------------------
    comps = {m: wb.compliance_from_inertance(model, method=m, horizon=sc.compliance_horizon)
             for m in wb.compliance.COMPLIANCE_METHODS}
    comp = comps[sc.compliance_method]
    compl = {}
    for m, c in comps.items():
        compl[m] = {
            "impulse_rel_error": wb.relative_markov_error(c.compliance, plant.compliance,
                                                          sc.markov_horizon),
            "impulse_rel_error_long": wb.relative_markov_error(c.compliance, plant.compliance,
                                                               sc.long_horizon),
            "fit_residual": c.fit_residual, "horizon": c.horizon}
    horizon_sweep = []
    for h in (20, 200, 2000):
        row = {"horizon": h}
        for m in wb.compliance.COMPLIANCE_METHODS:
            c = wb.compliance_from_inertance(model, method=m, horizon=h)
            row[m] = wb.relative_markov_error(c.compliance, plant.compliance, sc.markov_horizon)
        horizon_sweep.append(row)

    # --- designs (2.14)-(2.18), (4.1), closed loops (4.2)-(4.8), runs (Figs. 9-10) ---------
    def full(inertance, compliance, **kw):
        opts = dict(filt, E_u=sc.E_u, eps=sc.eps)
        opts.update(kw)
        d = wb.design_lqg(inertance, compliance, **opts)
        cl = wb.close_loop(plant, d)
        r = wb.simulate_tracking(plant, cl, duration=sc.sim_duration_s, bias=sc.bias,
                                 steady_window_s=sc.steady_window_s)
        return d, cl, r

    t1 = time.perf_counter()
    designs = {v: full(model, comp, variant=v) for v in wb.VARIANTS}
    timings["three_variants_design_close_simulate_s"] = time.perf_counter() - t1
    des, cl, trk = designs["consistent"]
    variants = {v: _design_summary(*designs[v], p, band=v == "consistent") for v in wb.VARIANTS}

    true_des, true_cl, true_trk = full(plant, None)
    nogbp_des, nogbp_cl, nogbp_trk = full(model, comp, G_bp=wb.identity_filter(p, ts),
                                          require_gbp_zero_dc=False)
    # Extension: with a force disturbance in the design model the estimator uses the
    # accelerometers, and G_bp becomes what keeps the bias out of the position.
    feedback = []
    feedback_loops = {}
    for sd in sc.force_noise_sweep:
        row = {"force_noise": sd}
        for key, gbp in (("with_G_bp", filt["G_bp"]), ("without_G_bp", wb.identity_filter(p, ts))):
            d, c, r = full(model, comp, G_bp=gbp, force_noise=sd,
                           require_gbp_zero_dc=key == "with_G_bp")
            info = _design_summary(d, c, r, p)
            row[key] = {k: info[k] for k in ("G_sens_v_dc_max_abs", "steady_rms_relative",
                                             "controller_gain_acc_max", "L_plant_block_max_abs",
                                             "closed_loop_rho")}
            feedback_loops[(sd, key)] = c
        no_bias = wb.simulate_tracking(plant, feedback_loops[(sd, "with_G_bp")],
                                       duration=sc.sim_duration_s, bias=(0.0,) * p,
                                       steady_window_s=sc.steady_window_s)
        row["with_G_bp"]["steady_rms_relative_no_bias"] = no_bias.steady_rms_relative.tolist()
        row["with_G_bp"]["peak_force_N_no_bias"] = float(np.abs(no_bias.u).max())
        feedback.append(row)
    printed_comp_des, _, printed_comp_trk = full(model, comps["printed"])
    p_est = wb.double_integration_estimate(trk.y_acc, ts)
    di_err = p_est - trk.y_pos
    bias = np.asarray(sc.bias)
    checkpoints = [10.0, 20.0, 40.0]
    baselines = {
        "double_integration": {
            "error_at_s": {str(s): np.abs(di_err[int(round(s / ts)) - 1]).tolist()
                           for s in checkpoints},
            "half_v_t_squared_at_s": {str(s): (0.5 * bias * s**2).tolist() for s in checkpoints},
        },
        "no_G_bp": _design_summary(nogbp_des, nogbp_cl, nogbp_trk, p),
        "true_model_design": _design_summary(true_des, true_cl, true_trk, p, band=True),
        "true_vs_identified_max_position_difference_m": float(
            np.abs(true_trk.y_pos - trk.y_pos).max()),
        "printed_compliance_design_steady_rms_relative":
            printed_comp_trk.steady_rms_relative.tolist(),
        "force_noise_sweep": feedback,
        "force_noise_figure": sc.force_noise_sweep[2],
    }

    sweep = []
    for E_u in sc.E_u_sweep:
        d, c, r = full(model, comp, E_u=E_u)
        sweep.append({"E_u": E_u, "steady_rms_relative": r.steady_rms_relative.tolist(),
                      "peak_force_N": float(np.abs(r.u).max()),
                      "rms_force_N": float(np.sqrt(np.mean(r.u**2))),
                      "control_residual": d.control_riccati.relative_residual,
                      "control_method": d.control_riccati.method,
                      "closed_loop_rho": c.spectral_radius})
    t1 = time.perf_counter()
    certificates, cert_times = _certificates(sc, plant, designs["consistent"][0])
    timings["certificates_s"] = time.perf_counter() - t1
    timings.update(cert_times)
    timings["total_s"] = time.perf_counter() - t0

    summary = {
        "scenario": asdict(sc),
        "plant": {"continuous_poles": plant.continuous_poles().tolist(),
                  "natural_frequencies_hz": plant.natural_frequencies_hz().tolist()},
        "identification": ident,
        "compliance": compl,
        "compliance_horizon_sweep": horizon_sweep,
        "variants": variants,
        "baselines": baselines,
        "E_u_sweep": sweep,
        "certificates": certificates,
        "figures": {},
        "frequency_checks": {},
        "environment": environment(),
    }
    figs, checks = _figures(out, sc, plant, model, comps, filt, cl, trk, nogbp_trk, true_trk,
                            p_est, designs, feedback_loops)
    summary["figures"] = figs
    summary["frequency_checks"] = checks
    write_json(out / "summary.json", summary)
    write_json(out / "timings.json", timings)
    write_text(out / "report.md", _report(sc, summary, figs))
    write_html_report(out / "report.md")
    return summary


# --------------------------------------------------------------------------------------------
# figures


def _band(ax):
    ax.axvspan(*BAND_HZ, color="0.9", zorder=0, label="command band 0.1–1 Hz")


def _figures(out, sc, plant, model, comps, filt, cl, trk, nogbp_trk, true_trk, p_est, designs,
             feedback_loops):
    plt.rcParams.update({"figure.dpi": 110, "font.size": 9, "axes.grid": True,
                         "grid.alpha": 0.3, "figure.constrained_layout.use": True})
    figs, checks = {}, {"digits": DIGITS}
    ts = plant.ts
    n_imp = 60_000
    t_imp = np.arange(n_imp) * ts
    h_true = wb.markov_parameters(plant.compliance, n_imp)
    h_id = {m: wb.markov_parameters(c.compliance, n_imp) for m, c in comps.items()}
    for fig_no, (i, j) in ((5, (0, 0)), (6, (1, 1))):
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
        a1.plot(t_imp, h_true[:, i, j], "k", lw=2, label="true compliance")
        a1.plot(t_imp, h_id["zoh"][:, i, j], "C0--", lw=1, label="identified, ZOH (3.13)")
        a1.set_ylabel(f"y_pos,{i + 1} (m)")
        a1.set_title(f"Fig. {fig_no}: position of m{i + 1}, unit impulse on u{j + 1} "
                     f"(other input 0)")
        a1.legend(loc="upper right")
        for m, style in (("zoh", "C0"), ("printed", "C3")):
            label = "ZOH (3.13)" if m == "zoh" else "printed (3.11)"
            a2.plot(t_imp, h_id[m][:, i, j] - h_true[:, i, j], style, lw=1, label=label)
        a2.set_ylabel("identified − true (m)")
        a2.set_xlabel("time (s)")
        a2.legend(loc="upper right")
        a2.ticklabel_format(axis="y", style="sci", scilimits=(0, 0))
        name = f"fig{fig_no:02d}_impulse_m{i + 1}.png"
        save_figure(fig, out / name)
        figs[f"fig{fig_no}"] = name

    for fig_no, key, title in ((7, "W_r", "Fig. 7: |W_r(1,1)|, (5.14)"),
                               (8, "G_bp", "Fig. 8: |G_bp(1,1)|, (5.15)")):
        fig, ax = plt.subplots(figsize=(7, 3.2))
        _band(ax)
        ax.semilogx(FREQ_HZ, _db(_magnitude(filt[key], 0, 0)), "C0")
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel("magnitude (dB)")
        ax.set_title(title)
        ax.legend(loc="upper right" if key == "W_r" else "lower right")
        name = f"fig{fig_no:02d}_{key}.png"
        save_figure(fig, out / name)
        figs[f"fig{fig_no}"] = name

    fig, axes = plt.subplots(2, 1, figsize=(7, 5.4), sharex=True, layout="constrained")
    for i, ax in enumerate(axes):
        ax.plot(trk.t, trk.r[:, i], "k--", lw=1.2, label="command r")
        ax.plot(trk.t, trk.y_pos[:, i], "C0", lw=1, label="position y_pos")
        ax.set_ylabel(f"m{i + 1} position (m)")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncol=2)
    axes[0].set_title("Fig. 9: position tracking, LQG on the identified model, biases 5, 3 m/s²")
    axes[-1].set_xlabel("time (s)")
    save_figure(fig, out / "fig09_tracking.png")
    figs["fig9"] = "fig09_tracking.png"

    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(trk.t, trk.y_acc[:, i], "C0", lw=1, label="measured acceleration")
        ax.plot(trk.t, trk.bias[:, i], "k--", lw=1.2, label="bias")
        late = trk.y_acc[trk.t >= 1.0, i]
        pad = 0.2 * (late.max() - late.min())
        ax.set_ylim(min(late.min(), 0.0) - pad, late.max() + pad)
        ax.annotate(f"start-up transient to {trk.y_acc[:, i].max():.0f} m/s² (clipped)",
                    xy=(0.0, late.max() + pad), xytext=(2.0, late.max() + 0.5 * pad),
                    fontsize=7, arrowprops=dict(arrowstyle="->", lw=0.6))
        ax.set_ylabel(f"m{i + 1} (m/s²)")
        ax.legend(loc="lower right")
    axes[0].set_title("Fig. 10: biased acceleration measurements during tracking")
    axes[-1].set_xlabel("time (s)")
    save_figure(fig, out / "fig10_acceleration.png")
    figs["fig10"] = "fig10_acceleration.png"

    for fig_no, sysname, title in ((11, "G_sens_r", "Fig. 11: |G_sens,r(i,i)|, r → z_pos (4.7)"),
                                   (12, "G_sens_v", "Fig. 12: |G_sens,v(i,i)|, v → y_pos (4.8)")):
        sys = getattr(cl, sysname)
        ext = _diag_magnitudes(sys, FREQ_EXT_HZ, DIGITS)
        dbl = _diag_magnitudes(sys, FREQ_HZ)
        checks[f"{sysname}_double_vs_extended_max_db"] = float(np.abs(
            _db(_diag_magnitudes(sys, FREQ_EXT_HZ)) - _db(ext)).max())
        checks[f"{sysname}_extended_max_db"] = float(_db(ext).max())
        checks[f"{sysname}_double_max_db"] = float(_db(dbl).max())
        fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
        for i, ax in enumerate(axes):
            _band(ax)
            ax.semilogx(FREQ_HZ, _db(dbl[:, i]), color="C1", lw=0.8, alpha=0.8,
                        label="double precision (python-control)")
            ax.semilogx(FREQ_EXT_HZ, _db(ext[:, i]), "C0", lw=1.5,
                        label=f"{DIGITS}-digit evaluation")
            ax.set_ylabel(f"({i + 1},{i + 1}) magnitude (dB)")
            ax.legend(loc="best", fontsize=7)
        axes[0].set_title(title)
        axes[-1].set_xlabel("frequency (Hz)")
        name = f"fig{fig_no:02d}_{sysname}.png"
        save_figure(fig, out / name)
        figs[f"fig{fig_no}"] = name

    # singular values
    fig, ax = plt.subplots(figsize=(7, 3.2))
    sv = model.singular_values / model.singular_values[0]
    ax.semilogy(np.arange(1, sv.size + 1), sv, "o-", ms=3)
    ax.axvline(sc.order + 0.5, color="C3", ls="--", label=f"order {sc.order}")
    ax.set_xlabel("index")
    ax.set_ylabel("σ_i / σ_1")
    ax.set_title("Order selection: singular values of the projected Hankel matrix (PO-MOESP)")
    ax.legend()
    save_figure(fig, out / "fig_singular_values.png")
    figs["singular_values"] = "fig_singular_values.png"

    # baseline: double integration
    fig, ax = plt.subplots(figsize=(7, 3.2))
    err = np.abs(p_est - trk.y_pos)
    for i in range(2):
        ax.loglog(trk.t[1:], err[1:, i], f"C{i}", label=f"m{i + 1}: |double integral − y_pos|")
        ax.loglog(trk.t[1:], 0.5 * sc.bias[i] * trk.t[1:] ** 2, "k:", lw=1.5, zorder=3,
                  label=f"m{i + 1}: v t²/2, v = {sc.bias[i]:g} m/s²")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position error (m)")
    ax.set_title("Baseline: position by double integration of the biased acceleration")
    ax.legend(fontsize=7)
    save_figure(fig, out / "fig_baseline_double_integration.png")
    figs["baseline_double_integration"] = "fig_baseline_double_integration.png"

    # baseline: no G_bp
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(trk.t, nogbp_trk.error[:, i], "C3", lw=1, label="LQG without G_bp (G_bp = I)")
        ax.plot(trk.t, trk.error[:, i], "C0", lw=1, label="LQG with G_bp (5.15)")
        ax.set_ylabel(f"m{i + 1}: y_pos − r (m)")
        ax.legend(loc="upper right")
    axes[0].set_title("Baseline: tracking error with and without the backward-path filter")
    axes[-1].set_xlabel("time (s)")
    save_figure(fig, out / "fig_baseline_no_gbp.png")
    figs["baseline_no_gbp"] = "fig_baseline_no_gbp.png"

    # baseline: true vs identified design
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(trk.t, true_trk.error[:, i], "k", lw=2, label="designed on the true model")
        ax.plot(trk.t, trk.error[:, i], "C0--", lw=1, label="designed on the identified model")
        ax.set_ylabel(f"m{i + 1}: y_pos − r (m)")
        ax.legend(loc="upper right")
    axes[0].set_title("Baseline: tracking error, LQG on the true vs the identified model")
    axes[-1].set_xlabel("time (s)")
    save_figure(fig, out / "fig_baseline_true_vs_identified.png")
    figs["baseline_true_vs_identified"] = "fig_baseline_true_vs_identified.png"

    # G_bp's role once the controller feeds back the accelerometers (force-noise extension)
    sd = sc.force_noise_sweep[2]
    slow = [m for m in feedback_loops[(sd, "with_G_bp")].slow_modes
            if m.dominant_block == "controller: G_bp estimate"][0]
    checks["gbp_cancelling_pole"] = slow.eigenvalue
    checks["gbp_cancelling_time_constant_s"] = slow.time_constant_s
    checks["gbp_corner_hz"] = 1.0 / (2 * np.pi * slow.time_constant_s)
    f_fb = np.logspace(-7, np.log10(499.0), 80)  # down to 1e-7 Hz, where G_bp acts
    mags = {key: _diag_magnitudes(feedback_loops[(sd, key)].G_sens_v, f_fb, DIGITS)
            for key in ("without_G_bp", "with_G_bp")}
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for i, ax in enumerate(axes):
        for key, style, label in (("without_G_bp", "C3", "without G_bp (G_bp = I)"),
                                  ("with_G_bp", "C0", "with G_bp (5.15)")):
            ax.semilogx(f_fb, _db(mags[key][:, i]), style, label=label)
        ax.set_ylabel(f"|G_sens,v({i + 1},{i + 1})| (dB)")
        ax.axvline(checks["gbp_corner_hz"], color="k", ls=":", lw=1,
                   label=f"corner of the cancelling pole, {checks['gbp_corner_hz']:.2g} Hz")
        ax.legend(loc="lower left", fontsize=7)
    axes[0].set_title(f"Bias to position with a force disturbance σ_d = {sd:g} N in the design "
                      "model")
    axes[-1].set_xlabel("frequency (Hz)")
    save_figure(fig, out / "fig_baseline_gbp_with_feedback.png")
    figs["baseline_gbp_with_feedback"] = "fig_baseline_gbp_with_feedback.png"

    # variants: estimator closed-loop poles nearest z = 1
    fig, ax = plt.subplots(figsize=(7, 3.9), layout="constrained")
    for k, (v, (d, _, _)) in enumerate(designs.items()):
        prob = d.problem
        lam = np.linalg.eigvals(prob.A - d.L @ prob.C)
        lam = lam[np.argsort(-np.abs(lam))][:4]
        ax.plot(np.full(lam.size, k), np.abs(lam) - 1, "o",
                label=f"{v}: max |λ| − 1 = {np.abs(lam).max() - 1:.2e}")
    ax.set_yscale("symlog", linthresh=1e-13)
    ax.axhline(0.0, color="k", lw=0.8)
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, max(hi, 1e-10))  # always show the unstable side
    ax.text(0.99, 0.98, "outside the unit circle (unstable) ↑", transform=ax.transAxes,
            ha="right", va="top", fontsize=7)
    ax.text(0.99, 0.02, "inside (stable) ↓", transform=ax.transAxes, ha="right", va="bottom",
            fontsize=7)
    ax.set_xticks(range(len(designs)), list(designs))
    ax.set_xlim(-0.5, len(designs) - 0.5)
    ax.set_ylabel("|λ| − 1 (symlog)")
    ax.set_title("Estimator poles (A − LC of the standard problem) nearest the unit circle")
    fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncol=3, fontsize=7)
    save_figure(fig, out / "fig_variants_estimator_poles.png")
    figs["variants_estimator_poles"] = "fig_variants_estimator_poles.png"
    return figs, checks


# --------------------------------------------------------------------------------------------
# report


def _pct(xs):
    return " / ".join(f"{100 * x:.2f} %" for x in xs)


def _certificate_section(c: dict) -> list:
    """The report's convex-certificate section (workbench.certificates, workbench.stability)."""
    rows = []
    for key in ("control", "estimator"):
        e = c[key]
        rows.append([key, fmt(e["residual"]), f"{e['spectral_radius']:.12f}",
                     fmt(e["min_eig_rel"]), fmt(e["relative_gap"]), fmt(e["dual_residual"]),
                     e.get("sdp_status", "—"), fmt(e["sdp_difference"]),
                     "certified" if e["certified"] else e["verdict"].replace("rejected: ",
                                                                              "rejected — ")])
    st, h2 = c["stability"], c["h2"]
    off = {k: fmt(abs(h2[k] / h2["extended"] - 1))  # each H2 value's distance to the 40 digits
           for k in ("lmi", "lyapunov", "lyapunov_double_residual", "python_control_dlyap")}
    qrows = [[f"±{100 * float(k):g} %", v["n_vertices"], f"{max(v['spectral_radii']):.12f}",
              fmt(v["margin"]), fmt(v["min_eig_X"]), fmt(v["min_eig_decrease"]),
              v["sdp_status"], "certified" if v["certified"] else "not certified"]
             for k, v in c["quadratic_stability"].items()]
    ol = c["open_loop_plant_quadratic_stability_0.1"]
    qrows.append(["±10 %, open-loop plant alone", ol["n_vertices"],
                  f"{max(ol['spectral_radii']):.12f}", fmt(ol["margin"]), fmt(ol["min_eig_X"]),
                  fmt(ol["min_eig_decrease"]), ol["sdp_status"],
                  "certified" if ol["certified"] else "not certified"])
    return [
        "## Convex certificates of the design",
        "",
        "Each Riccati solution is checked by the closed-form dual certificate (Z from the "
        "closed-loop Lyapunov equation; λ_min of the LMI matrix M(P) and the duality gap "
        "tr(W Res)/tr P, evaluated in numpy) and by the primal SDP (cvxpy + Clarabel, the "
        "workbench's conditioned formulation), `workbench.certify_design`:",
        "",
        markdown_table(["equation", "DARE residual", "ρ(closed loop)", "λ_min(M(P))/‖M‖",
                        "gap / tr P", "dual residual", "SDP status", "‖P_sdp − P‖/‖P‖",
                        "verdict"], rows),
        "",
        "On the estimator equation (closed-loop pole at 1 − 2.5e-9, LMI interior ~2e-9 wide) "
        "no SDP written in P converges; the SDP column is the centered formulation (the SDP in "
        "the correction around re-centered iterates, its constant part in extended "
        "precision; reports/dare_vs_sdp), which the automatic plan falls back to.",
        "",
        f"Closed-loop stability with the true plant: Lyapunov equation certificate "
        f"{'passed' if st['equation_certified'] else 'failed'} (residual "
        f"{fmt(st['equation_residual'])}); Lyapunov LMI in the whitened basis: {st['sdp_status']},"
        f" margin t = {fmt(st['margin'])}, λ_min(X − AᵀXA)/‖X‖ = {fmt(st['min_eig_decrease'])}"
        f" (independent check): {'certified' if st['certified'] else 'not certified'}.",
        "",
        "H2 norm of the design loop (w → z, the LQG cost):",
        "",
        markdown_table(["method", "‖T_zw‖₂"],
                       [["Lyapunov equation (SLICOT SB03MD, balanced, refined on "
                         "extended-precision residuals)", f"{h2['lyapunov']:.10g}"],
                        ["the same, refined on a double-precision residual",
                         f"{h2['lyapunov_double_residual']:.10g}"],
                        ["LMI (cvxpy + Clarabel, whitened basis)", f"{h2['lmi']:.10g}"],
                        ["python-control `norm(sys, 2)`", f"{h2['python_control']:.10g}"],
                        ["python-control `dlyap`", f"{h2['python_control_dlyap']:.10g}"],
                        ["Smith doubling in 40-digit arithmetic", f"{h2['extended']:.10g}"]]),
        "",
        "The 40-digit doubling sums the impulse response exactly for the float64 matrices; the "
        f"LMI agrees with it to {off['lmi']}, the Lyapunov equation to {off['lyapunov']} "
        f"(refined on a double-precision residual: {off['lyapunov_double_residual']}) and "
        f"python-control's dlyap to {off['python_control_dlyap']}: the loop has "
        "eigenvalue pairs with λ_i λ_j ≈ 1, which makes the Stein equation ill-conditioned, and "
        "a residual in double precision is lost in the rounding of A X Aᵀ. "
        "python-control's `norm` returns inf because a pole lies within its 1e-5 tolerance of "
        "the unit circle.",
        "",
        "Quadratic stability of the loop (the controller designed on the identified model) over "
        "the polytope of plants with ±spread on m1, m2, k1 and k2 (16 vertices and the true "
        "plant), by a common Lyapunov LMI and the independent eigenvalue check:",
        "",
        markdown_table(["spread", "vertices", "max ρ over vertices", "LMI margin t",
                        "λ_min(X)/‖X‖", "λ_min(X − AᵢᵀXAᵢ)/‖X‖", "SDP status", "verdict"],
                       qrows),
        "",
        "Every vertex is stable on its own. At ±10 % the LMI finds no common quadratic "
        f"Lyapunov function even for the open-loop plant family (best margin t = "
        f"{fmt(ol['margin'])}, solver status {ol['sdp_status']}: evidence, not a proof of "
        "infeasibility); the paper's controller leaves the plant dynamics as they are (it feeds "
        "back nothing), so its loop cannot be certified that way either. "
        + _quadratic_summary(c["quadratic_stability"]),
        "",
    ]


def _quadratic_summary(qs: dict) -> str:
    label = {k: f"±{100 * float(k):g} %" for k in qs}
    certified = [label[k] for k, v in qs.items() if v["certified"]]
    edge = [k for k, v in qs.items() if not v["certified"] and v["margin"] > 0]
    text = f"Certified by the LMI and the independent check: {', '.join(certified) or 'none'}."
    for k in edge:
        text += (f" At {label[k]} the solver's margin is positive (t = {fmt(qs[k]['margin'])}) "
                 f"but its X fails the independent check (λ_min(X − AᵢᵀXAᵢ)/‖X‖ = "
                 f"{fmt(qs[k]['min_eig_decrease'])}), so that is no certificate: margins this "
                 "small relative to ‖X‖ (the controller's slow modes) are below what a "
                 "double-precision check can confirm.")
    return text


def _report(sc: Scenario, s: dict, figs: dict) -> str:
    idn, comp, var, base = s["identification"], s["compliance"], s["variants"], s["baselines"]
    con = var["consistent"]
    env = s["environment"]
    pk = env["packages"]
    lines = [
        "# Paper reproduction: two-mass system with biased accelerometers",
        "",
        "Chandrasekar & Bernstein, *Position Control Using Acceleration-Based Identification and "
        "Feedback With Unknown Measurement Bias*, J. Dyn. Sys., Meas., Control 130(1), 014501 "
        "(2008). Generated by `studies/paper_two_mass.py` (`make reproduce`); every number below "
        "is in `summary.json`.",
        "",
        "## Key numbers",
        "",
        markdown_table(["quantity", "value", "target"], [
            ["identified inertance, relative Markov-parameter error (first "
             f"{idn['markov_horizon']} samples)", fmt(idn["markov_rel_error"]), "≤ 1e-8"],
            ["bias estimate v_id (m/s²)", ", ".join(f"{x:.12g}" for x in idn["bias_estimate"]),
             "[5, 3]"],
            ["bias estimate, max abs error", fmt(idn["bias_error_max_abs"]), "≤ 1e-8"],
            ["continuous-time pole error (rad/s)", fmt(idn["pole_error_rad_s"]), "—"],
            ["compliance impulse error, ZOH (3.13)", fmt(comp["zoh"]["impulse_rel_error"]),
             "≤ 2e-4"],
            ["compliance impulse error, printed (3.11)",
             fmt(comp["printed"]["impulse_rel_error"]), "reported"],
            ["max |G_sens,v(1)| (Proposition 2.1)", fmt(con["G_sens_v_dc_max_abs"]), "≤ 1e-10"],
            ["closed-loop spectral radius (true plant)", f"{con['closed_loop_rho']:.12f}", "< 1"],
            ["steady-state RMS error m1 / m2, last "
             f"{sc.steady_window_s:g} s of {sc.sim_duration_s:g} s",
             _pct(con["steady_rms_relative"]),
             "≤ 3 % each"],
            [f"peak force during the run (N), at t = {con['peak_force_time_s']:g} s",
             fmt(con["peak_force_N"]), "—"],
        ]),
        "",
        "## Assumptions of this reproduction",
        "",
        "The paper does not give these; NOTES §1 explains the defaults.",
        "",
        markdown_table(["item", "value", "why"], [
            ["m1, m2, k1, k2, c1, c2",
             ", ".join(f"{k}={v:g}" for k, v in sc.plant.items() if k != "ts"),
             "modes at " + ", ".join(f"{f:.3f} Hz" for f in s["plant"]["natural_frequencies_hz"])
             + ", inside the 0.1–1 Hz band"],
            ["sampling time t_s", f"{sc.plant['ts']:g} s",
             "W_r's poles 0.995 / 0.9995 sit at 0.8 / 0.08 Hz only at 1 kHz"],
            ["bias during identification and tracking",
             f"{list(sc.id_bias)} / {list(sc.bias)} m/s²", "second value cut off in the paper"],
            ["identification record", f"{sc.id_duration_s:g} s white force, σ = "
             f"{sc.id_force_std:g} N, seed {sc.id_seed}, no sensor noise", "as in the paper"],
            ["subspace method", f"PO-MOESP, {sc.block_rows} block rows, order {sc.order}",
             "constant input projected out; v in the final LS (NOTES §3)"],
            ["compliance", f"{sc.compliance_method} double integrator, horizon n + 1",
             "(3.13); C_pos = F G† (NOTES §2 items 4–5)"],
            ["W_r", f"(z − 1)/((z − {sc.W_r_poles[0]})(z − {sc.W_r_poles[1]})) I", "(5.14)"],
            ["G_bp", f"(z − 1)/(z − {sc.G_bp_pole}) I", "(5.15)"],
            ["W_b", f"(1 + {sc.W_b_gain}/(z − {sc.W_b_pole})) I",
             "not given; stable biproper low-pass (NOTES §1)"],
            ["E_u, ε", f"{sc.E_u:g} I, {sc.eps:g}",
             "not given; E_u from the sweep below, ε on both channels"],
            ["design variant", "consistent", "NOTES §2 items 1–2"],
        ]),
        "",
        "## Identification (3.1)–(3.6)",
        "",
        f"PO-MOESP on {idn['n_samples']} samples. The relative singular values of the projected "
        "Hankel matrix are " + ", ".join(fmt(x) for x in idn["singular_values_relative"])
        + ": four states stand clear of the round-off floor. Fit "
        + ", ".join(f"{x:.10g} %" for x in idn["fit_percent"]) + ".",
        "",
        f"![singular values]({figs['singular_values']})",
        "",
        "*Order selection: singular values of the projected Hankel matrix, normalized by the "
        "largest; the gap after the fourth is the model order.*",
        "",
        "## Compliance (3.11)–(3.24): printed (3.11) against the ZOH realization (3.13)",
        "",
        "Relative impulse-response error of the identified compliance against the true one, "
        "with the n + 1 Markov parameters of the paper and longer fit horizons:",
        "",
        markdown_table(["fit horizon", "ZOH (3.13)", "printed (3.11)"],
                       [[r["horizon"], fmt(r["zoh"]), fmt(r["printed"])]
                        for r in [{"horizon": f"n + 1 = {comp['zoh']['horizon']}",
                                   "zoh": comp["zoh"]["impulse_rel_error"],
                                   "printed": comp["printed"]["impulse_rel_error"]}]
                        + s["compliance_horizon_sweep"]]),
        "",
        f"Over {sc.long_horizon} samples ({sc.long_horizon * sc.plant['ts']:g} s, where the "
        f"impulse response has decayed) the errors are {fmt(comp['zoh']['impulse_rel_error_long'])}"
        f" (ZOH) and {fmt(comp['printed']['impulse_rel_error_long'])} (printed). The printed "
        "double integrator is a different system from its own realization (3.13) and costs about "
        "an order of magnitude in accuracy. Longer horizons make the fit worse: the cascade has a "
        "pole at z = 1 that the stable (A_id, B_id) cannot follow. Designed on the printed "
        "compliance, the loop tracks with "
        + _pct(base["printed_compliance_design_steady_rms_relative"]) + " steady-state RMS error.",
        "",
        "Beyond the paper (NOTES §3): the exact continuous-time relation C_pos = C_acc A_ct⁻² "
        "(`method=\"continuous\"`) gives an impulse error of "
        f"{fmt(comp['continuous']['impulse_rel_error'])}, and the CasADi constrained fit "
        "(`method=\"casadi\"`, the relation as a hard constraint, qpOASES) "
        f"{fmt(comp['casadi']['impulse_rel_error'])}, against "
        f"{fmt(comp['zoh']['impulse_rel_error'])} for the ZOH fit. The floor is the identified "
        "model's own accuracy; the design here keeps the paper's (3.13).",
        "",
        f"![Fig. 5]({figs['fig5']})",
        "",
        "*Fig. 5: position of m1 for a unit impulse on u1 (u2 = 0): true compliance and the "
        "identified one (top), and the error of the identified compliance with each double "
        "integrator (bottom).*",
        "",
        f"![Fig. 6]({figs['fig6']})",
        "",
        "*Fig. 6: the same for m2 and an impulse on u2 (u1 = 0).*",
        "",
        "## Filters",
        "",
        f"![Fig. 7]({figs['fig7']})",
        "",
        "*Fig. 7: |W_r(1,1)| (5.14), the command model: high gain in the 0.1–1 Hz band (grey), "
        "a zero at z = 1 (DC).*",
        "",
        f"![Fig. 8]({figs['fig8']})",
        "",
        "*Fig. 8: |G_bp(1,1)| (5.15): a zero at z = 1 blocks a constant bias, unit gain above "
        "about 2 Hz.*",
        "",
        "## Tracking with biased accelerometers (Figs. 9–10)",
        "",
        f"![Fig. 9]({figs['fig9']})",
        "",
        "*Fig. 9: commands (dashed) and true positions (solid) of m1 and m2, LQG designed on the "
        "identified model, closed around the true plant, constant biases "
        f"{list(sc.bias)} m/s² present from t = 0. Steady-state RMS error over the last "
        f"{sc.steady_window_s:g} s: {_pct(con['steady_rms_relative'])} of the amplitudes.*",
        "",
        f"![Fig. 10]({figs['fig10']})",
        "",
        "*Fig. 10: the biased acceleration measurements the controller receives (through G_bp); "
        "dashed: the biases.*",
        "",
        "## Sensitivities (4.7)–(4.8)",
        "",
        f"![Fig. 11]({figs['fig11']})",
        "",
        "*Fig. 11: |G_sens,r(i,i)|, command to tracking error, evaluated with "
        f"{s['frequency_checks']['digits']} digits (blue) and in double precision by "
        "python-control (orange); they differ by up to "
        f"{s['frequency_checks']['G_sens_r_double_vs_extended_max_db']:.2f} dB, near the 0.1 Hz "
        "mode, where closed-loop poles within 1e-9 of z = 1 amplify round-off. In the band "
        f"({s['frequency_checks']['digits']} digits): peak "
        + " / ".join(f"{x:.1f} dB" for x in con["G_sens_r_band_peak_db"]) + ", at the command "
        "frequencies " + " / ".join(f"{x:.1f} dB" for x in con["G_sens_r_at_command_db"])
        + ". Below the band the sensitivity rises: W_r has a zero at z = 1, so the design does "
        f"not track DC; |G_sens,r(1)| reaches {fmt(con['G_sens_r_dc_max_abs'])} through the slow "
        "mode described below.*",
        "",
        f"![Fig. 12]({figs['fig12']})",
        "",
        "*Fig. 12: |G_sens,v(i,i)|, bias to position. Evaluated with "
        f"{s['frequency_checks']['digits']} digits (blue), G_sens,v of the design's own matrices "
        f"stays below {s['frequency_checks']['G_sens_v_extended_max_db']:.0f} dB at every "
        "frequency: it is zero up to the rounding of the matrices, because this controller does "
        "not feed back the accelerometers (see the baselines). The double-precision curve "
        f"(orange, up to {s['frequency_checks']['G_sens_v_double_max_db']:.0f} dB) is round-off. "
        "The paper's Fig. 12 sits between −100 and −250 dB, the same range, which suggests that it "
        "shows round-off too. At DC, max |G_sens,v(1)| = "
        f"{fmt(con['G_sens_v_dc_max_abs'])} in double precision (Proposition 2.1).*",
        "",
        "## Slowest closed-loop modes (consistent design, true plant)",
        "",
        markdown_table(["eigenvalue", "1 − |λ|", "time constant (s)", "lives in (share)"],
                       [[f"{m['eigenvalue'].real:.12f}{m['eigenvalue'].imag:+.2e}j",
                         fmt(m["one_minus_abs"]), fmt(m["time_constant_s"]),
                         f"{m['block']} ({m['share']:.0%})"] for m in con["slow_modes"]]),
        "",
        "The slowest mode is internally stable in name only: its time constant is days. It lives "
        "in the controller's estimate of the W_r states, which see r only through W_r's zero at "
        "z = 1 (NOTES §2 item 3). A command with a DC component excites it; the sinusoidal "
        "commands here do not.",
        "",
        "## Consistent against printed standard problems",
        "",
        "- **consistent** (default): the standard problem built by interconnection, ε noise on "
        "both measurement channels (NOTES §2 items 1–2).",
        "- **as-printed**: (2.16)–(2.18) literally: no path from the bias model into x_bp, ε on "
        "the r channel only. In this model the bias reaches ỹ_acc through D_bp alone, bypassing "
        "G_bp's zero, so the channel is not blind at z = 1 and the estimator happens to be "
        "stabilizing; the model is still wrong about how the bias reaches the controller.",
        "- **printed-eps**: the consistent interconnection with ε on the r channel only, as "
        "printed in (2.18). Here the estimator Riccati equation has a unit-circle eigenvalue: "
        "the case NOTES §2 item 2 reports.",
        "",
        markdown_table(
            ["variant", "ρ(𝒜 − L𝒞) − 1", "estimator residual", "closed-loop ρ − 1",
             "max |G_sens,v(1)|", "steady RMS error m1 / m2", "slowest mode lives in"],
            [[v, f"{d['estimator_rho'] - 1:+.2e}", fmt(d["estimator_residual"]),
              f"{d['closed_loop_rho'] - 1:+.2e}", fmt(d["G_sens_v_dc_max_abs"]),
              _pct(d["steady_rms_relative"]), d["slow_modes"][0]["block"]]
             for v, d in var.items()]),
        "",
        f"![estimator poles]({figs['variants_estimator_poles']})",
        "",
        "*Signed distance |λ| − 1 of the estimator's closed-loop poles 𝒜 − L𝒞 from the unit "
        "circle for each variant (symmetric log scale, zero at the unit circle). The printed-eps "
        "estimator has a pole on the unit circle to round-off (|λ| − 1 = "
        f"{var['printed-eps']['estimator_rho'] - 1:+.1e}): its Riccati equation has a "
        "unit-circle eigenvalue, so the pole stays at z = 1 in exact arithmetic and only "
        "round-off (and the basis the solver worked in) decides on which side it lands. The "
        "loop is not asymptotically stable, although over 40 s nothing of it shows.*",
        "",
        "## Baselines",
        "",
        "### Double integration of the biased acceleration",
        "",
        markdown_table(["time (s)", "|error| m1 / m2 (m)", "v t²/2 m1 / m2 (m)"],
                       [[t, " / ".join(fmt(x) for x in base["double_integration"]["error_at_s"][t]),
                         " / ".join(fmt(x) for x in
                                    base["double_integration"]["half_v_t_squared_at_s"][t])]
                        for t in base["double_integration"]["error_at_s"]]),
        "",
        f"![double integration]({figs['baseline_double_integration']})",
        "",
        "*Position obtained by double integration (ZOH, from rest) of the measured acceleration "
        "during the tracking run, against the true position: the error follows v t²/2 "
        "(dotted).*",
        "",
        "### The same LQG without G_bp",
        "",
        "The expected result, a steady position offset from the bias, does **not** appear in "
        "the paper's standard problem. Without G_bp, max |G_sens,v(1)| = "
        f"{fmt(base['no_G_bp']['G_sens_v_dc_max_abs'])} and the steady-state RMS error is "
        + _pct(base["no_G_bp"]["steady_rms_relative"]) + " (with G_bp: "
        + _pct(con["steady_rms_relative"]) + "). The reason is structural: in (2.15)–(2.17) no "
        "noise drives the plant states (𝒟₁ has zero rows for x), and the plant is stable, so the "
        "steady-state Kalman gain on the plant-state estimate is zero (largest entry "
        f"{fmt(con['L_plant_block_max_abs'])}), and the states of G_bp and W_b carry no cost, so "
        "K ignores them. The controller therefore does not feed the accelerometers back: at the "
        f"command frequencies max |G_c,y| = {fmt(con['controller_gain_acc_max'])} "
        f"({s['frequency_checks']['digits']}-digit evaluation; double precision returns "
        f"{fmt(con['controller_gain_acc_max_double_precision'])}, round-off) against "
        f"max |G_c,r| = {fmt(con['controller_gain_r_max'])}. It runs the identified model open "
        "loop from r, and a bias cannot reach the position whether or not G_bp is there. Fig. 12's "
        "very low |G_sens,v| at all frequencies (the paper's too) says the same.",
        "",
        f"![no G_bp]({figs['baseline_no_gbp']})",
        "",
        "*Tracking error with the backward-path filter (blue) and without it (red), paper's "
        "problem: the two coincide, since this controller ignores the accelerometers.*",
        "",
        "To see what G_bp is for, the workbench can add a white force disturbance σ_d w_d at the "
        "plant input of the design model (`design_lqg(..., force_noise=σ_d)`, an extension; "
        "σ_d = 0 is the paper). Then the estimator uses the accelerometers and, without G_bp, the "
        "bias reaches the position; with G_bp it does not (Proposition 2.1):",
        "",
        markdown_table(["σ_d (N)", "max |G_c,y| at command freq.", "max |G_sens,v(1)| with G_bp",
                        "without G_bp", "steady RMS error with G_bp", "without G_bp",
                        "with G_bp, no bias"],
                       [[fmt(r["force_noise"]), fmt(r["with_G_bp"]["controller_gain_acc_max"]),
                         fmt(r["with_G_bp"]["G_sens_v_dc_max_abs"]),
                         fmt(r["without_G_bp"]["G_sens_v_dc_max_abs"]),
                         _pct(r["with_G_bp"]["steady_rms_relative"]),
                         _pct(r["without_G_bp"]["steady_rms_relative"]),
                         _pct(r["with_G_bp"]["steady_rms_relative_no_bias"])]
                        for r in base["force_noise_sweep"]]),
        "",
        f"![G_bp with feedback]({figs['baseline_gbp_with_feedback']})",
        "",
        f"*|G_sens,v| with σ_d = {base['force_noise_figure']:g} N in the design model "
        f"({DIGITS}-digit evaluation): without G_bp (red) the bias-to-position gain is flat down "
        "to DC, a steady offset per m/s² of bias; with G_bp (blue) it falls to zero at DC, but "
        "only below about "
        f"{fmt(s['frequency_checks']['gbp_corner_hz'])} Hz (dotted line). The LQG controller, "
        "which knows G_bp, nearly cancels its zero at z = 1 with a pole at "
        f"{s['frequency_checks']['gbp_cancelling_pole'].real:.10f} in its estimate of the G_bp "
        f"state (time constant {fmt(s['frequency_checks']['gbp_cancelling_time_constant_s'])} "
        "s), so G_bp protects the position only asymptotically, over hours. In the table, "
        "the largest σ_d tracks well without bias but badly with it: the transient of the bias "
        "switched on at t = 0 has not died out after "
        f"{sc.sim_duration_s:g} s. Proposition 2.1 is asymptotic, and here slow.*",
        "",
        "Controllers that use the accelerometers *and* forget a bias within seconds come from "
        "convex synthesis with a pole region (`design_lmi`: every closed-loop mode faster than "
        "τ_max, G_bp kept in the loop so that Proposition 2.1 still holds by structure); "
        "`reports/feedback_design/` compares them with these LQGs on the same identified model "
        "(tracking, force-disturbance rejection, bias steps and ramps, robust stability by a "
        "parameter-dependent certificate and a grid of the plant family) and says which of "
        "their targets are not met; `reports/bias_limit/` bounds what any linear controller "
        "can do there, from both sides (the best controllers found, and a proved lower bound "
        "of the trade-off between rejecting a force and forgetting a bias step).",
        "",
        "### LQG designed on the true model",
        "",
        markdown_table(["design model", "steady RMS error m1 / m2", "closed-loop ρ",
                        "max |G_sens,v(1)|", "peak force (N)"],
                       [["identified", _pct(con["steady_rms_relative"]),
                         f"{con['closed_loop_rho']:.12f}", fmt(con["G_sens_v_dc_max_abs"]),
                         fmt(con["peak_force_N"])],
                        ["true", _pct(base["true_model_design"]["steady_rms_relative"]),
                         f"{base['true_model_design']['closed_loop_rho']:.12f}",
                         fmt(base["true_model_design"]["G_sens_v_dc_max_abs"]),
                         fmt(base["true_model_design"]["peak_force_N"])]]),
        "",
        "Largest difference between the two position trajectories: "
        f"{fmt(base['true_vs_identified_max_position_difference_m'])} m.",
        "",
        f"![true vs identified]({figs['baseline_true_vs_identified']})",
        "",
        "*Tracking error of the design on the true model (black) and on the identified model "
        "(dashed): the identified model costs almost nothing here.*",
        "",
        "## Choice of E_u",
        "",
        "Smaller E_u tracks better, asks for more force and makes the Riccati equations harder "
        "(NOTES §3). Identified model, consistent variant, ε = " + f"{sc.eps:g}:",
        "",
        markdown_table(["E_u", "steady RMS error m1 / m2", "peak force (N)", "RMS force (N)",
                        "control DARE residual", "initial solver", "closed-loop ρ"],
                       [[fmt(r["E_u"]), _pct(r["steady_rms_relative"]), fmt(r["peak_force_N"]),
                         fmt(r["rms_force_N"]), fmt(r["control_residual"]), r["control_method"],
                         f"{r['closed_loop_rho']:.12f}"] for r in s["E_u_sweep"]]),
        "",
        f"E_u = {sc.E_u:g} is the default: it meets the 3 % target with margin on both masses. "
        f"The peak force is the start-up transient at t = {con['peak_force_time_s']:g} s: the "
        "sinusoidal commands start from rest with non-zero velocity. The bias plays no part: "
        "without it the peak is "
        f"{fmt(base['force_noise_sweep'][0]['with_G_bp']['peak_force_N_no_bias'])} N, "
        "since this controller does not feed back the accelerometers.",
        "",
        *_certificate_section(s["certificates"]),
        "## Reproducibility",
        "",
        f"Seeds: identification record {sc.id_seed}. Python {env['python']} on {env['machine']}; "
        + ", ".join(f"{k} {v}" for k, v in pk.items()) + ". Wall times are in `timings.json` "
        "(they vary between runs; nothing else does).",
        "",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="output folder "
                        "(default reports/paper_two_mass)")
    parser.add_argument("--seed", type=int, default=Scenario.id_seed,
                        help="seed of the identification record")
    args = parser.parse_args(argv)
    sc = Scenario(id_seed=args.seed)
    out = args.out if args.out is not None else report_dir(sc.name)
    out.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    s = run(sc, out)
    con = s["variants"]["consistent"]
    print(f"wrote {out} in {time.perf_counter() - t:.1f} s: Markov error "
          f"{s['identification']['markov_rel_error']:.2e}, compliance error "
          f"{s['compliance']['zoh']['impulse_rel_error']:.2e}, |G_sens,v(1)| "
          f"{con['G_sens_v_dc_max_abs']:.1e}, steady RMS error "
          f"{_pct(con['steady_rms_relative'])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
