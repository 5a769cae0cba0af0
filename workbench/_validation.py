"""Argument checks shared by the pipeline stages.

Each helper either returns a clean float array or raises :class:`~workbench.errors.InputError`
with a message naming the argument, what was found and what was expected.
"""

from __future__ import annotations

import numbers
from typing import TYPE_CHECKING

import numpy as np

from .errors import InputError

if TYPE_CHECKING:
    import control

__all__ = ["as_vector", "as_matrix", "as_signal", "as_positive_scalar", "as_int",
           "as_discrete_system", "as_real_array"]

#: Entries beyond this magnitude are refused: their squares (in every norm, Gram matrix and
#: least-squares step) would overflow double precision.
MAX_ABS = 1e100


def as_real_array(value, name: str, what: str = "a numeric array") -> np.ndarray:
    """`value` as a float array, refusing what ``np.asarray(value, float)`` would silently
    change: complex entries (imaginary part dropped), booleans (become 0/1), strings, objects.

    Parameters
    ----------
    value : array_like
        The input.
    name : str
        Its name in messages.
    what : str
        What was expected, for the message.

    Returns
    -------
    ndarray
        A float64 array (a copy only if a conversion was needed).
    """
    if isinstance(value, (str, bytes)):
        raise InputError(f"{name} should be {what}; got a string {value[:40]!r}.")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as err:
        raise InputError(f"{name} should be {what}; got {type(value).__name__} "
                         f"({' '.join(str(err).split())[:80]}).") from err
    kind = raw.dtype.kind
    if kind == "c":
        raise InputError(f"{name} should be real; got complex values (the imaginary part would "
                         f"be lost). Pass the real part explicitly if that is meant.")
    if kind == "b":
        raise InputError(f"{name} should be {what}; got booleans.")
    if kind not in "iuf":
        raise InputError(f"{name} should be {what}; got {type(value).__name__} of dtype "
                         f"{raw.dtype}.")
    arr = raw.astype(float, copy=False)
    if not arr.size or np.max(np.abs(arr)) <= MAX_ABS:  # False with a NaN: then look closer
        return arr
    big = np.abs(arr[np.isfinite(arr)])
    if big.size and big.max() > MAX_ABS:
        raise InputError(f"{name} has entries of magnitude up to {big.max():.3g}; expected at "
                         f"most {MAX_ABS:g} (their squares would overflow). Rescale the units.")
    return arr


def as_matrix(value, name: str, *, shape: tuple[int | None, int | None] | None = None,
              square: bool = False) -> np.ndarray:
    """Return `value` as a finite 2-D float array, checking its shape.

    A 1-D input is not silently promoted: matrices must be 2-D.  ``None`` in `shape` means any size
    along that axis.
    """
    arr = as_real_array(value, name, "a numeric matrix")
    if arr.ndim != 2:
        raise InputError(f"{name} should be a 2-D matrix; got an array with {arr.ndim} "
                         f"dimension(s) of shape {arr.shape}.")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} contains NaN or Inf entries.")
    if square and arr.shape[0] != arr.shape[1]:
        raise InputError(f"Matrix {name} should be square; got shape {arr.shape}.")
    if shape is not None:
        expected = tuple(arr.shape[i] if s is None else s for i, s in enumerate(shape))
        if arr.shape != expected:
            shown = tuple("any" if s is None else s for s in shape)
            raise InputError(f"Incompatible dimensions of {name}; expected {shown} but found "
                             f"{arr.shape}.")
    return arr


def as_vector(value, name: str, *, size: int | None = None) -> np.ndarray:
    """Return `value` as a finite 1-D float array (a scalar is a vector of one), of `size`."""
    arr = np.atleast_1d(as_real_array(value, name, "a vector of numbers"))
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise InputError(f"{name} should be a finite vector; got shape {arr.shape}"
                         + ("" if np.all(np.isfinite(arr)) else " with NaN or Inf") + ".")
    if size is not None and arr.size != size:
        raise InputError(f"{name} should have {size} entries; got {arr.size}.")
    return arr


def as_signal(value, name: str, *, channels: int | None = None,
              min_samples: int = 1) -> np.ndarray:
    """Return a signal as a finite float array of shape (N, channels).

    A 1-D array is accepted as a single channel (N, 1).
    """
    arr = as_real_array(value, name, "a numeric array of shape (N, channels)")
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise InputError(f"{name} should have shape (N, channels); got shape {arr.shape}.")
    if arr.shape[1] == 0:
        raise InputError(f"{name} has no channels (shape {arr.shape}); a signal needs at least "
                         "one column, samples along the first axis.")
    if not np.all(np.isfinite(arr)):
        bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise InputError(f"{name} contains {bad} NaN or Inf sample(s); clean the data first.")
    if channels is not None and arr.shape[1] != channels:
        raise InputError(f"{name} should have {channels} channel(s) (columns); got shape "
                         f"{arr.shape}. Signals are (N, channels), samples along the first axis.")
    if arr.shape[0] < min_samples:
        raise InputError(f"{name} has {arr.shape[0]} sample(s); at least {min_samples} are needed.")
    return arr


