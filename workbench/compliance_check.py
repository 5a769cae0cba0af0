"""The compliance checked where the design uses it: a long horizon and the command band.

The paper's fit (3.21)–(3.24) matches the first n + 1 Markov parameters of the cascade of the
identified inertance and the double integrator; its residual (``fit_residual``) says nothing
about the compliance beyond them.  A mode close to DC, or a rigid-body mode, gives the
acceleration a nonzero low-frequency gain; its double integral then grows without bound and
no stable n-state compliance can follow it, although the n + 1 fitted parameters agree.

:func:`check_compliance` compares the compliance ``C_pos (zI − A)⁻¹ B`` with the cascade
``G_dint(z) G_acc(z)`` (the ZOH double integrator (3.13) after the identified inertance):

- over a long horizon H of Markov parameters (the slowest mode's 1 % settling time, at least
  1 000 and at most 20 000 samples), relative Frobenius error;
- in frequency, the largest relative error ``σ̄(G_comp − G_ref) / σ̄(G_ref)`` on a grid over the
  command band (where ``|W_r|`` is within 3 dB of its peak, W_r the design's reference model)
  and over the two decades below it.

The cascade is the position of a continuous-time system up to O((ω t_s)²) relative at
frequencies well below the Nyquist frequency, so on a correct model both errors are small
(measured 1e-6 in band and over the horizon on the paper's plant, see the tests).  The
workbench's decision (issue 12): position is trusted only in a stated band; :func:`design_lqg
<workbench.design_lqg>` refuses a compliance whose in-band error exceeds a tolerance (10 % by
default) unless the caller overrides it, and ``workbench identify`` prints these errors.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control
import numpy as np

from ._choices import DEFAULT_COMPLIANCE_TOL
from ._results import Result
from .errors import InputError

__all__ = ["ComplianceCheck", "check_compliance", "DEFAULT_COMPLIANCE_TOL", "command_band"]

#: The lowest frequency the check looks at, as a fraction of the Nyquist frequency.
LOWEST_FREQUENCY = 1e-7

#: The static acceleration gain (relative to its peak) above which the inertance is said to
#: have a mode close to DC (a mass system has 0; the robot arm record 8e-3).
DC_ACCELERATION_LIMIT = 1e-3



@dataclass(frozen=True, repr=False, eq=False)
class ComplianceCheck(Result):
    """How well a compliance follows the double integral of its inertance.

    Attributes
    ----------
    band : (2,) ndarray
        The command band (rad/s): where ``|W_r|`` is within 3 dB of its peak.
    band_error : float
        Largest relative frequency-response error in the band.
    below_band_error : float
        Largest relative error over the two decades below the band.
    valid_from : float
        The lowest frequency (rad/s) from which up to the band the error stays within `tol`;
        0 if it does so down to 1e-7 of the Nyquist frequency, ``inf`` if it is exceeded at
        the bottom of the band already.  Position is not recoverable from this model below it.
    horizon : int
        Markov parameters compared.
    horizon_error : float
        Relative Frobenius error of the first `horizon` Markov parameters.
    dc_acceleration : float
        ``σ̄(G_acc(1)) / max_ω σ̄(G_acc)``: the inertance's static gain against its peak.  A mass
        system has 0 (a double zero at DC); a value above ~1e-3 means a mode close to DC, and
        position cannot be recovered from acceleration at low frequency.
    tol : float
        The tolerance on `band_error` the verdict used.
    """

    band: np.ndarray
    band_error: float
    below_band_error: float
    valid_from: float
    horizon: int
    horizon_error: float
    dc_acceleration: float
    tol: float
    settings: dict = field(default_factory=dict)

    @property
    def trusted(self) -> bool:
        """The in-band error is within the tolerance."""
        return bool(self.band_error <= self.tol)

    def as_dict(self) -> dict:
        """The numbers and the verdict, as design files and ``workbench identify`` store them."""
        return {"trusted": self.trusted, "band": self.band.tolist(),
                "band_error": self.band_error, "below_band_error": self.below_band_error,
                "valid_from": self.valid_from, "horizon": self.horizon,
                "horizon_error": self.horizon_error, "dc_acceleration": self.dc_acceleration,
                "tol": self.tol}

    @property
    def near_dc_mode(self) -> bool:
        """The inertance's static gain is not ~0: position is lost at low frequency."""
        return bool(self.dc_acceleration > DC_ACCELERATION_LIMIT)

    def describe(self) -> str:
        """A few lines for a person: the errors, the band and what they mean."""
        lo, hi = self.band
        horizon = (f"{_pct(self.horizon_error)} over {self.horizon} samples (the fitted "
                   f"residual covers only n + 1 Markov parameters)" if self.horizon > 0 else
                   "no long-horizon comparison (the model is unstable)")
        lines = [f"compliance error {_pct(self.band_error)} in the command band {lo:.3g}-"
                 f"{hi:.3g} rad/s, {_pct(self.below_band_error)} in the two decades below, "
                 + horizon]
        if self.near_dc_mode:
            lines.append(f"the acceleration has a static gain {self.dc_acceleration:.2g} of its "
                         f"peak (a mode close to DC): position cannot be recovered from "
                         f"acceleration at low frequency")
        if self.valid_from == np.inf:
            lines.append("position is wrong down to the bottom of the command band")
        elif self.valid_from > 0:
            lines.append(f"position is valid only above {self.valid_from:.3g} rad/s "
                         f"(error <= {_pct(self.tol)} from there up to the band)")
        if self.trusted:
            lines.append(f"trusted for design: in-band error <= {_pct(self.tol)}")
        else:
            lines.append(f"NOT trusted: in-band error > {_pct(self.tol)}; a design on it tracks "
                         f"a wrong position (design refuses it unless told otherwise)")
        return "; ".join(lines) + "."

    def __repr__(self) -> str:
        return (f"ComplianceCheck(trusted={self.trusted}, band_error={self.band_error:.3g}, "
                f"below_band_error={self.below_band_error:.3g}, "
                f"valid_from={self.valid_from:.3g}, horizon={self.horizon}, "
                f"horizon_error={self.horizon_error:.3g}, "
                f"dc_acceleration={self.dc_acceleration:.3g})")


