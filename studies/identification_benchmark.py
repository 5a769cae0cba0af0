"""The workbench's identification against public tools on identical data.

Writes ``reports/identification_benchmark/``: ``report.md``, ``summary.json`` and a figure.
Run with ``python -m studies.identification_benchmark [--out DIR]``; the peers are in the optional
extra ``pip install -e '.[bench]'`` (nfoursid, sippy-unipi, ctrlsys).  A missing peer is skipped
with a note in the report.

Cases (seeded): the paper's noise-free record at the control rate (20 s); 1 % sensor noise at
the control rate (60 s); and 300 s records with the excitation held for 100 samples, noise-free
and with 5 % noise, identified at the hold rate.  Every tool gets the same arrays.  Peers have
no bias input, so they get mean-removed data and their bias estimate is
``mean(y) − G(1) mean(u)``; their hold-rate models are converted to the control rate with the
workbench's ``resample_model`` (they have no such step).  On the control-rate records the
workbench is run twice: PO-MOESP on the record as it is, and ``identify_decimated`` (the
record anti-alias filtered and decimated by 50, A and C from there, B, D, x0, v refitted at the
control rate); ctrlsys on the same decimated record shows what the preprocessing alone gives a
peer.  Each (case, tool) runs in a fresh
process, which reports the wall time of the identification call and the growth of the peak
resident set size during it.
"""

from __future__ import annotations

import argparse
import importlib.util
import multiprocessing as mp
import tempfile
import time
import traceback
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

TOOLS = (("workbench", "workbench (PO-MOESP + bias)", None),
         ("workbench_dec", "workbench, decimated ×50 (identify_decimated)", None),
         ("nfoursid", "nfoursid (N4SID)", "nfoursid"),
         ("sippy", "SIPPY N4SID", "sippy_unipi"),
         ("ctrlsys", "ctrlsys IB01AD/BD/CD (MOESP)", "ctrlsys"),
         ("ctrlsys_dec", "ctrlsys on the same decimated record", "ctrlsys"),
         ("era", "python-control markov + ERA", None))
WORKBENCH = ("workbench", "workbench_dec")
CHECKS = ("ctrlsys_dec",)  # not a peer: a peer given the workbench's preprocessing
DECIMATED = ("workbench_dec", "ctrlsys_dec")  # run on control-rate records only


@dataclass(frozen=True)
class Scenario:
    name: str = "identification_benchmark"
    order: int = 4
    block_rows: int = 20
    slow_block_rows: int = 40
    hold: int = 100
    era_lags: int = 200
    decimation: int = 50
    markov_horizon: int = 10_000
    seeds: tuple = (1, 2, 3, 4)
    spread_seeds: tuple = (2, 7, 8, 9, 10)
    factor_sweep: tuple = (20, 25, 40, 50, 100)


CASES = (("control rate, noise-free, 20 s", 20.0, 1, 0.0),
         ("control rate, 1 % noise, 60 s", 60.0, 1, 0.01),
         ("multirate (hold 100), noise-free, 300 s", 300.0, 100, 0.0),
         ("multirate (hold 100), 5 % noise, 300 s", 300.0, 100, 0.05))


