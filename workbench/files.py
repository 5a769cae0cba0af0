"""Models and designs on disk: ``.npz`` arrays plus JSON metadata, no pickle, atomic writes.

A file holds plain float64 arrays and one JSON document (``__meta__``) with the kind, the format
version, the settings, provenance (workbench and dependency versions, the git commit of the
source tree when it is a checkout, the seed, the SHA-256 of the configuration) and a SHA-256
content hash over the arrays and the rest of the metadata.  Writes go to a temporary file that
is renamed into place, so an interrupted run leaves the previous file intact.

What reading promises (version 2 of the format):

- the archive is checked against a schema before any data is read: known member names only,
  each member's dtype and shape from its ``.npy`` header, its size bounded, never a pickle;
- the metadata's keys and types are checked, and an unknown format version is refused;
- every array the workbench uses is finite and of consistent shape;
- the content hash detects any edit made without recomputing it;
- a design file is consistent or refused: :func:`load_design` rebuilds the design from the
  stored model, filters and settings and compares every stored matrix with the rebuilt one.

What it does not promise: the files are not signed.  Whoever can write a file can recompute its
hash; what :func:`load_design` returns is still the design rebuilt from the stored model and
settings, never a stored controller taken on trust.

- ``save_model`` / ``load_model``: an identified inertance and, optionally, its compliance.
- ``save_design`` / ``load_design``: a design's inputs (the model it was built on, the filters,
  E_u, ε, variant) and its outputs (controller, K, L, P, Y).
"""

from __future__ import annotations

import hashlib
import io
import json
import subprocess
from pathlib import Path

import control
import numpy as np

from ._npz import Member, read_npz
from .compliance import ComplianceModel
from .errors import FileFormatError, InputError
from .identification import InertanceModel
from .reporting import _atomic_write, environment, to_jsonable
from .standard_problem import VARIANTS

__all__ = ["save_model", "load_model", "save_design", "load_design", "config_hash",
           "content_hash", "provenance", "FORMAT_VERSION"]

#: Version 2 added the content hash and the schema; version 1 files are refused.
FORMAT_VERSION = 2