def _pct(x: float) -> str:
    return f"{100 * x:.3g} %"


def command_band(W_r, ts: float) -> np.ndarray:
    """``[ω_lo, ω_hi]`` (rad/s) where ``σ̄(W_r(e^{jω t_s}))`` is within 3 dB of its peak.

    Parameters
    ----------
    W_r : control.StateSpace
        The design's reference model (discrete, sampling time `ts`).
    ts : float
        Sampling time (s).

    Returns
    -------
    (2,) ndarray
    """
    w = np.logspace(-7, 0, 1401) * np.pi / ts
    mag = _sigma_max(_freq(W_r.A, W_r.B, W_r.C, W_r.D, w, ts))
    inside = np.nonzero(mag >= mag.max() / np.sqrt(2))[0]
    return np.array([w[inside[0]], w[inside[-1]]])


def check_compliance(inertance, compliance, *, W_r=None, tol: float = DEFAULT_COMPLIANCE_TOL,
                     horizon: int | None = None) -> ComplianceCheck:
    """Measure a compliance against the double integral of its inertance (module docstring).

    Parameters
    ----------
    inertance : InertanceModel or Plant
        Anything with ``A, B, C_acc, D_acc, ts``.
    compliance : ComplianceModel or (p, n) array_like
        The compliance (its ``C_pos``) in the inertance's state basis.
    W_r : control.StateSpace, optional
        The reference model whose band is checked; default the paper's (5.14) at the model's
        sampling time.
    tol : float
        Largest in-band relative error called trusted.
    horizon : int, optional
        Markov parameters compared (default: the slowest mode's 1 % settling time, clipped to
        1 000 … 20 000).

    Returns
    -------
    ComplianceCheck
    """
    from .filters import paper_reference_filter

    A, B = np.asarray(inertance.A, float), np.asarray(inertance.B, float)
    C_acc, D_acc = np.asarray(inertance.C_acc, float), np.asarray(inertance.D_acc, float)
    ts = float(inertance.ts)
    C_pos = np.asarray(getattr(compliance, "C_pos", compliance), dtype=float)
    n, p = A.shape[0], C_acc.shape[0]
    if C_pos.shape != (p, n):
        raise InputError(f"the compliance's C_pos should be {p} x {n} (the inertance's outputs "
                         f"x states); got {C_pos.shape}.")
    if not (isinstance(tol, (int, float)) and tol > 0):
        raise InputError(f"tol should be a positive number; got {tol!r}.")
    W_r = paper_reference_filter(p, ts) if W_r is None else W_r
    rho = float(np.max(np.abs(np.linalg.eigvals(A))))
    if horizon is None:
        settle = np.log(100.0) / max(-np.log(rho), 1e-12) if rho < 1 else np.inf
        horizon = int(np.clip(np.ceil(settle), 1000, 20000))
    A_c, B_c, C_c, D_c, reference = _reference(inertance, A, B, C_acc, D_acc, ts)
    if rho < 1:  # impulse responses C A^k B, k < horizon: the compliance's and the reference's
        from .identification import markov_parameters

        h_comp = markov_parameters(control.ss(A, B, C_pos, 0 * D_acc, ts), horizon + 1)[1:]
        h_ref = markov_parameters(control.ss(A_c, B_c, C_c, D_c, ts), horizon + 1)[1:]
        ref_norm = max(float(np.linalg.norm(h_ref)), 1e-300)
        horizon_error = float(np.linalg.norm(h_comp - h_ref)) / ref_norm
    else:  # an unstable model: its impulse response has no long-horizon comparison
        horizon, horizon_error = 0, float("nan")
    band = command_band(W_r, ts)

    def rel_error(w):
        g_comp = _freq(A, B, C_pos, np.zeros_like(D_acc), w, ts)
        g_ref = _freq(A_c, B_c, C_c, D_c, w, ts)
        return _sigma_max(g_comp - g_ref) / np.maximum(_sigma_max(g_ref), 1e-300)

    band_error = float(np.max(rel_error(np.logspace(np.log10(band[0]), np.log10(band[1]),
                                                    60))))
    # Below the band, down to 1e-7 of the Nyquist frequency (20 points a decade): the two
    # decades under the band, and the lowest frequency from which the error stays <= tol.
    lowest = LOWEST_FREQUENCY * np.pi / ts
    decades = max(np.log10(band[0] / lowest), 0.0)
    w_low = np.logspace(np.log10(band[0]) - decades, np.log10(band[0]),
                        int(20 * decades) + 2)
    err_low = rel_error(w_low)
    below = float(np.max(err_low[w_low >= band[0] / 100]))
    bad = np.nonzero(err_low > tol)[0]
    if not bad.size:
        valid_from = 0.0
    elif bad[-1] + 1 < w_low.size:
        valid_from = float(w_low[bad[-1] + 1])
    else:  # wrong at the bottom of the band already
        valid_from = float("inf")
    w_all = np.logspace(-6, 0, 601) * np.pi / ts
    g_acc = _sigma_max(_freq(A, B, C_acc, D_acc, w_all, ts))
    g_dc = _sigma_max(C_acc @ np.linalg.solve(np.eye(n) - A, B)[None] + D_acc[None])[0] \
        if rho < 1 else np.inf
    dc_acc = float(g_dc / max(g_acc.max(), 1e-300))
    return ComplianceCheck(band=band, band_error=band_error, below_band_error=below,
                           valid_from=valid_from,
                           horizon=horizon, horizon_error=horizon_error, dc_acceleration=dc_acc,
                           tol=float(tol), settings={"reference": reference})


