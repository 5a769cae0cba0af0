"""The design filters of the standard problem: W_r (5.14), W_b (NOTES §1) and G_bp (5.15).

All are diagonal p×p discrete-time `control.StateSpace` systems with one SISO filter per channel.
"""

from __future__ import annotations

import control
import numpy as np
import scipy.signal

from ._validation import as_int, as_positive_scalar
from .errors import AssumptionError, InputError

__all__ = ["diagonal_filter", "paper_reference_filter", "paper_backward_path_filter",
           "default_bias_filter", "identity_filter", "dc_gain"]


def diagonal_filter(num, den, p: int, ts: float) -> control.StateSpace:
    """``num(z)/den(z) · I_p`` as a minimal state-space system (one realization per channel)."""
    p = as_int(p, "p")
    ts = as_positive_scalar(ts, "ts")
    # scipy's controllable canonical form keeps the coefficients exact (slycot's realization, used
    # by control.ss(tf), leaves round-off such as 1e-17 entries and G_bp(1) = 1e-14).
    siso = control.ss(*scipy.signal.tf2ss(num, den), ts)
    return control.append(*([siso] * p)) if p > 1 else siso


def paper_reference_filter(p: int = 2, ts: float = 1e-3, *, poles=(0.995, 0.9995)
                           ) -> control.StateSpace:
    """W_r(z) = (z − 1) / ((z − a)(z − b)) I_p, (5.14), with (a, b) = (0.995, 0.9995).

    Parameters
    ----------
    p : int
        Number of channels.
    ts : float
        Sampling time (s).
    poles : (2,) sequence of float
        The poles of ``(z − 1)/((z − a)(z − b))`` (5.14).

    Returns
    -------
    control.StateSpace
        W_r of (5.14).
    """
    a, b = poles
    return diagonal_filter([1.0, -1.0], np.poly([a, b]), p, ts)


def smoothed_reference_filter(p: int = 2, ts: float = 1e-3, *, cutoff_hz: float = 5.0,
                              poles=(0.995, 0.9995)) -> control.StateSpace:
    """W_r (5.14) followed by a unit-gain first-order low-pass at `cutoff_hz`.

    (5.14) has relative degree one: its commands carry a white innovation every sample that no
    controller can follow, and in an H2 cost that untrackable part outweighs the in-band
    tracking by orders of magnitude.  A low-pass well above the 0.1–1 Hz band keeps the band
    and removes it (a command model for synthesis; the paper's LQG keeps (5.14)).

    Parameters
    ----------
    p : int
        Number of channels.
    ts : float
        Sampling time (s).
    cutoff_hz : float
        Corner of the low-pass (Hz).
    poles : (2,) sequence of float
        The poles of (5.14).

    Returns
    -------
    control.StateSpace
        ``W_r(z) · (1 − a)/(z − a) · I_p`` with ``a = exp(−2π cutoff_hz t_s)``.
    """
    cutoff_hz = as_positive_scalar(cutoff_hz, "cutoff_hz")
    a = float(np.exp(-2 * np.pi * cutoff_hz * ts))
    num = np.polymul([1.0, -1.0], [1 - a])
    den = np.polymul(np.poly(poles), [1.0, -a])
    return diagonal_filter(num, den, p, ts)


def paper_backward_path_filter(p: int = 2, ts: float = 1e-3, *, pole: float = 0.99
                               ) -> control.StateSpace:
    """G_bp(z) = (z − 1) / (z − a) I_p, (5.15), a = 0.99: stable with G_bp(1) = 0.

    Parameters
    ----------
    p : int
        Number of channels.
    ts : float
        Sampling time (s).
    pole : float
        The pole of ``(z − 1)/(z − pole)`` (5.15).

    Returns
    -------
    control.StateSpace
        G_bp of (5.15), with G_bp(1) = 0 exactly.
    """
    if not 0 <= abs(pole) < 1:
        raise InputError(f"the pole of G_bp should lie inside the unit circle; got {pole}.")
    return diagonal_filter([1.0, -1.0], [1.0, -pole], p, ts)


def default_bias_filter(p: int = 2, ts: float = 1e-3, *, pole: float = 0.999, gain: float = 0.1
                        ) -> control.StateSpace:
    """W_b(z) = (1 + gain / (z − pole)) I_p: a stable, biproper low-pass bias model (NOTES §1).

    Parameters
    ----------
    p : int
        Number of channels.
    ts : float
        Sampling time (s).
    pole : float
        Pole of the low-pass part.
    gain : float
        Gain of the low-pass part, ``1 + gain/(z − pole)``.

    Returns
    -------
    control.StateSpace
    """
    if not 0 <= abs(pole) < 1:
        raise InputError(f"the pole of W_b should lie inside the unit circle; got {pole}.")
    return diagonal_filter([1.0, gain - pole], [1.0, -pole], p, ts)


def identity_filter(p: int = 2, ts: float = 1e-3) -> control.StateSpace:
    """A static identity, ``G_bp = I`` (the 'no backward-path filter' baseline).

    Parameters
    ----------
    p : int
        Number of channels.
    ts : float
        Sampling time (s).

    Returns
    -------
    control.StateSpace
        The static identity (no states).
    """
    return control.ss(np.zeros((0, 0)), np.zeros((0, p)), np.zeros((p, 0)), np.eye(p), ts)


def dc_gain(system: control.StateSpace) -> np.ndarray:
    """G(1) = C (I − A)^{-1} B + D of a discrete system, by a linear solve.

    Parameters
    ----------
    system : control.StateSpace
        Discrete-time system; its transfer matrix is evaluated at z = 1.

    Returns
    -------
    (p, m) ndarray
        The gain at z = 1.
    """
    n = system.nstates
    if n == 0:
        return np.asarray(system.D, dtype=float)
    try:
        return system.C @ np.linalg.solve(np.eye(n) - system.A, system.B) + system.D
    except np.linalg.LinAlgError:
        raise AssumptionError("no pole at z = 1", "the system has a pole at z = 1 (I - A is "
                              "singular): its DC gain is infinite.") from None
