"""Report writing shared by the studies: deterministic figures, tables, machine-readable summaries.

Figures are written without timestamps or software tags in their metadata, so an unchanged
pipeline regenerates byte-identical PNG files; summaries are JSON with sorted keys.  Files are
written to a temporary name and renamed, so an interrupted run never leaves a half-written file.
"""

from __future__ import annotations

import io
import json
import os
import platform
import stat
import tempfile
from importlib import metadata
from pathlib import Path

import numpy as np

__all__ = ["save_figure", "write_text", "write_csv", "write_json", "markdown_table", "environment",
           "fmt", "to_jsonable", "write_html_report", "html_repr"]

_PACKAGES = ("numpy", "scipy", "control", "slycot", "matplotlib", "casadi", "cvxpy", "clarabel",
             "python-flint")


def _new_file_mode(path: Path) -> int:
    """The mode ``open(path, "w")`` would leave: an existing file's own mode, else 0666 less the
    process umask (``mkstemp`` alone would give 0600)."""
    try:
        st = os.stat(path)
    except OSError:
        st = None
    if st is not None and stat.S_ISREG(st.st_mode):
        return stat.S_IMODE(st.st_mode)
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _atomic_write(path: Path, data: bytes) -> None:
    """Write `data` to a temporary file beside `path` and rename it into place.

    A symbolic link is written through (the file it names is replaced, the link kept); the mode
    is what ``open()`` would give; the temporary file is removed on any exception (the command
    line turns SIGTERM into one)."""
    path = Path(path)
    if path.is_symlink():
        path = Path(os.path.realpath(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    mode = _new_file_mode(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, mode)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def save_figure(fig, path: str | os.PathLike, *, dpi: int = 110) -> Path:
    """Save a matplotlib figure as PNG with no metadata that changes between runs, then close it."""
    import io

    import matplotlib.pyplot as plt

    path = Path(path)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    plt.close(fig)
    _atomic_write(path, buf.getvalue())
    return path


def validation_figure(path, record, val, *, title: str = "", max_outputs: int = 3) -> Path:
    """PNG of a validation: measured, simulated (and one-step predicted) output for up to
    `max_outputs` channels, and the residual autocorrelation with its 99 % band.

    Parameters
    ----------
    path : str or Path
        The PNG to write.
    record : Record
        The held-out record (``y_acc``, ``ts``).
    val : ValidationResult
        :func:`workbench.validate_model`'s result on it.
    title : str
        Figure title.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    y = record.y_acc
    p = min(y.shape[1], max_outputs)
    t = np.arange(y.shape[0]) * record.ts
    fig, axes = plt.subplots(p + 1, 1, figsize=(8, 2.2 * (p + 1)), squeeze=False)
    for j in range(p):
        ax = axes[j, 0]
        ax.plot(t, y[:, j], color="0.3", lw=1.0, label="measured")
        ax.plot(t, val.y_hat[:, j], lw=1.0, label=f"simulated ({val.fit_percent[j]:.1f} %)")
        if val.y_pred is not None:
            ax.plot(t, val.y_pred[:, j], lw=0.8, ls="--",
                    label=f"one-step predicted ({val.prediction_fit_percent[j]:.1f} %)")
        ax.set_ylabel(f"y{j + 1} (m/s²)")
        ax.legend(loc="upper right", fontsize=7)
    axes[p - 1, 0].set_xlabel("t (s)")
    ax = axes[p, 0]
    e = val.residual - val.residual.mean(axis=0)
    lags = np.arange(1, min(50, e.shape[0] // 4))
    for j in range(p):
        r = np.array([e[k:, j] @ e[:-k, j] for k in lags]) / max(float(e[:, j] @ e[:, j]),
                                                                1e-300)
        ax.plot(lags, r, marker=".", lw=0.8, label=f"y{j + 1} (whiteness "
                                                   f"{val.whiteness[j]:.2f})")
    bound = 2.58 / np.sqrt(e.shape[0])
    ax.axhspan(-bound, bound, color="0.85", label="99 % band of white noise")
    ax.set_xlabel("lag (samples)")
    ax.set_ylabel("residual autocorrelation")
    ax.legend(loc="upper right", fontsize=7)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path)


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write UTF-8 text atomically."""
    path = Path(path)
    _atomic_write(path, text.encode("utf-8"))
    return path


def write_csv(path: str | os.PathLike, columns: dict) -> Path:
    """Write named signals as CSV atomically: one header line, 17 significant digits.

    `columns` maps a name to a (N,) or (N, k) array; a (N, k) array becomes the columns
    ``name1 … namek``.  This is the record format the command line reads.
    """
    blocks = [np.asarray(v, dtype=float).reshape(len(v), -1) for v in columns.values()]
    names = [name if b.shape[1] == 1 and np.ndim(v) == 1 else f"{name}{i + 1}"
             for (name, v), b in zip(columns.items(), blocks, strict=True)
             for i in range(b.shape[1])]
    buf = io.StringIO()
    np.savetxt(buf, np.hstack(blocks), delimiter=",", fmt="%.17g", header=",".join(names),
               comments="")
    return write_text(path, buf.getvalue())


def to_jsonable(obj):
    """Convert numpy scalars/arrays, complex numbers and tuples into JSON-ready values."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (complex, np.complexfloating)):
        return {"re": float(obj.real), "im": float(obj.imag)}
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return str(obj)
    return obj


def write_json(path: str | os.PathLike, data) -> Path:
    """Write `data` as indented JSON with sorted keys, atomically."""
    text = json.dumps(to_jsonable(data), indent=2, sort_keys=True) + "\n"
    return write_text(path, text)


_NON_FINITE = {"nan": float("nan"), "inf": float("inf"), "-inf": float("-inf")}


def read_json(path: str | os.PathLike):
    """A summary written by :func:`write_json`, with its non-finite numbers (stored as the
    strings 'nan', 'inf', '-inf') floats again."""
    def back(obj):
        if isinstance(obj, dict):
            return {k: back(v) for k, v in obj.items()}
        if isinstance(obj, list):
            return [back(v) for v in obj]
        return _NON_FINITE.get(obj, obj) if isinstance(obj, str) else obj

    return back(json.loads(Path(path).read_text()))


def fmt(x, digits: int = 3) -> str:
    """A number for a report table: ``1.23e-05``, ``0.0123``, ``12.3``."""
    if isinstance(x, (complex, np.complexfloating)):
        return f"{fmt(x.real, digits)}{'+' if x.imag >= 0 else '-'}{fmt(abs(x.imag), digits)}j"
    x = float(x)
    if x == 0 or not np.isfinite(x):
        return str(x)
    if 1e-3 <= abs(x) < 1e4:
        return f"{x:.{digits}g}"
    return f"{x:.{digits - 1}e}"


def markdown_table(headers, rows) -> str:
    """A GitHub-flavoured markdown table; a ``|`` inside a cell (as in ``|G(1)|``) is escaped."""

    def cell(c) -> str:
        return str(c).replace("|", "\\|")

    lines = ["| " + " | ".join(cell(h) for h in headers) + " |",
             "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def environment() -> dict:
    """Python, platform and dependency versions, for a report's reproducibility section."""
    versions = {}
    for name in _PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    try:
        versions["workbench"] = metadata.version("workbench")
    except metadata.PackageNotFoundError:
        versions["workbench"] = "not installed (source tree)"
    return {"python": platform.python_version(), "machine": platform.machine(),
            "packages": versions, "source": _source_commit()}


def _source_commit() -> str:
    """The git commit of the source tree the workbench runs from (with ``+changes`` when the
    tracked files differ from it), or why it is not known."""
    import subprocess

    root = Path(__file__).resolve().parent.parent
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=10)
        if head.returncode != 0:
            return "not a git checkout"
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                "--untracked-files=no", "--", "workbench", "studies"],
                               capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return "unknown (git not available)"
    return head.stdout.strip() + ("+changes" if dirty.stdout.strip() else "")


