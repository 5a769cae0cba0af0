"""The ``workbench`` command line: from a record of force and acceleration to a certified design.

::

    workbench record PLANT.toml --duration 20 --seed 1 --out record.csv
    workbench identify record.csv --order 4 [--ts 0.001] [--hold 100 | --decimate 50]
                       --out model.npz
    workbench design model.npz [--config design.toml] --out design.npz
    workbench certify design.npz [--plant PLANT.toml] [--no-sdp]
    workbench simulate design.npz --plant PLANT.toml [--bias 5,3] [--command 0.5:0.25 ...]
    workbench reproduce

:data:`HELP_EPILOG` (shown by ``workbench --help``) lists the exit codes, the record columns
and the TOML keys; it is the one place they are written.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

from .compliance import COMPLIANCE_METHODS
from .errors import InputError, NumericalError, WorkbenchError
from .standard_problem import DEFAULT_E_U, DEFAULT_EPS, VARIANTS

__all__ = ["main", "read_data", "read_config", "read_plant", "HELP_EPILOG"]

EXIT_OK, EXIT_UNEXPECTED, EXIT_INPUT, EXIT_NUMERICAL, EXIT_NOT_CERTIFIED = 0, 1, 2, 3, 4

#: The [design] keys and their defaults; ``compliance = None`` keeps the model file's own
#: compliance (the method chosen at ``identify``), or ``"zoh"`` if it has none.
DESIGN_DEFAULTS = {"E_u": DEFAULT_E_U, "eps": DEFAULT_EPS, "variant": "consistent",
                   "force_noise": 0.0, "compliance": None}

PLANT_KEYS = ("M", "C", "K", "F", "ts")

HELP_EPILOG = f"""\
exit codes:
  {EXIT_OK}  success (for certify: certified)
  {EXIT_INPUT}  bad input: the message names the file, column or key and what was expected
  {EXIT_NUMERICAL}  a numerical or solver failure
  {EXIT_NOT_CERTIFIED}  certify: the design is not certified (the verdict says which part failed)
  {EXIT_UNEXPECTED}  anything unexpected

records (identify's DATA, record's output):
  CSV with a header line naming the columns: t or time (s, optional with --ts),
  u1, u2, ... (forces, N), y1, y2, ... or acc1, ... (accelerations, m/s^2);
  or .npz with arrays u (N, m), y_acc (N, p) and optionally ts.

