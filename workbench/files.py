"""Models and designs on disk: ``.npz`` arrays plus JSON metadata, no pickle, atomic writes.

A file holds plain float arrays and one JSON document (``__meta__``) with the kind, the settings
and provenance: workbench and dependency versions, the git commit of the source tree (when it is
a checkout), the seed, and the SHA-256 of the configuration that produced it.  Writes go to a
temporary file that is renamed into place, so an interrupted run leaves the previous file intact.

- ``save_model`` / ``load_model``: an identified inertance and, optionally, its compliance.
- ``save_design`` / ``load_design``: a design's inputs (the model it was built on, the filters,
  E_u, ε, variant) and its outputs (controller, K, L, P, Y).  Loading rebuilds the
  :class:`~workbench.synthesis.LQGDesign` from the inputs and checks that the stored controller
  agrees with the rebuilt one, so a file cannot silently describe another controller.
"""

from __future__ import annotations

import hashlib
import io
import json
import subprocess
from pathlib import Path

import control
import numpy as np

from .compliance import ComplianceModel
from .errors import InputError
from .identification import InertanceModel
from .reporting import _atomic_write, environment, to_jsonable

__all__ = ["save_model", "load_model", "save_design", "load_design", "config_hash",
           "provenance"]

FORMAT_VERSION = 1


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
            "config_sha256": None if config is None else config_hash(config),
            "format_version": FORMAT_VERSION}


def _write_npz(path, arrays: dict, meta: dict) -> Path:
    path = Path(path)
    if path.suffix != ".npz":
        raise InputError(f"{path}: model and design files end in .npz.")
    buf = io.BytesIO()
    np.savez(buf, __meta__=np.array(json.dumps(to_jsonable(meta), sort_keys=True)),
             **{k: np.asarray(v, dtype=float) for k, v in arrays.items()})
    _atomic_write(path, buf.getvalue())
    return path


def _read_npz(path, kind: str):
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file.")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: the file is empty.")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError) as err:
        raise InputError(f"{path}: not a workbench .npz file ({err}).") from err
    if "__meta__" not in arrays:
        raise InputError(f"{path}: no __meta__ entry; not written by the workbench.")
    try:
        meta = json.loads(str(arrays.pop("__meta__")))
    except json.JSONDecodeError as err:
        raise InputError(f"{path}: its metadata is not valid JSON ({err}).") from err
    if meta.get("kind") != kind:
        raise InputError(f"{path}: holds a {meta.get('kind')!r}, expected a {kind!r}.")
    return arrays, meta


def _require(arrays, path, names):
    missing = [n for n in names if n not in arrays]
    if missing:
        raise InputError(f"{path}: missing array(s) {missing}.")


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
    meta = {"kind": "model", "ts": model.ts,
            "settings": {k: v for k, v in model.settings.items() if k != "slow_model"},
            "provenance": provenance(seed=seed, config=config)}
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
    arrays, meta = _read_npz(path, "model")
    _require(arrays, path, ["A", "B", "C_acc", "D_acc", "v", "x0"])
    model = InertanceModel(A=arrays["A"], B=arrays["B"], C_acc=arrays["C_acc"],
                           D_acc=arrays["D_acc"], v=arrays["v"], x0=arrays["x0"],
                           ts=float(meta["ts"]),
                           singular_values=arrays.get("singular_values", np.zeros(0)),
                           settings=meta.get("settings", {}),
                           fit_percent=arrays.get("fit_percent", np.zeros(0)))
    comp = None
    if "C_pos" in arrays:
        c = meta.get("compliance", {})
        comp = ComplianceModel(A=model.A, B=model.B, C_pos=arrays["C_pos"], ts=model.ts,
                               method=c.get("method", "unknown"), horizon=c.get("horizon", 0),
                               fit_residual=c.get("fit_residual", float("nan")))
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
    design : LQGDesign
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
    pr = design.problem
    arrays = {"A": model.A, "B": model.B, "C_acc": model.C_acc, "D_acc": model.D_acc,
              "C_pos": compliance.C_pos, "K": design.K, "L": design.L, "P": design.P,
              "Y": design.Y, **_ss_arrays("controller", design.controller),
              **_ss_arrays("G_bp", design.G_bp), **_ss_arrays("W_r", design.W_r),
              **_ss_arrays("W_b", design.W_b)}
    meta = {"kind": "design", "ts": pr.ts, "settings": design.settings,
            "variant": pr.variant, "provenance": provenance(seed=seed, config=config)}
    return _write_npz(path, arrays, meta)


def load_design(path, *, rtol: float = 1e-9):
    """Read a design file and rebuild the design: ``(design, model, compliance, metadata)``.

    Raises :class:`InputError` when the stored controller differs from the rebuilt one by more
    than `rtol` (relative, Frobenius), i.e. the file is inconsistent.

    Parameters
    ----------
    path : str or Path
        A ``.npz`` written by :func:`save_design`.
    rtol : float, keyword-only
        Accepted relative difference between the stored and rebuilt controller.

    Returns
    -------
    tuple
        ``(design, model, compliance, metadata)``.
    """
    from .synthesis import design_lqg

    arrays, meta = _read_npz(path, "design")
    _require(arrays, path, ["A", "B", "C_acc", "D_acc", "C_pos", "controller_A"])
    ts = float(meta["ts"])
    model = InertanceModel(A=arrays["A"], B=arrays["B"], C_acc=arrays["C_acc"],
                           D_acc=arrays["D_acc"], v=np.zeros(arrays["C_acc"].shape[0]),
                           x0=np.zeros(arrays["A"].shape[0]), ts=ts,
                           singular_values=np.zeros(0))
    comp = ComplianceModel(A=model.A, B=model.B, C_pos=arrays["C_pos"], ts=ts, method="file",
                           horizon=0, fit_residual=float("nan"))
    s = meta["settings"]
    design = design_lqg(model, comp, G_bp=_ss_from(arrays, "G_bp", ts),
                        W_r=_ss_from(arrays, "W_r", ts), W_b=_ss_from(arrays, "W_b", ts),
                        E_u=s["E_u"], eps=s["eps"], variant=meta["variant"],
                        force_noise=s.get("force_noise", 0.0))
    for key, stored in (("A", arrays["controller_A"]), ("B", arrays["controller_B"]),
                        ("C", arrays["controller_C"])):
        new = np.asarray(getattr(design.controller, key))
        scale = max(np.linalg.norm(stored), 1e-300)
        if new.shape != stored.shape or np.linalg.norm(new - stored) > rtol * scale:
            raise InputError(f"{path}: the stored controller ({key}_c) does not match the one "
                             "rebuilt from the stored model and settings; the file is "
                             "inconsistent.")
    return design, model, comp, meta


