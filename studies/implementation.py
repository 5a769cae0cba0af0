"""From a design to a processor: realizations, number formats, and the compiled C step.

Writes ``reports/implementation/``: ``report.md``/``report.html``, ``summary.json``, figures.
Run with ``python -m studies.implementation [--out DIR] [--quick]``.

Designs on the model identified from the paper's record (the paper study's experiment),
closed around the true two-mass plant: the paper's LQG, an LQG with a force disturbance and a
heavier E_u, and an LMI design with a pole region.  For each design × form × number format:
the loop's spectral radius with the quantized coefficients; the relative coefficient
perturbation the loop tolerates (eigenvalue sensitivities, checked by perturbation); the
smallest fixed-point word length that keeps the loop stable.  For the paper design, one hour
at 1 kHz computed in float32 and float64 (numpy operations in that type) against the ideal, and
the generated C step timed at -O2 against an empty loop.
"""

from __future__ import annotations

import argparse
import ctypes
import shutil
import string
import subprocess
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import workbench as wb  # noqa: E402
from workbench import codegen  # noqa: E402
from workbench import fixed_point as fx  # noqa: E402
from workbench import realization as rz  # noqa: E402
from workbench.reporting import environment, markdown_table, save_figure  # noqa: E402

try:
    from studies.paths import report_dir, write_outputs
except ImportError:  # pragma: no cover
    from paths import report_dir, write_outputs


@dataclass(frozen=True)
class Scenario:
    name: str = "implementation"
    id_duration_s: float = 20.0
    id_seed: int = 1
    order: int = 4
    long_s: float = 3600.0
    steady_window_s: float = 60.0
    word_lengths: tuple = tuple(range(8, 65, 2))
    lmi: bool = True
    timing_steps: int = 2_000_000
    agreement_steps: int = 1_000_000  # delta form; the other forms 20 000
    fixed_s: float = 60.0  # integer-emulated runs (numpy int64; about 6 s per simulated minute)
    fixed_words: tuple = (16, 20, 24, 28)
    fixed_forms: tuple = ("delta", "delta-compensated", "observer-delta")


QUICK = dict(long_s=10.0, steady_window_s=5.0, word_lengths=(16, 24, 32, 48), lmi=False,
             timing_steps=100_000, agreement_steps=5_000, fixed_s=2.0, fixed_words=(28,),
             fixed_forms=("delta", "observer-delta"))

NUMBER_FORMATS = ("float64", "float32")
#: Forms run for one hour (the paper design); balanced is not available for it.
LONG_RUN_FORMS = ("as-designed", "modal", "delta", "delta-compensated", "observer-delta")
#: The issue's bound on the float32 tracking RMS against the float64 ideal (points).
TRACKING_TOLERANCE_POINTS = 0.05


def _designs(sc, model, comp, ts):
    out = {"paper": ("paper LQG", wb.design_lqg(model, comp)),
           "lqg_sd1_Eu1e-4": ("LQG, σ_d = 1 N, E_u = 1e-4",
                              wb.design_lqg(model, comp, E_u=1e-4, force_noise=1.0))}
    if sc.lmi:
        out["lmi_tau10"] = ("LMI, τ_max = 10 s, σ_d = 1 N",
                            wb.design_lmi(model, comp, E_u=1e-6, force_noise=1.0, tau_max=10.0,
                                          W_r=wb.smoothed_reference_filter(2, ts)))
    return out


def _smallest_word(radius_by_word: dict):
    """The smallest word length W such that every word length ≥ W tried keeps the loop stable
    (a short word can be "stable" by rounding the controller into another one)."""
    best = None
    for w in sorted(radius_by_word, key=int, reverse=True):
        if radius_by_word[w] < 1:
            best = int(w)
        else:
            break
    return best


def _fixed_radii(plant, d, form, words) -> dict:
    out = {}
    for w in words:
        try:
            out[str(w)] = rz.loop_radius(plant, rz.implement(d, form, f"fixed{w}"))
        except wb.WorkbenchError:
            out[str(w)] = float("inf")
    return out


