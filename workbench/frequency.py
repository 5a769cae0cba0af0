"""Frequency responses of discrete systems, in double or extended precision.

Double precision uses python-control.  Some transfer functions of this method are zero in exact
arithmetic but evaluate to round-off: the paper's LQG controller does not feed back the
accelerometers at all (see :mod:`workbench.synthesis`), so G_c,y and G_sens,v are exactly zero
for the matrices the design produces, while a double-precision evaluation returns 1e-7 to 1e-12
from round-off amplified by closed-loop poles within 1e-9 of z = 1.  ``digits=`` evaluates
``C (zI − A)⁻¹ B + D`` for the given float64 matrices in ball arithmetic (Arb, through
python-flint) at that many significant digits, which tells the two apart: each value is right to
double precision or to `digits` digits of the terms it sums (a rigorous bound, raised to more
working digits when it falls short).
"""

from __future__ import annotations

import functools

import control
import numpy as np

from . import _arb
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
        Evaluate in extended precision with this many significant digits (ball arithmetic: each
        entry is right to double precision or to `digits` digits of the terms it sums; the
        working precision is doubled, up to 4×, when the bound falls short, and NumericalError
        is raised beyond).  The default, None, uses python-control in double precision.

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
    n, p, m = sys.nstates, sys.noutputs, sys.ninputs
    if n == 0:
        gain = np.asarray(sys.D, dtype=float)
        return np.repeat(gain[:, :, None], f.size, axis=2).astype(complex)
    A, B, C, D = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
    out = np.empty((p, m, f.size), dtype=complex)
    for k, fk in enumerate(f):
        out[:, :, k] = _arb.evaluate(
            functools.partial(_response_at, A, B, C, D, ts, fk, digits), digits,
            f"the {digits}-digit frequency response at {fk:g} Hz",
            "zI − A is singular or too ill-conditioned at this frequency (a pole on the unit "
            "circle there)")
    return out


def _response_at(A, B, C, D, ts, fk, digits, dps):
    """``C (zI − A)⁻¹ B + D`` at ``z = exp(2πj·fk·ts)`` in ball arithmetic, and its excess."""
    import flint

    z = flint.acb(2 * flint.arb(float(fk)) * flint.arb(ts)).exp_pi_i()
    M = -_arb.acb_matrix(A)
    for i in range(A.shape[0]):
        M[i, i] += z
    X = M.solve(_arb.acb_matrix(B), nonstop=True)  # NaN entries where numerically singular
    Y = _arb.acb_matrix(C) * X + _arb.acb_matrix(D)
    value = _arb.midpoints(Y, complex)
    # the terms summed: |C| |X| + |D|; `digits` digits of them resolve an exact cancellation
    scale = np.abs(C) @ _arb.magnitudes(X) + np.abs(D)
    return value, _arb.excess(value, _arb.radii(Y), scale, digits)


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