def _peak_rss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _identify(tool, u, y, ts, n, block_rows, era_lags, factor):
    """(A, B, C, D, v, ts_model) from one tool; u, y at the identification rate."""
    if tool == "workbench":
        m = wb.identify_inertance(u, y, ts, n, block_rows=block_rows)
        return m.A, m.B, m.C_acc, m.D_acc, m.v, ts
    if tool == "workbench_dec":
        m = wb.identify_decimated(u, y, ts, n, factor=factor, block_rows=block_rows)
        return m.A, m.B, m.C_acc, m.D_acc, m.v, ts
    if tool == "ctrlsys_dec":
        from workbench.multirate import decimate

        return _identify("ctrlsys", decimate(u, factor), decimate(y, factor), ts * factor, n,
                         block_rows, era_lags, factor)
    uc, yc = u - u.mean(axis=0), y - y.mean(axis=0)
    if tool == "nfoursid":
        import pandas as pd
        from nfoursid.nfoursid import NFourSID

        cols_u = [f"u{i}" for i in range(u.shape[1])]
        cols_y = [f"y{i}" for i in range(y.shape[1])]
        df = pd.DataFrame(np.hstack([uc, yc]), columns=cols_u + cols_y)
        nfs = NFourSID(df, output_columns=cols_y, input_columns=cols_u,
                       num_block_rows=block_rows)
        nfs.subspace_identification()
        ss, _ = nfs.system_identification(rank=n)
        A, B, C, D = ss.a, ss.b, ss.c, ss.d
    elif tool == "sippy":
        from sippy_unipi import system_identification

        s = system_identification(yc.T, uc.T, "N4SID", SS_fixed_order=n, SS_f=block_rows,
                                  SS_p=block_rows, SS_D_required=True, tsample=ts)
        A, B, C, D = s.A, s.B, s.C, s.D
    elif tool == "ctrlsys":
        import ctrlsys

        uf, yf = np.asfortranarray(uc), np.asfortranarray(yc)
        nn, r, *_rest = ctrlsys.ib01ad("M", "C", "M", "O", "N", "N", block_rows, u.shape[1],
                                       y.shape[1], uf, yf, 0.0, -1.0)
        # SLICOT's workflow: IB01BD for A and C, then IB01CD for x0, B and D.
        out = ctrlsys.ib01bd("M", "C", "N", block_rows, n, u.shape[1], y.shape[1], u.shape[0],
                             r, 0.0)
        A, C = np.asfortranarray(out[0]), np.asfortranarray(out[1])
        B0 = np.zeros((n, u.shape[1]), order="F")
        D0 = np.zeros((y.shape[1], u.shape[1]), order="F")
        _x0, B, D, *_ = ctrlsys.ib01cd("X", "C", "D", n, u.shape[1], y.shape[1], A, B0, C, D0,
                                       uf, yf, 0.0)
    elif tool == "era":
        import control

        H = control.markov(yc.T, uc.T, m=era_lags)
        sys_era, _ = control.eigensys_realization(H, n, dt=ts)
        A, B, C, D = (np.asarray(M, float) for M in (sys_era.A, sys_era.B, sys_era.C,
                                                       sys_era.D))
    else:  # pragma: no cover
        raise ValueError(tool)
    A, B, C, D = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, C, D))
    G1 = C @ np.linalg.solve(np.eye(A.shape[0]) - A, B) + D
    v = y.mean(axis=0) - G1 @ u.mean(axis=0)
    return A, B, C, D, v, ts


#: The modules each tool imports on its first call (the workbench imports its own lazily).
_MODULES = {"workbench": ("workbench.identification",),
            "workbench_dec": ("workbench.identification", "workbench.multirate"),
            "ctrlsys": ("ctrlsys",), "ctrlsys_dec": ("ctrlsys", "workbench.multirate"),
            "nfoursid": ("pandas", "nfoursid.nfoursid"), "sippy": ("sippy_unipi",),
            "era": ("control",)}


def _preload(tool):
    import importlib

    for name in _MODULES.get(tool, ()):
        importlib.import_module(name)


def _worker(path, tool, ts, hold, n, block_rows, era_lags, factor, queue):
    try:
        data = np.load(path)
        u, y = data["u"], data["y"]
        if hold > 1:
            u, y = u[::hold], y[::hold]
        _preload(tool)  # imports are not the identification's time
        before = _peak_rss_mb()
        t0 = time.perf_counter()
        A, B, C, D, v, ts_model = _identify(tool, u, y, ts * hold, n, block_rows, era_lags,
                                            factor)
        elapsed = time.perf_counter() - t0
        queue.put({"A": A, "B": B, "C": C, "D": D, "v": v, "ts_model": ts_model,
                   "time_s": elapsed,
                   "peak_rss_growth_mb": _peak_rss_mb() - before, "error": None})
    except Exception as exc:  # every failure is recorded
        queue.put({"error": f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]}",
                   "trace": traceback.format_exc(limit=2)})


def _run_isolated(path, tool, ts, hold, sc, block_rows):
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_worker, args=(str(path), tool, ts, hold, sc.order, block_rows,
                                          sc.era_lags, sc.decimation, q))
    p.start()
    try:
        res = q.get(timeout=900)
    except Exception:
        res = {"error": "no result within 900 s"}
    p.join(timeout=60)
    return res


