"""The ``workbench`` command line: from a record of force and acceleration to a certified design.

::

    workbench record PLANT.toml --duration 20 --seed 1 --out record.csv
    workbench identify record.csv --order 4|auto [--ts 0.001] [--hold 100 | --decimate 50]
                       --out model.npz
    workbench validate model.npz held_out.csv [--figure validation.png]
    workbench design model.npz [--config design.toml] [--allow-untrusted-compliance]
                     --out design.npz
    workbench certify design.npz [--plant PLANT.toml] [--no-sdp]
    workbench simulate design.npz --plant PLANT.toml [--bias 5,3] [--command 0.5:0.25 ...]
    workbench reproduce

:data:`HELP_EPILOG` (shown by ``workbench --help``) lists the exit codes, the record columns
and the TOML keys; it is the one place they are written.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

from ._choices import (
    COMPLIANCE_METHODS,
    DEFAULT_COMPLIANCE_TOL,
    DEFAULT_E_U,
    DEFAULT_EPS,
    DEFAULT_ORDER,
    FORMS,
    VARIANTS,
)
from .errors import InputError, NumericalError, WorkbenchError

__all__ = ["main", "read_config", "read_plant", "HELP_EPILOG"]

EXIT_OK, EXIT_UNEXPECTED, EXIT_INPUT, EXIT_NUMERICAL, EXIT_NOT_CERTIFIED = 0, 1, 2, 3, 4
EXIT_SOLVER, EXIT_INTERRUPTED = 5, 130

#: The [design] keys and their defaults; ``compliance = None`` keeps the model file's own
#: compliance (the method chosen at ``identify``), or ``"zoh"`` if it has none.
DESIGN_DEFAULTS = {"E_u": DEFAULT_E_U, "eps": DEFAULT_EPS, "variant": "consistent",
                   "force_noise": 0.0, "compliance": None, "method": "lqg", "tau_max": None,
                   "reference_cutoff_hz": None, "bias_gain": 0.1, "bias_pole": 0.999,
                   "hinf": None}


#: Synthesis methods of ``workbench design``: Riccati equations or LMIs.
DESIGN_METHODS = ("lqg", "lmi")

PLANT_KEYS = ("M", "C", "K", "F", "ts")

HELP_EPILOG = f"""\
exit codes:
  {EXIT_OK}  success (for certify: certified)
  {EXIT_INPUT}  bad input: the message names the file, column or key and what was expected
  {EXIT_NUMERICAL}  a numerical or solver failure
  {EXIT_NOT_CERTIFIED}  certify: the design is not certified (the verdict says which part failed)
  {EXIT_SOLVER}  an external solver (cvxpy/Clarabel, CasADi) failed
  {EXIT_INTERRUPTED}  interrupted (Ctrl-C, SIGTERM, --time-limit); no output file is half-written
  {EXIT_UNEXPECTED}  an internal error (a bug): the message says where; --debug shows the traceback

records (identify's DATA, record's output):
  UTF-8 CSV (comma, semicolon or tab) with a header line naming the columns: t or time (s) or
  t_ms (ms), optional with --ts; u1, u2, ... (forces, N); y1, y2, ... or acc1, ...
  (accelerations, m/s^2).  Channels are taken by name and number, not by position; any other
  column is refused unless the columns are chosen with --time/--inputs/--outputs.  The time
  column must step evenly (1 % of a step); a --ts that contradicts it is refused.
  Or .npz with arrays u (N, m), y_acc (N, p) and optionally ts.

outputs (--out): never one of the inputs; an existing file of another kind or a
  write-protected one is replaced only with --force (its mode kept); a symbolic link is written
  through; the write is atomic (a temporary file renamed into place).

