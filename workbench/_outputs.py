"""Output paths that never destroy data.

:func:`prepare_output` is called by the command line before any work that ends in a write: it
refuses an output that is one of the inputs (the same file, by inode, whatever its name), a
target that is not a regular file, an existing file of another kind or a write-protected file
(both allowed with ``force``), and a directory that cannot be written.  A symbolic link is
written *through*: the file it points to is replaced (as ``open(path, "w")`` would), the link is
kept.  The write itself (:func:`workbench.reporting._atomic_write`) goes to a temporary file in
the same directory, renamed into place, with the mode an ``open()`` would give (the umask, or
the existing file's mode); the temporary file is removed on any exception, and the command line
turns SIGTERM into one, so an interrupted write leaves the old file and no debris.
"""

from __future__ import annotations

import errno
import json
import os
import re
import stat
import zipfile
from pathlib import Path

from .errors import InputError

__all__ = ["prepare_output", "file_kind"]

_KIND_NAMES = {"model": "a model file", "design": "a design file", "record": "a record",
               "trajectory": "a trajectory"}


def file_kind(path) -> str | None:
    """What an existing file is: ``"model"``, ``"design"``, ``"record"``, ``"trajectory"``, or
    None (something else).  Reads at most the archive's metadata or the first line.

    Parameters
    ----------
    path : Path
        An existing regular file.

    Returns
    -------
    str or None
    """
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(4)
        if head.startswith(b"PK"):
            with zipfile.ZipFile(path) as zf:
                names = set(zf.namelist())
                if "__meta__.npy" not in names:
                    return "record" if {"u.npy", "y_acc.npy"} <= names else (
                        "trajectory" if {"t.npy", "y_pos.npy"} <= names else None)
                info = zf.getinfo("__meta__.npy")
                if info.file_size > 2**22:
                    return None
                from ._npz import Member, _read_member
                meta = json.loads(str(_read_member(zf, info, "__meta__",
                                                   Member("U", (0,), max_bytes=2**22), path)))
            kind = meta.get("kind") if isinstance(meta, dict) else None
            return kind if kind in ("model", "design") else None
        with open(path, encoding="utf-8-sig", errors="strict") as fh:
            first = fh.readline(4096).strip().lower()
    except (OSError, ValueError, zipfile.BadZipFile, UnicodeDecodeError, RecursionError,
            InputError):
        return None
    columns = [n.strip().strip('"') for n in first.split(",")]
    if all(_TRAJECTORY.fullmatch(n) for n in columns) and "y_pos1" in columns:
        return "trajectory"
    from .records import is_record_header

    return "record" if is_record_header(columns) else None


_TRAJECTORY = re.compile(r"t|r\d+|y_pos\d+|y_acc\d+|u\d+")


def prepare_output(path, *, kind: str, suffixes, inputs=(), force: bool = False) -> Path:
    """Check an output path before the work that will write it.

    Parameters
    ----------
    path : str or Path
        The output (``--out``).
    kind : str
        What will be written: ``"model"``, ``"design"``, ``"record"`` or ``"trajectory"``.
    suffixes : sequence of str
        Accepted suffixes (lower case).
    inputs : sequence of paths, optional
        The command's input files; the output may be none of them.
    force : bool
        Replace an existing file of another kind, or a write-protected one.

    Returns
    -------
    Path
        The path to write: `path`, or the file a symbolic link points to.

    Raises
    ------
    InputError
        Naming the path and what is wrong.
    """
    path = Path(path)
    if path.suffix.lower() not in suffixes:
        raise InputError(f"{path}: the output should end in {' or '.join(suffixes)}.")
    target = path
    if path.is_symlink():
        try:
            target = Path(os.path.realpath(path, strict=False))
            os.stat(path)
        except FileNotFoundError:
            pass  # a dangling link: the file it names is created
        except OSError as err:
            if err.errno == errno.ELOOP:
                raise InputError(f"{path}: a loop of symbolic links; choose another output.") \
                    from None
            raise
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    except NotADirectoryError:
        raise InputError(f"{path}: a component of the path is a file, not a directory.") \
            from None
    if st is not None:
        if not stat.S_ISREG(st.st_mode):
            what = "a directory" if stat.S_ISDIR(st.st_mode) else "not a regular file"
            raise InputError(f"{path}: is {what}; the output should be a file path.")
        for source in inputs:
            try:
                same = os.path.samefile(target, source)
            except OSError:
                same = False
            if same:
                raise InputError(f"{path}: is the input {source}; writing it would destroy the "
                                 "input. Choose another output.")
        existing = file_kind(target)
        if existing != kind and not force:
            found = _KIND_NAMES.get(existing or "", "a file the workbench did not write")
            raise InputError(f"{path}: exists and is {found}, not {_KIND_NAMES[kind]}; pass "
                             "--force to replace it, or choose another output.")
        if not (st.st_mode & stat.S_IWUSR) or not os.access(target, os.W_OK):
            if not force:
                raise InputError(f"{path}: is write-protected; pass --force to replace it "
                                 "(its mode is kept), or choose another output.")
    parent = target.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(f"{path}: {parent} is not a directory.")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{path}: the directory {parent} is not writable.")
    return target
