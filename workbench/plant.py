"""The true plant: a force-actuated mechanical system sampled by zero-order hold, (5.1)–(5.13).

The continuous-time model is :math:`M\\ddot q + C\\dot q + K q = F u` with state
:math:`x = [q^T\\; \\dot q^T]^T`, an accelerometer and a position output on every mass:

.. math::

    \\dot x = A_{ct} x + B_{ct} u,\\qquad
    y_{acc} = C_{acc} x + D_{acc} u + v,\\qquad y_{pos} = C_{pos} x,

with :math:`A_{ct} = [[0, I], [-M^{-1}K, -M^{-1}C]]`, :math:`B_{ct} = [0; M^{-1}F]`,
:math:`C_{acc} = [-M^{-1}K, -M^{-1}C]`, :math:`D_{acc} = M^{-1}F`, :math:`C_{pos} = [I, 0]`.
Sampling with a zero-order hold on u (5.13) keeps the output matrices, since the outputs are
sampled, not averaged.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control
import numpy as np
import scipy.linalg
import scipy.signal

from ._results import Result
from ._validation import as_matrix, as_positive_scalar
from .errors import AssumptionError

__all__ = ["Plant", "mechanical_plant", "two_mass_plant"]


@dataclass(frozen=True, repr=False, eq=False)
class Plant(Result):
    """A sampled mechanical plant with accelerometer and position outputs.

    Attributes
    ----------
    A, B : (n, n), (n, m) ndarray
        ZOH-sampled dynamics (5.10), (5.13).
    C_acc, D_acc : (p, n), (p, m) ndarray
        Accelerometer output (5.11) (without the bias v).
    C_pos : (p, n) ndarray
        Position output (5.12).
    ts : float
        Sampling time in seconds.
    A_ct, B_ct : ndarray
        The continuous-time model (5.3), (5.5).
    parameters : dict
        The physical parameters the plant was built from.
    """

    A: np.ndarray
    B: np.ndarray
    C_acc: np.ndarray
    D_acc: np.ndarray
    C_pos: np.ndarray
    ts: float
    A_ct: np.ndarray
    B_ct: np.ndarray
    parameters: dict = field(default_factory=dict)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.C_acc.shape[0]

    @property
    def inertance(self) -> control.StateSpace:
        """Force → acceleration, :math:`G_{inrt}` of (2.4), without bias."""
        return control.ss(self.A, self.B, self.C_acc, self.D_acc, self.ts)

    @property
    def compliance(self) -> control.StateSpace:
        """Force → position, :math:`G_{comp}` of (2.4)."""
        return control.ss(self.A, self.B, self.C_pos, np.zeros_like(self.D_acc), self.ts)

    def continuous_poles(self) -> np.ndarray:
        """Eigenvalues of :math:`A_{ct}` in rad/s, sorted by imaginary part then real part."""
        return np.sort_complex(np.linalg.eigvals(self.A_ct))

    def natural_frequencies_hz(self) -> np.ndarray:
        """Undamped natural frequencies in Hz, one per mode, ascending."""
        w = np.abs(self.continuous_poles())
        return np.unique(np.round(w / (2 * np.pi), 12))

    def _repr_html_(self) -> str:
        from .reporting import html_repr

        return html_repr(self)

    def __repr__(self) -> str:
        f = ", ".join(f"{v:.3g}" for v in self.natural_frequencies_hz())
        rho = max(abs(np.linalg.eigvals(self.A)))
        return (f"Plant(n={self.n_states}, m={self.n_inputs}, p={self.n_outputs}, "
                f"ts={self.ts:g} s, modes=[{f}] Hz, spectral radius={rho:.9f})")


def mechanical_plant(M, C, K, F, ts: float, *, parameters: dict | None = None) -> Plant:
    """Sample :math:`M\\ddot q + C\\dot q + K q = F u` by zero-order hold.

    Parameters
    ----------
    M, C, K : (q, q) array_like
        Mass (symmetric positive definite), damping and stiffness matrices.
    F : (q, m) array_like
        Force input matrix.
    ts : float
        Sampling time in seconds, > 0.
    parameters : dict, optional
        Physical parameters recorded on the result.

    Returns
    -------
    Plant
        With an accelerometer and a position output on every mass (p = q).

    Raises
    ------
    InputError
        On malformed matrices or ``ts <= 0``.
    AssumptionError
        If M is not symmetric positive definite, or the plant is not asymptotically stable (the
        method of the paper requires a stable plant).
    """
    M = as_matrix(M, "M", square=True)
    q = M.shape[0]
    C = as_matrix(C, "C", shape=(q, q))
    K = as_matrix(K, "K", shape=(q, q))
    F = as_matrix(F, "F", shape=(q, None))
    ts = as_positive_scalar(ts, "ts")
    if not np.allclose(M, M.T, rtol=1e-12, atol=0.0):
        raise AssumptionError("M symmetric", "Mass matrix M should be symmetric.")
    try:
        np.linalg.cholesky(M)
    except np.linalg.LinAlgError as err:
        raise AssumptionError("M > 0", "Mass matrix M should be positive definite.") from err
    m = F.shape[1]
    Minv = np.linalg.inv(M)
    I, Z = np.eye(q), np.zeros((q, q))
    A_ct = np.block([[Z, I], [-Minv @ K, -Minv @ C]])
    B_ct = np.vstack([np.zeros((q, m)), Minv @ F])
    C_acc = A_ct[q:, :].copy()
    D_acc = B_ct[q:, :].copy()
    C_pos = np.hstack([I, Z])
    eig = np.linalg.eigvals(A_ct)
    if np.max(eig.real) >= 0:
        raise AssumptionError(
            "asymptotically stable",
            f"The plant should be asymptotically stable; A_ct has an eigenvalue with real part "
            f"{np.max(eig.real):.3g} >= 0 (add damping or check K and C).")
    A, B, *_ = scipy.signal.cont2discrete((A_ct, B_ct, C_pos, np.zeros((q, m))), ts, method="zoh")
    return Plant(A=A, B=B, C_acc=C_acc, D_acc=D_acc, C_pos=C_pos, ts=ts, A_ct=A_ct, B_ct=B_ct,
                 parameters=dict(parameters or {}))


def two_mass_plant(*, m1: float = 1.0, m2: float = 1.0, k1: float = 1.0, k2: float = 1.0,
                   c1: float = 0.1, c2: float = 0.1, ts: float = 1e-3) -> Plant:
    """The paper's two-mass system (5.1)–(5.13), Fig. 4.

    Mass m1 is tied to the ground by (k1, c1) and to m2 by (k2, c2).  Force u1 acts between the
    masses (−u1 on m1, +u1 on m2), u2 acts on m2 alone, as in (5.1)–(5.2).  The defaults are the
    workbench's choice (the paper gives no values; NOTES §1): modes near 0.10 and 0.26 Hz, inside
    the 0.1–1 Hz command band, sampled at 1 kHz.

    Parameters
    ----------
    m1, m2 : float
        Masses (kg).
    k1, k2 : float
        Spring constants (N/m): k1 ties m1 to the ground, k2 joins the masses.
    c1, c2 : float
        Damping coefficients (N s/m), beside k1 and k2.
    ts : float
        Sampling time (s).
    """
    for name, val in dict(m1=m1, m2=m2, k1=k1, k2=k2, ts=ts).items():
        as_positive_scalar(val, name)
    for name, val in dict(c1=c1, c2=c2).items():
        as_positive_scalar(val, name, allow_zero=True)
    M = np.diag([m1, m2])
    K = np.array([[k1 + k2, -k2], [-k2, k2]])
    Cd = np.array([[c1 + c2, -c2], [-c2, c2]])
    F = np.array([[-1.0, 0.0], [1.0, 1.0]])
    params = dict(m1=m1, m2=m2, k1=k1, k2=k2, c1=c1, c2=c2, ts=ts)
    return mechanical_plant(M, Cd, K, F, ts, parameters=params)