design TOML ([design] table, every key optional):
  E_u = {DEFAULT_E_U:g}          control weighting (2.11)
  eps = {DEFAULT_EPS:g}          epsilon of (2.18)
  variant = "{VARIANTS[0]}"  or {", ".join(f'"{v}"' for v in VARIANTS[1:])}
  force_noise = 0.0     force-disturbance intensity of the design model (N)
  compliance = "zoh"    {", ".join(COMPLIANCE_METHODS)} (default: the model file's own)
  method = "lqg"        or "lmi" (convex synthesis; needed by tau_max and [design.hinf])
  tau_max = 10.0        slowest closed-loop time constant (s), method = "lmi"
  reference_cutoff_hz, bias_gain = 0.1, bias_pole = 0.999   command and bias models
  [design.hinf]         method = "lmi": bound = ..., outputs = ["z_pos"], inputs = ["w_d"]
                        (labels of the standard problem's z and w; default all)

plant TOML ([plant] table; PLANT may also be the word "paper" for the paper's two-mass system):
  M, C, K = q x q matrices (mass, damping, stiffness), F = q x m force matrix, ts = seconds;
  M q'' + C q' + K q = F u with an accelerometer and a position output on every mass.

certify: certified = both Riccati solutions certified (closed-form dual certificate, plus the
primal SDP unless --no-sdp) AND closed-loop stability certified (Lyapunov equation, plus the
LMI unless --no-sdp; with the true plant under --plant) AND the design loop's H2 norm certified
by two of the workbench's own methods (Lyapunov equation, LMI unless --no-sdp, 40-digit
doubling as arbiter).  python-control's values are printed as a peer comparison and never
change the verdict.  --no-sdp checks less and can only certify less.
"""


#: Largest TOML file read (bytes); a configuration is a few hundred.
MAX_TOML_BYTES = 2**20


def _read_toml(path) -> dict:
    from ._npz import input_file

    path = input_file(path, "TOML file")
    if path.stat().st_size > MAX_TOML_BYTES:
        raise InputError(f"{path}: {path.stat().st_size} bytes; a TOML configuration is at "
                         f"most {MAX_TOML_BYTES}.")
    try:
        return tomllib.loads(path.read_bytes().decode("utf-8-sig"))
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{path}: malformed TOML ({' '.join(str(err).split())}).") from None
    except UnicodeDecodeError as err:
        raise InputError(f"{path}: not UTF-8 text ({err.reason} at byte {err.start}).") \
            from None
    except RecursionError:
        raise InputError(f"{path}: nested too deeply to be a configuration.") from None


def _only_table(cfg: dict, path, table: str) -> dict:
    """The one table of a TOML file; anything else in the file is refused (a typo'd table name
    would otherwise silently give the defaults)."""
    others = sorted(k for k in cfg if k != table)
    if others:
        raise InputError(f"{path}: unknown table(s) or key(s) {others} at the top level; "
                         f"expected only a [{table}] table.")
    if table not in cfg or not isinstance(cfg[table], dict):
        raise InputError(f"{path}: no [{table}] table.")
    return cfg[table]


def read_config(path) -> dict:
    """The [design] table of a TOML file merged over :data:`DESIGN_DEFAULTS`.

    Parameters
    ----------
    path : str or Path, optional
        TOML file with a ``[design]`` table; None gives the defaults.

    Returns
    -------
    dict
        Every key of :data:`DESIGN_DEFAULTS`.

    Raises
    ------
    InputError
        On an unreadable file, another table, an unknown key or a value of the wrong type.
    """
    if path is None:
        return dict(DESIGN_DEFAULTS)
    table = _only_table(_read_toml(path), path, "design")
    unknown = set(table) - set(DESIGN_DEFAULTS)
    if unknown:
        raise InputError(f"{path}: unknown key(s) {sorted(unknown)} in [design]; expected "
                         f"{sorted(DESIGN_DEFAULTS)}.")
    for key, low in (("E_u", "> 0"), ("eps", ">= 0"), ("force_noise", ">= 0")):
        if key not in table:
            continue
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{path}: [design] {key} should be a number; got {value!r}.")
        if not (np.isfinite(value) and (value > 0 if low == "> 0" else value >= 0)):
            raise InputError(f"{path}: [design] {key} should be a finite number {low}; got "
                             f"{value!r}.")
    for key, low in (("tau_max", "> 0"), ("reference_cutoff_hz", "> 0"), ("bias_gain", ">= 0"),
                     ("bias_pole", "in [0, 1)")):
        if key not in table:
            continue
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{path}: [design] {key} should be a number; got {value!r}.")
        ok = {"> 0": value > 0, ">= 0": value >= 0, "in [0, 1)": 0 <= value < 1}[low]
        if not (np.isfinite(value) and ok):
            raise InputError(f"{path}: [design] {key} should be a finite number {low}; got "
                             f"{value!r}.")
    if "hinf" in table:
        table["hinf"] = _hinf_table(table["hinf"], path)
    for key, choices in (("variant", VARIANTS), ("compliance", COMPLIANCE_METHODS),
                         ("method", DESIGN_METHODS)):
        if key in table and table[key] not in choices:
            raise InputError(f"{path}: [design] {key} should be one of {list(choices)}; got "
                             f"{table[key]!r}.")
    return {**DESIGN_DEFAULTS, **table}


def _hinf_table(h, path) -> dict:
    """The [design.hinf] table, checked by :func:`~workbench.lmi_synthesis.check_hinf`."""
    from .lmi_synthesis import check_hinf

    try:
        return check_hinf(h)
    except InputError as err:
        raise InputError(f"{path}: [design.hinf]: {err}") from None


def read_plant(spec):
    """The true plant from a TOML file with a ``[plant]`` table, or ``"paper"``.

    Parameters
    ----------
    spec : str or Path
        ``"paper"`` (the paper's two-mass system, :func:`~workbench.plant.two_mass_plant`) or a
        TOML file whose ``[plant]`` table holds M, C, K (q×q), F (q×m) and ts (s).

    Returns
    -------
    Plant

    Raises
    ------
    InputError
        On a missing file, a missing or unknown key, or malformed matrices.
    AssumptionError
        If the plant is not a stable mechanical system (see
        :func:`~workbench.plant.mechanical_plant`).
    """
    from .plant import mechanical_plant, two_mass_plant

    if str(spec) == "paper":
        return two_mass_plant()
    table = _only_table(_read_toml(spec), spec, "plant")
    missing = [k for k in PLANT_KEYS if k not in table]
    unknown = sorted(set(table) - set(PLANT_KEYS))
    if missing or unknown:
        raise InputError(f"{spec}: the [plant] table needs exactly the keys {list(PLANT_KEYS)}; "
                         f"missing {missing}, unknown {unknown}.")
    if isinstance(table["ts"], bool) or not isinstance(table["ts"], (int, float)):
        raise InputError(f"{spec}: [plant] ts should be a number of seconds; got "
                         f"{table['ts']!r}.")
    try:
        return mechanical_plant(table["M"], table["C"], table["K"], table["F"], table["ts"],
                                parameters={"file": str(spec)})
    except InputError as err:
        raise InputError(f"{spec}: [plant] {err}") from err


def _progress(args, message: str):
    """A progress line on stderr for a person at a terminal (not with --json, not in pipes)."""
    if not args.json and sys.stderr.isatty():
        print(f"workbench {args.subcommand}: {message}…", file=sys.stderr, flush=True)


def _emit(args, result: dict, text: str):
    from .reporting import to_jsonable

    if args.json:
        print(json.dumps(to_jsonable(result), sort_keys=True))
    else:
        print(text)


def _out(args, kind, suffixes, *inputs):
    """The checked output path (see :func:`workbench._outputs.prepare_output`)."""
    from ._outputs import prepare_output

    return prepare_output(args.out, kind=kind, suffixes=suffixes, force=args.force,
                          inputs=[i for i in inputs if i is not None and str(i) != "paper"])


def _order(text: str):
    """``--order``: a positive integer or ``auto``."""
    if text.strip().lower() == "auto":
        return "auto"
    return _number(int)(text)


def _cmd_identify(args):
    from workbench.records import read_record

    out = _out(args, "model", (".npz",), args.data)
    if args.hold > 1 and args.decimate > 1:
        raise InputError("--hold and --decimate exclude each other: --hold is for records "
                         "whose force was held, --decimate for records excited at the "
                         "control rate.")
    _progress(args, f"reading {args.data}")
    rec = read_record(args.data, ts=args.ts, time=args.time, inputs=args.inputs,
                      outputs=args.outputs)
    if not args.json:  # the columns used, before anything slow is imported
        print(f"read {args.data}: {rec.describe()}", flush=True)
    import workbench as wb
    from workbench import files
    from workbench.quality import identification_summary, summary_text

    u, y, ts = rec.u, rec.y_acc, rec.ts
    order_given = args.order is not None
    order = DEFAULT_ORDER if args.order is None else args.order
    if order == "auto":
        sv = wb.hankel_singular_values(u[::args.hold] if args.hold > 1 else u,
                                       y[::args.hold] if args.hold > 1 else y,
                                       block_rows=args.block_rows)
        order = wb.suggest_order(sv, max_order=min(sv.size - 1, 30))
    _progress(args, f"identifying order {order} from {u.shape[0]} samples")
    if args.hold > 1:
        model = wb.identify_multirate(u, y, ts, order, hold=args.hold,
                                      block_rows=args.block_rows)
    elif args.decimate > 1:
        with _warnings_as_notes():
            model = wb.identify_decimated(u, y, ts, order, factor=args.decimate,
                                          block_rows=args.block_rows)
    else:
        model = wb.identify_inertance(u, y, ts, order, block_rows=args.block_rows,
                                      noise_model=True)
    _progress(args, f"fitting the compliance ({args.compliance})")
    comp = wb.compliance_from_inertance(model, method=args.compliance)
    summary = identification_summary(model, comp, u, y, order_given=order_given)
    config = {"order": order, "order_given": order_given, "block_rows": args.block_rows,
              "hold": args.hold, "decimate": args.decimate, "compliance": args.compliance,
              "data": str(args.data), "columns": rec.columns,
              "ignored_columns": rec.ignored, "ts_source": rec.ts_source,
              "compliance_check": summary["compliance"], "warnings": summary["warnings"]}
    files.save_model(out, model, comp, config=config)
    result = {"out": str(args.out), "order": model.order, "ts": model.ts, "v": model.v,
              "fit_percent": model.fit_percent, "A": model.A, "C_pos": comp.C_pos,
              "columns": rec.columns, "ignored_columns": rec.ignored, "ts_source": rec.ts_source,
              "quality": summary}
    _emit(args, result, f"identified order {model.order} at ts={model.ts:g} s, bias "
                        f"{np.round(model.v, 6).tolist()}\n{summary_text(summary)}\n"
                        f"wrote {args.out}")
    return EXIT_OK


@contextlib.contextmanager
def _warnings_as_notes():
    """Silence :class:`WorkbenchWarning` s: the summary prints them as ``warning:`` lines."""
    import warnings

    from .errors import WorkbenchWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", WorkbenchWarning)
        yield


def _cmd_validate(args):
    from workbench.records import read_record

    rec = read_record(args.data, ts=args.ts, time=args.time, inputs=args.inputs,
                      outputs=args.outputs)
    if not args.json:
        print(f"read {args.data}: {rec.describe()}", flush=True)
    import workbench as wb
    from workbench import files

    model, comp, meta = files.load_model(args.model)
    if abs(rec.ts - model.ts) > 1e-9 * model.ts:
        raise InputError(f"{args.data}: sampled at {rec.ts:g} s; the model {args.model} is at "
                         f"{model.ts:g} s (validate on a record at the model's rate).")
    val = wb.validate_model(model, rec.u, rec.y_acc)
    lines = ["simulation fit per output: " + ", ".join(f"{f:.2f} %" for f in val.fit_percent)]
    if val.prediction_fit_percent is not None:
        lines.append("one-step prediction fit per output: "
                     + ", ".join(f"{f:.2f} %" for f in val.prediction_fit_percent))
    else:
        why = (model.settings.get("noise_model") or {}).get(
            "none", "the model file has no noise model")
        lines.append(f"one-step prediction: not available ({why})")
    lines.append("residual whiteness per output: " + ", ".join(f"{w:.2f}" for w in val.whiteness)
                 + " (0.99 expected); input correlation: "
                 + ", ".join(f"{c:.2f}" for c in val.input_correlation))
    check = None
    if comp is not None:
        check = wb.check_compliance(model, comp)
        lines.append(check.describe())
    if args.figure is not None:
        fig_out = _out(argparse.Namespace(out=args.figure, force=args.force), "figure",
                       (".png",), args.model, args.data)
        from workbench.reporting import validation_figure

        validation_figure(fig_out, rec, val, title=f"{args.model} on {args.data}")
        lines.append(f"wrote {args.figure}")
    result = {"fit_percent": val.fit_percent, "prediction_fit_percent":
              val.prediction_fit_percent, "whiteness": val.whiteness,
              "input_correlation": val.input_correlation, "v": val.v,
              "compliance_trusted": None if check is None else check.trusted,
              "columns": rec.columns, "figure": None if args.figure is None
              else str(args.figure)}
    _emit(args, result, "\n".join(lines))
    return EXIT_OK


def _cmd_record(args):
    import workbench as wb

    out = _out(args, "record", (".csv",), args.plant)
    plant = read_plant(args.plant)
    _progress(args, f"simulating a {args.duration:g} s identification record")
    data = wb.simulate_experiment(plant, duration=args.duration, seed=args.seed,
                                  hold=args.hold, bias=args.bias, noise_std=args.noise)
    data.to_csv(out)
    result = {"out": str(args.out), "n_samples": data.n_samples, "ts": plant.ts,
              "m": plant.n_inputs, "p": plant.n_outputs, "bias": data.settings["bias"],
              "seed": args.seed}
    _emit(args, result, f"recorded {data.n_samples} samples of {plant.n_inputs} force(s) and "
                        f"{plant.n_outputs} acceleration(s) at ts={plant.ts:g} s, bias "
                        f"{data.settings['bias']}, seed {args.seed}; wrote {args.out}")
    return EXIT_OK


def _cmd_design(args):
    import workbench as wb
    from workbench import files

    out = _out(args, "design", (".npz",), args.model, args.config)
    model, comp, _ = files.load_model(args.model)
    cfg = read_config(args.config)
    stored = None if comp is None else comp.method
    if cfg["compliance"] is None:
        cfg["compliance"] = stored or "zoh"
    if comp is None or cfg["compliance"] != stored:
        comp = wb.compliance_from_inertance(model, method=cfg["compliance"])
    tol = None if args.allow_untrusted_compliance else args.compliance_tol
    p, ts = model.C_acc.shape[0], model.ts
    filters = dict(W_b=wb.default_bias_filter(p, ts, gain=cfg["bias_gain"],
                                              pole=cfg["bias_pole"]))
    if cfg["reference_cutoff_hz"] is not None:
        filters["W_r"] = wb.smoothed_reference_filter(p, ts, cutoff_hz=cfg["reference_cutoff_hz"])
    if cfg["method"] == "lmi":
        _progress(args, "solving the LMIs (H2" + ("" if cfg["tau_max"] is None else
                                                 f", poles within tau_max = {cfg['tau_max']:g} s")
                  + ("" if cfg["hinf"] is None else f", H∞ < {cfg['hinf']['bound']:g}") + ")")
        lmi = wb.design_lmi(model, comp, E_u=cfg["E_u"], eps=cfg["eps"], variant=cfg["variant"],
                            force_noise=cfg["force_noise"], tau_max=cfg["tau_max"],
                            hinf=cfg["hinf"], compliance_tol=tol, **filters)
        files.save_design(out, lmi, model, comp, config=cfg)
        # without a bound, the force → position norm, to choose one from (if there is a force)
        force = None
        if cfg["hinf"] is None and cfg["force_noise"] > 0:
            force = lmi.channel_hinf(outputs=["z_pos"], inputs=["w_d"])
        result = {"out": str(args.out), "config": cfg, "h2": lmi.h2, "h2_bound": lmi.h2_bound,
                  "spectral_radius": lmi.spectral_radius, "region_radius": lmi.region_radius,
                  "hinf": lmi.hinf, "hinf_bound": lmi.hinf_bound, "hinf_w_d_to_z_pos": force,
                  "status": lmi.status, "solve_s": lmi.solve_s}
        if lmi.settings.get("compliance_check") is not None:
            result["compliance_check"] = lmi.settings["compliance_check"]
        _emit(args, result, f"LMI design: H2 {lmi.h2:.6g} (bound {lmi.h2_bound:.6g}), "
                            f"design-loop spectral radius {lmi.spectral_radius:.9f}"
                            + ("" if lmi.region_radius is None else
                               f" (region {lmi.region_radius:.9f})")
                            + ("" if lmi.hinf_bound is None else
                               f", H∞ {lmi.hinf:.6g} (bound {lmi.hinf_bound:.6g})")
                            + ("" if force is None else
                               f", H∞ of w_d → z_pos {force:.6g} (no bound asked)")
                            + f", solver {lmi.status!r} in {lmi.solve_s:.1f} s; wrote {args.out}")
        return EXIT_OK
    if cfg["tau_max"] is not None:
        raise InputError(f"{args.config}: [design] tau_max needs method = \"lmi\" (the LQG has "
                         "no pole region).")
    if cfg["hinf"] is not None:
        raise InputError(f"{args.config}: [design.hinf] needs method = \"lmi\" (the LQG has "
                         "no H∞ constraint).")
    _progress(args, "solving the control and estimator Riccati equations")
    design = wb.design_lqg(model, comp, E_u=cfg["E_u"], eps=cfg["eps"], variant=cfg["variant"],
                           force_noise=cfg["force_noise"], compliance_tol=tol, **filters)
    check = design.settings.get("compliance_check")
    files.save_design(out, design, model, comp, config=cfg)
    c, e = design.control_riccati, design.estimator_riccati
    result = {"out": str(args.out), "config": cfg, "K": design.K, "L": design.L,
              "control_residual": c.relative_residual, "estimator_residual": e.relative_residual,
              "control_rho": c.spectral_radius, "estimator_rho": e.spectral_radius}
    note = ""
    if check is not None:
        result["compliance_check"] = check
        note = (f"; compliance error {100 * check['band_error']:.3g} % in the command band"
                + ("" if check["trusted"] else " (NOT trusted; designed on it because of "
                   "--allow-untrusted-compliance)"))
    _emit(args, result, f"designed on the {cfg['compliance']} compliance: control residual "
                        f"{c.relative_residual:.1e}, estimator residual "
                        f"{e.relative_residual:.1e}{note}; wrote {args.out}")
    return EXIT_OK


def _cmd_certify(args):
    import workbench as wb
    from workbench import files

    design, *_ = files.load_design(args.design)
    plant = None if args.plant is None else read_plant(args.plant)
    cert = wb.certify_design(design, plant, sdp=not args.no_sdp, time_limit=args.time_limit,
                             progress=lambda stage: _progress(args, stage))
    result = cert.summary()
    loop = "the loop with the true plant" if plant is not None else "the design model's loop"
    _emit(args, result, repr(cert) + f"\n(stability certified for {loop})")
    return EXIT_OK if cert.certified else EXIT_NOT_CERTIFIED


def _cmd_simulate(args):
    import workbench as wb
    from workbench import files

    if args.out is not None:
        out = _out(args, "trajectory", (".csv", ".npz"), args.design, args.plant)
    design, *_ = files.load_design(args.design)
    plant = read_plant(args.plant)
    commands = None if args.command is None else [wb.Sinusoid(a, f) for a, f in args.command]
    _progress(args, f"simulating {args.duration:g} s")
    run = wb.simulate_tracking(plant, wb.close_loop(plant, design), duration=args.duration,
                               commands=commands, bias=args.bias,
                               steady_window_s=min(10.0, args.duration / 2))
    if args.out is not None:
        _write_trajectory(out, run)
    result = {"steady_rms_relative": run.steady_rms_relative, "steady_rms": run.steady_rms,
              "duration": args.duration, "bias": run.settings["bias"],
              "commands": run.settings["commands"], "plant": str(args.plant),
              "out": None if args.out is None else str(args.out)}
    _emit(args, result, repr(run) + f" (true plant: {args.plant})"
          + ("" if args.out is None else f"; wrote {args.out}"))
    return EXIT_OK


def _write_trajectory(path, run):
    """The run's signals: CSV ``t, r1…, y_pos1…, y_acc1…, u1…`` or .npz with those arrays."""
    import io

    from .reporting import _atomic_write, write_csv

    cols = {"t": run.t, "r": run.r, "y_pos": run.y_pos, "y_acc": run.y_acc, "u": run.u}
    if Path(path).suffix.lower() != ".npz":
        write_csv(path, cols)
        return
    buf = io.BytesIO()
    np.savez(buf, **cols)
    _atomic_write(Path(path), buf.getvalue())


def _cmd_export_c(args):
    from workbench import files
    from workbench.codegen import export_c
    from workbench.realization import loop_radius

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a directory; export-c writes a header and "
                         "a source into a directory.")
    design, _, _, meta = files.load_design(args.design)
    prov = json.dumps({"design_file": str(args.design),
                       "content_sha256": meta.get("content_sha256"),
                       "settings": meta.get("settings"), "provenance": meta.get("provenance")},
                      sort_keys=True, default=str, indent=1)
    res = export_c(design, out, form=args.form, dtype=args.dtype, name=args.name,
                   provenance="design: " + prov)
    impl = res["implementation"]
    result = {"header": str(res["header"]), "source": str(res["source"]), "form": args.form,
              "dtype": args.dtype, "states": impl.n_states,
              "operations_per_step": impl.operations_per_step}
    note = ""
    if args.plant is not None:
        plant = read_plant(args.plant)
        result["loop_spectral_radius"] = loop_radius(plant, impl)
        note = (f"; loop with {args.plant} and these {args.dtype} coefficients: spectral radius "
                f"{result['loop_spectral_radius']:.12f}"
                + ("" if result["loop_spectral_radius"] < 1 else " (UNSTABLE)"))
    _emit(args, result, f"wrote {res['header']} and {res['source']} ({args.form} form, "
                        f"{args.dtype}, {impl.n_states} states){note}")
    return EXIT_OK


def _cmd_reproduce(args):
    try:
        from studies import paper_two_mass
    except ImportError as err:
        raise InputError("reproduce runs studies/paper_two_mass.py: start it from a source "
                         "checkout of the workbench (where `make reproduce` works).") from err
    return paper_two_mass.main([])


def _float_list(text: str):
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") \
            from err
    if not all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
    return values


def _sinusoid(text: str):
    try:
        amp, freq = (float(x) for x in text.split(":"))
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected AMPLITUDE:FREQUENCY_HZ such as 0.5:0.25, "
                                         f"got {text!r}") from err
    if not (np.isfinite(amp) and np.isfinite(freq) and freq >= 0):
        raise argparse.ArgumentTypeError(f"expected a finite amplitude and a frequency >= 0, "
                                         f"got {text!r}")
    return amp, freq


def _column_list(text: str) -> list[str]:
    names = [n.strip() for n in text.split(",")]
    if not all(names):
        raise argparse.ArgumentTypeError(f"expected comma-separated column names, got {text!r}")
    return names


def _number(kind, *, allow_zero: bool = False):
    """An argparse type: a finite `kind` (int or float) that is > 0, or >= 0 with
    `allow_zero`."""
    if allow_zero:
        expected = "an integer >= 0" if kind is int else "a finite number >= 0"
        not_a_number = expected
    else:
        expected, not_a_number = f"a positive {kind.__name__}", f"a {kind.__name__}"

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {not_a_number}, got {text!r}") from None
        if not (np.isfinite(value) and (value >= 0 if allow_zero else value > 0)):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return value
    parse.__name__ = expected.removeprefix("a ").removeprefix("an ")
    return parse


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Defaults in every option's help (those that are not None or False, which the help
    text describes in words), and the epilog's layout kept."""

    def _get_help_string(self, action):
        if action.default is None or action.default is False:
            return action.help
        return super()._get_help_string(action)


