"""Reading files the workbench did not necessarily write: input paths and ``.npz`` archives with a
schema, every member's header checked before a byte of its data is read.

:func:`input_file` turns every way a path can fail to be a readable regular file into one
:class:`~workbench.errors.InputError` naming the path (no such file, a directory, a FIFO, a
symbolic-link loop, no permission).  :func:`read_npz` reads an archive against a schema: only
known member names, each member's dtype and shape read from its ``.npy`` header and checked,
its size bounded before it is inflated, and never a pickle.
"""

from __future__ import annotations

import errno
import os
import stat
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.lib.format as npformat

from .errors import FileFormatError, InputError

__all__ = ["Member", "input_file", "read_npz", "sniff"]

ZIP_MAGIC = b"PK\x03\x04"
NPY_MAGIC = b"\x93NUMPY"


@dataclass(frozen=True)
class Member:
    """What one member of an archive may hold.

    ``kinds`` are numpy dtype kinds ("f" float, "i"/"u" integer, "U" text); ``ndim`` the allowed
    numbers of dimensions; ``max_bytes`` the largest data size accepted.
    """

    kinds: str = "f"
    ndim: tuple[int, ...] = (2,)
    required: bool = True
    max_bytes: int = 2**28


def input_file(path, what: str = "file") -> Path:
    """`path` as a readable, non-empty regular file, or an :class:`InputError` saying why not.

    Parameters
    ----------
    path : str or Path
        The path.
    what : str
        What the file should be, for the message ("record", "design file").

    Returns
    -------
    Path
    """
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        if os.path.islink(path):
            raise InputError(f"{path}: a symbolic link to a missing file "
                             f"({os.readlink(path)}).") from None
        raise InputError(f"{path}: no such file.") from None
    except OSError as err:
        if err.errno == errno.ELOOP:
            raise InputError(f"{path}: a loop of symbolic links; expected a {what}.") from None
        raise InputError(f"{path}: cannot be read ({err.strerror}).") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"{path}: is a directory; expected a {what}.")
    if stat.S_ISFIFO(st.st_mode):
        raise InputError(f"{path}: is a FIFO (named pipe); expected a regular {what}.")
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"{path}: is not a regular file (a device or socket); expected a "
                         f"{what}.")
    if not os.access(path, os.R_OK):
        raise InputError(f"{path}: permission denied; the {what} is not readable.")
    if st.st_size == 0:
        raise InputError(f"{path}: the file is empty; expected a {what}.")
    return path


def sniff(path) -> str:
    """What the first bytes say a file is: ``"npz"``, ``"npy"``, ``"utf-16"``, ``"text"`` or
    ``"binary"``.

    Parameters
    ----------
    path : Path
        A readable file.

    Returns
    -------
    str
    """
    with open(path, "rb") as fh:
        head = fh.read(4096)
    if head.startswith(ZIP_MAGIC) or head.startswith(b"PK\x05\x06"):
        return "npz"
    if head.startswith(NPY_MAGIC):
        return "npy"
    if head.startswith((b"\xff\xfe", b"\xfe\xff")):
        return "utf-16"
    if b"\x00" in head:
        return "binary"
    return "text"


def _not_an_archive(path, kind: str) -> FileFormatError:
    found = {"npy": "a single .npy array (np.save), not an .npz archive (np.savez)",
             "utf-16": "UTF-16 text", "text": "text (a CSV?)",
             "binary": "binary data of another kind"}[kind]
    return FileFormatError(f"{path}: not an .npz archive: the file is {found}.")


