"""The whole pipeline on chains of N = 2…10 masses, and the cost of each stage against N.

Writes ``reports/mass_chain/``: ``report.md``/``report.html``, ``summary.json`` and a figure.
Run with ``python -m studies.mass_chain [--out DIR] [--seed N]``.

Chain: N unit masses in a line, mass i tied to mass i−1 (mass 1 to the ground) by a unit spring
and a 0.1 N s/m damper, a force actuator and an accelerometer on every mass (m = p = N), sampled
at 1 ms.  Per N: a noise-free 20 s identification record (seeded) with the bias
[5, 3, 5, 3, …] m/s², PO-MOESP of order 2N, the ZOH compliance, the LQG design (E_u = 1e-6,
ε = 1e-3, the paper's filters on every channel), the certificates (closed-form dual certificates
of both Riccati equations, the primal SDP of the control equation, and closed-loop stability by
the Lyapunov equation), and a tracking run with sinusoidal commands on every mass.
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

STAGES = ("identification", "compliance", "design", "certification", "simulation")


@dataclass(frozen=True)
class Scenario:
    name: str = "mass_chain"
    sizes: tuple = (2, 4, 6, 8, 10)
    seed: int = 11
    id_duration_s: float = 20.0
    block_rows: int = 20
    E_u: float = 1e-6
    eps: float = 1e-3
    sim_duration_s: float = 40.0


def chain_plant(n: int, ts: float = 1e-3) -> wb.Plant:
    """N unit masses in a line with unit springs and 0.1 N s/m dampers, a force on each."""
    K = 2 * np.eye(n) - np.eye(n, k=1) - np.eye(n, k=-1)
    K[-1, -1] = 1.0
    return wb.mechanical_plant(np.eye(n), 0.1 * K, K, np.eye(n), ts,
                               parameters={"N": n, "m": 1.0, "k": 1.0, "c": 0.1})


def _one(sc, n):
    plant = chain_plant(n)
    bias = np.resize([5.0, 3.0], n)
    times = {}
    t = time.perf_counter()
    data = wb.simulate_experiment(plant, duration=sc.id_duration_s, seed=sc.seed + n,
                                  bias=bias)
    model = wb.identify_inertance(data.u, data.y_acc, plant.ts, 2 * n, block_rows=sc.block_rows)
    times["identification"] = time.perf_counter() - t
    t = time.perf_counter()
    comp = wb.compliance_from_inertance(model, method="zoh")
    times["compliance"] = time.perf_counter() - t
    t = time.perf_counter()
    design = wb.design_lqg(model, comp, E_u=sc.E_u, eps=sc.eps)
    times["design"] = time.perf_counter() - t
    t = time.perf_counter()
    pr = design.problem
    ctrl = wb.certify_dare(pr.A, pr.B, pr.Q, pr.R, pr.S, P=design.P, name="control")
    est = wb.certify_dare(pr.A.T, pr.C.T, pr.V, pr.W, pr.N, P=design.Y, sdp=False,
                          name="estimator")
    loop = wb.close_loop(plant, design)
    stab = wb.certify_stability(loop.A_cl, sdp=False)
    times["certification"] = time.perf_counter() - t
    t = time.perf_counter()
    commands = tuple(wb.Sinusoid(0.5, f) for f in np.linspace(0.125, 0.5, n))
    run = wb.simulate_tracking(plant, loop, duration=sc.sim_duration_s, commands=commands,
                               bias=bias)
    times["simulation"] = time.perf_counter() - t
    return {"N": n, "plant_states": 2 * n, "augmented_states": int(pr.A.shape[0]),
            "pole_error_rad_s": wb.pole_error(model.A, plant.A_ct, plant.ts),
            "markov_rel_error": wb.relative_markov_error(model, plant, 10_000),
            "bias_error": float(np.abs(model.v - bias).max()),
            "compliance_error": wb.relative_markov_error(comp.compliance, plant.compliance,
                                                         10_000),
            "control_certified": ctrl.certified, "control_sdp_difference": ctrl.sdp_difference,
            "control_verdict": ctrl.verdict, "estimator_certified": est.certified,
            "estimator_gap": est.relative_gap, "stability_equation_certified":
                stab.equation_certified, "closed_loop_rho": loop.spectral_radius,
            "G_sens_v_dc": float(np.abs(loop.sensitivity_dc_gains()[1]).max()),
            "worse_steady_rms": float(np.nanmax(run.steady_rms_relative)),
            "times_s": times}


def run(sc: Scenario) -> dict:
    return {"scenario": asdict(sc), "rows": [_one(sc, n) for n in sc.sizes],
            "environment": environment()}


def _figure(out, s):
    rows = s["rows"]
    N = [r["N"] for r in rows]
    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    for k, stage in enumerate(STAGES):
        ax.semilogy(N, [r["times_s"][stage] for r in rows], "o-", color=f"C{k}", label=stage)
    ax.set_xlabel("masses N (plant states 2N, inputs and outputs N)")
    ax.set_ylabel("wall time (s)")
    ax.set_title("Cost of each pipeline stage against the chain length")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    save_figure(fig, out / "fig_stage_times.png")


def _report(sc, s) -> str:
    rows = s["rows"]
    acc = [[r["N"], r["augmented_states"], fmt(r["pole_error_rad_s"]),
            fmt(r["markov_rel_error"]), fmt(r["bias_error"]), fmt(r["compliance_error"]),
            "yes" if r["control_certified"] else "no", fmt(r["control_sdp_difference"]),
            "yes" if r["estimator_certified"] else "no",
            "yes" if r["stability_equation_certified"] else "no",
            fmt(r["G_sens_v_dc"]), f"{100 * r['worse_steady_rms']:.2f} %"] for r in rows]
    tim = [[r["N"]] + [fmt(r["times_s"][st]) for st in STAGES] for r in rows]
    last = rows[-1]
    return "\n".join([
        "# Chains of masses: the whole pipeline against N", "",
        "Generated by `studies/mass_chain.py`; every number is in `summary.json` (times vary "
        "between runs). Estimator certificate: the closed-form dual one (its SDP does not "
        "converge on these problems, see reports/dare_vs_sdp); control certificate: closed form "
        "and the primal SDP; stability: the Lyapunov-equation certificate of the loop with the "
        "true plant.", "",
        markdown_table(["N", "augmented states", "pole error (rad/s)", "Markov error",
                        "bias error", "compliance error", "control certified",
                        "SDP vs DARE", "estimator certified", "loop stable (Lyapunov)",
                        "|G_sens,v(1)|", "worse tracking error"], acc), "",
        "## Cost of each stage (s)", "",
        markdown_table(["N"] + list(STAGES), tim), "",
        "![stage times](fig_stage_times.png)", "",
        "*Wall time of each stage against N (log scale).*", "",
        f"At N = {last['N']} ({last['plant_states']} plant states, {last['augmented_states']} "
        f"augmented): identification {fmt(last['times_s']['identification'])} s, "
        f"certification {fmt(last['times_s']['certification'])} s; control equation "
        + ("certified" if last["control_certified"] else "not certified: "
           + last["control_verdict"][:120]) + ".", "",
        "## Reproducibility", "",
        f"Seeds: identification record of chain N is {sc.seed} + N. Python "
        f"{s['environment']['python']}; "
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
    _figure(out, s)
    write_outputs(out, s, _report(sc, s))
    print(f"wrote {out} in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
