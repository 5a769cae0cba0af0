"""The ``workbench`` command line: from a CSV of force and acceleration to a certified design.

::

    workbench identify DATA.csv --order 4 [--ts 0.001] [--hold 100 | --decimate 50] --out model.npz
    workbench design model.npz [--config design.toml] --out design.npz
    workbench certify design.npz [--no-sdp]
    workbench simulate design.npz [--duration 40]
    workbench reproduce

Every command takes ``--json`` for machine-readable output.  Exit codes: 0 success, 2 bad
input (the message says what was wrong), 3 a numerical failure, 4 a design that is not
certified, 1 anything unexpected.  Bad input prints one line, never a traceback.

Data files: a CSV with a header naming the columns (``u1, u2, ...`` for forces, ``y1, y2, ...``
or ``acc1, ...`` for accelerations, optionally ``t`` or ``time`` for the sampling instants), or an
``.npz`` with arrays ``u`` and ``y_acc`` (and ``ts``).  Design configurations are TOML::

    [design]
    E_u = 1e-6
    eps = 1e-3
    variant = "consistent"
    force_noise = 0.0
    compliance = "zoh"       # zoh, printed, continuous, casadi
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

from .errors import InputError, NumericalError, WorkbenchError
from .standard_problem import DEFAULT_E_U, DEFAULT_EPS

__all__ = ["main", "read_data", "read_config"]

EXIT_OK, EXIT_UNEXPECTED, EXIT_INPUT, EXIT_NUMERICAL, EXIT_NOT_CERTIFIED = 0, 1, 2, 3, 4

DESIGN_DEFAULTS = {"E_u": DEFAULT_E_U, "eps": DEFAULT_EPS, "variant": "consistent",
                   "force_noise": 0.0, "compliance": "zoh"}


def read_data(path, ts: float | None = None):
    """``(u, y_acc, ts)`` from a CSV with named columns or an .npz file.

    Parameters
    ----------
    path : str or Path
        CSV with named columns (``t``, ``u1``…, ``y1``…) or ``.npz`` (``u``, ``y_acc``, ``ts``).
    ts : float, optional
        Sampling time (s), when the file has no time column.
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


