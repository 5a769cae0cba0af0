"""A measured record: the DaISy flexible robot arm, identified, scored against peers, diagnosed.

Writes ``reports/real_data/``: ``report.md``/``report.html``, ``summary.json`` and two figures.
Run with ``python -m studies.real_data [--out DIR] [--quick]`` (the peers of the
identification benchmark need ``pip install -e '.[bench]'``; a missing one is skipped).

The record (``studies/data/daisy_robot_arm/``, provenance in its README) has 1024 samples of one
torque and one acceleration, no sampling time (``ts = 1`` here: frequencies are per sample).
The first 700 samples identify, the last 324 validate.  Every tool is scored by one function,
:func:`workbench.validate_model` on the held-out samples (x0 and v re-estimated, simulation
fit, whiteness), and timed in the same process, single-threaded, median of repeated calls
(the workbench and ctrlsys alternating call by call).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # single-threaded timings, before numpy
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import string  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import asdict, dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import workbench as wb  # noqa: E402
from workbench.reporting import environment, fmt, markdown_table, save_figure  # noqa: E402

try:
    from studies.identification_benchmark import _identify
    from studies.paths import REPO_ROOT, report_dir, write_outputs
except ImportError:  # pragma: no cover
    from identification_benchmark import _identify
    from paths import REPO_ROOT, report_dir, write_outputs

DATA = REPO_ROOT / "studies" / "data" / "daisy_robot_arm" / "robot_arm.csv"
PEERS = (("workbench", "workbench (PO-MOESP + bias)", None),
         ("ctrlsys", "ctrlsys IB01AD/BD/CD (SLICOT MOESP)", "ctrlsys"),
         ("nfoursid", "nfoursid (N4SID)", "nfoursid"),
         ("sippy", "SIPPY N4SID", "sippy_unipi"),
         ("era", "python-control markov + ERA", None))


@dataclass(frozen=True)
class Scenario:
    name: str = "real_data"
    split: int = 700
    orders: tuple = (2, 4, 6, 8)
    block_rows: int = 20
    era_lags: int = 100
    repeats: int = 201
    # synthetic records for the speed table: (samples, forces, accelerometers)
    speed_cases: tuple = ((1_000, 1, 1), (10_000, 2, 28), (100_000, 2, 4), (1_000_000, 1, 1))
    speed_order: int = 6
    speed_seed: int = 0
    cli_repeats: int = 5


def _available(module):
    if module is None:
        return True
    try:
        __import__(module)
        return True
    except ImportError:
        return False


def _as_model(A, B, C, D, v, ts):
    return wb.InertanceModel(A=A, B=B, C_acc=C, D_acc=D, v=np.asarray(v, float),
                             x0=np.zeros(A.shape[0]), ts=ts, singular_values=np.zeros(0))


def score(A, B, C, D, v, ts, u_val, y_val) -> dict:
    """The one scoring function: held-out simulation fit and whiteness (validate_model)."""
    val = wb.validate_model(_as_model(A, B, C, D, v, ts), u_val, y_val)
    rho = float(np.max(np.abs(np.linalg.eigvals(A))))
    return {"fit_percent": float(val.fit_percent[0]), "whiteness": float(val.whiteness[0]),
            "input_correlation": float(val.input_correlation[0]), "spectral_radius": rho}


def _interleaved_times(fns: dict, repeats: int) -> dict:
    """Median time of each function, calls alternating (a drifting machine load falls on all
    of them alike)."""
    times: dict = {key: [] for key in fns}
    for _ in range(repeats):
        for key, fn in fns.items():
            t = time.perf_counter()
            fn()
            times[key].append(time.perf_counter() - t)
    return {key: float(np.median(v)) for key, v in times.items()}


#: The tools timed against each other call by call (the speed target of the issue).
PAIRED = ("workbench", "ctrlsys")


def compare_peers(sc, u, y) -> list[dict]:
    ui, yi, uv, yv = u[:sc.split], y[:sc.split], u[sc.split:], y[sc.split:]
    rows = []
    for order in sc.orders:
        paired = {}
        for key, label, module in PEERS:
            row = {"order": order, "tool": key, "label": label}
            if not _available(module):
                rows.append({**row, "error": f"not installed ({module})"})
                continue
            try:
                out = _identify(key, ui, yi, 1.0, order, sc.block_rows, sc.era_lags, 1)
                row.update(score(*out[:5], 1.0, uv, yv))
                def call(k=key, o=order):
                    return _identify(k, ui, yi, 1.0, o, sc.block_rows, sc.era_lags, 1)

                if key in PAIRED:
                    paired[key] = (row, call)
                else:
                    row["time_s"] = _interleaved_times({key: call}, 3)[key]
            except Exception as err:  # a peer's failure is a result of the comparison
                row["error"] = f"{type(err).__name__}: {' '.join(str(err).split())[:90]}"
            rows.append(row)
        medians = _interleaved_times({k: call for k, (_, call) in paired.items()}, sc.repeats)
        for key, (row, _) in paired.items():
            row["time_s"] = medians[key]
    return rows


def _synthetic(N, m, p, n, seed):
    rng = np.random.default_rng(seed)
    poles = 0.97 * np.exp(1j * np.linspace(0.2, 1.2, n // 2))
    A = np.zeros((n, n))
    for i, z in enumerate(poles):
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[z.real, -z.imag], [z.imag, z.real]]
    B, C, D = rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))
    u = rng.standard_normal((N, m))
    import scipy.signal

    _, y, _ = scipy.signal.dlsim((A, B, C, D, 1.0), u)
    y = y + 0.05 * np.std(y) * rng.standard_normal(y.shape) + 0.3
    return u, y, (A, B, C, D)


def speed_table(sc) -> list[dict]:
    rows = []
    for N, m, p in sc.speed_cases:
        u, y, truth = _synthetic(N, m, p, sc.speed_order, sc.speed_seed)
        reps = 7 if N <= 10_000 else 5 if N <= 100_000 else 3
        row = {"samples": N, "inputs": m, "outputs": p, "order": sc.speed_order}
        calls = {}
        for key in PAIRED:
            if not _available("ctrlsys" if key == "ctrlsys" else None):
                row[key] = None
                continue
            out = _identify(key, u, y, 1.0, sc.speed_order, sc.block_rows, 0, 1)
            fit = wb.validate_model(_as_model(*out[:5], 1.0), u[:20000], y[:20000]).fit_percent
            calls[key] = lambda k=key, u=u, y=y: _identify(k, u, y, 1.0, sc.speed_order,
                                                           sc.block_rows, 0, 1)
            row[key] = {"mean_fit_percent": float(np.mean(fit)),
                        "markov_error": wb.relative_markov_error(_as_model(*out[:5], 1.0),
                                                                 _as_model(*truth, 0.0, 1.0),
                                                                 500)}
        for key, t in _interleaved_times(calls, reps).items():
            row[key]["time_s"] = t
        rows.append(row)
    return rows


def cli_times(sc, tmp: Path) -> dict:
    exe = [sys.executable, "-m", "workbench.cli"]
    helps, firsts = [], []
    for _ in range(sc.cli_repeats):
        t = time.perf_counter()
        subprocess.run(exe + ["--help"], capture_output=True, check=True)
        helps.append(time.perf_counter() - t)
        t = time.perf_counter()
        proc = subprocess.Popen(exe + ["identify", str(DATA), "--ts", "1", "--force", "--out",
                                       str(tmp / "model.npz")], stdout=subprocess.PIPE,
                                text=True)
        first = proc.stdout.readline()
        firsts.append(time.perf_counter() - t)
        rest = proc.stdout.read()
        proc.wait()
    return {"help_s": float(np.median(helps)), "first_output_s": float(np.median(firsts)),
            "first_line": first.strip(), "identify_output": (first + rest).strip()}


def run(sc: Scenario, out: Path, quick: bool = False) -> dict:
    data = np.loadtxt(DATA, delimiter=",", skiprows=1)
    u, y = data[:, :1], data[:, 1:]
    ui, yi, uv, yv = u[:sc.split], y[:sc.split], u[sc.split:], y[sc.split:]
    sv = wb.hankel_singular_values(ui, yi, block_rows=sc.block_rows)
    suggested = wb.suggest_order(sv, max_order=20)
    diag = []
    for order in (4, 6):
        model = wb.identify_inertance(ui, yi, 1.0, order, block_rows=sc.block_rows,
                                      noise_model=True)
        comp = wb.compliance_from_inertance(model)
        check = wb.check_compliance(model, comp)
        try:
            wb.design_lqg(model, comp)
            refused = None
        except wb.AssumptionError as err:
            refused = str(err)
        pem = wb.refine_pem(model, ui, yi, validation=(uv, yv))
        plain = wb.refine_pem(model, ui, yi)
        diag.append({"order": order, "fit_residual": comp.fit_residual,
                     "band": check.band.tolist(), "band_error": check.band_error,
                     "below_band_error": check.below_band_error,
                     "horizon": check.horizon, "horizon_error": check.horizon_error,
                     "dc_acceleration": check.dc_acceleration, "trusted": check.trusted,
                     "describe": check.describe(), "design_refused": refused,
                     "noise_model": model.settings["noise_model"],
                     "pem_validation": pem.settings["pem"],
                     "pem_plain": {**plain.settings["pem"], "validation_fit_after": float(
                         wb.validate_model(plain, uv, yv).fit_percent[0])},
                     "subspace_validation_fit": float(
                         wb.validate_model(model, uv, yv).fit_percent[0])})
    peers = compare_peers(sc, u, y)
    speed = [] if quick else speed_table(sc)
    cli = cli_times(sc, out)
    return {"scenario": asdict(sc), "singular_values": sv[:12].tolist(),
            "suggested_order": suggested, "diagnosis": diag, "peers": peers, "speed": speed,
            "cli": cli, "environment": environment()}


def _figures(out, s, u, y, sc):
    fig, ax = plt.subplots(figsize=(6, 3))
    sv = np.asarray(s["singular_values"])
    ax.semilogy(np.arange(1, sv.size + 1), sv, "o-")
    ax.axvline(s["suggested_order"] + 0.5, color="0.5", ls="--",
               label=f"largest gap: order {s['suggested_order']}")
    ax.set_xlabel("index")
    ax.set_ylabel("Hankel singular value")
    ax.legend()
    fig.tight_layout()
    save_figure(fig, out / "fig_singular_values.png")
    model = wb.identify_inertance(u[:sc.split], y[:sc.split], 1.0, 4, block_rows=sc.block_rows)
    comp = wb.compliance_from_inertance(model)
    from workbench.compliance_check import _freq, _reference

    w = np.logspace(-5, 0, 400) * np.pi
    A_c, B_c, C_c, D_c, _ = _reference(model, model.A, model.B, model.C_acc, model.D_acc, 1.0)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.loglog(w, np.abs(_freq(model.A, model.B, model.C_acc, model.D_acc, w, 1.0)[:, 0, 0]),
              label="inertance (identified, order 4)")
    ax.loglog(w, np.abs(_freq(A_c, B_c, C_c, D_c, w, 1.0)[:, 0, 0]),
              label="double integral of it (the position it implies)")
    ax.loglog(w, np.abs(_freq(model.A, model.B, comp.C_pos, np.zeros((1, 1)), w, 1.0)[:, 0, 0]),
              ls="--", label="compliance fitted by (3.21)-(3.24)")
    band = s["diagnosis"][0]["band"]
    ax.axvspan(*band, color="0.9", label="command band of W_r (5.14)")
    ax.set_xlabel("ω (rad/sample)")
    ax.set_ylabel("gain")
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out / "fig_compliance.png")


TEMPLATE = string.Template("""\
# A measured record: the DaISy flexible robot arm