_HTML_TEMPLATE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ font-family: sans-serif; max-width: 60rem; margin: 2rem auto; line-height: 1.45;
       color: #222; padding: 0 1rem; }}
table {{ border-collapse: collapse; font-size: 0.85rem; margin: 1rem 0; display: block;
         max-width: 100%; overflow-x: auto; }}
th, td {{ border: 1px solid #ccc; padding: 0.25rem 0.5rem; text-align: left; }}
th {{ background: #f3f3f3; }}
img {{ max-width: 100%; }}
code {{ background: #f6f6f6; padding: 0 0.2rem; }}
</style></head>
<body>
{body}
<script>
window.addEventListener("load", function () {{
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.every(function (i) {{ return i.complete && i.naturalWidth > 0; }});
  document.body.setAttribute("data-images", String(imgs.length));
  document.body.setAttribute("data-images-loaded", String(ok));
}});
</script>
</body></html>
"""


def write_html_report(markdown_path: str | os.PathLike, html_path=None) -> Path:
    """A self-contained ``report.html`` beside a ``report.md``: figures embedded as data URIs.

    Markdown is converted by the ``markdown`` package (tables extension).  A small script sets
    ``data-images-loaded`` on the body once every image has decoded, which the browser test
    checks.  Written atomically.
    """
    import base64
    import html
    import re

    import markdown as md

    markdown_path = Path(markdown_path)
    html_path = markdown_path.with_suffix(".html") if html_path is None else Path(html_path)
    text = markdown_path.read_text(encoding="utf-8")

    def embed(match):
        alt, src = match.group(1), match.group(2)
        img = markdown_path.parent / src
        if src.startswith(("http:", "https:", "data:")) or not img.is_file():
            return match.group(0)
        data = base64.b64encode(img.read_bytes()).decode("ascii")
        return f"![{alt}](data:image/png;base64,{data})"

    text = re.sub(r"!\[([^\]]*)\]\(([^)]+)\)", embed, text)
    body = md.markdown(text, extensions=["tables"])
    title = next((ln[2:].strip() for ln in text.splitlines() if ln.startswith("# ")), "Report")
    page = _HTML_TEMPLATE.format(title=html.escape(title), body=body)
    _atomic_write(html_path, page.encode("utf-8"))
    return html_path


def html_repr(obj) -> str:
    """Notebook view of a result: its ``repr`` and, if it has ``summary()``, a table of its
    scalar entries.  Used by the ``_repr_html_`` of the main result classes.

    Parameters
    ----------
    obj : object
        A workbench result.
    """
    import html

    parts = [f"<pre style='white-space:pre-wrap'>{html.escape(repr(obj))}</pre>"]
    summary = getattr(obj, "summary", None)
    if callable(summary):
        rows = [(k, v) for k, v in summary().items()
                if isinstance(v, (int, float, str, bool, np.floating, np.integer))]
        if rows:
            def text(v):
                return fmt(v) if isinstance(v, (float, np.floating)) else str(v)

            cells = "".join(f"<tr><td>{html.escape(str(k))}</td><td>{html.escape(text(v))}"
                            "</td></tr>" for k, v in rows)
            parts.append(f"<table>{cells}</table>")
    return "".join(parts)
