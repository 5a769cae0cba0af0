"""Design trade-offs: E_u, ε, the G_bp pole and W_r swept; tracking against force.

Writes ``reports/design_tradeoffs/``: ``report.md``/``report.html``, ``summary.json`` and
figures.  Run with ``python -m studies.design_tradeoffs [--out DIR]``.  Designs on the true plant,
simulated on the paper's commands with both biases.

For every design: steady-state RMS tracking error (last 10 s of 40 s), peak and RMS force,
|G_sens,v(1)|, the slowest closed-loop time constant, and whether scipy's
``solve_discrete_are`` alone solves both Riccati equations (the designs the workbench's robust
path makes reachable are those where it raises).  The Pareto front of tracking error against
peak and against RMS force is drawn, and the sensitivities of a few designs are compared.
"""

from __future__ import annotations

import argparse
import itertools
import time
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402
import scipy.linalg  # noqa: E402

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
    name: str = "design_tradeoffs"
    E_u: tuple = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
    eps: tuple = (1e-3, 1e-1)
    gbp_pole: tuple = (0.9, 0.99)
    wr_poles: tuple = ((0.995, 0.9995), (0.99, 0.999))
    duration_s: float = 40.0
    freq_hz: tuple = tuple(np.logspace(-2, np.log10(499.0), 200).tolist())


def _scipy_solves(pr) -> bool:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            scipy.linalg.solve_discrete_are(pr.A, pr.B, pr.Q, pr.R, s=pr.S)
            scipy.linalg.solve_discrete_are(pr.A.T, pr.C.T, pr.V, pr.W, s=pr.N)
            return True
        except (np.linalg.LinAlgError, ValueError):
            return False


def run(sc: Scenario) -> dict:
    plant = wb.two_mass_plant()
    rows = []
    for E_u, eps, gp, wr in itertools.product(sc.E_u, sc.eps, sc.gbp_pole, sc.wr_poles):
        W_r = diagonal_filter(np.poly([1.0]), np.poly(list(wr)), 2, plant.ts)
        G = wb.paper_backward_path_filter(2, plant.ts, pole=gp)
        row = {"E_u": E_u, "eps": eps, "gbp_pole": gp, "wr_poles": list(wr)}
        try:
            d = wb.design_lqg(plant, W_r=W_r, G_bp=G, E_u=E_u, eps=eps)
        except wb.WorkbenchError as err:
            row["error"] = str(err)[:160]
            rows.append(row)
            continue
        cl = wb.close_loop(plant, d)
        r = wb.simulate_tracking(plant, cl, duration=sc.duration_s)
        row.update(error=None, steady_rms_relative=r.steady_rms_relative.tolist(),
                   worse_rms=float(max(r.steady_rms_relative)),
                   peak_force_N=float(np.abs(r.u).max()),
                   rms_force_N=float(np.sqrt(np.mean(r.u ** 2))),
                   G_sens_v_dc=float(np.abs(cl.sensitivity_dc_gains()[1]).max()),
                   slowest_tau_s=cl.slow_modes[0].time_constant_s,
                   scipy_solves=_scipy_solves(d.problem),
                   control_method=d.control_riccati.method,
                   estimator_method=d.estimator_riccati.method)
        rows.append(row)
    return {"scenario": asdict(sc), "rows": rows, "environment": environment()}


def _pareto(points):
    """Indices of the non-dominated points (minimize both coordinates)."""
    idx = []
    for i, (x, y) in enumerate(points):
        if not any((x2 <= x and y2 <= y) and (x2 < x or y2 < y) for x2, y2 in points):
            idx.append(i)
    return sorted(idx, key=lambda i: points[i][0])


