"""Ball arithmetic (Arb, through python-flint) for the extended-precision evaluations.

The frequency responses at ``digits=``, the arbiter H2 norm and the reference DARE residual
evaluate expressions of float64 matrices in more digits than double carries.  Arb represents
every number as a midpoint and a rigorous radius, so each evaluation also says how many of its
digits are right.  :func:`evaluate` runs a computation at the precision asked and accepts it when
every radius is within what it promises, ``2⁻⁵³·|value| + 10^−digits·scale`` (double precision
of the value, or `digits` digits of the magnitude of the terms it sums); otherwise it runs again
at twice the precision, up to four times, and then raises :class:`NumericalError`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import numpy as np

from .errors import NumericalError

T = TypeVar("T")

#: relative accuracy of a double: a radius below this fraction of the value is round-off
DOUBLE_EPS = 2.0 ** -53


def _flint():
    import flint  # imported on use: the workbench starts without it

    return flint


def _ball_matrix(M, kind: str):
    """The float64 matrix `M` as an exact flint ``arb_mat`` or ``acb_mat`` (`kind`)."""
    cls = getattr(_flint(), kind)
    M = np.atleast_2d(M)  # the callers' float64 arrays: a double converts exactly
    return cls(*M.shape) if M.size == 0 else cls(M.tolist())


def arb_matrix(M):
    """The float64 matrix `M` as an exact real ball matrix (at the current precision)."""
    return _ball_matrix(M, "arb_mat")


def acb_matrix(M):
    """The float64 matrix `M` as an exact complex ball matrix (at the current precision)."""
    return _ball_matrix(M, "acb_mat")


def midpoints(M, dtype=float) -> np.ndarray:
    """Midpoints of a ball matrix as a numpy array."""
    convert = complex if dtype is complex else float
    return np.array([convert(x.mid()) for x in M.entries()]).reshape(M.nrows(), M.ncols())


def radii(M) -> np.ndarray:
    """Radii of a ball matrix (upper bounds), as floats; inf for a non-finite entry."""
    rad = [float(x.rad()) if x.is_finite() else np.inf for x in M.entries()]
    return np.array(rad).reshape(M.nrows(), M.ncols())


def magnitudes(M) -> np.ndarray:
    """Upper bounds of ``|x|`` of every entry, as floats."""
    mags = [float(abs(x).upper()) if x.is_finite() else np.inf for x in M.entries()]
    return np.array(mags).reshape(M.nrows(), M.ncols())


def excess(value: np.ndarray, radius: np.ndarray, scale, digits: int) -> float:
    """Worst ratio of a radius to what `digits` promises (≤ 1 is accepted, nan counts as inf)."""
    allowed = DOUBLE_EPS * np.abs(value) + 10.0 ** (-digits) * np.asarray(scale)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(radius == 0, 0.0, radius / allowed)
    ratio = np.where(np.isnan(ratio), np.inf, ratio)
    return float(np.max(ratio, initial=0.0))


def evaluate(compute: Callable[[int], tuple[T, float]], digits: int, what: str,
             hint: str = "the matrices are singular or too ill-conditioned",
             attempts: int = 3) -> T:
    """Run ``compute(dps)`` at `digits`, then 2×, 4× …, until its excess is ≤ 1.

    `compute` receives the working precision in decimal digits (already set in flint's context)
    and returns ``(result, excess)``.  Raises NumericalError when the last attempt still falls
    short, naming `what`, the precision reached and `hint` (the likely cause).
    """
    flint = _flint()
    dps, worst = int(digits), np.inf
    for _ in range(attempts):
        with flint.ctx.workdps(dps):
            result, worst = compute(dps)
        if worst <= 1.0:
            return result
        dps *= 2
    bound = ("no finite error bound" if not np.isfinite(worst) else
             f"the error bound is {worst:.3g} times the one asked")
    raise NumericalError(f"{what}: not accurate to {digits} digits even at {dps // 2} working "
                         f"digits ({bound}); {hint}.")