def read_npz(path, schema: dict[str, Member], *, what: str = "workbench file",
             max_total_bytes: int = 2**30) -> dict[str, np.ndarray]:
    """The members of an ``.npz`` archive, checked against `schema` before they are read.

    Parameters
    ----------
    path : str or Path
        The archive.
    schema : dict
        Member name (without ``.npy``) to :class:`Member`.  A member not in it is refused.
    what : str
        What the file should be, for messages.
    max_total_bytes : int
        Largest sum of the members' data sizes.

    Returns
    -------
    dict
        Name to array (a fresh, writable array for each member).

    Raises
    ------
    InputError
        If the path is not a readable file.
    FileFormatError
        If it is not an archive, or a member is unknown, missing, of the wrong dtype, shape or
        size, or corrupted.
    """
    path = input_file(path, what)
    kind = sniff(path)
    if kind != "npz":
        raise _not_an_archive(path, kind)
    try:
        zf = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, ValueError, EOFError) as err:
        raise FileFormatError(f"{path}: a truncated or corrupted .npz archive ({err}).") from None
    with zf:
        infos = zf.infolist()
        names = [i.filename for i in infos]
        bare = [n[:-4] if n.endswith(".npy") else n for n in names]
        dup = sorted({n for n in bare if bare.count(n) > 1})
        unknown = sorted(n for n in bare if n not in schema)
        missing = sorted(n for n, spec in schema.items() if spec.required and n not in bare)
        if dup or unknown or missing:
            parts = [f"duplicate member(s) {dup}" if dup else "",
                     f"unknown member(s) {unknown[:10]}" if unknown else "",
                     f"missing member(s) {missing}" if missing else ""]
            raise FileFormatError(f"{path}: not a valid {what}: "
                                  + "; ".join(p for p in parts if p)
                                  + f". Expected members {sorted(schema)}.")
        out, total = {}, 0
        for info, name in zip(infos, bare, strict=True):
            if not info.filename.endswith(".npy"):
                raise FileFormatError(f"{path}: member {info.filename!r} is not an .npy array.")
            arr = _read_member(zf, info, name, schema[name], path)
            total += arr.nbytes
            if total > max_total_bytes:
                raise FileFormatError(f"{path}: the members hold more than "
                                      f"{max_total_bytes} bytes; not a {what}.")
            out[name] = arr
    return out


def _read_member(zf, info, name, spec: Member, path) -> np.ndarray:
    where = f"{path}: member {name!r}"
    try:
        with zf.open(info) as fh:
            version = npformat.read_magic(fh)
            if version == (1, 0):
                shape, fortran, dtype = npformat.read_array_header_1_0(fh)
            elif version in ((2, 0), (3, 0)):
                shape, fortran, dtype = npformat.read_array_header_2_0(fh)
            else:
                raise FileFormatError(f"{where}: unknown .npy version {version}.")
            if dtype.hasobject or dtype.kind not in spec.kinds or dtype.fields is not None:
                raise FileFormatError(f"{where} has dtype {dtype}; expected "
                                      + " or ".join(_KIND_NAMES[k] for k in spec.kinds) + ".")
            if len(shape) not in spec.ndim:
                raise FileFormatError(f"{where} has shape {shape}; expected "
                                      f"{' or '.join(str(d) for d in spec.ndim)} dimension(s).")
            nbytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
            if nbytes > spec.max_bytes:
                raise FileFormatError(f"{where} claims shape {shape} ({nbytes} bytes); at most "
                                      f"{spec.max_bytes} bytes are accepted.")
            data = fh.read(nbytes + 1)
    except FileFormatError:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, RuntimeError,
            NotImplementedError) as err:
        raise FileFormatError(f"{where} is corrupted ({' '.join(str(err).split())[:120]})."
                              ) from None
    if len(data) != nbytes:
        raise FileFormatError(f"{where} holds {len(data)} bytes where its header (shape "
                              f"{shape}, {dtype}) announces {nbytes}; truncated or corrupted.")
    arr = np.frombuffer(data, dtype=dtype).reshape(shape, order="F" if fortran else "C")
    return arr.astype(dtype.newbyteorder("=") if dtype.kind in "fiu" else dtype, copy=True)


_KIND_NAMES = {"f": "floating point", "i": "integer", "u": "unsigned integer", "U": "text"}