def _figures(out, sc, s):
    ok = [r for r in s["rows"] if not r.get("error")]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
    for ax, key, label in ((axes[0], "peak_force_N", "peak force (N)"),
                           (axes[1], "rms_force_N", "RMS force (N)")):
        pts = [(r[key], 100 * r["worse_rms"]) for r in ok]
        colors = ["C0" if r["scipy_solves"] else "C3" for r in ok]
        ax.scatter([p[0] for p in pts], [p[1] for p in pts], c=colors, s=18)
        front = _pareto(pts)
        ax.loglog([pts[i][0] for i in front], [pts[i][1] for i in front], "k-", lw=1)
        ax.set_xlabel(label)
        ax.set_ylabel("worse steady RMS tracking error (%)")
        ax.grid(True, which="both", alpha=0.3)
        # ticks at 1, 2, 5 per decade in plain numbers: matplotlib's minor labels of a short
        # log axis (2x10^0, 3x10^0, ...) collide
        ax.xaxis.set_major_locator(matplotlib.ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda x, _: f"{x:g}"))
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    axes[0].set_title("against peak force")
    axes[1].set_title("against RMS force")
    fig.suptitle("Tracking error against force; black: Pareto front; blue: scipy solves both "
                 "DAREs, red: only the robust path", fontsize=10)
    save_figure(fig, out / "fig_pareto.png")
    # Sensitivities of the paper-like designs across E_u.
    plant = wb.two_mass_plant()
    f = np.asarray(sc.freq_hz)
    fig, axes = plt.subplots(2, 1, figsize=(7, 5.5), layout="constrained", sharex=True)
    for k, E_u in enumerate(sc.E_u):
        d = wb.design_lqg(plant, E_u=E_u, eps=1e-3)
        cl = wb.close_loop(plant, d)
        axes[0].semilogx(f, wb.magnitude_db(cl.G_sens_r, f, 0, 0), f"C{k}",
                         label=f"E_u = {E_u:g}")
        d2 = wb.design_lqg(plant, E_u=E_u, eps=1e-3, force_noise=1.0)
        cl2 = wb.close_loop(plant, d2)
        axes[1].semilogx(f, wb.magnitude_db(cl2.G_sens_v, f, 0, 0), f"C{k}")
    axes[0].set_ylabel("|G_sens,r(1,1)| (dB)")
    axes[0].set_title("Command sensitivity, paper problem (ε = 1e-3, W_r and G_bp of the paper)")
    axes[0].legend(fontsize=7)
    axes[1].set_ylabel("|G_sens,v(1,1)| (dB)")
    axes[1].set_title("Bias sensitivity with a 1 N force disturbance in the design model")
    axes[1].set_xlabel("frequency (Hz)")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    save_figure(fig, out / "fig_sensitivities.png")


def _report(sc, s) -> str:
    ok = [r for r in s["rows"] if not r.get("error")]
    failed = [r for r in s["rows"] if r.get("error")]
    pts = [(r["peak_force_N"], r["worse_rms"]) for r in ok]
    front = [ok[i] for i in _pareto(pts)]
    rob = [r for r in ok if not r["scipy_solves"]]
    table = [[fmt(r["E_u"]), fmt(r["eps"]), r["gbp_pole"], str(tuple(r["wr_poles"])),
              " / ".join(f"{100 * v:.2f} %" for v in r["steady_rms_relative"]),
              fmt(r["peak_force_N"]), fmt(r["rms_force_N"]), fmt(r["G_sens_v_dc"]),
              fmt(r["slowest_tau_s"]), "yes" if r["scipy_solves"] else "no"] for r in front]
    lines = [
        "# Design trade-offs", "",
        "Generated by `studies/design_tradeoffs.py`; every number is in `summary.json`. "
        f"{len(s['rows'])} designs on the true plant: E_u {list(sc.E_u)}, ε {list(sc.eps)}, "
        f"G_bp pole {list(sc.gbp_pole)}, W_r poles {[list(w) for w in sc.wr_poles]}. Tracking: "
        f"steady RMS error, last 10 s of {sc.duration_s:g} s, paper commands, both biases.", "",
        "## Pareto front (tracking against peak force)", "",
        markdown_table(["E_u", "ε", "G_bp pole", "W_r poles", "steady RMS m1 / m2",
                        "peak force (N)", "RMS force (N)", "|G_sens,v(1)|", "slowest τ (s)",
                        "scipy alone"], table), "",
        "![pareto](fig_pareto.png)", "",
        "*Every design's worse tracking error against its peak (left) and RMS (right) force; "
        "black: the Pareto front; red points: designs whose Riccati equations scipy's "
        "solve_discrete_are cannot solve.*", "",
        "## What the robust Riccati path makes reachable", "",
        f"scipy's solve_discrete_are raises on {len(rob)} of the {len(ok)} designs "
        f"(E_u in {sorted({r['E_u'] for r in rob})}); the workbench solves them "
        f"(initial solver: {', '.join(sorted({r['control_method'] for r in rob}))}, then "
        "Newton refinement). "
        + (f"Pareto-optimal designs among them: {sum(1 for r in front if not r['scipy_solves'])}"
           f" of {len(front)}." if rob else ""), "",
        f"Designs that failed: {len(failed)}" + (": " + "; ".join(r["error"][:80]
                                                            for r in failed) if failed else "."),
        "",
        "## Sensitivities", "",
        "![sensitivities](fig_sensitivities.png)", "",
        "*Top: |G_sens,r(1,1)| of the paper problem for each E_u: smaller E_u lowers the "
        "sensitivity in the command band. Bottom: |G_sens,v(1,1)| with a force disturbance in "
        "the design model, where the controller uses the accelerometers; the bias gain falls to "
        "zero only far below the band (the G_bp zero is nearly cancelled, paper study). Double "
        "precision (python-control); the notch near 0.1 Hz of the smallest E_u is round-off "
        "(the paper study compares with 40-digit evaluations).*", "",
        "Every design keeps |G_sens,v(1)| ≤ "
        f"{fmt(max(r['G_sens_v_dc'] for r in ok))}, since none feeds back the accelerometers "
        "(no force disturbance in these design models).", "",
        "## Reproducibility", "",
        "No random numbers. Python "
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