def config_hash(config) -> str:
    """SHA-256 of a configuration (dict), canonical JSON.

    Parameters
    ----------
    config : dict
        The configuration.

    Returns
    -------
    str
        Hex digest.
    """
    text = json.dumps(to_jsonable(config), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _git_commit() -> str | None:
    root = Path(__file__).resolve().parent.parent
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def provenance(*, seed=None, config=None) -> dict:
    """Versions, git commit, seed and configuration hash for a file or report.

    Parameters
    ----------
    seed : int, optional
        The seed of the run.
    config : dict, optional
        The configuration, hashed.

    Returns
    -------
    dict
    """
    env = environment()
    return {"workbench": env["packages"].get("workbench"), "python": env["python"],
            "packages": env["packages"], "git_commit": _git_commit(), "seed": seed,
            "config_sha256": None if config is None else config_hash(config)}


def content_hash(arrays: dict, meta: dict) -> str:
    """SHA-256 over a file's arrays (name, shape, float64 bytes) and its metadata (canonical
    JSON, without the ``content_sha256`` entry itself).

    Parameters
    ----------
    arrays : dict
        Member name to array.
    meta : dict
        The metadata.

    Returns
    -------
    str
        Hex digest.
    """
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name], dtype="<f8")
        h.update(f"{name}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    body = {k: v for k, v in meta.items() if k != "content_sha256"}
    h.update(json.dumps(to_jsonable(body), sort_keys=True, separators=(",", ":")).encode())
    return h.hexdigest()


def _write_npz(path, arrays: dict, meta: dict) -> Path:
    path = Path(path)
    if path.suffix.lower() != ".npz":
        raise InputError(f"{path}: model and design files end in .npz.")
    arrays = {k: np.ascontiguousarray(v, dtype=float) for k, v in arrays.items()}
    meta = json.loads(json.dumps(to_jsonable(meta), sort_keys=True))
    meta["format_version"] = FORMAT_VERSION
    meta["content_sha256"] = content_hash(arrays, meta)
    buf = io.BytesIO()
    np.savez(buf, __meta__=np.array(json.dumps(meta, sort_keys=True)), **arrays)
    _atomic_write(path, buf.getvalue())
    return path


#: Largest state dimension a model or design file may describe.
MAX_ORDER = 4000

_MATRIX = Member(kinds="f", ndim=(2,))
_VECTOR = Member(kinds="f", ndim=(1,))
_META = Member(kinds="U", ndim=(0,), max_bytes=2**22)

_MODEL_SCHEMA = {"__meta__": _META, "A": _MATRIX, "B": _MATRIX, "C_acc": _MATRIX,
                 "D_acc": _MATRIX, "v": _VECTOR, "x0": _VECTOR,
                 "singular_values": Member("f", (1,), required=False),
                 "fit_percent": Member("f", (1,), required=False),
                 "C_pos": Member("f", (2,), required=False),
                 "K": Member("f", (2,), required=False)}

_SS = {f"{prefix}_{k}": _MATRIX for prefix in ("controller", "G_bp", "W_r", "W_b")
       for k in "ABCD"}
_OPTIONAL_MATRIX = Member("f", (2,), required=False)
# K, L, P, Y: the LQG's gains and Riccati solutions (an LMI design has none).
_DESIGN_SCHEMA = {"__meta__": _META, "A": _MATRIX, "B": _MATRIX, "C_acc": _MATRIX,
                  "D_acc": _MATRIX, "C_pos": _MATRIX, "K": _OPTIONAL_MATRIX,
                  "L": _OPTIONAL_MATRIX, "P": _OPTIONAL_MATRIX, "Y": _OPTIONAL_MATRIX, **_SS}
_LQG_MEMBERS = ("K", "L", "P", "Y")


def _read_npz(path, kind: str, schema: dict):
    from ._outputs import file_kind

    what = f"workbench {kind} file"
    found = file_kind(path) if Path(path).is_file() else None
    if found is not None and found != kind:
        raise FileFormatError(f"{path}: holds a {found}, expected a {kind}"
                              + (" (design takes the model file written by identify)"
                                 if found == "design" else "")
                              + (" (certify and simulate take the design file written by "
                                 "design)" if found == "model" else "") + ".")
    arrays = read_npz(path, schema, what=what)
    try:
        meta = json.loads(str(arrays.pop("__meta__")))
    except (json.JSONDecodeError, RecursionError) as err:
        raise FileFormatError(f"{path}: its metadata (__meta__) is not valid JSON "
                              f"({' '.join(str(err).split())[:100]}).") from None
    if not isinstance(meta, dict):
        raise FileFormatError(f"{path}: its metadata should be a JSON object; got "
                              f"{type(meta).__name__}.")
    if meta.get("kind") != kind:  # file_kind could not tell: the metadata say it
        raise FileFormatError(f"{path}: holds a {meta.get('kind')!r}, expected a {kind!r}.")
    version = meta.get("format_version")
    if version != FORMAT_VERSION:
        raise FileFormatError(f"{path}: format version {version!r}; this workbench reads "
                              f"version {FORMAT_VERSION} only"
                              + (" (version 1 had no content hash: write the file again with "
                                 "this workbench)" if version == 1 else "") + ".")
    stored = meta.get("content_sha256")
    if not isinstance(stored, str) or stored != content_hash(arrays, meta):
        raise FileFormatError(f"{path}: its content hash does not match: the arrays or the "
                              "metadata were changed after the workbench wrote the file.")
    return arrays, meta


def _check(meta: dict, path, spec: dict, where: str = "metadata") -> None:
    """Metadata keys against `spec` (key -> (checker, required)); unknown keys refused."""
    unknown = sorted(set(meta) - set(spec))
    if unknown:
        raise FileFormatError(f"{path}: unknown {where} key(s) {unknown}.")
    for key, (ok, required, expected) in spec.items():
        if key not in meta:
            if required:
                raise FileFormatError(f"{path}: {where} has no {key!r}.")
            continue
        if not ok(meta[key]):
            raise FileFormatError(f"{path}: {where} {key!r} should be {expected}; got "
                                  f"{str(meta[key])[:60]!r}.")


def _is_num(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _positive(x) -> bool:
    return _is_num(x) and np.isfinite(x) and x > 0


def _nonneg(x) -> bool:
    return _is_num(x) and np.isfinite(x) and x >= 0


def _numbers(x) -> bool:
    return _nonneg(x) or (isinstance(x, list) and len(x) > 0 and all(
        _nonneg(v) or (isinstance(v, list) and all(_is_num(w) and np.isfinite(w) for w in v))
        for v in x))


_COMMON = {"kind": (lambda x: isinstance(x, str), True, "a string"),
           "ts": (_positive, True, "a positive number of seconds"),
           "provenance": (lambda x: isinstance(x, dict), True, "a table"),
           "format_version": (lambda x: x == FORMAT_VERSION, True, str(FORMAT_VERSION)),
           "content_sha256": (lambda x: isinstance(x, str), True, "a hex digest"),
           "settings": (lambda x: isinstance(x, dict), True, "a table")}


def _model_dims(arrays, path, names=("A", "B", "C_acc", "D_acc")) -> tuple[int, int, int]:
    A, B, C, D = (arrays[k] for k in names)
    n = A.shape[0]
    if not 1 <= n <= MAX_ORDER or A.shape != (n, n):
        raise FileFormatError(f"{path}: A has shape {A.shape}; expected a square matrix of "
                              f"order 1 to {MAX_ORDER}.")
    m, p = B.shape[1], C.shape[0]
    for name, arr, shape in zip(names[1:], (B, C, D), ((n, m), (p, n), (p, m)), strict=True):
        if arr.shape != shape or 0 in shape:
            raise FileFormatError(f"{path}: {name} has shape {arr.shape}; expected {shape} "
                                  f"(n={n} states, m={m} forces, p={p} accelerometers).")
    return n, m, p


def _finite(arrays, path, names) -> None:
    bad = [k for k in names if k in arrays and not np.all(np.isfinite(arrays[k]))]
    if bad:
        raise FileFormatError(f"{path}: array(s) {bad} contain NaN or Inf.")


def save_model(path, model: InertanceModel, compliance: ComplianceModel | None = None, *,
               seed=None, config=None) -> Path:
    """Write an identified inertance (and its compliance) to `path` (.npz).

    Parameters
    ----------
    path : str or Path
        Destination (``.npz``).
    model : InertanceModel
        The identified inertance.
    compliance : ComplianceModel, optional
        Its compliance.
    seed, config : optional
        Recorded in the provenance.

    Returns
    -------
    Path
        The file written.
    """
    arrays = {"A": model.A, "B": model.B, "C_acc": model.C_acc, "D_acc": model.D_acc,
              "v": model.v, "x0": model.x0, "singular_values": model.singular_values,
              "fit_percent": model.fit_percent}
    prov = provenance(seed=seed, config=config)
    if config is not None:  # what was read and decided: columns, order, checks, warnings
        prov["config"] = to_jsonable(config)
    meta = {"kind": "model", "ts": model.ts,
            "settings": {k: v for k, v in model.settings.items() if k != "slow_model"},
            "provenance": prov}
    if model.K is not None:
        arrays["K"] = model.K
    if compliance is not None:
        arrays["C_pos"] = compliance.C_pos
        meta["compliance"] = {"method": compliance.method, "horizon": compliance.horizon,
                              "fit_residual": compliance.fit_residual}
    return _write_npz(path, arrays, meta)


def load_model(path) -> tuple[InertanceModel, ComplianceModel | None, dict]:
    """Read a model file: ``(inertance, compliance or None, metadata)``.

    Parameters
    ----------
    path : str or Path
        A ``.npz`` written by :func:`save_model`.

    Returns
    -------
    tuple
        ``(inertance, compliance or None, metadata)``.
    """
    arrays, meta = _read_npz(path, "model", _MODEL_SCHEMA)
    _check(meta, path, {**_COMMON, "compliance": (lambda x: isinstance(x, dict), False,
                                                  "a table")})
    n, m, p = _model_dims(arrays, path)
    for name, size in (("v", p), ("x0", n)):
        if arrays[name].shape != (size,):
            raise FileFormatError(f"{path}: {name} has shape {arrays[name].shape}; expected "
                                  f"({size},).")
    _finite(arrays, path, ["A", "B", "C_acc", "D_acc", "v", "x0", "C_pos", "K"])
    if "K" in arrays and arrays["K"].shape != (n, p):
        raise FileFormatError(f"{path}: K has shape {arrays['K'].shape}; expected ({n}, {p}) "
                              f"(states x accelerometers).")
    model = InertanceModel(A=arrays["A"], B=arrays["B"], C_acc=arrays["C_acc"],
                           D_acc=arrays["D_acc"], v=arrays["v"], x0=arrays["x0"],
                           ts=float(meta["ts"]),
                           singular_values=arrays.get("singular_values", np.zeros(0)),
                           settings=meta["settings"],
                           fit_percent=arrays.get("fit_percent", np.zeros(0)),
                           K=arrays.get("K"))
    comp = None
    if "C_pos" in arrays:
        if arrays["C_pos"].shape[1] != n or "compliance" not in meta:
            raise FileFormatError(f"{path}: C_pos has shape {arrays['C_pos'].shape}; expected "
                                  f"(p, {n}) with a 'compliance' metadata table.")
        c = meta["compliance"]
        _check(c, path, {"method": (lambda x: isinstance(x, str), True, "a string"),
                         "horizon": (lambda x: isinstance(x, int) and not isinstance(x, bool)
                                     and x >= 0, True, "an integer >= 0"),
                         "fit_residual": (lambda x: x is None or _is_num(x), True, "a number")},
               "compliance metadata")
        comp = ComplianceModel(A=model.A, B=model.B, C_pos=arrays["C_pos"], ts=model.ts,
                               method=c["method"], horizon=c["horizon"],
                               fit_residual=float("nan") if c["fit_residual"] is None
                               else float(c["fit_residual"]))
    return model, comp, meta


def _ss_arrays(prefix, sys):
    return {f"{prefix}_{k}": np.asarray(getattr(sys, k), dtype=float) for k in "ABCD"}


def _ss_from(arrays, prefix, ts):
    return control.ss(*(arrays[f"{prefix}_{k}"] for k in "ABCD"), ts)


def save_design(path, design, model: InertanceModel, compliance: ComplianceModel, *,
                seed=None, config=None) -> Path:
    """Write a design, with the model it was built on, to `path` (.npz).

    Parameters
    ----------
    path : str or Path
        Destination (``.npz``).
    design : LQGDesign or LMIDesign
        The design.
    model, compliance : InertanceModel, ComplianceModel
        The model it was designed on.
    seed, config : optional
        Recorded in the provenance.

    Returns
    -------
    Path
        The file written.
    """
    from .lmi_synthesis import LMIDesign
    from .synthesis import LQGDesign

    if not isinstance(design, (LQGDesign, LMIDesign)):
        raise InputError(f"save_design stores an LQGDesign or an LMIDesign; got "
                         f"{type(design).__name__} (a RobustDesign of design_multi_model has no "
                         f"file format yet; its controller is design.controller).")
    pr = design.problem
    gains = ({} if isinstance(design, LMIDesign) else
             {"K": design.K, "L": design.L, "P": design.P, "Y": design.Y})
    arrays = {"A": model.A, "B": model.B, "C_acc": model.C_acc, "D_acc": model.D_acc,
              "C_pos": compliance.C_pos, **gains, **_ss_arrays("controller", design.controller),
              **_ss_arrays("G_bp", design.G_bp), **_ss_arrays("W_r", design.W_r),
              **_ss_arrays("W_b", design.W_b)}
    meta = {"kind": "design", "ts": pr.ts, "settings": design.settings,
            "variant": pr.variant, "provenance": provenance(seed=seed, config=config)}
    return _write_npz(path, arrays, meta)


_DESIGN_SETTINGS = {
    "E_u": (_numbers, True, "a number >= 0, a list of them or a finite matrix"),
    "eps": (_nonneg, True, "a number >= 0"),
    "variant": (lambda x: x in VARIANTS, True, f"one of {list(VARIANTS)}"),
    "force_noise": (_nonneg, True, "a number >= 0"),
    "n_c": (lambda x: isinstance(x, int) and not isinstance(x, bool) and x > 0, True,
            "a positive integer"),
    "G_bp_dc_gain": (lambda x: _is_num(x), True, "a number"),
    "compliance_check": (lambda x: x is None or _is_compliance_check(x), False,
                         "null or the compliance check's table (trusted, band, band_error, "
                         "below_band_error, valid_from, horizon, horizon_error, "
                         "dc_acceleration, tol, enforced)"),
}

_LMI_SETTINGS = {
    "method": (lambda x: x == "lmi", True, '"lmi"'),
    "E_u": _DESIGN_SETTINGS["E_u"],
    "eps": (_positive, True, "a number > 0"),
    "variant": _DESIGN_SETTINGS["variant"],
    "force_noise": _DESIGN_SETTINGS["force_noise"],
    "tau_max": (lambda x: x is None or _positive(x), True, "null or a number > 0 (s)"),
    "hinf": (lambda x: x is None or _is_hinf_spec(x), True,
             "null or a table with a bound > 0 and optional lists of output and input labels"),
    "solver": (lambda x: isinstance(x, str), True, "a solver name"),
    "tol": (_positive, True, "a number > 0"),
    "reconstruction_margin": (_nonneg, True, "a number >= 0"),
    "reconstruction": (lambda x: x in ("exact", "observer"), False, '"exact" or "observer"'),
    "n_c": _DESIGN_SETTINGS["n_c"],
    "G_bp_dc_gain": _DESIGN_SETTINGS["G_bp_dc_gain"],
    "h2_bound": (_positive, True, "a number > 0"),
    "compliance_check": _DESIGN_SETTINGS["compliance_check"],
}


def _is_hinf_spec(x) -> bool:
    from .lmi_synthesis import is_hinf_spec

    return is_hinf_spec(x)


_CHECK_KEYS = {"trusted", "band", "band_error", "below_band_error", "valid_from", "horizon",
               "horizon_error", "dc_acceleration", "tol", "enforced"}


def _is_compliance_check(x) -> bool:
    return (isinstance(x, dict) and set(x) == _CHECK_KEYS
            and isinstance(x["trusted"], bool) and isinstance(x["enforced"], bool)
            and isinstance(x["band"], list) and len(x["band"]) == 2
            and all(_is_num(v) for v in x["band"])
            and all(_is_num(x[k]) or x[k] in ("nan", "inf")  # (non-finite as JSON writes it)
                    for k in _CHECK_KEYS - {"trusted", "enforced", "band"})
            and _is_num(x["tol"]) and x["tol"] > 0)


def load_design(path, *, rtol: float = 1e-9, riccati_rtol: float = 1e-7):
    """Read a design file and rebuild the design: ``(design, model, compliance, metadata)``.

    The file is read against its schema (known members only, each member's dtype and shape
    checked before it is read, sizes bounded), its content hash is checked, and the design is
    rebuilt from the stored model, filters and settings.  Every stored matrix the workbench
    uses (the controller's A, B, C, D, the gains K and L, the Riccati solutions P and Y) is
    then compared with the rebuilt one by a NaN-safe relative test; a file that disagrees is
    refused.  The content hash is not a signature: someone who edits a file and recomputes
    the hash can change what the file claims, but not what :func:`load_design` returns, which
    is always the design rebuilt from the stored model and settings.

    Parameters
    ----------
    path : str or Path
        A ``.npz`` written by :func:`save_design`.
    rtol : float, keyword-only
        Accepted relative (Frobenius) difference between a stored and a rebuilt controller
        matrix or gain.
    riccati_rtol : float, keyword-only
        The same for the Riccati solutions P and Y, which an ill-conditioned equation determines
        to fewer digits than the gains.

    Returns
    -------
    tuple
        ``(design, model, compliance, metadata)``.

    Raises
    ------
    FileFormatError
        If the file does not follow the schema, its hash does not match, or a stored matrix
        differs from the rebuilt one.
    """
    from .synthesis import design_lqg

    arrays, meta = _read_npz(path, "design", _DESIGN_SCHEMA)
    _check(meta, path, {**_COMMON, "variant": (lambda x: x in VARIANTS, True,
                                               f"one of {list(VARIANTS)}")})
    lmi = isinstance(meta["settings"], dict) and meta["settings"].get("method") == "lmi"
    _check(meta["settings"], path, _LMI_SETTINGS if lmi else _DESIGN_SETTINGS,
           "design settings")
    present = [k for k in _LQG_MEMBERS if k in arrays]
    if lmi and present:
        raise FileFormatError(f"{path}: an LMI design holds no LQG gains; found {present}.")
    if not lmi and len(present) != len(_LQG_MEMBERS):
        missing = [k for k in _LQG_MEMBERS if k not in arrays]
        raise FileFormatError(f"{path}: an LQG design file needs the members {missing} "
                              "(gains and Riccati solutions); they are missing.")
    if meta["settings"]["variant"] != meta["variant"]:
        raise FileFormatError(f"{path}: the metadata name two variants "
                              f"({meta['variant']!r} and {meta['settings']['variant']!r}).")
    n, _, p = _model_dims(arrays, path)
    if arrays["C_pos"].shape != (p, n):
        raise FileFormatError(f"{path}: C_pos has shape {arrays['C_pos'].shape}; expected "
                              f"({p}, {n}).")
    _finite(arrays, path, sorted(arrays))
    ts = float(meta["ts"])
    model = InertanceModel(A=arrays["A"], B=arrays["B"], C_acc=arrays["C_acc"],
                           D_acc=arrays["D_acc"], v=np.zeros(p), x0=np.zeros(n), ts=ts,
                           singular_values=np.zeros(0))
    comp = ComplianceModel(A=model.A, B=model.B, C_pos=arrays["C_pos"], ts=ts, method="file",
                           horizon=0, fit_residual=float("nan"))
    filters = {}
    for prefix in ("G_bp", "W_r", "W_b"):
        try:
            filters[prefix] = _ss_from(arrays, prefix, ts)
        except (ValueError, TypeError) as err:
            raise FileFormatError(f"{path}: the stored {prefix} is not a state-space system "
                                  f"({' '.join(str(err).split())[:100]}).") from None
    s = meta["settings"]
    if lmi:
        return _load_lmi(path, arrays, meta, model, comp, filters), model, comp, meta
    check = s.get("compliance_check")
    # Rebuilt as it was designed: with the stored tolerance, or without one if it was waived.
    tol = check["tol"] if check is not None and check["enforced"] else None
    if check is None:
        from .compliance_check import DEFAULT_COMPLIANCE_TOL as tol
    design = design_lqg(model, comp, **filters, E_u=s["E_u"], eps=s["eps"],
                        variant=meta["variant"], force_noise=s["force_noise"],
                        compliance_tol=tol)
    rebuilt = {f"controller_{k}": np.asarray(getattr(design.controller, k)) for k in "ABCD"}
    rebuilt.update(K=design.K, L=design.L, P=design.P, Y=design.Y)
    for key, new in rebuilt.items():
        stored = arrays[key]
        tol = riccati_rtol if key in ("P", "Y") else rtol
        scale = max(float(np.linalg.norm(new)), 1e-300)
        same = stored.shape == new.shape and bool(np.linalg.norm(stored - new) <= tol * scale)
        if not same:
            shown = key.replace("controller_", "") + ("_c" if key.startswith("controller")
                                                       else "")
            raise FileFormatError(f"{path}: the stored {shown} does not match the one rebuilt "
                                  "from the stored model and settings; the file is "
                                  "inconsistent.")
    return design, model, comp, meta


def _load_lmi(path, arrays, meta, model, comp, filters):
    """An LMI design: the stored controller, checked again (the SDP is not re-solved)."""
    from .errors import SolverError
    from .lmi_synthesis import verified_design

    try:
        ctrl = _ss_from(arrays, "controller", float(meta["ts"]))
    except (ValueError, TypeError) as err:
        raise FileFormatError(f"{path}: the stored controller is not a state-space system "
                              f"({' '.join(str(err).split())[:100]}).") from None
    if np.abs(np.asarray(ctrl.D)).max(initial=0.0) != 0.0:
        raise FileFormatError(f"{path}: the stored controller has a feedthrough D_c; an LMI "
                              "design's controller is strictly proper.")
    try:
        return verified_design(model, comp, ctrl, **filters, settings=meta["settings"])
    except SolverError as err:
        raise FileFormatError(f"{path}: the stored controller fails the design's own check: "
                              f"{err}") from None