def as_positive_scalar(value, name: str, *, allow_zero: bool = False) -> float:
    """Return a finite positive (or non-negative) float."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{name} should be a real number; got {type(value).__name__}.")
    val = float(value)
    if not np.isfinite(val) or val < 0 or (val == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise InputError(f"{name} should be finite and {bound}; got {value!r}.")
    return val


def as_record(u, y_acc) -> tuple[np.ndarray, np.ndarray]:
    """Force and acceleration records as (N, m) and (N, p) arrays with the same N."""
    u = as_signal(u, "u")
    y = as_signal(y_acc, "y_acc")
    if u.shape[0] != y.shape[0]:
        raise InputError(f"u and y_acc should have the same number of samples; got "
                         f"{u.shape[0]} and {y.shape[0]}.")
    return u, y


def as_int(value, name: str, *, minimum: int = 1) -> int:
    """Return an integer >= `minimum`."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InputError(f"{name} should be an integer; got {value!r}.")
    if value < minimum:
        raise InputError(f"{name} should be >= {minimum}; got {value}.")
    return int(value)


def as_discrete_system(value, name: str, *, ts: float | None = None,
                       inputs: int | None = None, outputs: int | None = None) -> control.StateSpace:
    """Return `value` as a discrete-time `control.StateSpace`.

    Accepts a `control.StateSpace` or `control.TransferFunction`.  A system with ``dt=True``
    (unspecified sampling time) takes `ts`; a system with another sampling time is rejected.
    """
    import control

    if isinstance(value, control.TransferFunction):
        value = control.ss(value)
    if not isinstance(value, control.StateSpace):
        raise InputError(f"{name} should be a control.StateSpace or control.TransferFunction; got "
                         f"{type(value).__name__}.")
    if value.dt is None or value.dt == 0:
        raise InputError(f"{name} should be a discrete-time system; got a continuous-time one.")
    if ts is not None and value.dt is not True and not np.isclose(value.dt, ts, rtol=1e-12):
        raise InputError(f"{name} has sampling time {value.dt}; expected {ts}.")
    if inputs is not None and value.ninputs != inputs:
        raise InputError(f"{name} should have {inputs} input(s); got {value.ninputs}.")
    if outputs is not None and value.noutputs != outputs:
        raise InputError(f"{name} should have {outputs} output(s); got {value.noutputs}.")
    if ts is not None and value.dt is True:
        value = control.ss(value.A, value.B, value.C, value.D, ts)
    return value


def finite_system_matrices(sys, name: str = "sys") -> tuple[np.ndarray, ...]:
    """(A, B, C, D) of a ``control.StateSpace`` checked by :func:`as_matrix` (finite, at most
    MAX_ABS in magnitude), named ``sys.A`` … in the messages."""
    return tuple(as_matrix(getattr(sys, label), f"{name}.{label}") for label in "ABCD")


def as_dare_data(A, B, Q, R, S=None):
    """Validated ``(A, B, Q, R, S, n, m)`` of a DARE; S defaults to zeros."""
    A = as_matrix(A, "A", square=True)
    n = A.shape[0]
    B = as_matrix(B, "B", shape=(n, None))
    m = B.shape[1]
    Q = as_matrix(Q, "Q", shape=(n, n))
    R = as_matrix(R, "R", shape=(m, m))
    S = np.zeros((n, m)) if S is None else as_matrix(S, "S", shape=(n, m))
    return A, B, Q, R, S, n, m


def require_plant(plant, role: str = "") -> None:
    """Raise InputError unless `plant` is a :class:`~workbench.plant.Plant`; `role` (e.g. "the
    true system") is said in parentheses."""
    from .plant import Plant

    if not isinstance(plant, Plant):
        raise InputError(f"plant should be a Plant{f' ({role})' if role else ''}; got "
                         f"{type(plant).__name__}.")


def require_design(design) -> None:
    """Raise InputError unless `design` is a controller design (LQG, LMI or multi-model)."""
    from .synthesis import ControllerDesign

    if not isinstance(design, ControllerDesign):
        raise InputError(f"design should be an LQGDesign or an LMIDesign; got "
                         f"{type(design).__name__}.")