def _long_run(sc, plant, d, form, dtype):
    ts = plant.ts
    n = int(round(sc.long_s / ts))
    t = np.arange(n) * ts
    r = wb.simulation.command_signal(wb.PAPER_COMMANDS, t)
    v = np.tile(wb.PAPER_BIAS, (n, 1))
    impl = rz.implement(d, form, dtype)
    t0 = time.perf_counter()
    run = rz.simulate_implementation(plant, impl, r, v, exact_order=False)
    win = t >= t[-1] + ts - sc.steady_window_s - 1e-12
    err = run["y_pos"][win] - r[win]
    amp = np.array([c.amplitude for c in wb.PAPER_COMMANDS])
    return {"y_pos": run["y_pos"], "u": run["u"],
            "rms_relative": (np.sqrt(np.mean(err ** 2, axis=0)) / amp).tolist(),
            "run_s": time.perf_counter() - t0}


HARNESS = """#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "{name}.h"
static double now(void) {{ struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec; }}
int main(void) {{
  static {name}_real y[{p}], r[{p}], u[{m}];
  volatile {name}_real sink = 0;
  long k, n = {steps};
  double t0, t1, t2;
  {name}_init();
  t0 = now();
  for (k = 0; k < n; ++k) {{ y[0] = ({name}_real)(k & 7); sink += y[0]; }}
  t1 = now();
  for (k = 0; k < n; ++k) {{ y[0] = ({name}_real)(k & 7); {name}_step(y, r, u); sink += u[0]; }}
  t2 = now();
  printf("%.6f %.6f\\n", (t1 - t0) / n * 1e9, (t2 - t1) / n * 1e9);
  return 0;
}}
"""


def _c_timing(sc, d, form, dtype, workdir):
    cc = shutil.which("cc")
    if cc is None:
        return None
    res = codegen.export_c(d, workdir, form=form, dtype=dtype)
    impl = res["implementation"]
    harness = workdir / "harness.c"
    harness.write_text(HARNESS.format(name="wb_controller", p=impl.n_y, m=impl.C.shape[0],
                                      steps=sc.timing_steps))
    exe = workdir / "harness"
    subprocess.run([cc, "-O2", "-std=c99", "-o", str(exe), str(harness), str(res["source"])],
                   check=True, capture_output=True)
    empty, step = (float(x) for x in subprocess.run([str(exe)], check=True, capture_output=True,
                                                     text=True).stdout.split())
    return {"empty_ns": empty, "step_ns": step, "net_ns": step - empty}


def _c_agreement(plant, d, form, dtype, workdir, n=20_000):
    """Closed loop with the compiled C step against the numpy implementation, n steps."""
    cc = shutil.which("cc")
    if cc is None:
        return None
    res = codegen.export_c(d, workdir, form=form, dtype=dtype)
    so = workdir / "lib.so"
    subprocess.run([cc, "-O2", "-std=c99", "-shared", "-fPIC", "-o", str(so),
                    str(res["source"])], check=True, capture_output=True)
    lib = ctypes.CDLL(str(so))
    ct = ctypes.c_double if dtype == "float64" else ctypes.c_float
    Y, R, U = (ct * 2)(), (ct * 2)(), (ct * 2)()
    lib.wb_controller_init()

    def step(y, r):
        Y[0], Y[1], R[0], R[1] = float(y[0]), float(y[1]), float(r[0]), float(r[1])
        lib.wb_controller_step(Y, R, U)
        return [U[0], U[1]]

    t = np.arange(n) * plant.ts
    r = wb.simulation.command_signal(wb.PAPER_COMMANDS, t)
    v = np.tile(wb.PAPER_BIAS, (n, 1))
    impl = res["implementation"]
    c = rz.simulate_implementation(plant, impl, r, v, step=step)
    py = rz.simulate_implementation(plant, impl, r, v)
    diff = np.abs(c["u"] - py["u"])
    return {"steps": n, "max_abs_difference": float(diff.max()),
            "max_relative_difference": float(diff.max() / np.abs(py["u"]).max())}


