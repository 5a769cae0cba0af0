"""Monte Carlo robustness of the whole method, run through Dask.

Writes ``reports/monte_carlo/``: ``report.md``/``report.html``, ``summary.json`` and a figure.
Run with ``python -m studies.monte_carlo [--runs 1000] [--workers 2] [--scheduler ADDRESS]
[--seed N] [--out DIR]``.  Without ``--scheduler`` a local Dask cluster with `--workers`
processes is started; with it, the runs go to that scheduler.  Every run draws its own
parameters from ``numpy.random.SeedSequence(seed).spawn(runs)[i]``, so the results do not depend
on the number of workers or on which worker ran what.

One run: a true plant with m1, m2, k1, k2 drawn uniformly within ±10 % of the defaults; a sensor
noise level (0, 1 % or 5 %) and a record length (100 s or 300 s) drawn uniformly; the
identification record with the excitation held for 100 samples, simulated directly at the hold
rate (for a held input that record is the exact ZOH sampling, NOTES §3); identification at the
hold rate and conversion to 1 ms; ZOH compliance; the LQG design (E_u = 1e-6, ε = 1e-3) on the
identified model; the loop with the run's true plant: stability (eigenvalues), the Lyapunov-LMI
stability certificate of that loop (``certify_stability``), and tracking of the paper's commands.
"""

from __future__ import annotations

import os

# One BLAS thread per process, set before numpy is imported here and inherited by the Dask
# worker processes: with `workers` processes each running OpenBLAS on every core, the small
# products of a run oversubscribe the cores (measured: 1000 runs took 359 s on one machine and
# had not finished after 19 min on another).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections import Counter  # noqa: E402
from dataclasses import asdict, dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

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
    name: str = "monte_carlo"
    runs: int = 1000
    seed: int = 2026
    spread: float = 0.10
    noise_levels: tuple = (0.0, 0.01, 0.05)
    durations_s: tuple = (100.0, 300.0)
    hold: int = 100
    block_rows: int = 40
    E_u: float = 1e-6
    eps: float = 1e-3
    sim_duration_s: float = 40.0
    certify: bool = True


def one_run(index: int, entropy, sc_dict: dict) -> dict:
    """Run `index` of the study; a pure function of its seed, so any worker gives the same."""
    import numpy as np

    import workbench as wb

    sc = Scenario(**sc_dict)
    rng = np.random.default_rng(np.random.SeedSequence(entropy).spawn(sc.runs)[index])
    pars = {k: float(1.0 + sc.spread * rng.uniform(-1, 1)) for k in ("m1", "m2", "k1", "k2")}
    noise = float(rng.choice(sc.noise_levels))
    duration = float(rng.choice(sc.durations_s))
    exp_seed = int(rng.integers(2**31))
    out = {"index": index, "parameters": pars, "noise": noise, "duration_s": duration}
    t0 = time.perf_counter()
    try:
        plant = wb.two_mass_plant(**pars)
        slow_plant = wb.two_mass_plant(**pars, ts=plant.ts * sc.hold)
        data = wb.simulate_experiment(slow_plant, duration=duration, seed=exp_seed,
                                      noise_std=noise)
        slow = wb.identify_inertance(data.u, data.y_acc, slow_plant.ts, 4,
                                     block_rows=sc.block_rows)
        model = wb.resample_model(slow, plant.ts)
        out["pole_error_rad_s"] = wb.pole_error(model.A, plant.A_ct, plant.ts)
        out["bias_error"] = float(np.abs(model.v - [5.0, 3.0]).max())
        comp = wb.compliance_from_inertance(model, method="zoh")
        out["compliance_error"] = wb.relative_markov_error(comp.compliance, plant.compliance,
                                                           10_000)
        design = wb.design_lqg(model, comp, E_u=sc.E_u, eps=sc.eps)
        loop = wb.close_loop(plant, design)
        out["closed_loop_rho"] = loop.spectral_radius
        out["stable"] = bool(loop.stable)
        if sc.certify and loop.stable:
            out["certified"] = bool(wb.certify_stability(loop.A_cl).certified)
        else:
            out["certified"] = False
        if loop.stable:
            run = wb.simulate_tracking(plant, loop, duration=sc.sim_duration_s)
            out["steady_rms_relative"] = run.steady_rms_relative.tolist()
        out["error"] = None
    except Exception as exc:  # every failure is a result
        out["error"] = f"{type(exc).__name__}: {' '.join(str(exc).split())[:160]}"
        out.setdefault("stable", False)
        out.setdefault("certified", False)
    out["time_s"] = time.perf_counter() - t0
    return out


