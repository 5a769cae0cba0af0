"""Closed-loop tracking simulations of Figs. 9–10 and the baselines a reader asks for.

The closed loop of :func:`~workbench.closed_loop.close_loop` is driven by the position commands r
and the bias v (added to the true acceleration, then passed through G_bp into the controller).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._lsim import lsim
from ._results import Result
from ._validation import as_positive_scalar, as_real_array, as_signal
from .closed_loop import ClosedLoop, close_loop
from .compliance import double_integrator
from .errors import InputError
from .experiment import _bias_vector
from .plant import Plant
from .resources import check_memory

__all__ = ["Sinusoid", "PAPER_COMMANDS", "TrackingRun", "simulate_tracking",
           "default_commands",
           "double_integration_estimate", "command_signal"]


@dataclass(frozen=True)
class Sinusoid:
    """A command ``amplitude · sin(2π frequency_hz · t)`` in metres."""

    amplitude: float
    frequency_hz: float


#: Sec. 5: 0.5 m at 0.25 Hz on m1, 1.0 m at 0.125 Hz on m2.
PAPER_COMMANDS = (Sinusoid(0.5, 0.25), Sinusoid(1.0, 0.125))


def default_commands(p: int) -> tuple:
    """The default commands for `p` position outputs: the paper's two sinusoids, repeated over
    the channels when p ≠ 2.

    Parameters
    ----------
    p : int
        Number of position outputs.

    Returns
    -------
    tuple of Sinusoid
    """
    return tuple(PAPER_COMMANDS[i % len(PAPER_COMMANDS)] for i in range(p))


def command_signal(commands, t: np.ndarray) -> np.ndarray:
    """Commands evaluated at times t, shape (N, p)."""
    return np.column_stack([c.amplitude * np.sin(2 * np.pi * c.frequency_hz * t)
                            for c in commands])


@dataclass(frozen=True, repr=False, eq=False)
class TrackingRun(Result):
    """One closed-loop run.

    Attributes
    ----------
    t : (N,) ndarray
    r, y_pos, y_acc, u, bias : (N, p) or (N, m) ndarray
        Command, true position, measured (biased) acceleration, force, bias.
    steady_rms : (p,) ndarray
        RMS of y_pos − r over the last `steady_window_s` seconds.
    steady_rms_relative : (p,) ndarray
        The same divided by each command amplitude (NaN for a zero command).
    """

    t: np.ndarray
    r: np.ndarray
    y_pos: np.ndarray
    y_acc: np.ndarray
    u: np.ndarray
    bias: np.ndarray
    steady_window_s: float
    steady_rms: np.ndarray
    steady_rms_relative: np.ndarray
    steady_mean_error: np.ndarray
    settings: dict = field(default_factory=dict)

    @property
    def error(self) -> np.ndarray:
        return self.y_pos - self.r

    def _repr_html_(self) -> str:
        from .reporting import html_repr

        return html_repr(self)

    def __repr__(self) -> str:
        rel = ", ".join(f"{x:.2%}" for x in self.steady_rms_relative)
        return (f"TrackingRun(duration={self.t[-1] + self.t[1]:g} s, steady-state RMS error over "
                f"the last {self.steady_window_s:g} s = [{rel}] of the amplitudes)")


def simulate_tracking(plant: Plant, design, *, duration: float = 40.0,
                      commands=None, bias=None, force=None,
                      steady_window_s: float = 10.0) -> TrackingRun:
    """Simulate Figs. 9–10: track `commands` with a constant `bias` on the accelerometers.

    Parameters
    ----------
    plant : Plant
        The true system.
    design : LQGDesign, LMIDesign or ClosedLoop
        The controller (closed around `plant`) or an already closed loop.
    duration : float
        Seconds; starts from rest.
    commands : sequence of Sinusoid, optional
        One per position output; default :func:`default_commands` (the paper's two, repeated
        over the channels of a plant with p ≠ 2).
    bias : (p,) array_like or (N, p) array, optional
        Constant bias (a scalar is the same on every channel), or a bias signal sampled at the
        control rate; default :func:`~workbench.experiment.default_bias`.
    force : (N, m) array, optional
        A force disturbance added to the plant's inputs, sampled at the control rate (N).
    steady_window_s : float
        Window at the end of the run over which the steady-state error is measured.

    Returns
    -------
    TrackingRun
    """
    duration = as_positive_scalar(duration, "duration")
    steady_window_s = as_positive_scalar(steady_window_s, "steady_window_s")
    p = plant.n_outputs
    commands = default_commands(p) if commands is None else tuple(commands)
    if not all(isinstance(c, Sinusoid) for c in commands):
        raise InputError("commands should be a sequence of Sinusoid(amplitude, frequency_hz).")
    if len(commands) != p:
        raise InputError(f"commands should give one Sinusoid per position output ({p}); got "
                         f"{len(commands)}.")
    cl = design if isinstance(design, ClosedLoop) else close_loop(plant, design)
    sys_ = cl.system
    n_float = duration / plant.ts
    check_memory(8.0 * 3 * n_float * (sys_.nstates + sys_.ninputs + sys_.noutputs + 2 * p),
                 f"a {duration:g} s closed-loop simulation at ts={plant.ts:g} s "
                 f"({n_float:.3g} samples, {sys_.nstates} states)", "Use a shorter duration.")
    n_samples = int(round(n_float))
    if n_samples < 2:
        raise InputError(f"duration {duration:g} s gives {n_samples} sample(s) at "
                         f"ts={plant.ts:g} s; need at least 2.")
    if steady_window_s > duration:
        raise InputError(f"the steady-state window (steady_window_s = {steady_window_s:g} s) is "
                         f"longer than the run (duration = {duration:g} s); shorten the window "
                         "or lengthen the run.")
    t = np.arange(n_samples) * plant.ts
    r = command_signal(commands, t)
    bias = _bias_vector(None, p) if bias is None else as_real_array(bias, "bias")
    if bias.ndim <= 1:
        bias = _bias_vector(bias, p)
        v = np.broadcast_to(bias, (n_samples, p))
    else:
        v = bias
    if v.shape != (n_samples, p) or not np.all(np.isfinite(v)):
        raise InputError(f"bias should be a finite array of shape ({p},) or ({n_samples}, {p}); "
                         f"got {bias.shape}.")
    m = plant.n_inputs
    if force is None:
        d = np.zeros((n_samples, m))
    else:
        d = as_real_array(force, "force")
        if d.shape != (n_samples, m) or not np.all(np.isfinite(d)):
            raise InputError(f"force should be a finite ({n_samples}, {m}) array (a force "
                             f"disturbance per sample and input, N); got {d.shape}.")
    sys = cl.system
    y = lsim(sys.A, sys.B, sys.C, sys.D, np.hstack([r, v, d]))
    y_pos, y_acc, u = y[:, p:2 * p], y[:, 2 * p:3 * p], y[:, 3 * p:3 * p + m]
    win = t >= t[-1] + plant.ts - steady_window_s - 1e-12
    err = y_pos[win] - r[win]
    rms = np.sqrt(np.mean(err**2, axis=0))
    amp = np.array([c.amplitude for c in commands], dtype=float)
    rel = np.divide(rms, amp, out=np.full_like(rms, np.nan), where=amp != 0)
    return TrackingRun(t=t, r=r, y_pos=y_pos, y_acc=y_acc, u=u, bias=np.array(v),
                       steady_window_s=steady_window_s, steady_rms=rms,
                       steady_rms_relative=rel, steady_mean_error=err.mean(axis=0),
                       settings=dict(duration=duration, bias=bias.tolist() if bias.ndim == 1
                                     else "signal",
                                     commands=[(c.amplitude, c.frequency_hz) for c in commands]))


def double_integration_estimate(y_acc: np.ndarray, ts: float) -> np.ndarray:
    """Position by double integration of measured acceleration, from rest, with (3.13)'s ZOH
    double integrator: the textbook estimate whose error grows like ``v t² / 2`` with a bias v.

    Parameters
    ----------
    y_acc : (N, p) array_like
        Measured (biased) acceleration.
    ts : float
        Sampling time (s).

    Returns
    -------
    (N, p) ndarray
        Estimated position (m).
    """
    y_acc = as_signal(y_acc, "y_acc")
    ts = as_positive_scalar(ts, "ts")
    p = y_acc.shape[1]
    dint = double_integrator(p, ts, "zoh")
    return lsim(dint.A, dint.B, dint.C, dint.D, y_acc)