def run(sc: Scenario) -> dict:
    plant = wb.two_mass_plant()
    data = wb.simulate_experiment(plant, duration=sc.id_duration_s, seed=sc.id_seed,
                                  force_std=1.0, bias=(5.0, 3.0))
    model = wb.identify_inertance(data.u, data.y_acc, plant.ts, sc.order)
    comp = wb.compliance_from_inertance(model)
    ds = _designs(sc, model, comp, plant.ts)
    rows = {}
    for key, (label, d) in ds.items():
        row = {"label": label, "forms": {}}
        for form in wb.realization.FORMS:
            entry = {}
            try:
                impls = {fmt_: rz.implement(d, form, fmt_) for fmt_ in NUMBER_FORMATS}
            except wb.WorkbenchError as err:
                entry["error"] = str(err)
                row["forms"][form] = entry
                continue
            for fmt_, impl in impls.items():
                entry[fmt_] = {"radius": rz.loop_radius(plant, impl)}
            impl = impls["float64"]
            entry["margin"] = rz.stability_margin(plant, impl)
            entry["fixed_radius"] = _fixed_radii(plant, d, form, sc.word_lengths)
            entry["smallest_fixed_word"] = _smallest_word(entry["fixed_radius"])
            entry["operations_per_step"] = impl.operations_per_step
            entry["state_bytes"] = {f: rz.implement(d, form, f).state_bytes
                                    for f in ("float64", "float32", "fixed16")}
            row["forms"][form] = entry
        rows[key] = row
    # long runs and C timing, paper design
    d = ds["paper"][1]
    long = {}
    ideal = _long_run(sc, plant, d, "as-designed", "float64")
    for form in LONG_RUN_FORMS:
        for fmt_ in NUMBER_FORMATS:
            lr = ideal if (form, fmt_) == ("as-designed", "float64") else _long_run(
                sc, plant, d, form, fmt_)
            dev = np.abs(lr["y_pos"] - ideal["y_pos"]).max(axis=1)
            du = lr["u"] - ideal["u"]
            q = max(1, dev.size // 10)
            long[f"{form}/{fmt_}"] = {
                "rms_relative": lr["rms_relative"],
                "rms_difference_points": float(100 * max(abs(a - b) for a, b in zip(
                    lr["rms_relative"], ideal["rms_relative"], strict=True))),
                "max_deviation_m": float(dev.max()),
                "deviation_first_tenth_m": float(dev[:q].max()),
                "deviation_last_tenth_m": float(dev[-q:].max()),
                "max_force_deviation_N": float(np.abs(du).max()),
                "force_deviation_rms_N": float(np.sqrt(np.mean(du ** 2))), "run_s": lr["run_s"]}
            del lr, dev, du
    fixed = _fixed_runs(sc, plant, d)
    timing, agreement = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for form in ("as-designed", "delta", "delta-compensated", "observer-delta"):
            for fmt_ in NUMBER_FORMATS:
                wd = Path(tmp) / f"{form}_{fmt_}"
                timing[f"{form}/{fmt_}"] = _c_timing(sc, d, form, fmt_, wd)
                agreement[f"{form}/{fmt_}"] = _c_agreement(
                    plant, d, form, fmt_, wd, n=sc.agreement_steps
                    if form in ("delta", "observer-delta") else min(20_000, sc.agreement_steps))
    return {"scenario": asdict(sc), "designs": rows, "long_runs": long, "fixed_runs": fixed,
            "c_timing": timing, "c_agreement": agreement, "environment": environment()}


def _fixed_runs(sc, plant, d) -> dict:
    """The paper design computing in W-bit integers (workbench.fixed_point) for fixed_s
    seconds of the paper's commands, against the float64 ideal."""
    ts = plant.ts
    n = int(round(sc.fixed_s / ts))
    t = np.arange(n) * ts
    r = wb.simulation.command_signal(wb.PAPER_COMMANDS, t)
    v = np.tile(wb.PAPER_BIAS, (n, 1))
    amp = np.array([c.amplitude for c in wb.PAPER_COMMANDS])
    ideal = rz.simulate_implementation(plant, rz.implement(d, "as-designed", "float64"), r, v,
                                       exact_order=False)
    out = {}
    for form in sc.fixed_forms:
        for w in sc.fixed_words:
            key = f"{form}/fixed{w}"
            try:
                fpc = fx.fixed_point_controller(d, form, w, plant, r, v)
            except wb.WorkbenchError as err:
                out[key] = {"error": str(err)}
                continue
            run = fx.simulate_fixed_point(plant, fpc, r, v)
            dev = run["y_pos"] - ideal["y_pos"]
            out[key] = {
                "radius": rz.loop_radius(plant, fpc.implementation),
                "frac_bits": fpc.frac, "saturations": run["saturations"],
                "max_deviation_m": float(np.abs(dev).max()),
                "rms_deviation_points": (100 * np.sqrt(np.mean(dev ** 2, axis=0)) / amp).tolist(),
                "max_force_deviation_N": float(np.abs(run["u"] - ideal["u"]).max())}
    return out


def _figures(out, sc, s):
    fig, axes = plt.subplots(1, len(s["designs"]), figsize=(4.2 * len(s["designs"]), 3.8),
                             layout="constrained", squeeze=False)
    for ax, row in zip(axes[0], s["designs"].values(), strict=True):
        for form, entry in row["forms"].items():
            if "fixed_radius" not in entry:
                continue
            items = sorted((int(k), v) for k, v in entry["fixed_radius"].items())
            w = np.array([k for k, _ in items])
            rad = np.array([v for _, v in items])
            gap = np.maximum(np.abs(rad - 1), 1e-16)
            (line,) = ax.semilogy(w, gap, "-", lw=1,
                                  label=f"{form} (stable from {entry['smallest_fixed_word']} "
                                        "bits)")
            ax.semilogy(w[rad < 1], gap[rad < 1], "o", ms=3, color=line.get_color())
            ax.semilogy(w[rad >= 1], gap[rad >= 1], "x", ms=5, color=line.get_color())
        ax.set_xlabel("fixed-point word length (bits)")
        ax.set_ylabel("|spectral radius − 1| (o stable, x unstable)")
        ax.set_title(row["label"], fontsize=9)
        ax.legend(fontsize=7)
    save_figure(fig, out / "fig_word_length.png")
    fr = s.get("fixed_runs", {})
    forms = sorted({k.split("/fixed")[0] for k in fr})
    if forms:
        fig, ax = plt.subplots(figsize=(5.5, 3.8), layout="constrained")
        for form in forms:
            pts = sorted((int(k.split("/fixed")[1]), e) for k, e in fr.items()
                         if k.startswith(form + "/") and "error" not in e)
            w = np.array([k for k, _ in pts])
            dev = np.array([max(e["rms_deviation_points"]) for _, e in pts])
            ok = np.array([e["radius"] < 1 and e["saturations"] == 0 for _, e in pts])
            (line,) = ax.semilogy(w, dev, "-", lw=1, label=form)
            ax.semilogy(w[ok], dev[ok], "o", ms=4, color=line.get_color())
            ax.semilogy(w[~ok], dev[~ok], "x", ms=6, color=line.get_color())
        ax.axhline(TRACKING_TOLERANCE_POINTS, color="k", lw=0.8, ls="--")
        ax.set_xlabel("fixed-point word length (bits)")
        ax.set_ylabel("RMS deviation from float64 (points)")
        ax.set_title(f"paper design in integer arithmetic, {sc.fixed_s:g} s", fontsize=9)
        ax.legend(fontsize=7)
        save_figure(fig, out / "fig_fixed_point.png")


TEMPLATE = string.Template("""\
# Implementation: realizations, number formats, generated C

Generated by `studies/implementation.py`; every number is in `summary.json`. Designs on the
model identified from the paper's record (seed $id_seed, order $order), closed around the true
two-mass plant. The controller includes G_bp and takes the raw accelerometer samples. Forms:
as designed; balanced (Gramians: needs a stable, minimal controller); modal (real block
diagonal, SLICOT MB03RD); delta (x ← x + Δ(A_δ x + B_δ y) on the modal basis, Δ = 2⁻¹⁰ s);
delta-compensated (the same, state update summed by Kahan's method); observer and
observer-delta (LQG designs only: the estimator–regulator structure kept, u = K x computed
first and fed back, x ← (𝒜 − L𝒞) x + (ℬ − L𝒟) u + L [ỹ; r], on the basis that balances the
Gramians of the observer itself (G_bp and 𝒜 − L𝒞, driven by [ỹ; r] and u, seen through K;
stable whenever the estimator is), floored at $floor of their mean eigenvalue).
Fixed point: one signed word per coefficient, fraction bits chosen per matrix from its largest
entry, round to nearest, saturate (coefficients only: the arithmetic is not emulated).

## Stability with quantized coefficients

$radius_table

"Margin" is the relative perturbation of every stored coefficient the loop tolerates to first
order (eigenvalue sensitivities), checked by random sign perturbations of that size; "bits" is
−log₂ of it: what a floating-point mantissa needs. Fixed point with one scale per matrix is
coarser: it moves a small entry by up to its whole value, so it needs more bits than the
margin says. "Smallest stable fixed word": every word length from it up to 64 keeps the loop
stable (a very short word can give a stable loop by rounding the controller into another
one, which is not counted).

![word length](fig_word_length.png)

*Distance of the loop's spectral radius from 1 against the fixed-point word length, per form
(dots: stable, crosses: unstable; the delta curves lie on each other).*

## One hour at 1 kHz, paper design

$long_table

Tracking RMS over the last $window s of $hours h of the paper's commands with biases [5, 3],
the controller computing in its own type (numpy operations in that type), the float64
as-designed loop as the ideal.

## Fixed-point arithmetic, paper design

$fixed_table

![fixed point](fig_fixed_point.png)

*RMS deviation of the positions from the float64 ideal (the worse of the two masses, in
percentage points of the command amplitude) against the word length, the controller computing
in W-bit integers (dots: loop stable and no saturation; crosses: not; dashed: the 0.05-point
bound; delta and delta-compensated lie on each other).*

$fixed_s s of the paper's commands with the controller computing in W-bit integers
(`workbench.fixed_point`, numpy int64, exact): states, inputs and outputs scaled by powers of
two from a float64 run (one bit of headroom above their peaks), coefficients rounded per row
(each state's and output's accumulator has its own format; the table above rounds per matrix,
unscaled), products summed exactly and rounded once per state, saturating; the delta-compensated
form carries the bits that rounding drops into the next step (error feedback). The loop radius
is that of the rounded coefficients; deviations are from the float64 ideal.

## Generated C

$c_table

$c_text

## What this shows

$conclusion

## Reproducibility

Identification seed $id_seed. $env
""")


def _report(sc, s) -> str:
    head = ["design", "form", "float64 radius", "float32 radius", "margin (bits)",
            "smallest stable fixed word", "ops / step", "state bytes f64/f32/fx16"]
    rows = []
    for row in s["designs"].values():
        for form, e in row["forms"].items():
            if "error" in e:
                rows.append([row["label"], form, "not available: " + e["error"][:80], "", "",
                             "", "", ""])
                continue
            r64, r32 = e["float64"]["radius"], e["float32"]["radius"]
            m = e["margin"]
            rows.append([row["label"], form, f"{r64:.12f}",
                         f"{r32:.12f}" + ("" if r32 < 1 else " **unstable**"),
                         f"{m['margin']:.3g} ({m['bits']:.1f})"
                         + ("" if m["checked_stable"] else " (check failed)"),
                         str(e["smallest_fixed_word"]) if e["smallest_fixed_word"]
                         else f"> {max(sc.word_lengths)}", str(e["operations_per_step"]),
                         "/".join(str(v) for v in e["state_bytes"].values())])
    lhead = ["form / type", "tracking RMS m1 / m2", "difference (points)",
             "max deviation from ideal (m)", "first / last tenth (m)",
             "force deviation RMS / max (N)"]
    lrows = [[k, " / ".join(f"{100 * x:.4f} %" for x in v["rms_relative"]),
              f"{v['rms_difference_points']:.2e}", f"{v['max_deviation_m']:.3g}",
              f"{v['deviation_first_tenth_m']:.3g} / {v['deviation_last_tenth_m']:.3g}",
              f"{v['force_deviation_rms_N']:.3g} / {v['max_force_deviation_N']:.3g}"]
             for k, v in s["long_runs"].items()]
    chead = ["form / type", "C step (ns, net of an empty loop)", "loop with C vs numpy: max "
             "relative difference of u"]
    crows = []
    for k, tm in s["c_timing"].items():
        ag = s["c_agreement"][k]
        crows.append([k, "no C compiler" if tm is None else f"{tm['net_ns']:.1f}",
                      "no C compiler" if ag is None else
                      f"{ag['max_relative_difference']:.1e} over {ag['steps']} steps"])
    c_text = ("C99 from a template (`workbench.export_c`, `workbench export-c`): static "
              "coefficient arrays as exact hexadecimal literals, static state, no heap, no "
              "libm; the step's operation order is the one of `simulate_implementation`, so "
              "the loop with the compiled step and the numpy loop agree bit for bit (0 above "
              "means identical). Compiled with `cc -O2 -std=c99`; timing from "
              f"{sc.timing_steps} steps against an empty loop in the same run.")
    paper = s["designs"]["paper"]["forms"]
    fail32 = [f for f, e in paper.items() if "float32" in e and e["float32"]["radius"] >= 1]
    ok32 = [f for f, e in paper.items() if "float32" in e and e["float32"]["radius"] < 1]
    words = {f: e.get("smallest_fixed_word") for f, e in paper.items() if "margin" in e}
    best = min((w, f) for f, w in words.items() if w) if any(words.values()) else None
    lr = s["long_runs"]
    parts = [
        "Paper design in float32: unstable in " + (", ".join(
            f"{f} (radius 1 + {paper[f]['float32']['radius'] - 1:.2g})" for f in fail32)
            or "no form") + "; stable in " + (", ".join(ok32) or "no form") + ".",
        "Smallest fixed-point word keeping the paper design's loop stable: " + ", ".join(
            f"{f} {w if w else '> ' + str(max(sc.word_lengths))} bits" for f, w in words.items())
        + (f"; the fewest bits: {best[1]} ({best[0]})." if best else ".")
        + " Stable is not faithful: " + "; ".join(
            f"{f} at {w} bits has loop radius 1 − {1 - paper[f]['fixed_radius'][str(w)]:.3g} "
            f"against 1 − {1 - paper[f]['float64']['radius']:.3g} in float64"
            for f, w in words.items() if w) + " (rounding the slowest poles of the shift and "
        "modal forms moves them away from z = 1: another controller, which this table does not "
        "score).",
        f"One hour in float32 against the float64 ideal (bound: {TRACKING_TOLERANCE_POINTS} "
        "percentage points of tracking RMS): " + "; ".join(
            f"{k.split('/')[0]} {v['rms_difference_points']:.2g} points, force deviation "
            f"{v['force_deviation_rms_N']:.2g} N RMS"
            + (" (within)" if v["rms_difference_points"] <= TRACKING_TOLERANCE_POINTS
               else " (outside)")
            for k, v in lr.items() if k.endswith("/float32")) + ". "
        + _float32_verdict(lr),
        _fixed_verdict(s["fixed_runs"], sc),
    ]
    fhead = ["form / word", "loop radius", "fraction bits per row A / B / C", "saturations",
             "max deviation (m)", "RMS deviation m1 / m2 (points)", "max force deviation (N)"]
    frows = []
    for k, e in s["fixed_runs"].items():
        if "error" in e:
            frows.append([k, "not available: " + e["error"][:80], "", "", "", "", ""])
            continue
        fb = e["frac_bits"]
        frows.append([k, f"{e['radius']:.10f}" + ("" if e["radius"] < 1 else " **unstable**"),
                      " / ".join(f"{min(fb[k])}–{max(fb[k])}" for k in "ABC"),
                      str(e["saturations"]),
                      f"{e['max_deviation_m']:.3g}",
                      " / ".join(f"{x:.3g}" for x in e["rms_deviation_points"]),
                      f"{e['max_force_deviation_N']:.3g}"])
    env = s["environment"]
    return TEMPLATE.substitute(
        fixed_table=markdown_table(fhead, frows), fixed_s=f"{sc.fixed_s:g}",
        id_seed=sc.id_seed, order=sc.order, radius_table=markdown_table(head, rows),
        floor=f"{rz.OBSERVER_GRAMIAN_FLOOR:g}",
        long_table=markdown_table(lhead, lrows), window=f"{sc.steady_window_s:g}",
        hours=f"{sc.long_s / 3600:g}", c_table=markdown_table(chead, crows), c_text=c_text,
        conclusion="\n\n".join(parts),
        env=f"Python {env['python']} ({env['machine']}); "
            + ", ".join(f"{k} {v}" for k, v in env["packages"].items()) + ".")


def _fixed_verdict(fr, sc) -> str:
    good = {}
    for k, e in fr.items():
        form, word = k.split("/fixed")
        if "error" not in e and e["radius"] < 1 and e["saturations"] == 0 and max(
                e["rms_deviation_points"]) <= TRACKING_TOLERANCE_POINTS:
            good.setdefault(form, []).append(int(word))
    tried = ", ".join(str(w) for w in sc.fixed_words)
    if not good:
        return (f"In integer arithmetic ({sc.fixed_s:g} s, words {tried} bits) no form is "
                f"stable, free of saturation and within {TRACKING_TOLERANCE_POINTS} points "
                "of the ideal.")
    return (f"In integer arithmetic ({sc.fixed_s:g} s, words {tried} bits), stable, free of "
            f"saturation and within {TRACKING_TOLERANCE_POINTS} points of the ideal: "
            + "; ".join(f"{f} from {min(w)} bits" for f, w in good.items()) + ".")


def _float32_verdict(lr) -> str:
    ok = [k.split("/")[0] for k, v in lr.items()
          if k.endswith("/float32") and v["rms_difference_points"] <= TRACKING_TOLERANCE_POINTS]
    if not ok:
        return "No form meets the bound in float32."
    return (f"Meeting the bound: {', '.join(ok)}. The collapsed forms (A_c = 𝒜 + ℬK − L(𝒞 + "
            "𝒟K) in any basis) carry the high-gain product ℬK inside entries whose float32 "
            "rounding moves the model's dynamics; the observer structure keeps the model and "
            "the gain apart, and its balanced basis makes the states' sizes match their effect "
            "on u.")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="output folder (default reports/implementation)")
    ap.add_argument("--quick", action="store_true", help="short runs (for the tests)")
    ap.add_argument("--from-summary", action="store_true", help="re-render the report and "
                    "figure from the folder's summary.json")
    args = ap.parse_args(argv)
    sc = Scenario(**QUICK) if args.quick else Scenario()
    out = Path(args.out) if args.out else report_dir(sc.name)
    out.mkdir(parents=True, exist_ok=True)
    if args.from_summary:
        import json

        s = json.loads((out / "summary.json").read_text())
        for row in s["designs"].values():
            for e in row["forms"].values():
                if "fixed_radius" in e:
                    e["smallest_fixed_word"] = _smallest_word(e["fixed_radius"])
        _figures(out, sc, s)
        write_outputs(out, s, _report(sc, s))
        return 0
    t0 = time.perf_counter()
    s = run(sc)
    s["elapsed_s"] = time.perf_counter() - t0
    _figures(out, sc, s)
    write_outputs(out, s, _report(sc, s))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
