"""An H∞ bound on the force-disturbance channel of the LMI design, and its certificate.

Writes ``reports/hinf_bound/``: ``report.md``/``report.html``, ``summary.json`` and a figure.
Run with ``python -m studies.hinf_bound [--out DIR] [--quick]``.

On the paper's identified model (the feedback-design study's first LMI design: τ_max = 10 s,
σ_d = 1 N, E_u = 1e-6, ε = 1e-3, the 5 Hz command model, W_b = 0.1/(z − 0.999)), the design is
solved without an H∞ constraint and then with ``‖T_{w_d → z_pos}‖∞ < f · γ₀`` for several
factors f of the free design's own norm γ₀.  Each design is certified by ``certify_design``
with the true plant (its H∞ claim by the bounded-real LMI, checked in 40-digit balls:
:func:`workbench.hinf.certify_hinf`).  ``--quick`` runs the one-mass plant of the tests.
"""

from __future__ import annotations

import argparse
import string
import time
from dataclasses import asdict, dataclass

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import workbench as wb  # noqa: E402
from workbench.hinf import hinf_norm  # noqa: E402
from workbench.reporting import environment, fmt, markdown_table, save_figure  # noqa: E402
from workbench.stability import _hinf_channel_of, design_closed_loop  # noqa: E402

try:
    from studies.feedback_design import QUICK as FEEDBACK_QUICK
    from studies.feedback_design import Scenario as FeedbackScenario
    from studies.feedback_design import evaluate, identified_model
    from studies.paths import report_dir, write_outputs
except ImportError:  # pragma: no cover
    from feedback_design import QUICK as FEEDBACK_QUICK
    from feedback_design import Scenario as FeedbackScenario
    from feedback_design import evaluate, identified_model
    from paths import report_dir, write_outputs

CHANNEL = {"inputs": ["w_d"], "outputs": ["z_pos"]}


@dataclass(frozen=True)
class Scenario:
    name: str = "hinf_bound"
    plant: str = "paper"  # or "one_mass" (the tests' plant, for --quick)
    factors: tuple = (4.0, 2.0, 1.0, 0.7)
    tau_max: float = 10.0
    force_noise: float = 1.0
    E_u: float = 1e-6
    eps: float = 1e-3
    W_r_cutoff_hz: float = 5.0
    W_b_gain: float = 0.1
    W_b_pole: float = 0.999


QUICK = dict(plant="one_mass", factors=(2.0, 0.7), E_u=1e-2, eps=1e-2, tau_max=5.0)


def _problem(sc: Scenario):
    """(true plant, model, compliance, filters) of the scenario."""
    if sc.plant == "paper":
        plant = wb.two_mass_plant()
        model, comp = identified_model(FeedbackScenario(), plant)
    else:
        plant = wb.chain_plant([2.0], [3.0], [0.2], ts=1e-3)
        model, comp = plant, None
    p, ts = plant.n_outputs, plant.ts
    if sc.plant != "paper":  # the tests' design: the default filters
        return plant, model, comp, {}
    filters = dict(W_r=wb.smoothed_reference_filter(p, ts, cutoff_hz=sc.W_r_cutoff_hz),
                   W_b=wb.default_bias_filter(p, ts, gain=sc.W_b_gain, pole=sc.W_b_pole))
    return plant, model, comp, filters


def _evaluation_scenario(sc: Scenario) -> FeedbackScenario:
    """The feedback-design study's evaluation (tracking with the biases, 1 N white force, bias
    step), shortened and with one bias for the one-mass plant."""
    if sc.plant == "paper":
        return FeedbackScenario()
    short = {k: FEEDBACK_QUICK[k] for k in ("track_duration_s", "steady_window_s",
                                            "force_duration_s", "force_skip_s",
                                            "step_duration_s")}
    return FeedbackScenario(bias=(5.0,), **short)


def _row(label, factor, design, solve_s, plant, free_h2, ev_sc):
    channel = _hinf_channel_of(design, design_closed_loop(design), {"bound": 1.0, **CHANNEL})
    A, B, C, D = (np.asarray(M) for M in (channel.A, channel.B, channel.C, channel.D))
    t0 = time.perf_counter()
    cert = wb.certify_design(design, plant)
    w = np.logspace(-3, np.log10(0.49 / plant.ts), 300)  # (frequency_response: below Nyquist)
    resp = wb.frequency_response(channel, w)  # (p, m, n_freq)
    mag = np.linalg.svd(np.moveaxis(resp, 2, 0), compute_uv=False)[:, 0].tolist()
    ev = evaluate(ev_sc, plant, design)
    return {"label": label, "factor": factor, "hinf_bound": design.hinf_bound,
            "tracking_rms_relative": ev.get("tracking_rms_relative"),
            "disturbance_position_exact": ev.get("disturbance_position_exact"),
            "step_within_s": ev.get("step_within_s"), "loop_stable": ev["stable"],
            "hinf": hinf_norm(A, B, C, D, plant.ts), "h2": design.h2, "h2_bound":
                design.h2_bound, "h2_ratio": design.h2 / free_h2 if free_h2 else 1.0,
            "spectral_radius": design.spectral_radius, "region_radius": design.region_radius,
            "solve_s": solve_s, "certify_s": time.perf_counter() - t0,
            "certified": cert.certified, "checks": cert.checks,
            "hinf_certificate": None if cert.hinf is None else cert.hinf.summary(),
            "freq_hz": w.tolist(), "sigma_max": mag}