design TOML ([design] table, every key optional):
  E_u = {DEFAULT_E_U:g}          control weighting (2.11)
  eps = {DEFAULT_EPS:g}          epsilon of (2.18)
  variant = "{VARIANTS[0]}"  or {", ".join(f'"{v}"' for v in VARIANTS[1:])}
  force_noise = 0.0     force-disturbance intensity of the design model (N)
  compliance = "zoh"    {", ".join(COMPLIANCE_METHODS)} (default: the model file's own)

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


def read_data(path, ts: float | None = None):
    """``(u, y_acc, ts)`` from a CSV with named columns or an .npz file.

    Parameters
    ----------
    path : str or Path
        CSV with named columns (``t``, ``u1``…, ``y1``…) or ``.npz`` (``u``, ``y_acc``, ``ts``).
    ts : float, optional
        Sampling time (s), when the file has no time column.

    Returns
    -------
    tuple
        ``(u, y_acc, ts)``: (N, m) and (N, p) float arrays and the sampling time.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file.")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: the file is empty.")
    if path.suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as z:
                if "u" not in z.files or "y_acc" not in z.files:
                    raise InputError(f"{path}: an .npz data file needs arrays 'u' and 'y_acc'; "
                                     f"found {z.files}.")
                u, y = z["u"], z["y_acc"]
                file_ts = float(z["ts"]) if "ts" in z.files else None
        except (OSError, ValueError) as err:
            raise InputError(f"{path}: cannot read it as .npz ({err}).") from err
    else:
        with open(path, encoding="utf-8") as fh:
            header = [h.strip().lower() for h in fh.readline().strip().split(",")]
        if not header or not any(header):
            raise InputError(f"{path}: the first line should name the columns.")
        try:
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        except ValueError as err:
            raise InputError(f"{path}: malformed CSV ({' '.join(str(err).split())[:120]}).") \
                from err
        if data.shape[1] != len(header):
            raise InputError(f"{path}: the header names {len(header)} columns, the rows have "
                             f"{data.shape[1]}.")
        ucols = [i for i, h in enumerate(header) if h.startswith("u")]
        ycols = [i for i, h in enumerate(header) if h.startswith(("y", "acc"))]
        tcols = [i for i, h in enumerate(header) if h in ("t", "time")]
        if not ucols or not ycols:
            raise InputError(f"{path}: need force columns named u1, u2, ... and acceleration "
                             f"columns named y1, ... or acc1, ...; found {header}.")
        u, y = data[:, ucols], data[:, ycols]
        file_ts = None
        if tcols:
            t = data[:, tcols[0]]
            dt = np.diff(t)
            if dt.size == 0 or np.any(dt <= 0) or np.ptp(dt) > 1e-6 * np.mean(dt):
                raise InputError(f"{path}: the time column should increase in equal steps.")
            file_ts = float(np.mean(dt))
    if ts is None:
        ts = file_ts
    if ts is None:
        raise InputError(f"{path}: no sampling time: add a 't' column or pass --ts.")
    return np.asarray(u, float), np.asarray(y, float), float(ts)


def _read_toml(path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file.")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8-sig"))
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{path}: malformed TOML ({err}).") from err
    except UnicodeDecodeError as err:
        raise InputError(f"{path}: not UTF-8 text ({err.reason} at byte {err.start}).") from err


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
    for key in ("E_u", "eps", "force_noise"):
        if key in table and (isinstance(table[key], bool)
                             or not isinstance(table[key], (int, float))):
            raise InputError(f"{path}: [design] {key} should be a number; got "
                             f"{table[key]!r}.")
    for key, choices in (("variant", VARIANTS), ("compliance", COMPLIANCE_METHODS)):
        if key in table and table[key] not in choices:
            raise InputError(f"{path}: [design] {key} should be one of {list(choices)}; got "
                             f"{table[key]!r}.")
    return {**DESIGN_DEFAULTS, **table}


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
        print(f"workbench {args.command}: {message}…", file=sys.stderr, flush=True)


def _emit(args, result: dict, text: str):
    from .reporting import to_jsonable

    if args.json:
        print(json.dumps(to_jsonable(result), sort_keys=True))
    else:
        print(text)


def _cmd_identify(args):
    import workbench as wb
    from workbench import files

    _progress(args, f"reading {args.data}")
    u, y, ts = read_data(args.data, args.ts)
    _progress(args, f"identifying order {args.order} from {u.shape[0]} samples")
    if args.hold > 1 and args.decimate > 1:
        raise InputError("--hold and --decimate exclude each other: --hold is for records "
                         "whose force was held, --decimate for records excited at the "
                         "control rate.")
    if args.hold > 1:
        model = wb.identify_multirate(u, y, ts, args.order, hold=args.hold,
                                      block_rows=args.block_rows)
    elif args.decimate > 1:
        model = wb.identify_decimated(u, y, ts, args.order, factor=args.decimate,
                                      block_rows=args.block_rows)
    else:
        model = wb.identify_inertance(u, y, ts, args.order, block_rows=args.block_rows)
    _progress(args, f"fitting the compliance ({args.compliance})")
    comp = wb.compliance_from_inertance(model, method=args.compliance)
    config = {"order": args.order, "block_rows": args.block_rows, "hold": args.hold,
              "decimate": args.decimate, "compliance": args.compliance, "data": str(args.data)}
    files.save_model(args.out, model, comp, config=config)
    result = {"out": str(args.out), "order": model.order, "ts": model.ts, "v": model.v,
              "fit_percent": model.fit_percent, "A": model.A, "C_pos": comp.C_pos}
    _emit(args, result, f"identified order {model.order} at ts={model.ts:g} s, bias "
                        f"{np.round(model.v, 6).tolist()}, wrote {args.out}")
    return EXIT_OK


def _cmd_record(args):
    import workbench as wb

    plant = read_plant(args.plant)
    _progress(args, f"simulating a {args.duration:g} s identification record")
    data = wb.simulate_experiment(plant, duration=args.duration, seed=args.seed,
                                  hold=args.hold, bias=args.bias, noise_std=args.noise)
    _check_out(args.out, (".csv",))
    data.to_csv(args.out)
    result = {"out": str(args.out), "n_samples": data.n_samples, "ts": plant.ts,
              "m": plant.n_inputs, "p": plant.n_outputs, "bias": data.settings["bias"],
              "seed": args.seed}
    _emit(args, result, f"recorded {data.n_samples} samples of {plant.n_inputs} force(s) and "
                        f"{plant.n_outputs} acceleration(s) at ts={plant.ts:g} s, bias "
                        f"{data.settings['bias']}, seed {args.seed}; wrote {args.out}")
    return EXIT_OK


def _check_out(path, suffixes):
    if Path(path).suffix.lower() not in suffixes:
        raise InputError(f"{path}: the output should end in {' or '.join(suffixes)}.")


def _cmd_design(args):
    import workbench as wb
    from workbench import files

    model, comp, _ = files.load_model(args.model)
    cfg = read_config(args.config)
    stored = None if comp is None else comp.method
    if cfg["compliance"] is None:
        cfg["compliance"] = stored or "zoh"
    if comp is None or cfg["compliance"] != stored:
        comp = wb.compliance_from_inertance(model, method=cfg["compliance"])
    _progress(args, "solving the control and estimator Riccati equations")
    design = wb.design_lqg(model, comp, E_u=cfg["E_u"], eps=cfg["eps"], variant=cfg["variant"],
                           force_noise=cfg["force_noise"])
    files.save_design(args.out, design, model, comp, config=cfg)
    c, e = design.control_riccati, design.estimator_riccati
    result = {"out": str(args.out), "config": cfg, "K": design.K, "L": design.L,
              "control_residual": c.relative_residual, "estimator_residual": e.relative_residual,
              "control_rho": c.spectral_radius, "estimator_rho": e.spectral_radius}
    _emit(args, result, f"designed on the {cfg['compliance']} compliance: control residual "
                        f"{c.relative_residual:.1e}, estimator residual "
                        f"{e.relative_residual:.1e}; wrote {args.out}")
    return EXIT_OK


def _cmd_certify(args):
    import workbench as wb
    from workbench import files

    design, *_ = files.load_design(args.design)
    plant = None if args.plant is None else read_plant(args.plant)
    _progress(args, "certifying both Riccati equations, stability and H2"
              + ("" if args.no_sdp else " (with SDPs)"))
    cert = wb.certify_design(design, plant, sdp=not args.no_sdp)
    result = cert.summary()
    loop = "the loop with the true plant" if plant is not None else "the design model's loop"
    _emit(args, result, repr(cert) + f"\n(stability certified for {loop})")
    return EXIT_OK if cert.certified else EXIT_NOT_CERTIFIED


def _cmd_simulate(args):
    import workbench as wb
    from workbench import files

    design, *_ = files.load_design(args.design)
    plant = read_plant(args.plant)
    if args.out is not None:
        _check_out(args.out, (".csv", ".npz"))
    commands = None if args.command is None else [wb.Sinusoid(a, f) for a, f in args.command]
    _progress(args, f"simulating {args.duration:g} s")
    run = wb.simulate_tracking(plant, wb.close_loop(plant, design), duration=args.duration,
                               commands=commands, bias=args.bias)
    if args.out is not None:
        _write_trajectory(args.out, run)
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


def _positive(kind):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError as err:
            raise argparse.ArgumentTypeError(f"expected a {kind.__name__}, got {text!r}") \
                from err
        if not value > 0 or (kind is float and not np.isfinite(value)):
            raise argparse.ArgumentTypeError(f"expected a positive {kind.__name__}, got "
                                             f"{text!r}")
        return value
    parse.__name__ = f"positive {kind.__name__}"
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
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def add(name, func, help_):
        sp = sub.add_parser(name, help=help_, description=help_, epilog=HELP_EPILOG,
                            formatter_class=_Formatter)
        sp.add_argument("--json", action="store_true", help="machine-readable output")
        sp.set_defaults(func=func)
        return sp

    plant_help = "the true plant: a TOML file with a [plant] table, or 'paper'"
    sp = add("record", _cmd_record, "simulate an identification record on a plant and write it "
                                    "as CSV (white force, biased accelerometers)")
    sp.add_argument("plant", help=plant_help)
    sp.add_argument("--duration", type=_positive(float), default=20.0, help="seconds")
    sp.add_argument("--seed", type=int, default=1, help="seed of the force and noise")
    sp.add_argument("--bias", type=_float_list, default=None,
                    help="accelerometer biases in m/s^2, comma-separated (default: 5,3 "
                         "repeated over the accelerometers)")
    sp.add_argument("--noise", type=float, default=0.0,
                    help="sensor-noise std relative to each channel's RMS (0.01 is 1 %%)")
    sp.add_argument("--hold", type=_positive(int), default=1,
                    help="hold each force sample for HOLD control samples")
    sp.add_argument("--out", type=Path, default=Path("record.csv"), help="CSV to write")

    sp = add("identify", _cmd_identify, "identify the inertance and compliance from a record")
    sp.add_argument("data", type=Path, help="CSV with named columns, or .npz (u, y_acc, ts)")
    sp.add_argument("--ts", type=_positive(float), default=None,
                    help="sampling time (s), if the record has no time column")
    sp.add_argument("--order", type=_positive(int), default=4, help="model order n")
    sp.add_argument("--block-rows", type=_positive(int), default=20,
                    help="block rows of the Hankel matrices")
    sp.add_argument("--hold", type=_positive(int), default=1,
                    help="identify at the hold rate (records whose force was held)")
    sp.add_argument("--decimate", type=_positive(int), default=1,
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

    sp = add("certify", _cmd_certify, "certify a design file (both Riccati equations, "
                                      "closed-loop stability, H2); exit 4 if not certified")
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
    sp.add_argument("--duration", type=_positive(float), default=40.0, help="seconds")
    sp.add_argument("--bias", type=_float_list, default=None,
                    help="accelerometer biases in m/s^2, comma-separated (default: 5,3 "
                         "repeated over the accelerometers)")
    sp.add_argument("--command", type=_sinusoid, action="append", default=None,
                    metavar="AMP:FREQ",
                    help="a position command (m, Hz), once per position output (default: "
                         "0.5:0.25 and 1:0.125 repeated over the outputs)")
    sp.add_argument("--out", type=Path, default=None,
                    help="write the trajectory (t, r, y_pos, y_acc, u) as .csv or .npz")
    add("reproduce", _cmd_reproduce, "run the paper study (writes reports/paper_two_mass)")
    return p


def main(argv=None) -> int:
    """Entry point of the ``workbench`` console script; returns the exit code.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code.
    """
    args = _parser().parse_args(argv)
    t0 = time.perf_counter()
    try:
        code = args.func(args)
    except InputError as err:
        print(f"workbench {args.command}: error: {err}", file=sys.stderr)
        return EXIT_INPUT
    except (NumericalError, WorkbenchError) as err:
        print(f"workbench {args.command}: numerical failure: {err}", file=sys.stderr)
        return EXIT_NUMERICAL
    except KeyboardInterrupt:  # pragma: no cover
        print(f"workbench {args.command}: interrupted", file=sys.stderr)
        return EXIT_UNEXPECTED
    if not args.json and time.perf_counter() - t0 > 2:
        print(f"({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    return code


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
