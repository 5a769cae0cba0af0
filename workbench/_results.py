"""The base of the workbench's frozen result objects.

A result is a frozen dataclass; :class:`Result` makes "frozen" hold for its arrays too and
gives it an equality that means something:

- every ``numpy.ndarray`` field is copied on construction and made read-only, so
  ``plant.A[0, 0] = 5`` raises ``ValueError: assignment destination is read-only`` instead of
  silently changing a plant that other objects were built from;
- ``a == b`` compares field by field, arrays by value (``numpy.array_equal`` with NaNs in the
  same places counted equal, so a result with a NaN field, such as a margin that was not
  computed, equals itself), ``control.StateSpace`` fields by their matrices and sampling time;
  results are not hashable (they hold mutable dicts).

Subclasses are declared ``@dataclass(frozen=True, eq=False)`` so that the dataclass machinery
does not replace this ``__eq__`` with its tuple comparison (which raises numpy's "truth value
of an array is ambiguous").
"""

from __future__ import annotations

import dataclasses
import numbers
import sys

import numpy as np

__all__ = ["Result", "check_fields", "values_equal"]


def values_equal(a, b) -> bool:
    """Equality by value for the kinds of values results hold.

    Parameters
    ----------
    a, b : object
        Arrays, state-space systems, results, containers of them or plain values.

    Returns
    -------
    bool
        True when both have the same type and the same values.
    """
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        if not (isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.shape == b.shape):
            return False
        try:
            return bool(np.array_equal(a, b, equal_nan=True))
        except TypeError:  # non-numeric dtypes have no NaN
            return bool(np.array_equal(a, b))
    control = sys.modules.get("control")  # not imported: nothing here is a StateSpace
    if control is not None and (isinstance(a, control.StateSpace)
                                or isinstance(b, control.StateSpace)):
        return (isinstance(a, control.StateSpace) and isinstance(b, control.StateSpace)
                and a.dt == b.dt
                and all(values_equal(np.asarray(getattr(a, k)), np.asarray(getattr(b, k)))
                        for k in "ABCD"))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(values_equal(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return (type(a) is type(b) and len(a) == len(b)
                and all(values_equal(x, y) for x, y in zip(a, b, strict=True)))
    if isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b):
        return True
    result = a == b
    return bool(result) if isinstance(result, (bool, np.bool_)) else False

_SCALARS = {
    "float": (numbers.Real,), "int": (numbers.Integral,), "complex": (numbers.Complex,),
    "bool": (bool, np.bool_), "str": (str,), "dict": (dict,), "list": (list,),
    "tuple": (tuple,), "np.ndarray": (np.ndarray,), "object": (object,),
}
_NOT_BOOL = ("float", "int", "complex")  # True is an int to Python, never a number here
_FIELD_TYPES: dict[type, dict[str, tuple[tuple[str, ...], bool]]] = {}


def _declared(cls) -> dict[str, tuple[tuple[str, ...], bool]]:
    """Each field's declared type names (generic arguments dropped) and whether None is allowed,
    read once per class from its annotations (strings under ``from __future__ import
    annotations``)."""
    if cls not in _FIELD_TYPES:
        table = {}
        for f in dataclasses.fields(cls):
            names = [part.strip().split("[", 1)[0] for part in str(f.type).split("|")]
            table[f.name] = (tuple(n for n in names if n != "None"), "None" in names)
        _FIELD_TYPES[cls] = table
    return _FIELD_TYPES[cls]


def _matches(value, name: str, module) -> bool:
    if name in _SCALARS:
        if name in _NOT_BOOL and isinstance(value, (bool, np.bool_)):
            return False
        return isinstance(value, _SCALARS[name])
    if name == "control.StateSpace":
        control = sys.modules.get("control")
        return control is not None and isinstance(value, control.StateSpace)
    kind = getattr(module, name, None)  # another result class of the package
    return not isinstance(kind, type) or isinstance(value, kind)  # unresolvable: not checked


def check_fields(result) -> None:
    """Raise TypeError when a field of ``result`` does not hold its declared type.

    A result promises its reader the types its class declares (a float, not ``None``; an
    array, not a list): a mismatch is a bug of the workbench, caught where the result is built
    instead of in the caller's arithmetic.  Numbers are checked by kind (any real for
    ``float``, numpy scalars included; never a bool), classes by ``isinstance``; a name that does
    not resolve at run time is not checked.
    """
    cls = type(result)
    module = sys.modules.get(cls.__module__)
    for name, (kinds, optional) in _declared(cls).items():
        value = getattr(result, name)
        if value is None and optional:
            continue
        if not kinds or any(_matches(value, kind, module) for kind in kinds):
            continue
        declared = " | ".join(kinds + (("None",) if optional else ()))
        raise TypeError(f"{cls.__name__}.{name} should be {declared}; got "
                        f"{type(value).__name__} {value!r:.80}")


class Result:
    """Mixin of the frozen result dataclasses: read-only arrays, equality by value, fields
    checked against their declared types (:func:`check_fields`)."""

    def __post_init__(self):
        check_fields(self)
        for f in dataclasses.fields(self):  # type: ignore[arg-type]  # subclasses are dataclasses
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                frozen = np.array(value, copy=True)
                frozen.setflags(write=False)
                object.__setattr__(self, f.name, frozen)

    def __eq__(self, other):
        if type(other) is not type(self):
            return NotImplemented
        return all(values_equal(getattr(self, f.name), getattr(other, f.name))
                   for f in dataclasses.fields(self))  # type: ignore[arg-type]

    __hash__ = None  # type: ignore[assignment]
