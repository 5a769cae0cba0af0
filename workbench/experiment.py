"""Seeded simulation of an identification experiment on the true plant (Sec. 5, Fig. 5–6 data).

The force is white noise, optionally held for ``hold`` samples; the accelerometers carry a bias
that is constant, ramps or random-walks, and optional white sensor noise.  All signals are arrays
of shape (N, channels).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._lsim import lsim
from ._results import Result
from ._validation import as_int, as_positive_scalar
from .errors import AssumptionError, InputError
from .plant import Plant, check_asymptotically_stable
from .resources import check_memory

__all__ = ["ExperimentData", "simulate_experiment", "bias_signal", "PAPER_BIAS",
           "default_bias"]

#: Sec. 5 and NOTES §1: constant accelerometer biases in m/s².
PAPER_BIAS = (5.0, 3.0)


def default_bias(p: int) -> np.ndarray:
    """The default bias for `p` accelerometers: the paper's (5, 3) m/s², repeated over the
    channels when p ≠ 2 (5, 3, 5, …).

    Parameters
    ----------
    p : int
        Number of accelerometers.

    Returns
    -------
    (p,) ndarray
    """
    return np.resize(np.asarray(PAPER_BIAS, dtype=float), p)


@dataclass(frozen=True, repr=False, eq=False)
class ExperimentData(Result):
    """One identification record.

    Attributes
    ----------
    u : (N, m) ndarray
        Applied force.
    y_acc : (N, p) ndarray
        Measured acceleration: true acceleration + bias + sensor noise.
    y_pos : (N, p) ndarray
        True position (for evaluation only; the method never sees it).
    bias : (N, p) ndarray
        The bias signal v(k) that was added.
    ts : float
        Sampling time.
    seed : int
        Seed of the generator that drew force and noise.
    settings : dict
        Everything else needed to regenerate the record.
    """

    u: np.ndarray
    y_acc: np.ndarray
    y_pos: np.ndarray
    bias: np.ndarray
    ts: float
    seed: int
    settings: dict = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        return self.u.shape[0]

    @property
    def t(self) -> np.ndarray:
        """Sample times in seconds, shape (N,)."""
        return np.arange(self.n_samples) * self.ts

    def to_csv(self, path):
        """Write ``t, u1…, y1…`` (17 significant digits) for the command line, atomically.

        Parameters
        ----------
        path : str or Path
            Destination.
        """
        from .reporting import write_csv

        return write_csv(path, {"t": self.t, "u": self.u, "y": self.y_acc})

    def _repr_html_(self) -> str:
        from .reporting import html_repr

        return html_repr(self)

    def __repr__(self) -> str:
        return (f"ExperimentData(N={self.n_samples}, duration={self.n_samples * self.ts:g} s, "
                f"m={self.u.shape[1]}, p={self.y_acc.shape[1]}, seed={self.seed}, "
                f"bias={self.settings.get('bias_kind')}, "
                f"noise_std={self.settings.get('noise_std')})")


def bias_signal(n_samples: int, ts: float, bias, *, ramp=None, walk_std: float = 0.0,
                rng: np.random.Generator | None = None) -> np.ndarray:
    """A bias of shape (N, p): ``bias + ramp * t + random walk``.

    Parameters
    ----------
    n_samples : int
        Number of samples N.
    ts : float
        Sampling time (s).
    bias : (p,) array_like
        Value at t = 0 (m/s²).
    ramp : (p,) array_like, optional
        Drift rate in m/s² per second.
    walk_std : float
        Random-walk intensity in m/s² per sqrt(second); needs `rng`.
    rng : numpy.random.Generator, optional
        Source of the random walk.

    Returns
    -------
    (N, p) ndarray
        The bias at every sample (m/s²).
    """
    bias = np.atleast_1d(np.asarray(bias, dtype=float))
    if bias.ndim != 1 or not np.all(np.isfinite(bias)):
        raise InputError(f"bias should be a finite vector of shape (p,); got {np.shape(bias)}.")
    t = np.arange(n_samples)[:, None] * ts
    out = np.tile(bias, (n_samples, 1))
    if ramp is not None:
        ramp = np.broadcast_to(np.asarray(ramp, dtype=float), bias.shape)
        out = out + t * ramp
    if walk_std:
        if rng is None:
            raise InputError("a random-walk bias needs a seeded generator `rng`.")
        steps = rng.standard_normal((n_samples, bias.size)) * walk_std * np.sqrt(ts)
        steps[0] = 0.0
        out = out + np.cumsum(steps, axis=0)
    return out


def _bias_vector(bias, p: int) -> np.ndarray:
    """A constant bias as a (p,) vector: None is :func:`default_bias`, a scalar is the same bias
    on every channel."""
    from ._validation import as_vector

    if bias is None:
        return default_bias(p)
    b = as_vector(bias, "bias")
    if b.size == 1:
        return np.full(p, b[0])
    if b.size != p:
        raise InputError(f"bias should have one value per accelerometer ({p}) or be a scalar; "
                         f"got {b.size} values.")
    return b


def simulate_experiment(plant: Plant, *, duration: float = 60.0, seed: int = 0,
                        force_std: float = 1.0, hold: int = 1, bias=None,
                        bias_ramp=None, bias_walk_std: float = 0.0, noise_std: float = 0.0,
                        noise_relative: bool = True) -> ExperimentData:
    """Simulate an identification run on `plant`.

    Parameters
    ----------
    plant : Plant
        The true system.
    duration : float
        Record length in seconds.
    seed : int
        Seed of ``numpy.random.default_rng``; force and noise are drawn from it in that order.
    force_std : float
        Standard deviation of the white force (N).
    hold : int
        Each force sample is held for this many control samples (1 = white at the control rate).
    bias : (p,) array_like, optional
        The bias at t = 0 (m/s²); default :func:`default_bias` (the paper's (5, 3), repeated
        over the channels of a plant with p ≠ 2 accelerometers).
    bias_ramp, bias_walk_std
        Drift of the bias, see :func:`bias_signal`.
    noise_std : float
        Sensor-noise standard deviation; relative to each channel's acceleration RMS when
        `noise_relative` (so 0.05 is "5 % noise"), else in m/s².

    Returns
    -------
    ExperimentData
    """
    duration = as_positive_scalar(duration, "duration")
    force_std = as_positive_scalar(force_std, "force_std")
    hold = as_int(hold, "hold")
    noise_std = as_positive_scalar(noise_std, "noise_std", allow_zero=True)
    check_asymptotically_stable(plant.A_ct)  # the test and margin of mechanical_plant
    rho = float(max(abs(np.linalg.eigvals(plant.A))))
    if not rho < 1:  # a Plant whose A was replaced without its A_ct
        raise AssumptionError("stable plant", f"the plant is not stable (spectral radius "
                              f"{rho:.9f}): the method identifies a stable system from an "
                              "open-loop experiment (Sec. 3).")
    n_float = duration / plant.ts
    check_memory(8.0 * 3 * n_float * (plant.n_states + 4 * plant.n_outputs + 2 * plant.n_inputs),
                 f"a {duration:g} s record at ts={plant.ts:g} s ({n_float:.3g} samples)",
                 "Use a shorter duration.")
    n_samples = int(round(n_float))
    if n_samples < 2 * hold:
        raise InputError(f"duration {duration} s gives {n_samples} samples; need at least "
                         f"{2 * hold} for hold={hold}.")
    p, m = plant.n_outputs, plant.n_inputs
    bias = _bias_vector(bias, p)
    rng = np.random.default_rng(seed)
    n_slow = -(-n_samples // hold)
    u = np.repeat(rng.standard_normal((n_slow, m)) * force_std, hold, axis=0)[:n_samples]
    C = np.vstack([plant.C_acc, plant.C_pos])
    D = np.vstack([plant.D_acc, np.zeros((p, m))])
    y = lsim(plant.A, plant.B, C, D, u)
    acc, pos = y[:, :p], y[:, p:]
    noise = rng.standard_normal((n_samples, p))
    if noise_std:
        scale = noise_std * (np.sqrt(np.mean(acc**2, axis=0)) if noise_relative else 1.0)
        noise = noise * scale
    else:
        noise = np.zeros_like(noise)
    v = bias_signal(n_samples, plant.ts, bias, ramp=bias_ramp, walk_std=bias_walk_std, rng=rng)
    kind = "constant" if bias_ramp is None and not bias_walk_std else "drifting"
    settings = dict(duration=duration, force_std=force_std, hold=hold, bias=bias.tolist(),
                    bias_ramp=None if bias_ramp is None else np.asarray(bias_ramp).tolist(),
                    bias_walk_std=bias_walk_std, noise_std=noise_std,
                    noise_relative=noise_relative, bias_kind=kind)
    return ExperimentData(u=u, y_acc=acc + v + noise, y_pos=pos, bias=v, ts=plant.ts, seed=seed,
                          settings=settings)
