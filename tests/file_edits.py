"""Editing a workbench file as someone who knows the format would: read its arrays and
metadata, change them, write it back with the content hash recomputed (so that only the
reader's content checks can see the change)."""

import json

import numpy as np

from workbench import files


def arrays_meta(path):
    """The arrays and the metadata dict of a workbench ``.npz`` file."""
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays.pop("__meta__")))
    return arrays, meta


def write(path, arrays, meta, *, rehash=True):
    """Write a (possibly edited) workbench file; `rehash` recomputes the content hash."""
    meta = dict(meta)
    if rehash:
        meta["content_sha256"] = files.content_hash(arrays, meta)
    np.savez(path, __meta__=np.array(json.dumps(meta)), **arrays)
    return path


def edit(src, dst, change, *, rehash=True):
    """`src` with ``change(arrays, meta)`` applied, written to `dst`."""
    arrays, meta = arrays_meta(src)
    change(arrays, meta)
    return write(dst, arrays, meta, rehash=rehash)