Generated by `studies/real_data.py`; every number is in `summary.json`. The record is DaISy
96-009 (KU Leuven; provenance in `studies/data/daisy_robot_arm/README.md`): 1024 samples of
the reaction torque (input) and the arm's acceleration (output), mean-removed, no sampling
time (ts = 1: frequencies are in rad/sample). Samples 0-$split_m1 identify, $split-1023
validate. Single-threaded BLAS; times are medians of $repeats calls in one process, the
workbench and ctrlsys alternating call by call.

## Order

![singular values](fig_singular_values.png)

*Hankel singular values of the identification part (block rows $block_rows). The largest gap
is after order $suggested (`suggest_order`).* First values: $sv.

## The workbench against the peers, one scoring function

Every tool identifies from the same 700 samples; `validate_model` scores every model on the
324 held-out samples (x0 and v re-estimated; fit = 100 (1 − ‖y − ŷ‖/‖y − ȳ‖); whiteness =
share of residual autocorrelations inside the 99 % band, 0.99 for white noise).

$peer_table

$peer_verdict

## The compliance: what the workbench says

$diag_table

$diag_text

![compliance](fig_compliance.png)

*Identified inertance, the position it implies (its double integral), and the compliance the
paper's fit builds, against the command band. The acceleration has a nonzero static gain (a
mode close to DC), so its double integral grows without bound at low frequency; no stable
compliance follows it, although the n + 1 fitted Markov parameters agree (`fit_residual`).*

