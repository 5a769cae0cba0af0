"""Frequency responses of discrete systems, in double or extended precision.

Double precision uses python-control.  Some transfer functions of this method are zero in exact
arithmetic but evaluate to round-off: the paper's LQG controller does not feed back the
accelerometers at all (see :mod:`workbench.synthesis`), so G_c,y and G_sens,v are exactly zero
for the matrices the design produces, while a double-precision evaluation returns 1e-7 to 1e-12
from round-off amplified by closed-loop poles within 1e-9 of z = 1.  ``digits=`` evaluates
``C (zI − A)⁻¹ B + D`` for the given float64 matrices with mpmath at that many significant
digits, which tells the two apart.
"""

from __future__ import annotations

import control
import numpy as np

from ._validation import as_int
from .errors import InputError

__all__ = ["frequency_response", "magnitude_db"]


def frequency_response(sys: control.StateSpace, freq_hz, *, digits: int | None = None
                       ) -> np.ndarray:
    """Complex response of a discrete system at frequencies in Hz, shape (p, m, n_freq).

    The axes are python-control's (``control.frequency_response(sys, w).complex``): output,
    input, frequency.

    Parameters
    ----------
    sys : control.StateSpace
        Discrete-time system.
    freq_hz : array_like
        Frequencies in Hz, below the Nyquist frequency.
    digits : int, optional
        Evaluate in extended precision with this many significant digits (mpmath).  The default,
        None, uses python-control in double precision.

    Returns
    -------
    (p, m, n_freq) complex ndarray
    """
    if not isinstance(sys, control.StateSpace) or not sys.isdtime(strict=True):
        raise InputError("sys should be a discrete-time control.StateSpace.")
    f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
    ts = float(sys.dt)
    if np.any(f < 0) or np.any(f >= 0.5 / ts):
        raise InputError(f"frequencies should lie in [0, {0.5 / ts:g}) Hz (Nyquist).")
    if digits is None:
        resp = control.frequency_response(sys, 2 * np.pi * f)
        return np.asarray(resp.complex).reshape(sys.noutputs, sys.ninputs, f.size)
    digits = as_int(digits, "digits", minimum=16)
    import mpmath

    ctx = mpmath.MPContext()
    ctx.dps = digits
    n, p, m = sys.nstates, sys.noutputs, sys.ninputs
    if n == 0:
        gain = np.asarray(sys.D, dtype=float)
        return np.repeat(gain[:, :, None], f.size, axis=2).astype(complex)
    A, B, C, D = (ctx.matrix(np.asarray(M, dtype=float).tolist())
                  for M in (sys.A, sys.B, sys.C, sys.D))
    out = np.empty((f.size, p, m), dtype=complex)
    for k, fk in enumerate(f):
        z = ctx.exp(2j * ctx.pi * ctx.mpf(fk) * ctx.mpf(ts))
        LU, perm = ctx.LU_decomp(z * ctx.eye(n) - A)  # once per frequency, for all columns
        for j in range(m):
            b = B[:, j]
            x = ctx.U_solve(LU, ctx.L_solve(LU, b, perm))
            y = C * x
            for i in range(p):
                out[k, i, j] = complex(y[i] + D[i, j])
    return np.moveaxis(out, 0, -1)


def magnitude_db(sys: control.StateSpace, freq_hz, i: int = 0, j: int = 0, *,
                 digits: int | None = None) -> np.ndarray:
    """``20 log10 |G_ij|`` at `freq_hz` (floored at −1000 dB for an exact zero).

    Parameters
    ----------
    sys : control.StateSpace
        Discrete-time system.
    freq_hz : array_like
        Frequencies (Hz), below Nyquist.
    i, j : int
        Output and input of the entry.
    digits : int, optional
        Extended precision, see :func:`frequency_response`.

    Returns
    -------
    (n_freq,) ndarray
    """
    H = frequency_response(sys[i, j], freq_hz, digits=digits)[0, 0]
    return 20 * np.log10(np.maximum(np.abs(H), 1e-50))
