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
from ._validation import as_matrix, as_positive_scalar, require_plant
from .errors import AssumptionError, InputError

__all__ = ["Plant", "mechanical_plant", "two_mass_plant", "chain_plant", "perturbed_plant"]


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
        The physical parameters the plant was built from (with ``"builder"``, the function
        that built it, for :func:`perturbed_plant`).
    M, C, K, F : ndarray or None
        The mechanical matrices of :func:`mechanical_plant` (None for a plant made otherwise).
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
    M: np.ndarray | None = None
    C: np.ndarray | None = None
    K: np.ndarray | None = None
    F: np.ndarray | None = None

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


#: Relative margin of the stability test: an eigenvalue of A_ct counts as stable when its real
#: part is below ``-STABILITY_RTOL * max(1, ||A_ct||_2)``.  Round-off in the eigenvalues of a
#: matrix of norm a is about 1e-16 a, so a rigid-body or undamped mode lands within 1e-15 a of
#: the axis on either side; 1e-9 leaves six decades for that and still accepts a damping ratio
#: of 1e-8 on a mode of the largest frequency.
STABILITY_RTOL = 1e-9


def check_asymptotically_stable(A_ct) -> None:
    """Refuse a continuous-time state matrix with an eigenvalue within the margin of the axis.

    The one test of :func:`mechanical_plant` and :func:`workbench.simulate_experiment`: every
    eigenvalue needs a real part below ``-STABILITY_RTOL * max(1, ||A_ct||_2)``.

    Raises
    ------
    AssumptionError
        With the largest real part and the likely cause (rigid-body or undamped mode).
    """
    eig = np.linalg.eigvals(A_ct)
    margin = STABILITY_RTOL * max(1.0, float(np.linalg.norm(A_ct, 2)))
    if not np.max(eig.real) < -margin:
        raise AssumptionError(
            "asymptotically stable",
            f"The plant should be asymptotically stable: every eigenvalue of A_ct needs real part "
            f"< -{margin:.2g} (-{STABILITY_RTOL:g} x max(1, ||A_ct||), below which round-off "
            f"decides the sign); the largest is {np.max(eig.real):.3g}. A rigid-body mode (free "
            f"masses, K singular) or an undamped mode (C = 0) is not stable; add damping or "
            f"check K and C.")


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
    if q == 0 or F.shape[1] == 0:
        raise InputError(f"a mechanical plant needs at least one degree of freedom and one force; "
                         f"got M of shape {M.shape} and F of shape {F.shape}.")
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
    check_asymptotically_stable(A_ct)
    A, B, *_ = scipy.signal.cont2discrete((A_ct, B_ct, C_pos, np.zeros((q, m))), ts, method="zoh")
    return Plant(A=A, B=B, C_acc=C_acc, D_acc=D_acc, C_pos=C_pos, ts=ts, A_ct=A_ct, B_ct=B_ct,
                 parameters={"builder": "mechanical_plant", **(parameters or {})},
                 M=M, C=C, K=K, F=F)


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

    Returns
    -------
    Plant
    """
    for name, val in dict(m1=m1, m2=m2, k1=k1, k2=k2, ts=ts).items():
        as_positive_scalar(val, name)
    for name, val in dict(c1=c1, c2=c2).items():
        as_positive_scalar(val, name, allow_zero=True)
    M = np.diag([m1, m2])
    K = np.array([[k1 + k2, -k2], [-k2, k2]])
    Cd = np.array([[c1 + c2, -c2], [-c2, c2]])
    F = np.array([[-1.0, 0.0], [1.0, 1.0]])
    params = dict(builder="two_mass_plant", m1=m1, m2=m2, k1=k1, k2=k2, c1=c1, c2=c2, ts=ts)
    return mechanical_plant(M, Cd, K, F, ts, parameters=params)



def chain_plant(masses, springs, dampers, F=None, *, ts: float) -> Plant:
    """Masses in a line: spring and damper i join mass i − 1 to mass i (mass 1 to the ground).

    Parameters
    ----------
    masses, springs, dampers : (q,) array_like
        Masses (kg, > 0), spring constants (N/m, > 0) and damping coefficients (N s/m, ≥ 0).
    F : (q, m) array_like, optional
        Force input matrix (default: one force on each mass, ``F = I``).
    ts : float, keyword-only
        Sampling time (s).

    Returns
    -------
    Plant
        With parameters ``m1…, k1…, c1…`` for :func:`perturbed_plant` and
        :func:`~workbench.stability.plant_polytope`.
    """
    from ._validation import as_vector

    m_ = as_vector(masses, "masses")
    q = m_.size
    k_ = as_vector(springs, "springs", size=q)
    c_ = as_vector(dampers, "dampers", size=q)
    for i in range(q):
        as_positive_scalar(m_[i], f"masses[{i}]")
        as_positive_scalar(k_[i], f"springs[{i}]")
        as_positive_scalar(c_[i], f"dampers[{i}]", allow_zero=True)

    def ladder(x):
        out = np.diag(x + np.append(x[1:], 0.0))
        return out - np.diag(x[1:], 1) - np.diag(x[1:], -1)

    F = np.eye(q) if F is None else as_matrix(F, "F", shape=(q, None))
    params = {"builder": "chain_plant", **{f"m{i + 1}": float(v) for i, v in enumerate(m_)},
              **{f"k{i + 1}": float(v) for i, v in enumerate(k_)},
              **{f"c{i + 1}": float(v) for i, v in enumerate(c_)},
              "F": F.tolist(), "ts": ts}
    return mechanical_plant(np.diag(m_), ladder(c_), ladder(k_), F, ts, parameters=params)


def perturbed_plant(plant: Plant, factors: dict) -> Plant:
    """The plant rebuilt with some physical parameters multiplied by factors.

    Parameters
    ----------
    plant : Plant
        Made by :func:`two_mass_plant` or :func:`chain_plant` (parameters ``m1, k1, c1, …``),
        or by :func:`mechanical_plant` (then ``"M"``, ``"C"``, ``"K"`` scale a whole matrix and,
        for a diagonal M, ``"m1", "m2", …`` one mass).
    factors : dict
        ``{parameter name: factor}``, for example ``{"m1": 1.1, "k2": 0.9}``.

    Returns
    -------
    Plant

    Raises
    ------
    InputError
        For a name the plant has no parameter of, or a factor that is not positive.
    """
    import re

    from .errors import InputError

    require_plant(plant)
    params = dict(plant.parameters)
    builder = params.pop("builder", None)
    for name, f in factors.items():
        as_positive_scalar(f, f"factor of {name!r}")
    if builder in ("two_mass_plant", "chain_plant"):
        scalars = [k for k, v in params.items() if re.fullmatch(r"[mkc]\d+", k)]
        unknown = sorted(set(factors) - set(scalars))
        if unknown:
            raise InputError(f"the plant has no parameter(s) {unknown}; its physical "
                             f"parameters are {scalars}.")
        new = {k: params[k] * factors.get(k, 1.0) for k in scalars}
        if builder == "two_mass_plant":
            return two_mass_plant(**new, ts=plant.ts)
        q = sum(1 for k in new if k.startswith("m"))
        return chain_plant([new[f"m{i + 1}"] for i in range(q)],
                           [new[f"k{i + 1}"] for i in range(q)],
                           [new[f"c{i + 1}"] for i in range(q)], params["F"], ts=plant.ts)
    if plant.M is None:
        raise InputError("this plant carries no mechanical matrices (it was not made by "
                         "mechanical_plant, two_mass_plant or chain_plant): it cannot be "
                         "perturbed.")
    M, C, K = (np.array(X, dtype=float) for X in (plant.M, plant.C, plant.K))
    diagonal = np.array_equal(M, np.diag(np.diag(M)))
    allowed = ["M", "C", "K"] + ([f"m{i + 1}" for i in range(M.shape[0])] if diagonal else [])
    for name, f in factors.items():
        if name == "M":
            M = M * f
        elif name == "C":
            C = C * f
        elif name == "K":
            K = K * f
        elif name in allowed:
            i = int(name[1:]) - 1
            M[i, i] *= f
        else:
            raise InputError(f"the plant has no parameter {name!r}; a plant made by "
                             f"mechanical_plant takes {allowed}.")
    return mechanical_plant(M, C, K, plant.F, plant.ts, parameters=params)