## Refining by prediction error (`refine_pem`)

$pem_table

$pem_text

## Speed: identification against SLICOT (ctrlsys IB01)

$speed_text

$speed_table

## The command line

`workbench --help` takes $help_s s (median of $cli_repeats); `workbench identify` prints its
first line after $first_s s. Its output on the whole record:

```
$identify_output
```

## What a user may and may not do with this record

- **May:** use the inertance (force to acceleration) model: held-out fit $fit4 % at order 4,
  $fit6 % at order 6, on par with SLICOT; order $suggested is what the singular values
  suggest, 6 is as good on held-out data.
- **May not:** design a position controller on it. The compliance is $band4 % wrong in the
  command band and over $horizon4 samples; `design` refuses it (override:
  `--allow-untrusted-compliance`, recorded in the design file). Position is not recoverable
  from this acceleration at low frequency: the arm's acceleration has a static gain
  $dc4 of its peak.
- **May not:** predict one step ahead: no noise model exists for these residuals (they are
  deterministic model error, whiteness $white4; the covariance and two-stage estimates of K
  give an unstable predictor), and the workbench says so instead of inventing a gain.

## Reproducibility

No random numbers on the record; the speed table's synthetic records use seed $speed_seed.
Python $python; $packages.
""")


def _report(sc, s) -> str:
    peers = s["peers"]
    rows = []
    for r in peers:
        if "error" in r:
            rows.append([r["order"], r["label"], r["error"], "", "", ""])
        else:
            rows.append([r["order"], r["label"], f"{r['fit_percent']:.3f}",
                         f"{r['whiteness']:.2f}", f"{r['spectral_radius']:.4f}",
                         f"{1e3 * r['time_s']:.2f}"])
    verdict = []
    for order in (4, 6):
        w = next(r for r in peers if r["order"] == order and r["tool"] == "workbench")
        c = next((r for r in peers if r["order"] == order and r["tool"] == "ctrlsys"
                  and "error" not in r), None)
        if c is None:
            verdict.append(f"Order {order}: ctrlsys not available.")
            continue
        verdict.append(f"Order {order}: held-out fit {w['fit_percent']:.3f} % against ctrlsys "
                       f"{c['fit_percent']:.3f} % (difference "
                       f"{abs(w['fit_percent'] - c['fit_percent']):.3f} percentage points); "
                       f"time {1e3 * w['time_s']:.2f} ms against {1e3 * c['time_s']:.2f} ms "
                       f"(ratio {w['time_s'] / c['time_s']:.2f}).")
    d = s["diagnosis"]
    diag_rows = [[x["order"], fmt(x["fit_residual"]), fmt(x["band_error"]),
                  fmt(x["below_band_error"]), f"{fmt(x['horizon_error'])} ({x['horizon']})",
                  fmt(x["dc_acceleration"]), "yes" if x["trusted"] else "no",
                  "refused" if x["design_refused"] else "accepted"] for x in d]
    pem_rows = []
    for x in d:
        pv, pp = x["pem_validation"], x["pem_plain"]
        pem_rows.append([x["order"], f"{x['subspace_validation_fit']:.3f}",
                         f"{pp['validation_fit_after']:.3f} ({pp['status']}, best iteration "
                         f"{pp['best_iteration']})",
                         f"{pv['validation_fit_after']:.3f} ({pv['status']}, best iteration "
                         f"{pv['best_iteration']})"])
    speed = s["speed"]
    if speed:
        srows = [[f"{r['samples']:,}", r["inputs"], r["outputs"],
                  fmt(r["workbench"]["time_s"]),
                  fmt(r["ctrlsys"]["time_s"]) if r["ctrlsys"] else "—",
                  f"{r['workbench']['time_s'] / r['ctrlsys']['time_s']:.2f}"
                  if r["ctrlsys"] else "—",
                  f"{r['workbench']['mean_fit_percent']:.2f} / "
                  + (f"{r['ctrlsys']['mean_fit_percent']:.2f}" if r["ctrlsys"] else "—"),
                  f"{fmt(r['workbench']['markov_error'])} / "
                  + (fmt(r["ctrlsys"]["markov_error"]) if r["ctrlsys"] else "—")]
                 for r in speed]
        speed_table = markdown_table(["samples", "m", "p", "workbench (s)", "ctrlsys (s)",
                                      "ratio", "fit % (wb / ctrlsys)",
                                      "Markov error (wb / ctrlsys)"], srows)
        speed_text = (f"Synthetic records (order {sc.speed_order}, 5 % output noise, seed "
                      f"{sc.speed_seed}), both tools at order {sc.speed_order} with "
                      f"{sc.block_rows} block rows; the workbench also estimates the bias. "
                      "Fit: simulation fit on the first 20 000 samples; Markov error: first "
                      "500 Markov parameters against the truth. Times: medians of 7, 5 and 3 "
                      "calls (up to 10 000, 100 000 and 10⁶ samples), the two tools "
                      "alternating.")
    else:
        speed_table, speed_text = "", "Not run (`--quick`)."
    w4 = next(r for r in peers if r["order"] == 4 and r["tool"] == "workbench")
    w6 = next(r for r in peers if r["order"] == 6 and r["tool"] == "workbench")
    env = s["environment"]
    return TEMPLATE.substitute(
        split=sc.split, split_m1=sc.split - 1, block_rows=sc.block_rows,
        suggested=s["suggested_order"], sv=", ".join(fmt(v) for v in s["singular_values"][:8]),
        peer_table=markdown_table(["order", "tool", "held-out fit (%)", "whiteness",
                                   "spectral radius", "time (ms)"], rows),
        peer_verdict=" ".join(verdict),
        diag_table=markdown_table(["order", "fit_residual (n + 1 parameters)",
                                   "in-band error", "two decades below",
                                   "long horizon (samples)", "static accel. gain / peak",
                                   "trusted", "design"], diag_rows),
        diag_text=("`workbench identify` and `check_compliance` say: *" + d[0]["describe"]
                   + "* `design` answers: *" + (d[0]["design_refused"] or "accepted") + "*"),
        pem_table=markdown_table(["order", "subspace held-out fit (%)",
                                  "PEM on training cost", "PEM, best held-out iterate"],
                                 pem_rows),
        pem_text=("On training cost alone IPOPT raises the identification fit and lowers the "
                  "held-out fit; with the held-out record the best iterate is kept and the "
                  "search stops after 10 iterations without improvement, so the result is "
                  "never worse than the subspace estimate. IPOPT's status is reported as it "
                  "is (`User_Requested_Stop` is the early stop; `converged` is False)."),
        speed_text=speed_text, speed_table=speed_table,
        help_s=f"{s['cli']['help_s']:.2f}", first_s=f"{s['cli']['first_output_s']:.2f}",
        cli_repeats=sc.cli_repeats, repeats=sc.repeats, identify_output=s["cli"]["identify_output"],
        fit4=f"{w4.get('fit_percent', float('nan')):.2f}",
        fit6=f"{w6.get('fit_percent', float('nan')):.2f}",
        band4=f"{100 * d[0]['band_error']:.0f}", horizon4=d[0]["horizon"],
        dc4=fmt(d[0]["dc_acceleration"]), white4=f"{w4.get('whiteness', float('nan')):.2f}",
        speed_seed=sc.speed_seed, python=env["python"],
        packages=", ".join(f"{k} {v}" for k, v in env["packages"].items()))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--quick", action="store_true", help="skip the speed table")
    args = parser.parse_args(argv)
    sc = Scenario()
    out = args.out if args.out is not None else report_dir(sc.name)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    s = run(sc, out, quick=args.quick)
    data = np.loadtxt(DATA, delimiter=",", skiprows=1)
    _figures(out, s, data[:, :1], data[:, 1:], sc)
    (out / "model.npz").unlink(missing_ok=True)
    write_outputs(out, s, _report(sc, s))
    print(f"wrote {out} in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