def _reference(model, A, B, C_acc, D_acc, ts):
    """The position the inertance implies: ZOH samples of ``G_acc(s) / s²``, and its name.

    With the continuous-time model ``(A_ct, B_ct) = (logm(A)/t_s, …)`` the double integral of
    the acceleration is the (n + 2p)-state system ``ẋ = A_ct x + B_ct u``, ``q̇₁ = C_acc x +
    D_acc u``, ``q̇₂ = q₁``, sampled by zero-order hold: exact for a force held between samples.
    Without a real logarithm of A (an eigenvalue on the negative real axis), the sampled
    cascade with the ZOH double integrator (3.13) stands in (O((ω t_s)²) at low frequency).
    """
    import scipy.signal

    from .compliance import cascade, continuous_model
    from .errors import AssumptionError

    n, p, m = A.shape[0], C_acc.shape[0], B.shape[1]
    try:
        A_ct, B_ct = continuous_model(model)
    except AssumptionError:
        A_c, B_c, C_c = cascade(model, "zoh")
        return (A_c, B_c, C_c, np.zeros((p, m)),
                "ZOH double integrator (3.13) after the sampled inertance")
    Z = np.zeros
    A_aug = np.block([[A_ct, Z((n, 2 * p))],
                      [C_acc, Z((p, 2 * p))],
                      [Z((p, n)), np.eye(p), Z((p, p))]])
    B_aug = np.vstack([B_ct, D_acc, Z((p, m))])
    C_aug = np.hstack([Z((p, n + p)), np.eye(p)])
    A_d, B_d, *_ = scipy.signal.cont2discrete((A_aug, B_aug, C_aug, Z((p, m))), ts, method="zoh")
    return (A_d, B_d, C_aug, Z((p, m)),
            "ZOH samples of G_acc(s)/s^2 (the continuous-time inertance, logm(A)/ts)")


def _freq(A, B, C, D, w, ts):
    """Frequency response ``C (zI − A)⁻¹ B + D`` at ``z = e^{jω t_s}``, shape (len(w), p, m)."""
    A, B, C, D = (np.asarray(M, dtype=float) for M in (A, B, C, D))
    z = np.exp(1j * np.asarray(w) * ts)
    n = A.shape[0]
    X = np.linalg.solve(z[:, None, None] * np.eye(n) - A, np.broadcast_to(B, (z.size, *B.shape)))
    return C @ X + D


def _sigma_max(G) -> np.ndarray:
    return np.linalg.norm(G, ord=2, axis=(-2, -1))