def _parser():
    from . import __version__

    p = argparse.ArgumentParser(prog="workbench", formatter_class=_Formatter,
                                description="From a record of force and acceleration samples "
                                "to a certified LQG position controller (Chandrasekar & "
                                "Bernstein 2008).", epilog=HELP_EPILOG)
    p.add_argument("--version", action="version", version=f"workbench {__version__}")
    sub = p.add_subparsers(dest="subcommand", required=True, metavar="COMMAND")

    def add(name, func, help_, writes=True):
        sp = sub.add_parser(name, help=help_, description=help_, epilog=HELP_EPILOG,
                            formatter_class=_Formatter)
        sp.add_argument("--json", action="store_true", help="machine-readable output")
        sp.add_argument("--debug", action="store_true",
                        help="show the Python traceback of an error")
        if writes:
            sp.add_argument("--force", action="store_true",
                            help="replace an existing --out file of another kind or a "
                                 "write-protected one (never an input)")
        sp.set_defaults(func=func)
        return sp

    plant_help = "the true plant: a TOML file with a [plant] table, or 'paper'"
    sp = add("record", _cmd_record, "simulate an identification record on a plant and write it "
                                    "as CSV (white force, biased accelerometers)")
    sp.add_argument("plant", help=plant_help)
    sp.add_argument("--duration", type=_number(float), default=20.0, help="seconds")
    sp.add_argument("--seed", type=_number(int, allow_zero=True), default=1,
                    help="seed of the force and noise (an integer >= 0)")
    sp.add_argument("--bias", type=_float_list, default=None,
                    help="accelerometer biases in m/s^2, comma-separated (default: 5,3 "
                         "repeated over the accelerometers)")
    sp.add_argument("--noise", type=_number(float, allow_zero=True), default=0.0,
                    help="sensor-noise std relative to each channel's RMS (0.01 is 1 %%)")
    sp.add_argument("--hold", type=_number(int), default=1,
                    help="hold each force sample for HOLD control samples")
    sp.add_argument("--out", type=Path, default=Path("record.csv"), help="CSV to write")

    sp = add("identify", _cmd_identify, "identify the inertance and compliance from a record")
    sp.add_argument("data", type=Path, help="CSV with named columns, or .npz (u, y_acc, ts)")
    sp.add_argument("--ts", type=_number(float), default=None,
                    help="sampling time (s): needed if the record has no time column, checked "
                         "against it if it has one")
    sp.add_argument("--time", default=None, metavar="COLUMN",
                    help="the time column (s), choosing the columns explicitly (other "
                         "columns are then ignored and listed)")
    sp.add_argument("--inputs", type=_column_list, default=None, metavar="COL,COL",
                    help="the force columns in channel order, e.g. F_left,F_right")
    sp.add_argument("--outputs", type=_column_list, default=None, metavar="COL,COL",
                    help="the acceleration columns in channel order")
    sp.add_argument("--order", type=_order, default=None,
                    help=f"model order n, or 'auto' for suggest_order's choice from the Hankel "
                         f"singular values; a warning says when they suggest another order "
                         f"(default: {DEFAULT_ORDER})")
    sp.add_argument("--block-rows", type=_number(int), default=20,
                    help="block rows of the Hankel matrices")
    sp.add_argument("--hold", type=_number(int), default=1,
                    help="identify at the hold rate (records whose force was held)")
    sp.add_argument("--decimate", type=_number(int), default=1,
                    help="anti-alias filter and identify at DECIMATE x ts (noisy records "
                         "excited at the control rate; try 50 and --block-rows 40)")
    sp.add_argument("--compliance", default="zoh",
                    choices=COMPLIANCE_METHODS,
                    help="compliance method, stored in the model file and used by design")
    sp.add_argument("--out", type=Path, default=Path("model.npz"), help="model file to write")

    sp = add("design", _cmd_design, "design the LQG controller on a model file")
    sp.add_argument("model", type=Path, help="model file written by identify")
    sp.add_argument("--config", type=Path, default=None,
                    help="design TOML with a [design] table (keys below)")
    sp.add_argument("--out", type=Path, default=Path("design.npz"), help="design file to write")
    sp.add_argument("--compliance-tol", type=_number(float), default=DEFAULT_COMPLIANCE_TOL,
                    help="largest relative compliance error in the command band the design "
                         "accepts (against the double integral of the inertance)")
    sp.add_argument("--allow-untrusted-compliance", action="store_true",
                    help="design even on a compliance that fails that check (the design file "
                         "records it)")

    sp = add("validate", _cmd_validate, "score a model file on a held-out record: simulation "
                                        "and one-step prediction fit, residual whiteness, "
                                        "input correlation, compliance check", writes=True)
    sp.add_argument("model", type=Path, help="model file written by identify")
    sp.add_argument("data", type=Path, help="held-out record (CSV or .npz, as for identify)")
    sp.add_argument("--ts", type=_number(float), default=None, help="as for identify")
    sp.add_argument("--time", default=None, metavar="COLUMN", help="as for identify")
    sp.add_argument("--inputs", type=_column_list, default=None, metavar="COL,COL",
                    help="as for identify")
    sp.add_argument("--outputs", type=_column_list, default=None, metavar="COL,COL",
                    help="as for identify")
    sp.add_argument("--figure", type=Path, default=None,
                    help="write a PNG figure: measured, simulated and predicted output, "
                         "residual autocorrelation")

    sp = add("certify", _cmd_certify, "certify a design file (both Riccati equations, "
                                      "closed-loop stability, H2); exit 4 if not certified",
             writes=False)
    sp.add_argument("--time-limit", type=_number(float), default=None, metavar="SECONDS",
                    help="stop (exit 130) if certifying takes longer")
    sp.add_argument("design", type=Path, help="design file written by design")
    sp.add_argument("--plant", default=None,
                    help=plant_help + "; certifies stability of the loop with it (default: "
                                      "the design model's own loop)")
    sp.add_argument("--no-sdp", action="store_true",
                    help="closed-form certificates and equations only, no SDP or LMI: faster, "
                         "checks less, can only certify less")

    sp = add("simulate", _cmd_simulate, "track sinusoidal commands with biased accelerometers, "
                                        "the design closed around the true plant")
    sp.add_argument("design", type=Path, help="design file written by design")
    sp.add_argument("--plant", required=True, help=plant_help)
    sp.add_argument("--duration", type=_number(float), default=40.0, help="seconds")
    sp.add_argument("--bias", type=_float_list, default=None,
                    help="accelerometer biases in m/s^2, comma-separated (default: 5,3 "
                         "repeated over the accelerometers)")
    sp.add_argument("--command", type=_sinusoid, action="append", default=None,
                    metavar="AMP:FREQ",
                    help="a position command (m, Hz), once per position output (default: "
                         "0.5:0.25 and 1:0.125 repeated over the outputs)")
    sp.add_argument("--out", type=Path, default=None,
                    help="write the trajectory (t, r, y_pos, y_acc, u) as .csv or .npz")
    sp = add("export-c", _cmd_export_c, "write the controller (with G_bp) as C99 code: a header "
                                        "and a source, static state, no heap", writes=False)
    sp.add_argument("design", type=Path, help="design file written by design")
    sp.add_argument("--form", default="delta", choices=FORMS,
                    help="realization (delta: x += Δ(A_δ x + B_δ y), on the modal basis)")
    sp.add_argument("--dtype", default="float32", choices=("float32", "float64"),
                    help="number format of the coefficients, state and arithmetic")
    sp.add_argument("--name", default="wb_controller", help="prefix of files and functions")
    sp.add_argument("--plant", default=None,
                    help=plant_help + "; reports the loop's spectral radius with the exported "
                                      "coefficients")
    sp.add_argument("--out", type=Path, default=Path("controller"), help="directory to write")
    add("reproduce", _cmd_reproduce, "run the paper study (writes reports/paper_two_mass)",
        writes=False)
    return p


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised as an exception so that every ``finally`` (the atomic write's clean-up of
    its temporary file among them) runs."""


def _on_sigterm(signum, frame):
    raise _Terminated()


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split()) or type(err).__name__


def _internal_where(err: BaseException) -> str:
    import traceback

    frames = traceback.extract_tb(err.__traceback__)
    ours = [f for f in frames if "workbench" in f.filename] or frames
    if not ours:
        return "unknown place"
    f = ours[-1]
    return f"{Path(f.filename).name}:{f.lineno} ({f.name})"


def main(argv=None) -> int:
    """Entry point of the ``workbench`` console script; returns the exit code.

    Every exception ends here as one line on stderr and an exit code by class (see
    :data:`HELP_EPILOG`); ``--debug`` adds the traceback.  SIGTERM is handled like Ctrl-C, so
    that a write in progress removes its temporary file.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code.
    """
    import signal
    import threading
    import traceback

    args = _parser().parse_args(argv)
    t0 = time.perf_counter()
    name = f"workbench {args.subcommand}"
    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if in_main else None
    try:
        code = args.func(args)
    except BaseException as err:  # noqa: BLE001 - this is the boundary
        if isinstance(err, SystemExit):
            raise
        if args.debug:
            traceback.print_exc()
        return _report(name, err)
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, previous)
    if not args.json and time.perf_counter() - t0 > 2:
        print(f"({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    return code


def _report(name: str, err: BaseException) -> int:
    """Print `err` as one line; return its exit code."""
    from .errors import ResourceError, SolverError, TimeLimitError

    def say(kind, text):
        print(f"{name}: {kind}: {text}", file=sys.stderr)

    if isinstance(err, KeyboardInterrupt):
        how = "SIGTERM" if isinstance(err, _Terminated) else "Ctrl-C"
        say("interrupted", f"{how}; no output file was half-written.")
        return EXIT_INTERRUPTED
    if isinstance(err, TimeLimitError):
        say("interrupted", _one_line(err))
        return EXIT_INTERRUPTED
    if isinstance(err, ResourceError):
        say("too large", _one_line(err))
        return EXIT_INPUT
    if isinstance(err, InputError):
        say("error", _one_line(err))
        return EXIT_INPUT
    if isinstance(err, SolverError):
        say(f"solver failure ({err.solver}: {err.status})", _one_line(err))
        return EXIT_SOLVER
    if isinstance(err, (NumericalError, WorkbenchError)):
        say("numerical failure", _one_line(err))
        return EXIT_NUMERICAL
    if isinstance(err, OSError):
        target = f"{err.filename}: " if err.filename else ""
        say("error", f"{target}{err.strerror or _one_line(err)} (operating system error "
                     f"{err.errno}); nothing was written.")
        return EXIT_INPUT
    if isinstance(err, MemoryError):
        say("out of memory", "the computation needed more memory than the machine could give; "
                             "use a shorter record or a smaller order, or set "
                             "WORKBENCH_MEMORY_LIMIT lower so that it is refused before it "
                             "starts.")
        return EXIT_NUMERICAL
    if isinstance(err, RecursionError):
        say("error", "an input is nested too deeply to be read.")
        return EXIT_INPUT
    say("internal error", f"{type(err).__name__}: {_one_line(err)} at {_internal_where(err)}. "
                          "This is a bug in the workbench: please report it with the command "
                          "line and the output of --debug.")
    return EXIT_UNEXPECTED


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