def read_config(path) -> dict:
    """The [design] table of a TOML file merged over :data:`DESIGN_DEFAULTS`.

    Parameters
    ----------
    path : str or Path, optional
        TOML file with a ``[design]`` table; None gives the defaults.
    """
    if path is None:
        return dict(DESIGN_DEFAULTS)
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file.")
    try:
        cfg = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{path}: malformed TOML ({err}).") from err
    table = cfg.get("design", {})
    unknown = set(table) - set(DESIGN_DEFAULTS)
    if unknown:
        raise InputError(f"{path}: unknown key(s) {sorted(unknown)} in [design]; expected "
                         f"{sorted(DESIGN_DEFAULTS)}.")
    return {**DESIGN_DEFAULTS, **table}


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
        model = wb.identify_multirate(u, y, ts, args.hold, args.order,
                                      block_rows=args.block_rows)
    elif args.decimate > 1:
        model = wb.identify_decimated(u, y, ts, args.decimate, args.order,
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


def _cmd_design(args):
    import workbench as wb
    from workbench import files

    model, comp, _ = files.load_model(args.model)
    cfg = read_config(args.config)
    if comp is None or cfg["compliance"] != comp.method:
        comp = wb.compliance_from_inertance(model, method=cfg["compliance"])
    _progress(args, "solving the control and estimator Riccati equations")
    design = wb.design_lqg(model, comp, E_u=cfg["E_u"], eps=cfg["eps"], variant=cfg["variant"],
                           force_noise=cfg["force_noise"])
    files.save_design(args.out, design, model, comp, config=cfg)
    c, e = design.control_riccati, design.estimator_riccati
    result = {"out": str(args.out), "config": cfg, "K": design.K, "L": design.L,
              "control_residual": c.relative_residual, "estimator_residual": e.relative_residual,
              "control_rho": c.spectral_radius, "estimator_rho": e.spectral_radius}
    _emit(args, result, f"designed: control residual {c.relative_residual:.1e}, estimator "
                        f"residual {e.relative_residual:.1e}; wrote {args.out}")
    return EXIT_OK


def _cmd_certify(args):
    import workbench as wb
    from workbench import files

    design, *_ = files.load_design(args.design)
    _progress(args, "certifying both Riccati equations, stability" + ("" if args.no_sdp else
                                                                      " and H2 (SDPs)"))
    cert = wb.certify_design(design, sdp=not args.no_sdp, h2=not args.no_sdp)
    result = cert.summary()
    _emit(args, result, repr(cert))
    return EXIT_OK if cert.certified else EXIT_NOT_CERTIFIED


def _cmd_simulate(args):
    import workbench as wb
    from workbench import files

    design, *_ = files.load_design(args.design)
    _progress(args, f"simulating {args.duration:g} s")
    plant = wb.two_mass_plant()
    run = wb.simulate_tracking(plant, wb.close_loop(plant, design), duration=args.duration)
    result = {"steady_rms_relative": run.steady_rms_relative, "duration": args.duration}
    _emit(args, result, repr(run) + " (true plant: the paper's two-mass system)")
    return EXIT_OK


def _cmd_reproduce(args):
    try:
        from studies import paper_two_mass
    except ImportError as err:
        raise InputError("reproduce runs studies/paper_two_mass.py: start it from a source "
                         "checkout of the workbench (where `make reproduce` works).") from err
    return paper_two_mass.main([])


def _parser():
    p = argparse.ArgumentParser(prog="workbench", description="From a CSV of force and "
                                "acceleration samples to a certified LQG design.")
    sub = p.add_subparsers(dest="command", required=True)

    def add(name, func, help_):
        sp = sub.add_parser(name, help=help_, description=help_)
        sp.add_argument("--json", action="store_true", help="machine-readable output")
        sp.set_defaults(func=func)
        return sp

    sp = add("identify", _cmd_identify, "identify the inertance and compliance from data")
    sp.add_argument("data", type=Path, help="CSV with named columns, or .npz (u, y_acc, ts)")
    sp.add_argument("--ts", type=float, default=None, help="sampling time (s), if no t column")
    sp.add_argument("--order", type=int, default=4)
    sp.add_argument("--block-rows", type=int, default=20)
    sp.add_argument("--hold", type=int, default=1, help="identify at the hold rate (>1)")
    sp.add_argument("--decimate", type=int, default=1,
                    help="anti-alias filter and identify at DECIMATE x ts (noisy records "
                         "excited at the control rate; try 50 and --block-rows 40)")
    sp.add_argument("--compliance", default="zoh",
                    choices=("zoh", "printed", "continuous", "casadi"))
    sp.add_argument("--out", type=Path, default=Path("model.npz"))
    sp = add("design", _cmd_design, "design the LQG controller on a model file")
    sp.add_argument("model", type=Path)
    sp.add_argument("--config", type=Path, default=None, help="design TOML ([design] table)")
    sp.add_argument("--out", type=Path, default=Path("design.npz"))
    sp = add("certify", _cmd_certify, "certify a design file (both Riccati equations, "
                                      "stability, H2)")
    sp.add_argument("design", type=Path)
    sp.add_argument("--no-sdp", action="store_true",
                    help="closed-form certificates only (without this flag the primal SDPs run "
                         "too; on the paper's estimator equation the SDP does not converge, so "
                         "that certificate reports 'rejected', see reports/dare_vs_sdp)")
    sp = add("simulate", _cmd_simulate, "run the paper's commands on the design")
    sp.add_argument("design", type=Path)
    sp.add_argument("--duration", type=float, default=40.0)
    add("reproduce", _cmd_reproduce, "run the paper study (writes reports/paper_two_mass)")
    return p


def main(argv=None) -> int:
    """Entry point of the ``workbench`` console script; returns the exit code.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``).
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
