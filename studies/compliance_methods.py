"""Compliance methods against sensor noise, and what each does to the closed loop.

Writes ``reports/compliance_methods/``: ``report.md``, ``summary.json`` and two figures.  Run
with ``python -m studies.compliance_methods [--out DIR]``.

Identification records (seeded): the paper's noise-free 20 s record at the control rate, and
300 s records with 1 % and 5 % sensor noise (σ relative to each channel's acceleration RMS)
identified at the hold rate (excitation held for 100 samples, NOTES §3), with and without PEM
refinement; the control-rate subspace identification of the 1 % record is shown beside them.
On every model: the compliance by the printed double integrator (3.11), the ZOH one (3.13), the
CasADi constrained fit and the exact continuous relation; its error against the true compliance;
and the LQG designed on it (E_u = 1e-6, consistent variant), closed around the true plant and
run on the paper's commands with both biases.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import asdict, dataclass

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import workbench as wb  # noqa: E402
from workbench.frequency import frequency_response  # noqa: E402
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

METHODS = (("printed", "printed (3.11)"), ("zoh", "ZOH (3.13)"),
           ("casadi", "CasADi constrained"), ("continuous", "continuous, exact"))


@dataclass(frozen=True)
class Scenario:
    name: str = "compliance_methods"
    noise_free_duration_s: float = 20.0
    noise_free_seed: int = 1
    noisy_duration_s: float = 300.0
    noisy_seed: int = 3
    noise_levels: tuple = (0.01, 0.05)
    hold: int = 100
    slow_block_rows: int = 40
    decimation: int = 50
    order: int = 4
    E_u: float = 1e-6
    eps: float = 1e-3
    sim_duration_s: float = 120.0  # plant modes decay with τ = 2m/c = 20 s; see the report
    markov_horizon: int = 10_000
    structure_tol: float = 1.0  # accept noisy models' C_pos B_ct ≠ 0 (reported, not gated)
    control_rate_comparison: bool = True


def _models(sc: Scenario, plant):
    """(label, model, identification info) for every record and identification path."""
    out = []
    d = wb.simulate_experiment(plant, duration=sc.noise_free_duration_s, seed=sc.noise_free_seed)
    out.append(("noise-free, control rate (paper)",
                wb.identify_inertance(d.u, d.y_acc, plant.ts, sc.order, block_rows=20), 0.0))
    for noise in sc.noise_levels:
        d = wb.simulate_experiment(plant, duration=sc.noisy_duration_s, seed=sc.noisy_seed,
                                   hold=sc.hold, noise_std=noise)
        if noise == sc.noise_levels[0] and sc.control_rate_comparison:
            dc = wb.simulate_experiment(plant, duration=sc.noisy_duration_s,
                                        seed=sc.noisy_seed, noise_std=noise)
            out.append((f"{100 * noise:g} % noise, control rate",
                        wb.identify_inertance(dc.u, dc.y_acc, plant.ts, sc.order,
                                              block_rows=20), noise))
            out.append((f"{100 * noise:g} % noise, control rate, decimated ×{sc.decimation}",
                        wb.identify_decimated(dc.u, dc.y_acc, plant.ts, sc.order,
                                              factor=sc.decimation,
                                              block_rows=sc.slow_block_rows), noise))
        mr = wb.identify_multirate(d.u, d.y_acc, plant.ts, sc.order, hold=sc.hold,
                                   block_rows=sc.slow_block_rows)
        out.append((f"{100 * noise:g} % noise, multirate", mr, noise))
        slow = wb.refine_pem(mr.settings["slow_model"], d.u[::sc.hold], d.y_acc[::sc.hold])
        out.append((f"{100 * noise:g} % noise, multirate + PEM",
                    wb.resample_model(slow, plant.ts), noise))
    return out


def _downstream(sc, plant, model, comp):
    try:
        design = wb.design_lqg(model, comp, E_u=sc.E_u, eps=sc.eps)
        loop = wb.close_loop(plant, design)
        if not loop.stable:
            return {"error": f"closed loop unstable (ρ = {loop.spectral_radius:.9f})",
                    "closed_loop_rho": loop.spectral_radius}
        run = wb.simulate_tracking(plant, loop, duration=sc.sim_duration_s)
        f = [c.frequency_hz for c in wb.PAPER_COMMANDS]
        Hs = np.abs(frequency_response(loop.G_sens_r, f))
        return {"error": None, "closed_loop_rho": loop.spectral_radius,
                "steady_rms_relative": run.steady_rms_relative.tolist(),
                "G_sens_r_at_commands_db": [float(20 * np.log10(Hs[k, k, k]))
                                            for k in range(len(f))]}
    except wb.AssumptionError as err:
        if err.assumption == "compliance valid in the command band":
            check = wb.check_compliance(model, comp)
            return {"error": f"refused: compliance not trusted ({100 * check.band_error:.3g} % "
                             f"in band)"}
        return {"error": f"{type(err).__name__}: {err}"}
    except wb.WorkbenchError as err:
        return {"error": f"{type(err).__name__}: {err}"}


def run(sc: Scenario) -> dict:
    plant = wb.two_mass_plant()
    rows = []
    for label, model, noise in _models(sc, plant):
        row = {"identification": label, "noise": noise,
               "pole_error_rad_s": wb.pole_error(model.A, plant.A_ct, plant.ts),
               "markov_rel_error": wb.relative_markov_error(model, plant, sc.markov_horizon),
               "bias_estimate": np.asarray(model.v).tolist(),
               "pem": model.settings.get("pem"), "methods": {}}
        if row["pem"] is not None:
            row["pem"] = {k: v for k, v in row["pem"].items() if k != "time_s"}
        for key, _ in METHODS:
            try:
                comp = wb.compliance_from_inertance(model, method=key,
                                                    structure_tol=sc.structure_tol)
                entry = {"compliance_error": wb.relative_markov_error(
                    comp.compliance, plant.compliance, sc.markov_horizon),
                    "structure_residual": comp.settings.get("structure_residual")}
                entry.update(_downstream(sc, plant, model, comp))
            except wb.WorkbenchError as err:
                entry = {"compliance_error": None, "error": f"{type(err).__name__}: {err}"}
            row["methods"][key] = entry
        rows.append(row)
    return {"scenario": asdict(sc), "rows": rows, "environment": environment()}


def _figures(out, s):
    rows = s["rows"]
    labels = [r["identification"] for r in rows]
    x = np.arange(len(rows))
    fig, axes = plt.subplots(2, 1, figsize=(9, 6.5), layout="constrained", sharex=True)
    width = 0.2
    for k, (key, label) in enumerate(METHODS):
        ce = [r["methods"][key].get("compliance_error") or np.nan for r in rows]
        tr = [max(r["methods"][key].get("steady_rms_relative") or [np.nan]) * 100
              for r in rows]
        axes[0].bar(x + (k - 1.5) * width, ce, width, label=label)
        axes[1].bar(x + (k - 1.5) * width, tr, width, label=label)
    axes[0].set_yscale("log")
    axes[0].set_ylabel("compliance impulse error")
    axes[0].axhline(1e-2, color="k", ls=":", lw=1)
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, fontsize=8, ncol=4, loc="outside upper center")
    axes[0].set_title("Compliance error against the truth (dotted: 1e-2)")
    axes[1].set_yscale("log")
    axes[1].axhline(5.0, color="k", ls=":", lw=1)
    axes[1].set_ylabel("worse steady RMS error (%)")
    axes[1].set_title("Tracking with the LQG designed on each model (dotted: 5 %; missing bar: "
                      "design refused or unstable)")
    axes[1].set_xticks(x, labels, rotation=15, ha="right", fontsize=7)
    save_figure(fig, out / "fig_compliance_methods.png")


def _identification_sentence(sc, rows) -> list:
    by = {r["identification"]: r for r in rows}
    n = sc.noise_levels[0]
    keys = [f"{100 * n:g} % noise, control rate",
            f"{100 * n:g} % noise, control rate, decimated ×{sc.decimation}",
            f"{100 * n:g} % noise, multirate", f"{100 * n:g} % noise, multirate + PEM"]
    if not all(k in by for k in keys):
        return []
    a, ad, b, c = (by[k]["pole_error_rad_s"] for k in keys)
    return [f"At the control rate, {100 * n:g} % noise already moves the poles by {fmt(a)} "
            f"rad/s, {fmt(ad)} rad/s after decimating the same record by {sc.decimation} "
            f"(`identify_decimated`); with the excitation held for {sc.hold} samples and "
            f"identified at the hold rate, {fmt(b)} rad/s, and PEM refinement {fmt(c)} rad/s."]


def _report(sc, s) -> str:
    rows = s["rows"]
    head = ["identification", "pole error (rad/s)", "Markov error", "bias estimate"]
    ident = [[r["identification"], fmt(r["pole_error_rad_s"]), fmt(r["markov_rel_error"]),
              ", ".join(fmt(v, 4) for v in r["bias_estimate"])] for r in rows]
    table = []
    for r in rows:
        for key, label in METHODS:
            e = r["methods"][key]
            track = ("fails: " + e["error"][:70]) if e.get("error") else " / ".join(
                f"{100 * v:.2f} %" for v in e["steady_rms_relative"])
            gs = (" / ".join(f"{v:.1f}" for v in e["G_sens_r_at_commands_db"])
                  if e.get("G_sens_r_at_commands_db") else "—")
            table.append([r["identification"], label,
                          fmt(e["compliance_error"]) if e.get("compliance_error") else "—",
                          track, gs])
    five = [r for r in rows if r["noise"] == 0.05 and "PEM" in r["identification"]]
    lines = [
        "# Compliance methods against sensor noise",
        "",
        "Generated by `studies/compliance_methods.py`; every number is in `summary.json`. "
        "Compliance error: relative error of the first "
        f"{sc.markov_horizon} Markov parameters of the compliance against the true one. "
        "Tracking: steady-state RMS position error over the last 10 s of a "
        f"{sc.sim_duration_s:g} s run (paper commands, biases 5 and 3 m/s²), LQG with "
        f"E_u = {sc.E_u:g}, ε = {sc.eps:g}, designed on the model, closed around the true plant. "
        f"The run is {sc.sim_duration_s:g} s, several plant time constants (τ = 2m/c = 20 s), "
        "so that the window sees the steady state: this controller runs its model open loop "
        "from r (it does not feed back the accelerometers, see the paper study) and does not "
        "damp the plant's start-up transient.",
        "",
        "## Identification",
        "",
        markdown_table(head, ident),
        "",
        *_identification_sentence(sc, rows),
        "",
        "## Compliance and tracking",
        "",
        markdown_table(["identification", "compliance", "compliance error",
                        "steady RMS error m1 / m2",
                        "|G_sens,r(i,i)| at the command frequency (dB)"], table),
        "",
        "![compliance methods](fig_compliance_methods.png)",
        "",
        "*Top: compliance error of each method on each model (log scale). Bottom: the worse of "
        "the two steady-state RMS tracking errors of the design built on it (log scale).*",
        "",
    ]
    ok = []
    for r in rows:
        if r["noise"] != 0.05:
            continue
        for key, label in METHODS:
            e = r["methods"][key]
            if (r["pole_error_rad_s"] <= 2e-3 and (e.get("compliance_error") or 1) <= 1e-2
                    and not e.get("error") and max(e["steady_rms_relative"]) <= 0.05):
                ok.append([r["identification"], label, fmt(r["pole_error_rad_s"]),
                           fmt(e["compliance_error"]),
                           " / ".join(f"{100 * v:.2f} %" for v in e["steady_rms_relative"])])
    lines += [
        "## The 5 % targets",
        "",
        f"Pole error ≤ 2e-3 rad/s, compliance error ≤ 1e-2 and tracking ≤ 5 % on both masses, "
        f"from {sc.noisy_duration_s:g} s of data with 5 % noise, all three at once:",
        "",
        markdown_table(["identification", "compliance", "pole error (rad/s)",
                        "compliance error", "steady RMS error m1 / m2"], ok) if ok
        else "No combination meets all three.",
        "",
    ]
    if five:
        c = five[0]["methods"]["continuous"]
        z = five[0]["methods"]["zoh"]
        lines += [
            "A lower compliance error does not always track better. On the PEM-refined 5 % "
            f"model the continuous compliance has the lower error ({fmt(c['compliance_error'])}"
            f" against {fmt(z['compliance_error'])} for ZOH) but its design tracks with "
            + (" / ".join(f"{100 * v:.2f} %" for v in c["steady_rms_relative"])
               if not c.get("error") else c["error"])
            + " against "
            + " / ".join(f"{100 * v:.2f} %" for v in z["steady_rms_relative"])
            + ": its |G_sens,r| at the command frequencies is "
            + " / ".join(f"{v:.1f}" for v in c.get("G_sens_r_at_commands_db", []))
            + " dB against "
            + " / ".join(f"{v:.1f}" for v in z.get("G_sens_r_at_commands_db", []))
            + " dB. This controller runs its model open loop from r, so what matters is the "
            "model's accuracy in the directions the command excites at 0.125 and 0.25 Hz, "
            "which a Markov-parameter norm does not weigh. Left for a later study: fitting "
            "the compliance with a frequency weight on the command band.",
            "",
        ]
    lines += [
        "## Reproducibility",
        "",
        "One seeded record per noise level: these are single realizations, not statistics "
        "(the Monte Carlo study is separate). "
        f"Seeds: noise-free record {sc.noise_free_seed}, noisy records {sc.noisy_seed}. "
        f"Python {s['environment']['python']}; "
        + ", ".join(f"{k} {v}" for k, v in s["environment"]["packages"].items()) + ".",
        "",
    ]
    return "\n".join(lines)


def write(sc: Scenario, out) -> dict:
    """Run the study and write its report into `out`."""
    out.mkdir(parents=True, exist_ok=True)
    s = run(sc)
    _figures(out, s)
    write_outputs(out, s, _report(sc, s))
    return s


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=__import__("pathlib").Path, default=None)
    args = parser.parse_args(argv)
    sc = Scenario()
    out = args.out if args.out is not None else report_dir(sc.name)
    t0 = time.perf_counter()
    write(sc, out)
    print(f"wrote {out} in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