def run_all(sc: Scenario, *, scheduler: str | None = None, workers: int = 2) -> list[dict]:
    """All runs through Dask: an existing scheduler, or a local cluster of `workers` processes."""
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        futures = client.map(one_run, range(sc.runs), entropy=sc.seed, sc_dict=asdict(sc),
                             pure=False)
        results, start = [], time.perf_counter()
        for future in as_completed(futures):  # progress, so that a slow run shows
            results.append(future.result())
            if len(results) % max(sc.runs // 10, 1) == 0 or len(results) == sc.runs:
                slowest = max(results, key=lambda r: r["time_s"])
                print(f"{len(results)} of {sc.runs} runs, {time.perf_counter() - start:.0f} s; "
                      f"slowest so far: run {slowest['index']} ({slowest['time_s']:.1f} s)",
                      file=sys.stderr, flush=True)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return sorted(results, key=lambda r: r["index"])


def refused(r) -> bool:
    """The workbench declined to design (an AssumptionError: for these runs, a compliance it
    cannot trust): an answer of the method, not a failure of the run."""
    return bool(r["error"]) and r["error"].startswith("AssumptionError")


def _stats(results):
    ok = [r for r in results if not r["error"]]
    n_refused = sum(refused(r) for r in results)
    out = {"runs": len(results), "refused": n_refused,
           "failed": len(results) - len(ok) - n_refused,
           "stable_share": float(np.mean([r["stable"] for r in results])),
           "certified_share": float(np.mean([r["certified"] for r in results])),
           "stable_share_designed": (float(np.mean([r["stable"] for r in ok])) if ok
                                     else float("nan"))}
    for key in ("pole_error_rad_s", "compliance_error", "bias_error"):
        v = np.array([r[key] for r in ok if key in r])
        out[key] = {q: float(np.quantile(v, x)) for q, x in (("median", 0.5), ("p90", 0.9),
                                                             ("max", 1.0))} if v.size else {}
    tr = np.array([max(r["steady_rms_relative"]) for r in ok if "steady_rms_relative" in r])
    out["worse_tracking"] = ({q: float(np.quantile(tr, x)) for q, x in
                              (("median", 0.5), ("p90", 0.9), ("max", 1.0))} if tr.size else {})
    out["tracking_within_3pct_share"] = float(np.mean(tr <= 0.03)) if tr.size else 0.0
    return out


def _by_condition(sc, results):
    rows = []
    for noise in sc.noise_levels:
        for dur in sc.durations_s:
            sel = [r for r in results if r["noise"] == noise and r["duration_s"] == dur]
            if not sel:
                continue
            st = _stats(sel)
            rows.append({"noise": noise, "duration_s": dur, **st})
    return rows


def _figure(out, results):
    ok = [r for r in results if not r["error"] and "steady_rms_relative" in r]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), layout="constrained")
    if not ok:
        return
    pe = np.log10([max(r["pole_error_rad_s"], 1e-16) for r in ok])
    tr = [100 * max(r["steady_rms_relative"]) for r in ok]
    bins_pe = np.linspace(pe.min(), pe.max(), 60)
    bins_tr = np.linspace(0.0, max(tr), 60)
    for noise, color in ((0.0, "C0"), (0.01, "C1"), (0.05, "C3")):
        sel = [r for r in ok if r["noise"] == noise]
        if not sel:
            continue
        axes[0].hist(np.log10([max(r["pole_error_rad_s"], 1e-16) for r in sel]), bins=bins_pe,
                     histtype="step", lw=1.5, color=color, label=f"{100 * noise:g} % noise")
        axes[1].hist([100 * max(r["steady_rms_relative"]) for r in sel], bins=bins_tr,
                     histtype="step", lw=1.5, color=color, label=f"{100 * noise:g} % noise")
    axes[0].set_xlabel("log10 continuous-time pole error (rad/s)")
    axes[1].set_xlabel("worse steady RMS tracking error (%)")
    for ax in axes:
        ax.set_ylabel("runs")
        ax.legend(fontsize=8)
    axes[0].set_title("Identification")
    axes[1].set_title("Tracking on the run's own ±10 % plant")
    save_figure(fig, out / "fig_distributions.png")


