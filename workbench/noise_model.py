"""A noise model for the identified inertance: the Kalman gain of its innovations form.

The subspace step gives the deterministic part ``(A, B, C_acc, D_acc, v)``.  What it leaves,
the simulation residual ``e = y − ŷ``, is modelled as the output of a stochastic system with
the same A and C (the innovations form ``x⁺ = A x + B u + K ε``, ``y = C x + D u + v + ε``),
as SLICOT's IB01BD does from the subspace covariances (Van Overschee & De Moor 1996, Ch. 3):

1. the residual's sample autocovariances ``Λ_j = E[e(k + j) e(k)ᵀ]``, j = 0 … L;
2. ``G`` from ``Λ_j = C A^(j−1) G`` (j ≥ 1) by least squares;
3. the forward Riccati equation ``P = A P Aᵀ + (G − A P Cᵀ)(Λ₀ − C P Cᵀ)⁻¹(G − A P Cᵀ)ᵀ``
   (scipy's DARE with ``X = −P``), then ``K = (G − A P Cᵀ)(Λ₀ − C P Cᵀ)⁻¹`` and the
   innovation covariance ``Λ₀ − C P Cᵀ``.

The result is accepted only if the covariance sequence is positive real in the sense that
matters: the innovation covariance is positive definite and ``A − K C`` is stable.  Otherwise
the two-stage method of Hannan and Rissanen is tried: a long autoregression of the residual
estimates the innovations ε̂, and ``e(k) = Σ_j C A^(j−1) K ε̂(k − j) + ε(k)`` is linear in K.
If neither gives a stable predictor there is no noise model and one-step prediction is not
offered (a clear :class:`NumericalError`, never a gain that makes the predictor diverge).

References
----------
P. Van Overschee, B. De Moor, *Subspace Identification for Linear Systems*, Kluwer, 1996.
E. J. Hannan, J. Rissanen, "Recursive estimation of mixed autoregressive-moving average
order", Biometrika 69(1), 81–94, 1982.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from .errors import NumericalError

__all__ = ["kalman_gain", "one_step_prediction"]


def kalman_gain(A, C, residual, *, lags: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(K, R_e)``: the innovations-form Kalman gain and innovation covariance.

    Parameters
    ----------
    A : (n, n) array_like
        The identified state matrix.
    C : (p, n) array_like
        The identified output matrix.
    residual : (N, p) array_like
        The simulation residual of the identified model on its record.
    lags : int, optional
        Autocovariance lags used (default ``max(2 n, 10)``).

    Returns
    -------
    tuple of ndarray
        ``K`` (n, p) and ``R_e`` (p, p).

    Raises
    ------
    NumericalError
        If the covariances admit no stable predictor (see the module docstring).
    """
    A, C = np.asarray(A, float), np.asarray(C, float)
    e = np.asarray(residual, float)
    e = e - e.mean(axis=0)
    n = A.shape[0]
    L = max(2 * n, 10) if lags is None else int(lags)
    N = e.shape[0]
    if N < 4 * L:
        raise NumericalError(f"{N} residual samples are too few for a noise model from {L} "
                             f"autocovariance lags.")
    try:
        return _covariance_gain(A, C, e, L)
    except NumericalError as first:
        try:
            return _two_stage_gain(A, C, e, L)
        except NumericalError as second:
            raise NumericalError(f"{first} The two-stage fit fails too: {second}") from None