def run(sc: Scenario) -> dict:
    plant, model, comp, filters = _problem(sc)
    ev_sc = _evaluation_scenario(sc)
    kw = dict(E_u=sc.E_u, eps=sc.eps, force_noise=sc.force_noise, tau_max=sc.tau_max,
              **filters)
    t0 = time.perf_counter()
    free = wb.design_lmi(model, comp, **kw)
    rows = [_row("no H∞ bound", None, free, time.perf_counter() - t0, plant, free.h2, ev_sc)]
    gamma0 = rows[0]["hinf"]
    for f in sc.factors:
        t0 = time.perf_counter()
        try:
            d = wb.design_lmi(model, comp, hinf={"bound": f * gamma0, **CHANNEL}, **kw)
        except wb.SolverError as err:
            rows.append({"label": f"bound {f:g} γ₀", "factor": f, "hinf_bound": f * gamma0,
                         "failed": str(err), "solver_status": err.status,
                         "solve_s": time.perf_counter() - t0})
            continue
        rows.append(_row(f"bound {f:g} γ₀", f, d, time.perf_counter() - t0, plant, free.h2,
                         ev_sc))
    return {"scenario": asdict(sc), "gamma0": gamma0, "rows": rows,
            "environment": environment()}


def _figure(out, s):
    fig, ax = plt.subplots(figsize=(7.5, 4.2), layout="constrained")
    for k, r in enumerate(x for x in s["rows"] if "failed" not in x):
        ax.loglog(r["freq_hz"], r["sigma_max"], color=f"C{k}",
                  label=f"{r['label']}: H∞ {r['hinf']:.3g}, H2 × {r['h2_ratio']:.2f}")
        if r["hinf_bound"] is not None:
            ax.axhline(r["hinf_bound"], color=f"C{k}", ls="--", lw=0.8)
    top = max(max(r["sigma_max"]) for r in s["rows"] if "failed" not in r)
    bounds = [r["hinf_bound"] for r in s["rows"] if r["hinf_bound"] is not None]
    ax.set_ylim(top * 1e-4, 2 * max([top, *bounds]))
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("σ_max of w_d → z_pos")
    ax.set_title("Force disturbance to position of the design loop (dashed: the bounds)")
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    save_figure(fig, out / "fig_hinf.png")


TEMPLATE = string.Template("""\
# An H∞ bound on the force-disturbance channel, and its certificate

Generated by `studies/hinf_bound.py`; every number is in `summary.json`. Plant: $plant. The LMI
design of $what (τ_max = $tau_max s, σ_d = $force_noise N, E_u = $E_u, ε = $eps), solved free
and then with ‖T‖∞ < f·γ₀ on the channel w_d → z_pos (the force disturbance to the position
error of the design loop), γ₀ = $gamma0 being the free design's own norm. "Certified" is
`certify_design` with the true plant: stability, H2 norm, pole region, H2 bound and, for the
bounded designs, the H∞ bound by the bounded-real LMI checked in 40-digit ball arithmetic
(margin: a rigorous lower bound of −λ_max of the LMI at the solver's answer). The last three
columns close each controller around the true plant as `reports/feedback_design/` does:
tracking of its commands with the biases from t = 0 (m1 / m2, % of the amplitude), position
RMS under a white force of 1 N per sample (mm; exact, σ times the H2 norm of the loop's force
rows), and the time after a bias step from which the positions stay within 1 mm.

$table

![H-infinity](fig_hinf.png)

*σ_max of w_d → z_pos of each design loop against frequency; dashed lines: the bounds asked.*

## What this shows

$conclusion

## Reproducibility

Seeds: the identification record 1 and the white force 3, both the feedback-design study's.
Run time $elapsed s. $env
""")


def _report(sc, s) -> str:
    rows = []
    for r in s["rows"]:
        if "failed" in r:
            rows.append([r["label"], fmt(r["hinf_bound"]), "—", "—", "—",
                         f"{r['solve_s']:.0f}", _no_solution(r), "—", "—", "—", "—"])
            continue
        hc = r["hinf_certificate"]
        rows.append([r["label"], "—" if r["hinf_bound"] is None else fmt(r["hinf_bound"]),
                     fmt(r["hinf"]), fmt(r["h2"]), f"{r['h2_ratio']:.3f}",
                     f"{r['solve_s']:.0f}", "yes" if r["certified"] else
                     "no: " + ", ".join(k for k, v in r["checks"].items() if not v),
                     "—" if hc is None else fmt(hc["lmi_margin"]),
                     _slash(r["tracking_rms_relative"], 100, "%"),
                     _slash(r["disturbance_position_exact"], 1e3, ""), _within(r["step_within_s"])])
    table = markdown_table(["design", "H∞ bound", "H∞ reached", "H2", "H2 / free", "solve (s)",
                            "certified", "H∞ LMI margin", "tracking RMS (true plant)",
                            "position RMS, 1 N force (mm)", "bias step: within 1 mm after (s)"],
                           rows)
    return TEMPLATE.substitute(
        plant="the paper's two-mass system" if sc.plant == "paper" else "one mass on a spring",
        what="the feedback-design study" if sc.plant == "paper" else "the tests",
        tau_max=f"{sc.tau_max:g}", force_noise=f"{sc.force_noise:g}", E_u=f"{sc.E_u:g}",
        eps=f"{sc.eps:g}", gamma0=fmt(s["gamma0"]), table=table,
        conclusion=_conclusion(s), elapsed=f"{s['elapsed_s']:.0f}",
        env=f"Python {s['environment']['python']}; " + ", ".join(
            f"{a} {b}" for a, b in s["environment"]["packages"].items()) + ".")