def _report(sc, s) -> str:
    st, rows = s["stats"], s["by_condition"]
    worst = [r for r in s["results"] if refused(r)]
    refusal_note = ""
    if worst:
        cells = Counter((f"{100 * r['noise']:g} %", fmt(r["duration_s"])) for r in worst)
        where = ", ".join(f"{n} with {noise} noise and {dur} s" for (noise, dur), n
                          in sorted(cells.items()))
        errs = [r["compliance_error"] for r in worst if "compliance_error" in r]
        refusal_note = (f": {where}; their compliance errors over 10 000 samples "
                        f"{fmt(min(errs))} to {fmt(max(errs))}, against a median of "
                        f"{fmt(st['compliance_error'].get('median', np.nan))} over the "
                        "designed runs"
                        if errs else f": {where}")
    table = [[f"{100 * r['noise']:g} %", fmt(r["duration_s"]), r["runs"],
              fmt(r["pole_error_rad_s"].get("median", np.nan)),
              fmt(r["compliance_error"].get("median", np.nan)),
              r["refused"], f"{100 * r['stable_share_designed']:.1f} %",
              f"{100 * r['certified_share']:.1f} %",
              fmt(100 * r["worse_tracking"].get("median", np.nan)) + " %",
              f"{100 * r['tracking_within_3pct_share']:.1f} %"] for r in rows]
    return "\n".join([
        "# Monte Carlo robustness", "",
        f"Generated by `studies/monte_carlo.py`: {st['runs']} runs (seed {sc.seed}), plant "
        f"parameters within ±{100 * sc.spread:g} %, noise {list(sc.noise_levels)}, records "
        f"{list(sc.durations_s)} s, held 100 samples; every number is in `summary.json`. "
        f"Wall time {fmt(s['wall_time_s'])} s on {s['workers']} worker(s) "
        f"({'scheduler ' + s['scheduler'] if s['scheduler'] else 'local Dask cluster'}).", "",
        f"- refused: {st['refused']} run(s), where the workbench declined to design because "
        f"it cannot trust the identified compliance (`AssumptionError`{refusal_note}); failed "
        f"(any other error): {st['failed']}.",
        f"- stable closed loops: {100 * st['stable_share_designed']:.1f} % of the "
        f"{st['runs'] - st['refused'] - st['failed']} designed loops "
        f"({100 * st['stable_share']:.1f} % of all runs); certified by the Lyapunov LMI of the "
        f"run's loop: {100 * st['certified_share']:.1f} % of all runs.",
        f"- tracking within 3 % on both masses: {100 * st['tracking_within_3pct_share']:.1f} %; "
        f"median worse error {fmt(100 * st['worse_tracking'].get('median', np.nan))} %.", "",
        markdown_table(["noise", "record (s)", "runs", "median pole error (rad/s)",
                        "median compliance error", "refused", "stable (designed)",
                        "certified (all)",
                        "median worse tracking", "tracking ≤ 3 %"], table), "",
        "![distributions](fig_distributions.png)", "",
        "*Distributions of the identification's pole error (left, log scale) and of the worse "
        "tracking error (right) per noise level.*", "",
        "The certificate here is the Lyapunov LMI of each run's own closed loop (its true "
        "plant). Quadratic stability over the whole ±10 % polytope is not certifiable for this "
        "method: the open-loop plant family itself has no common quadratic Lyapunov function "
        "(paper study), and the controller, which does not feed back the accelerometers, "
        "cannot change that.", "",
        "## Reproducibility", "",
        f"Seed {sc.seed}; run i uses SeedSequence({sc.seed}).spawn({sc.runs})[i], so the "
        "results are the same for any number of workers. Python "
        f"{s['environment']['python']}; "
        + ", ".join(f"{k} {v}" for k, v in s["environment"]["packages"].items()) + ".", ""])


def redraw(out) -> None:
    """Redraw the figure and the report from an existing ``summary.json`` (no new runs; its
    statistics are computed again from the runs, so a change in how they are counted reaches
    the summary too)."""
    import json

    out = Path(out)
    s = json.loads((out / "summary.json").read_text())
    sc = Scenario(**{k: tuple(v) if isinstance(v, list) else v
                     for k, v in s["scenario"].items()})
    s["stats"], s["by_condition"] = _stats(s["results"]), _by_condition(sc, s["results"])
    _figure(out, s["results"])
    write_outputs(out, s, _report(sc, s))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=Scenario.runs)
    parser.add_argument("--seed", type=int, default=Scenario.seed)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--scheduler", default=None, help="address of an existing Dask "
                        "scheduler (tcp://host:port); default: a local cluster")
    parser.add_argument("--no-certify", action="store_true")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    sc = Scenario(runs=args.runs, seed=args.seed, certify=not args.no_certify)
    out = args.out if args.out is not None else report_dir(sc.name)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results = run_all(sc, scheduler=args.scheduler, workers=args.workers)
    s = {"scenario": asdict(sc), "results": results, "stats": _stats(results),
         "by_condition": _by_condition(sc, results), "wall_time_s": time.perf_counter() - t0,
         "workers": args.workers, "scheduler": args.scheduler, "environment": environment()}
    _figure(out, results)
    write_outputs(out, s, _report(sc, s))
    print(f"wrote {out} in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