def _covariance_gain(A, C, e, L):
    """Steps 1-3 of the module docstring (the stochastic realization)."""
    n, p, N = A.shape[0], C.shape[0], e.shape[0]
    lam = np.array([e[j:].T @ e[:N - j] / N for j in range(L + 1)])  # (L+1, p, p)
    from .identification import _powers

    obs = _powers(A, C, L).reshape(L * p, n)  # [C; C A; …; C A^(L−1)]
    G = np.linalg.lstsq(obs, lam[1:].reshape(L * p, p), rcond=None)[0]  # (n, p)
    lam0 = (lam[0] + lam[0].T) / 2
    try:
        X = scipy.linalg.solve_discrete_are(A.T, C.T, np.zeros((n, n)), lam0, s=G)
    except (np.linalg.LinAlgError, ValueError) as err:
        raise NumericalError(f"no noise model: the residual covariances give no Riccati "
                             f"solution ({' '.join(str(err).split())[:120]}).") from None
    P = -X
    R_e = lam0 - C @ P @ C.T
    R_e = (R_e + R_e.T) / 2
    if not np.all(np.isfinite(P)) or np.min(np.linalg.eigvalsh(R_e)) <= 0:
        raise NumericalError("no noise model: the innovation covariance Λ₀ − C P Cᵀ is not "
                             "positive definite (the residual is not the output of a stable "
                             "stochastic system with this A and C).")
    K = np.linalg.solve(R_e, (G - A @ P @ C.T).T).T
    rho = float(np.max(np.abs(np.linalg.eigvals(A - K @ C))))
    if not rho < 1:
        raise NumericalError(f"no noise model: the predictor A − K C would not be stable "
                             f"(spectral radius {rho:.6f}).")
    return K, R_e


def _two_stage_gain(A, C, e, L):
    """Hannan–Rissanen: innovations from a long autoregression, then K by least squares."""
    from .identification import _shared_regressors

    n, p, N = A.shape[0], C.shape[0], e.shape[0]
    order = 2 * L
    lagged = np.hstack([e[order - i:N - i] for i in range(1, order + 1)])  # (N - order, p·order)
    coef = np.linalg.lstsq(lagged, e[order:], rcond=None)[0]
    eps = np.zeros_like(e)
    eps[order:] = e[order:] - lagged @ coef
    # e(k) - ε̂(k) = C A^k x0 + Σ_{j<k} C A^(k-1-j) K ε̂(j): the regressors of x0 and vec(K).
    Phi = _shared_regressors(A, C, eps).reshape(N * p, -1)
    theta = np.linalg.lstsq(Phi, (e - eps).ravel(), rcond=None)[0]
    K = theta[n:].reshape((n, p), order="F")
    rho = float(np.max(np.abs(np.linalg.eigvals(A - K @ C))))
    if not rho < 1:
        raise NumericalError(f"the predictor A − K C would not be stable (spectral radius "
                             f"{rho:.6f}).")
    innov = eps[order:]
    R_e = innov.T @ innov / innov.shape[0]
    return K, (R_e + R_e.T) / 2


def one_step_prediction(model, K, u, y) -> np.ndarray:
    """One-step-ahead prediction ``ŷ(k | k − 1)`` of the innovations-form predictor.

    ``x̂⁺ = A x̂ + B u + K (y − C x̂ − D u − v)``, ``ŷ = C x̂ + D u + v``, started at x̂ = 0 (it
    forgets the start at the rate of ``A − K C``).

    Parameters
    ----------
    model : InertanceModel
        Anything with ``A, B, C_acc, D_acc, v``.
    K : (n, p) array_like
        The Kalman gain.
    u, y : (N, m), (N, p) ndarray
        The record.

    Returns
    -------
    (N, p) ndarray
    """
    from .identification import simulate_output

    A, B, C, D = (np.asarray(M, float) for M in (model.A, model.B, model.C_acc, model.D_acc))
    K = np.asarray(K, float)
    v = np.asarray(model.v, float)
    p = C.shape[0]
    # Inputs [u, y, 1]: x̂⁺ = (A − K C) x̂ + (B − K D) u + K y − K v.
    B_p = np.hstack([B - K @ D, K, -(K @ v)[:, None]])
    D_p = np.hstack([D, np.zeros((p, p)), v[:, None]])
    w = np.hstack([u, y, np.ones((u.shape[0], 1))])
    n = A.shape[0]
    return simulate_output(A - K @ C, B_p, C, D_p, np.zeros(p), np.zeros(n), w)