def _status(r) -> str:
    if "solver_status" in r:
        return r["solver_status"]
    import re

    found = re.search(r"solver status '([^']*)'", r.get("failed", ""))
    return found.group(1) if found else ""


def _no_solution(r) -> str:
    status = _status(r)
    return ("infeasible (the solver's certificate)" if status.startswith("infeasible")
            else "no solution: the solver stopped (" + status.split(" (")[0] + ")")


def _slash(values, scale, unit) -> str:
    if values is None:
        return "—"
    return " / ".join(f"{scale * v:.3g}" + (f" {unit}" if unit else "") for v in values)


def _within(t) -> str:
    return "—" if t is None else ("not settled" if not np.isfinite(t) else f"{t:.1f}")


def _conclusion(s) -> str:
    bounded = [r for r in s["rows"] if r["factor"] is not None]
    solved = [r for r in bounded if "failed" not in r]
    failed = [r for r in bounded if "failed" in r]
    parts = []
    if solved:
        met = all(r["hinf"] <= r["hinf_bound"] * (1 + 1e-6) for r in solved)
        parts.append(
            f"Every solved bound is met ({'yes' if met else 'NO'}) and "
            + ("every design is certified, its H∞ claim included"
               if all(r["certified"] for r in solved) else "not every design is certified")
            + ". The H2 cost of a bound: " + "; ".join(
                f"f = {r['factor']:g}: H∞ {r['hinf'] / s['gamma0']:.2f} γ₀ at "
                f"{r['h2_ratio']:.2f}× the free H2" for r in solved) + ".")
        free = s["rows"][0]
        if free.get("disturbance_position_exact") is not None:
            parts.append(
                "On the true plant the worse-mass position RMS under the 1 N force goes from "
                f"{1e3 * max(free['disturbance_position_exact']):.3g} mm (free) to " + ", ".join(
                    f"{1e3 * max(r['disturbance_position_exact']):.3g} mm (f = {r['factor']:g})"
                    for r in solved if r.get("disturbance_position_exact") is not None)
                + ": the H∞ bound on the design model's force channel lowers its peak, "
                "not necessarily the RMS on the plant.")
        loose = [r for r in solved if r["factor"] >= 2 and r["h2_ratio"] > 1.01]
        if loose:
            parts.append(
                "A bound above the free design's norm still costs H2: the H∞ and H2 LMIs "
                "share one Lyapunov matrix (Scherer, Gahinet & Chilali 1997), which is "
                "conservative; the design reaches far below the bound it was given "
                "(" + ", ".join(f"{r['hinf'] / r['hinf_bound']:.2f}" for r in loose)
                + " of it).")
    if failed:
        stopped = [r for r in failed if not _status(r).startswith("infeasible")]
        parts.append("No solution for " + ", ".join(f"f = {r['factor']:g}" for r in failed)
                     + (": Clarabel stopped without one (" + ", ".join(
                         f"f = {r['factor']:g}" for r in stopped) + "), which is not a proof "
                        "of infeasibility: near the edge of feasibility the solves are "
                        "sensitive to round-off, so another BLAS thread count can solve one of "
                        "these" if stopped else "")
                     + ". The solver's messages are in summary.json.")
    return " ".join(parts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="output folder (default reports/hinf_bound)")
    ap.add_argument("--quick", action="store_true", help="the one-mass plant (for the tests)")
    ap.add_argument("--from-summary", action="store_true", help="re-render the report and "
                    "figure from the folder's summary.json (no designs)")
    args = ap.parse_args(argv)
    sc = Scenario(**QUICK) if args.quick else Scenario()
    from pathlib import Path

    out = Path(args.out) if args.out else report_dir(sc.name)
    out.mkdir(parents=True, exist_ok=True)
    if args.from_summary:
        from workbench.reporting import read_json

        s = read_json(out / "summary.json")
        sc = Scenario(**s["scenario"])
        _figure(out, s)
        write_outputs(out, s, _report(sc, s))
        return 0
    t0 = time.perf_counter()
    s = run(sc)
    s["elapsed_s"] = time.perf_counter() - t0
    _figure(out, s)
    write_outputs(out, s, _report(sc, s))
    print(f"wrote {out} in {s['elapsed_s']:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
