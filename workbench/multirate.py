"""Multirate identification, order selection and validation (NOTES §3).

At t_s = 1 ms the 0.1–0.3 Hz modes move by a few 1e-4 of the unit circle per sample, and with
1 % sensor noise subspace identification at the control rate misses the poles by hundreds of
rad/s.  Holding the excitation for `hold` samples makes the record, sampled at the hold
instants, the exact zero-order-hold discretization at ``hold · t_s``: identify there, convert
to continuous time (``logm``, the inverse of ZOH) and discretize again at the control rate
(scipy's ``cont2discrete``).  Output matrices and the bias are rate-independent.

A record whose excitation was *not* held (white noise at the control rate) can still be
identified at a slow rate: :func:`identify_decimated` low-pass filters force and acceleration
with the same zero-phase anti-aliasing filter and keeps every `factor`-th sample
(``scipy.signal.decimate``).  Filtering both signals with one LTI filter leaves the input–output
relation, the poles and the (unit-DC-gain filtered) bias unchanged, so A and C_acc come from the
slow record; the slow-rate B and D are not the ZOH ones (the filtered input is not piecewise
constant), so B, D_acc, x0 and v are refitted by least squares on the full control-rate record
with A and C_acc fixed.

Validation on held-out data follows MATLAB's ``compare`` and ``resid``: the initial state and
the bias are re-estimated by least squares on the validation record, the fit is
``100 (1 − ‖y − ŷ‖ / ‖y − mean y‖)`` per channel, and the residual autocorrelation for lags
1…L is compared with the 99 % band ``±2.58/√N`` of white noise.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field, replace

import control
import numpy as np
import scipy.signal

from ._results import Result
from ._validation import as_int, as_positive_scalar, as_record, as_signal
from .errors import InputError, WorkbenchWarning
from .identification import (
    InertanceModel,
    as_inertance_model,
    fit_output_parameters,
    identify_inertance,
    markov_parameters,
    simulate_output,
)

__all__ = ["identify_multirate", "identify_decimated", "decimate", "suggest_order",
           "ValidationResult", "validate_model", "resample_model"]


def suggest_order(singular_values, *, max_order: int | None = None) -> int:
    """The order at the largest gap ``σ_k / σ_{k+1}`` of the Hankel singular values.

    Parameters
    ----------
    singular_values : array_like
        Hankel singular values, largest first.
    max_order : int, optional
        Largest order considered.

    Returns
    -------
    int
        The suggested model order.
    """
    sv = np.asarray(singular_values, dtype=float)
    sv = sv[sv > 0]
    if sv.size < 2:
        raise InputError("need at least two positive singular values to suggest an order.")
    k_max = sv.size - 1 if max_order is None else min(as_int(max_order, "max_order"),
                                                      sv.size - 1)
    ratios = sv[:k_max] / sv[1:k_max + 1]
    return int(np.argmax(ratios) + 1)


def resample_model(model: InertanceModel, ts_new: float) -> InertanceModel:
    """The same continuous-time model sampled at `ts_new` (ZOH): through ``logm`` and back.

    Parameters
    ----------
    model : InertanceModel
        The model at its own sampling time.
    ts_new : float
        The new sampling time (s).

    Returns
    -------
    InertanceModel
        The model at `ts_new`.
    """
    from .compliance import continuous_model

    model = as_inertance_model(model)
    ts_new = as_positive_scalar(ts_new, "ts_new")
    A_ct, B_ct = continuous_model(model)
    p, m = model.C_acc.shape[0], B_ct.shape[1]
    A, B, *_ = scipy.signal.cont2discrete((A_ct, B_ct, model.C_acc, model.D_acc), ts_new,
                                          method="zoh")
    return replace(model, A=A, B=B, ts=ts_new, x0=np.zeros(A.shape[0]),
                   settings={**model.settings, "resampled_from_ts": model.ts,
                             "inputs": m, "outputs": p})


def identify_multirate(u, y_acc, ts: float, order: int, *, hold: int, block_rows: int = 20,
                       estimate_bias: bool = True) -> InertanceModel:
    """Identify at the hold rate, return the model at the control rate `ts`.

    Parameters
    ----------
    u, y_acc : (N, m), (N, p) array_like
        Force (held constant over blocks of `hold` samples, starting at sample 0) and biased
        acceleration at the control rate.
    ts : float
        Control-rate sampling time (s).
    hold : int
        Samples per held force value; the model is identified at ``hold · ts``.
    order, block_rows, estimate_bias
        As in :func:`~workbench.identification.identify_inertance`, at the slow rate.

    Returns
    -------
    InertanceModel
        At the control rate; ``settings["slow_model"]`` keeps the slow-rate identification.
    """
    t0 = time.perf_counter()
    ts = as_positive_scalar(ts, "ts")
    hold = as_int(hold, "hold")
    u, y = as_record(u, y_acc)
    n_blocks = u.shape[0] // hold
    blocks = u[: n_blocks * hold].reshape(n_blocks, hold, u.shape[1])
    if hold > 1 and not np.all(blocks == blocks[:, :1, :]):
        raise InputError(f"u is not held constant over blocks of {hold} samples starting at "
                         "sample 0 (simulate_experiment(..., hold=...) produces such records).")
    slow = identify_inertance(u[::hold][:n_blocks], y[::hold][:n_blocks], hold * ts, order,
                              block_rows=block_rows, estimate_bias=estimate_bias)
    fast = resample_model(slow, ts)
    settings = {**slow.settings, "hold": hold, "slow_ts": hold * ts, "slow_model": slow,
                "algorithm": slow.settings["algorithm"] + f"; identified at {hold} x ts, "
                             "converted through continuous time"}
    return replace(fast, settings=settings, elapsed_s=time.perf_counter() - t0)


def decimate(x, factor: int) -> np.ndarray:
    """Anti-alias filter and keep every `factor`-th sample, along axis 0.

    ``scipy.signal.decimate`` (zero-phase order-8 Chebyshev I, passband to 80 % of the new
    Nyquist frequency), applied in stages of at most 13 as its documentation advises for large
    factors.

    Parameters
    ----------
    x : (N, channels) array_like
        The signal, samples along axis 0.
    factor : int
        Decimation factor (≥ 1), with no prime divisor above 13.

    Raises
    ------
    InputError
        If `factor` has a prime divisor above 13.
    """
    x = np.asarray(x, dtype=float)
    factor = as_int(factor, "factor")
    rest = factor
    for f in range(13, 1, -1):
        while rest % f == 0:
            rest //= f
    if rest != 1:
        raise InputError(f"factor {factor} has a prime divisor above 13 ({rest}); choose a "
                         "factor made of 2, 3, 5, 7, 11 and 13 (for example 20, 50 or 100).")
    while factor > 1:
        step = next(f for f in range(min(factor, 13), 1, -1) if factor % f == 0)
        x = scipy.signal.decimate(x, step, axis=0, zero_phase=True)
        factor //= step
    return x


#: Ratio of the residual's mean power density above the decimated passband to that below it
#: beyond which :func:`identify_decimated` says that dynamics were lost (a white residual has
#: about 1).
DECIMATION_PSD_RATIO = 10.0


def decimation_check(residual, ts: float, factor: int) -> dict:
    """Did decimation by `factor` lose dynamics?  The bandwidth condition of
    :func:`identify_decimated`, checked on the control-rate residual of the model.

    Dynamics above the decimated passband (80 % of the slow Nyquist frequency) are invisible
    to the slow identification and stay in the residual, whose power density is then much
    higher above the passband than below; for a white residual the two are about equal.

    Returns
    -------
    dict
        ``cutoff_hz``, ``psd_ratio`` per output, ``beyond_bandwidth`` (any ratio above
        :data:`DECIMATION_PSD_RATIO`) and a ``message`` for a person.
    """
    e = np.asarray(residual, float)
    cutoff = 0.8 * 0.5 / (factor * ts)
    f, pxx = scipy.signal.welch(e, fs=1.0 / ts, axis=0, nperseg=min(e.shape[0], 4096))
    above, below = f > cutoff, (f > 0) & (f <= cutoff)
    if not above.any() or not below.any():
        ratio = np.zeros(e.shape[1])
    else:
        ratio = pxx[above].max(axis=0) / np.maximum(pxx[below].mean(axis=0), 1e-300)
    bad = bool(np.max(ratio) > DECIMATION_PSD_RATIO)
    message = (f"decimation by {factor} keeps {cutoff:.4g} Hz and below; the residual's power "
               f"density peaks above it at {np.max(ratio):.3g} times its mean below"
               + (": modes above the decimated Nyquist frequency were lost (use a smaller "
                  "factor)." if bad else "."))
    return {"cutoff_hz": float(cutoff), "psd_ratio": ratio.tolist(), "beyond_bandwidth": bad,
            "message": message}


def identify_decimated(u, y_acc, ts: float, order: int, *, factor: int, block_rows: int = 40,
                       estimate_bias: bool = True) -> InertanceModel:
    """Identify a control-rate record at ``factor · ts`` after anti-alias filtering.

    For records excited at the control rate (no hold) with sensor noise, where PO-MOESP at the
    control rate fails (NOTES §3).  See the module docstring for the steps.

    Parameters
    ----------
    u, y_acc : (N, m), (N, p) array_like
        Force and biased acceleration at the control rate.
    ts : float
        Control-rate sampling time (s).
    factor : int
        Decimation factor (≥ 2); the slow rate ``1 / (factor · ts)`` must stay well above the
        plant's bandwidth (the filter passes 80 % of the slow Nyquist frequency).  Factors with
        prime divisors above 13 are not supported.
    order, block_rows, estimate_bias
        As in :func:`~workbench.identification.identify_inertance`, at the slow rate.

    Returns
    -------
    InertanceModel
        At the control rate; ``settings["slow_model"]`` keeps the slow-rate identification.

    Raises
    ------
    InputError
        On malformed data, a bad factor, or too few samples after decimation.
    NumericalError, AssumptionError
        From the slow identification or its conversion through continuous time.
    """
    t0 = time.perf_counter()
    ts = as_positive_scalar(ts, "ts")
    factor = as_int(factor, "factor", minimum=2)
    u, y = as_record(u, y_acc)
    # scipy's decimate needs a record longer than its filter's padding at every stage.
    if u.shape[0] < 30 * factor:
        raise InputError(f"{u.shape[0]} samples are too few to decimate by {factor}; need at "
                         f"least {30 * factor}.")
    slow = identify_inertance(decimate(u, factor), decimate(y, factor), factor * ts, order,
                              block_rows=block_rows, estimate_bias=estimate_bias)
    fast = resample_model(slow, ts)
    refit = fit_output_parameters(fast.A, fast.C_acc, u, y, estimate_bias=estimate_bias)
    check = decimation_check(refit.pop("residual"), ts, factor)
    if check["beyond_bandwidth"]:
        warnings.warn(check["message"], WorkbenchWarning, stacklevel=2)
    settings = {**slow.settings, "decimation": factor, "slow_ts": factor * ts,
                "decimation_check": check,
                "slow_model": slow, "n_samples": u.shape[0],
                "algorithm": slow.settings["algorithm"] + f"; A, C_acc from the record decimated "
                             f"by {factor}, converted through continuous time; B, D_acc, x0, v "
                             f"refitted at the control rate"}
    return replace(fast, settings=settings, elapsed_s=time.perf_counter() - t0, **refit)


@dataclass(frozen=True, repr=False, eq=False)
class ValidationResult(Result):
    """How a model predicts a held-out record (MATLAB's ``compare`` and ``resid``).

    Attributes
    ----------
    fit_percent : (p,) ndarray
        ``100 (1 − ‖y − ŷ‖ / ‖y − mean y‖)`` per channel.
    residual_rms : (p,) ndarray
    whiteness : (p,) ndarray
        Share of the residual autocorrelations at lags 1…`max_lag` inside ``±2.58/√N``
        (0.99 expected for white residuals).
    input_correlation : (p,) ndarray
        The same share for the cross-correlation of residual and every input, lags 0…max_lag.
    x0, v : ndarray
        Initial state and bias re-estimated on the validation record.
    prediction_fit_percent : (p,) ndarray or None
        The fit of the one-step-ahead prediction (the model's noise model K, with the
        re-estimated v), or None for a model without a noise model.
    """

    fit_percent: np.ndarray
    residual_rms: np.ndarray
    whiteness: np.ndarray
    input_correlation: np.ndarray
    x0: np.ndarray
    v: np.ndarray
    residual: np.ndarray | None = field(repr=False, default=None)
    prediction_fit_percent: np.ndarray | None = None
    y_hat: np.ndarray | None = field(repr=False, default=None)
    y_pred: np.ndarray | None = field(repr=False, default=None)

    def __repr__(self) -> str:
        f = ", ".join(f"{x:.2f}" for x in self.fit_percent)
        w = ", ".join(f"{x:.2f}" for x in self.whiteness)
        return f"ValidationResult(fit=[{f}] %, whiteness=[{w}])"


def _corr_share(a, b, lags, bound):
    a = (a - a.mean()) / (a.std() or 1.0)
    b = (b - b.mean()) / (b.std() or 1.0)
    n = a.size
    vals = np.array([np.dot(a[k:], b[:n - k]) / n for k in lags])
    return float(np.mean(np.abs(vals) <= bound))


def validate_model(model: InertanceModel, u, y_acc, *, max_lag: int = 25) -> ValidationResult:
    """Simulate `model` (or a discrete `control.StateSpace`) on a held-out record and measure
    the fit and residual whiteness.

    Parameters
    ----------
    model : InertanceModel
        The model to validate.
    u, y_acc : (N, m), (N, p) array_like
        The held-out record, at the model's sampling time.
    max_lag : int
        Largest lag of the residual correlations.

    Returns
    -------
    ValidationResult
    """
    model = as_inertance_model(model)
    max_lag = as_int(max_lag, "max_lag")
    u = as_signal(u, "u")
    y = as_signal(y_acc, "y_acc", min_samples=max_lag + 2)
    if u.shape[0] != y.shape[0]:
        raise InputError(f"u and y_acc should have the same number of samples; got "
                         f"{u.shape[0]} and {y.shape[0]}.")
    A, B, C, D = model.A, model.B, model.C_acc, model.D_acc
    n, p = A.shape[0], C.shape[0]
    if u.shape[1] != B.shape[1] or y.shape[1] != p:
        raise InputError(f"the model has {B.shape[1]} inputs and {p} outputs; the record has "
                         f"{u.shape[1]} and {y.shape[1]}.")
    # forced response by FFT convolution (dlsim's Python loop took 0.3 s per 20 000 samples)
    y_forced = simulate_output(A, B, C, D, np.zeros(p), np.zeros(n), u)
    # Free response C A^k (by doubling) and the constant bias: the regressors of x0 and v.
    free = markov_parameters(control.ss(A, np.eye(n), C, np.zeros((p, n)), model.ts),
                             y.shape[0] + 1)[1:]  # (N, p, n): C A^k
    Phi_x0v = np.concatenate([free, np.broadcast_to(np.eye(p), (y.shape[0], p, p))],
                             axis=2).reshape(y.shape[0] * p, n + p)
    scale = np.linalg.norm(Phi_x0v, axis=0)
    scale[scale == 0] = 1.0
    theta = np.linalg.lstsq(Phi_x0v / scale, (y - y_forced).ravel(), rcond=None)[0] / scale
    y_hat = y_forced + (Phi_x0v @ theta).reshape(y.shape)
    e = y - y_hat
    denom = np.linalg.norm(y - y.mean(axis=0), axis=0)
    denom[denom == 0] = 1.0
    fit = 100.0 * (1.0 - np.linalg.norm(e, axis=0) / denom)
    bound = 2.58 / np.sqrt(y.shape[0])
    white = np.array([_corr_share(e[:, i], e[:, i], range(1, max_lag + 1), bound)
                      for i in range(p)])
    cross = np.array([np.mean([_corr_share(e[:, i], u[:, j], range(0, max_lag + 1), bound)
                               for j in range(u.shape[1])]) for i in range(p)])
    pred_fit = y_pred = None
    if getattr(model, "K", None) is not None:
        from .noise_model import one_step_prediction

        y_pred = one_step_prediction(replace(model, v=theta[n:]), model.K, u, y)
        pred_fit = 100.0 * (1.0 - np.linalg.norm(y - y_pred, axis=0) / denom)
    return ValidationResult(fit_percent=fit, residual_rms=np.sqrt(np.mean(e**2, axis=0)),
                            whiteness=white, input_correlation=cross, x0=theta[:n],
                            v=theta[n:], residual=e, prediction_fit_percent=pred_fit,
                            y_hat=y_hat, y_pred=y_pred)
