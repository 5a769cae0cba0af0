"""The workbench's exception hierarchy.

Every error the workbench raises on purpose derives from :class:`WorkbenchError`, so a caller can
catch the workbench's own failures in one clause and let genuine bugs through.

- :class:`InputError` (also a :class:`ValueError`): the caller passed something the method cannot
  use (a wrong shape, NaN samples, ``ts <= 0``, ...).  The message names the argument, what was
  found and what was expected.
- :class:`AssumptionError` (an :class:`InputError`): the data are well formed but a standing
  assumption of the method fails (for example ``G_bp(1) != 0`` or a non-stabilizable pair).
- :class:`NumericalError` (also a :class:`numpy.linalg.LinAlgError`): a computation on valid input
  failed numerically (for example no stabilizing Riccati solution).
- :class:`SolverError`: an external solver (cvxpy, CasADi) failed; it carries the solver's own
  status.
- :class:`ResourceError` (an :class:`InputError`): the request is well formed but would need more
  memory or time than is available; the message says how much and what to change.
- :class:`TimeLimitError`: a computation given a time limit (``certify --time-limit``) ran out
  of it.
- :class:`FileFormatError` (an :class:`InputError`): a file is not what it claims to be: not a
  workbench file, a member of the wrong type or size, an unknown format version, or contents
  edited after writing.
"""

from __future__ import annotations

import numpy as np

__all__ = ["WorkbenchError", "WorkbenchWarning", "InputError", "AssumptionError",
           "NumericalError", "SolverError", "ResourceError", "FileFormatError", "TimeLimitError"]


def _require_text(value, what: str) -> str:
    """``value`` if it is a non-empty string; a TypeError naming ``what`` otherwise."""
    if not isinstance(value, str) or not value.strip():
        raise TypeError(f"a workbench error needs {what} as a non-empty string; got {value!r}")
    return value


class WorkbenchError(Exception):
    """Base class of every error the workbench raises on purpose.

    Its first argument is the message, a non-empty string (the contract above: it names what
    was wrong and what was expected); an error built without one is a bug of the workbench and
    raises TypeError where it is built, instead of reaching the caller with nothing to read.
    """

    def __init__(self, message: str, *args):
        super().__init__(_require_text(message, "a message"), *args)


class InputError(WorkbenchError, ValueError):
    """An argument is malformed: wrong shape, non-finite, out of range."""


class AssumptionError(InputError):
    """A standing assumption of the method fails for well-formed data.

    Attributes
    ----------
    assumption : str
        Short name of the failed assumption, e.g. ``"stabilizable"`` or ``"G_bp(1) = 0"``.
    """

    def __init__(self, assumption: str, message: str):
        super().__init__(message)
        self.assumption = _require_text(assumption, "the name of the assumption")

    def __reduce__(self):  # pickle (multiprocessing, a process pool) rebuilds it from both
        return type(self), (self.assumption, str(self))


class NumericalError(WorkbenchError, np.linalg.LinAlgError):
    """A numerical computation failed on valid input."""


class SolverError(WorkbenchError):
    """An external solver failed.

    Attributes
    ----------
    solver : str
        Name of the solver.
    status : str
        The solver's own status string.
    """

    def __init__(self, solver: str, status: str, message: str):
        super().__init__(message)
        self.solver = _require_text(solver, "the solver's name")
        self.status = _require_text(status, "the solver's status")

    def __reduce__(self):
        return type(self), (self.solver, self.status, str(self))


class ResourceError(InputError):
    """A well-formed request needs more memory (or time) than is available."""


class FileFormatError(InputError):
    """A file does not follow its schema, or was changed after the workbench wrote it."""


class TimeLimitError(WorkbenchError):
    """A computation ran past the time limit it was given."""


class WorkbenchWarning(UserWarning):
    """A result that is computed but should not be trusted without a look (the message says
    why): dynamics lost to decimation, a poor fit, an input with a nonzero mean."""