def _metrics(res, plant, sc):
    if res.get("error"):
        return {"error": res["error"]}
    ts_model = float(res["ts_model"])
    model_slow = wb.InertanceModel(A=res["A"], B=res["B"], C_acc=res["C"], D_acc=res["D"],
                                   v=np.asarray(res["v"]), x0=np.zeros(res["A"].shape[0]),
                                   ts=ts_model, singular_values=np.ones(1), settings={},
                                   fit_percent=np.zeros(res["C"].shape[0]),
                                   residual_rms=np.zeros(res["C"].shape[0]), elapsed_s=0.0)
    out = {"time_s": res["time_s"], "peak_rss_growth_mb": res["peak_rss_growth_mb"],
           "bias_error": float(np.abs(np.asarray(res["v"]) - [5.0, 3.0]).max()),
           "spectral_radius": float(max(abs(np.linalg.eigvals(res["A"]))))}
    try:
        model = (model_slow if np.isclose(ts_model, plant.ts)
                 else wb.resample_model(model_slow, plant.ts))
        out["pole_error_rad_s"] = wb.pole_error(model.A, plant.A_ct, plant.ts)
        out["markov_rel_error"] = wb.relative_markov_error(model, plant, sc.markov_horizon)
    except Exception as exc:
        out["error"] = f"{type(exc).__name__}: {' '.join(str(exc).split())[:160]}"
    return out


def run(sc: Scenario) -> dict:
    plant = wb.two_mass_plant()
    available = {key: (mod is None or importlib.util.find_spec(mod) is not None)
                 for key, _, mod in TOOLS}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for (label, duration, hold, noise), seed in zip(CASES, sc.seeds, strict=True):
            d = wb.simulate_experiment(plant, duration=duration, seed=seed, hold=hold,
                                       noise_std=noise)
            path = Path(tmp) / f"case{seed}.npz"
            np.savez(path, u=d.u, y=d.y_acc)
            br = sc.block_rows if hold == 1 else sc.slow_block_rows
            row = {"case": label, "seed": seed, "samples": d.u.shape[0], "hold": hold,
                   "noise": noise, "tools": {}}
            for key, _, _mod in TOOLS:
                if not available[key]:
                    row["tools"][key] = {"error": "not installed (pip install -e '.[bench]')"}
                    continue
                if key in DECIMATED and hold > 1:
                    row["tools"][key] = {"skipped": "not run: the record is held, so every "
                                                    "tool already identifies at the hold rate"}
                    continue
                res = _run_isolated(path, key, plant.ts, hold, sc,
                                    sc.slow_block_rows if key in DECIMATED else br)
                row["tools"][key] = _metrics(res, plant, sc)
            rows.append(row)
    spread = []
    if available["ctrlsys"]:
        for seed in sc.spread_seeds:
            d = wb.simulate_experiment(plant, duration=60.0, seed=seed, noise_std=0.01)
            entry = {"seed": seed}
            for key in ("workbench_dec", "ctrlsys_dec"):
                A, B, C, D, v, ts_model = _identify(key, d.u, d.y_acc, plant.ts, sc.order,
                                                    sc.slow_block_rows, sc.era_lags,
                                                    sc.decimation)
                entry[key] = _metrics({"A": A, "B": B, "C": C, "D": D, "v": v,
                                       "ts_model": ts_model, "time_s": float("nan"),
                                       "peak_rss_growth_mb": float("nan")}, plant, sc)
            spread.append(entry)
    # How the choice of the decimation factor matters, on case 2's record.
    d = wb.simulate_experiment(plant, duration=60.0, seed=sc.seeds[1], noise_std=0.01)
    sweep = []
    for factor in sc.factor_sweep:
        m = wb.identify_decimated(d.u, d.y_acc, plant.ts, sc.order, factor=factor,
                                  block_rows=sc.slow_block_rows)
        sweep.append({"factor": factor,
                      "pole_error_rad_s": wb.pole_error(m.A, plant.A_ct, plant.ts)})
    fastest_mode_hz = float(np.abs(np.linalg.eigvals(plant.A_ct)).max() / (2 * np.pi))
    return {"scenario": asdict(sc), "cases": rows, "available": available,
            "seed_spread": spread, "factor_sweep": sweep, "fastest_mode_hz": fastest_mode_hz,
            "ts": plant.ts, "environment": environment()}


def _figure(out, s):
    rows = s["cases"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.6), layout="constrained")
    x = np.arange(len(rows))
    w = 0.8 / len(TOOLS)
    offset = (len(TOOLS) - 1) / 2
    for k, (key, label, _) in enumerate(TOOLS):
        pe = [r["tools"][key].get("pole_error_rad_s", np.nan) for r in rows]
        tt = [r["tools"][key].get("time_s", np.nan) for r in rows]
        axes[0].bar(x + (k - offset) * w, np.clip(pe, 1e-14, 1e4), w, label=label)
        axes[1].bar(x + (k - offset) * w, tt, w, label=label)
    for ax, yl in ((axes[0], "continuous-time pole error (rad/s)"),
                   (axes[1], "identification wall time (s)")):
        ax.set_yscale("log")
        ax.set_ylabel(yl)
        ax.set_xticks(x, [f"case {i + 1}" for i in x])
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=4, fontsize=7)
    axes[0].set_title("Accuracy (missing bar: failed or not run)")
    axes[1].set_title("Cost")
    save_figure(fig, out / "fig_benchmark.png")


def _report(sc, s) -> str:
    rows = s["cases"]
    lines = ["# Identification benchmark: the workbench against public tools", "",
             "Generated by `studies/identification_benchmark.py`; every number is in "
             "`summary.json`. Pole error: largest distance between matched continuous-time "
             "poles and the truth (rad/s); Markov error: relative error of the first "
             f"{sc.markov_horizon} control-rate Markov parameters; bias error: max |v − v_true|"
             " (m/s²); time: the identification call alone; memory: growth of the process's "
             "peak resident set size during the call (MB).", "",
             "Cases: " + "; ".join(f"{i + 1}. {r['case']} (seed {r['seed']}, "
                                   f"{r['samples']} samples)" for i, r in enumerate(rows)) + ".",
             ""]
    missing = [label for key, label, _ in TOOLS if not s["available"][key]]
    if missing:
        lines += ["**Not installed, skipped:** " + ", ".join(missing) + ".", ""]
    for i, r in enumerate(rows):
        table = []
        for key, label, _ in TOOLS:
            e = r["tools"][key]
            if e.get("skipped"):
                table.append([label, e["skipped"], "", "", "", ""])
                continue
            if e.get("error") and "pole_error_rad_s" not in e:
                table.append([label, "fails: " + e["error"][:90], "", "", "", ""])
                continue
            table.append([label, fmt(e.get("pole_error_rad_s", np.nan)),
                          fmt(e.get("markov_rel_error", np.nan)), fmt(e["bias_error"]),
                          fmt(e["time_s"]), fmt(e["peak_rss_growth_mb"])])
        lines += [f"## Case {i + 1}: {r['case']}", "",
                  markdown_table(["tool", "pole error (rad/s)", "Markov error", "bias error",
                                  "time (s)", "memory (MB)"], table), ""]
        ok = {k: v for k, v in r["tools"].items() if "pole_error_rad_s" in v}
        peers = {k: v for k, v in ok.items() if k not in WORKBENCH + CHECKS}
        for key in (k for k in WORKBENCH if k in ok and peers):
            best_peer = min((v["pole_error_rad_s"], k) for k, v in peers.items())
            fastest = min((v["time_s"], k) for k, v in peers.items())
            wbv = ok[key]
            lines += [f"`{key}`: pole error {fmt(wbv['pole_error_rad_s'])} against the best "
                      f"peer's {fmt(best_peer[0])} ({best_peer[1]}); time "
                      f"{fmt(wbv['time_s'])} s against the fastest peer's "
                      f"{fmt(fastest[0])} s ({fastest[1]}), a ratio of "
                      f"{wbv['time_s'] / fastest[0]:.2g}.", ""]
    stand = []
    for i, r in enumerate(rows):
        ok = {k: v for k, v in r["tools"].items() if "pole_error_rad_s" in v}
        peers = {k: v for k, v in ok.items() if k not in WORKBENCH + CHECKS}
        ranks = []
        for key in WORKBENCH:
            if r["tools"][key].get("skipped"):
                continue
            if key not in ok:
                ranks.append(f"`{key}` failed")
                continue
            mine = ok[key]["pole_error_rad_s"]
            rank = 1 + sum(v["pole_error_rad_s"] < mine for v in peers.values())
            ranks.append(f"`{key}` rank {rank} of {len(peers) + 1} ({fmt(mine)} rad/s"
                         + ("" if mine < 1.0 else ", unusable") + ")")
        stand.append(f"- Case {i + 1} ({r['case']}): " + "; ".join(ranks)
                     + " among the workbench method and the peers on the same record.")
    dec_cases = [r for r in rows if not r["tools"]["workbench_dec"].get("skipped")]
    direct_bad = [i + 1 for i, r in enumerate(rows)
                  if r["tools"]["workbench"].get("pole_error_rad_s", np.inf) >= 1.0]
    stand += ["", "On the control-rate records (cases "
              + ", ".join(str(rows.index(r) + 1) for r in dec_cases) + ") the direct "
              "PO-MOESP fit is the right one for noise-free data and fails with noise (case"
              + ("s " if len(direct_bad) != 1 else " ")
              + ", ".join(map(str, direct_bad)) + "), as every peer does on the record as it "
              "is (NOTES §3: at 1 kHz the modes move by ~1e-4 of the unit circle per sample). "
              f"Decimating first, by one factor for both records ({sc.decimation}: a "
              f"{1 / (sc.decimation * s['ts']):g} Hz rate, "
              f"{1 / (sc.decimation * s['ts']) / s['fastest_mode_hz']:.0f}× the fastest mode "
              f"at {s['fastest_mode_hz']:.3g} Hz), gives a usable model on both; on case 2's "
              "record, with 40 block rows, the factor moves the pole error as follows: "
              + ", ".join(f"{r['factor']}: {fmt(r['pole_error_rad_s'])}"
                          for r in s["factor_sweep"])
              + " rad/s. The preprocessing is not "
              "the workbench's alone: the `ctrlsys_dec` row gives ctrlsys the same decimated "
              "record. Its poles are about as good (the seed spread below), its Markov and "
              "bias errors are not: it fits B and D at the slow rate, where the filtered input "
              "is not piecewise constant, and removes the mean instead of identifying the bias."]
    spread = s.get("seed_spread")
    if spread:
        table = [[str(r["seed"])] + [fmt(r[k][m]) for k in ("workbench_dec", "ctrlsys_dec")
                                     for m in ("pole_error_rad_s", "markov_rel_error",
                                               "bias_error")] for r in spread]
        stand += ["", f"**Seed spread, case 2 conditions (1 % noise, 60 s, decimated by "
                  f"{sc.decimation})**, identified in this process (times not compared):", "",
                  markdown_table(["seed", "wb pole", "wb Markov", "wb bias", "ctrlsys pole",
                                  "ctrlsys Markov", "ctrlsys bias"], table), "",
                  "Pole error: identify_decimated is the smaller in "
                  f"{_wins(spread, 'pole_error_rad_s')} of {len(spread)} seeds; Markov and "
                  f"bias error in {_wins(spread, 'markov_rel_error')} and "
                  f"{_wins(spread, 'bias_error')} of {len(spread)}."]
    lines += ["## Where the workbench stands", "", *stand, "",
              "Memory is the growth of the peak resident set size during the call; 0 means "
              "the call stayed below the peak the process had already reached by importing "
              "its libraries.", ""]
    lines += ["![benchmark](fig_benchmark.png)", "",
              "*Pole error (left) and identification time (right) per case and tool, log "
              "scales.*", "",
              "## Reproducibility", "",
              "Seeds per case: " + ", ".join(str(r["seed"]) for r in rows) + "; seed spread: "
              + ", ".join(map(str, sc.spread_seeds)) + ". Python "
              f"{s['environment']['python']}; "
              + ", ".join(f"{k} {v}" for k, v in s["environment"]["packages"].items())
              + ". Peer versions: " + ", ".join(f"{m} {_version(m)}"
                                             for m in dict.fromkeys(m for _, _, m in TOOLS if m))
              + ". Times vary from run to run.", ""]
    return "\n".join(lines)


def _wins(spread, metric):
    return sum(r["workbench_dec"][metric] < r["ctrlsys_dec"][metric] for r in spread)


def _version(mod):
    from importlib import metadata

    name = {"sippy_unipi": "sippy-unipi"}.get(mod, mod)
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    sc = Scenario()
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
