"""The compliance from the identified inertance, (3.11)–(3.24), Fig. 3.

The identified inertance is cascaded with a double integrator G_dint (3.12) and an output matrix
:math:`C_{pos,id}` is fitted so that ``(A_id, B_id, C_pos,id)`` reproduces the first Markov
parameters of the cascade (3.21)–(3.23).  Two double integrators are offered:

- ``"zoh"`` (default): the realization (3.13), the zero-order-hold double integrator
  :math:`t_s^2 (z + 1) / (2 (z - 1)^2)`;
- ``"printed"``: the transfer function printed in (3.11), :math:`t_s^2 / (z - 1)^2`.
  NOTES §2 item 4: the paper prints (3.11) and (3.13) as the same system; they are not.

The least-squares solution of :math:`C G = F` is :math:`C = F G^\\dagger` (NOTES §2 item 5; the
printed (3.24), :math:`(G^\\dagger F)^T`, is dimensionally inconsistent).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control
import numpy as np

from ._validation import as_int
from .errors import InputError
from .identification import InertanceModel

__all__ = ["ComplianceModel", "compliance_from_inertance", "double_integrator",
           "COMPLIANCE_METHODS"]

COMPLIANCE_METHODS = ("zoh", "printed")


@dataclass(frozen=True, repr=False)
class ComplianceModel:
    """An identified compliance (3.19): ``(A, B, C_pos)`` with zero feedthrough.

    Attributes
    ----------
    A, B : ndarray
        The identified inertance's A_id, B_id.
    C_pos : (p, n) ndarray
        The fitted position output matrix (3.24), corrected.
    ts : float
        Sampling time.
    method : str
        ``"zoh"`` or ``"printed"``, the double integrator used.
    horizon : int
        Number of Markov parameters fitted.
    fit_residual : float
        Relative residual ``‖C_pos G − F‖_F / ‖F‖_F`` of the fit (3.22).
    """

    A: np.ndarray
    B: np.ndarray
    C_pos: np.ndarray
    ts: float
    method: str
    horizon: int
    fit_residual: float
    settings: dict = field(default_factory=dict)

    @property
    def compliance(self) -> control.StateSpace:
        """The identified compliance (3.19) as a `control.StateSpace`."""
        p, m = self.C_pos.shape[0], self.B.shape[1]
        return control.ss(self.A, self.B, self.C_pos, np.zeros((p, m)), self.ts)

    def __repr__(self) -> str:
        return (f"ComplianceModel(method={self.method!r}, horizon={self.horizon}, "
                f"fit_residual={self.fit_residual:.3e}, n={self.A.shape[0]}, ts={self.ts:g} s)")


def double_integrator(p: int, ts: float, method: str = "zoh") -> control.StateSpace:
    """The p×p double integrator G_dint of (3.11)/(3.13), 2p states.

    ``"zoh"`` is (3.13): ``A = [[1, ts], [0, 1]]``, ``B = [ts²/2; ts]``, ``C = [1, 0]`` per channel.
    ``"printed"`` realizes (3.11), ``ts²/(z−1)²``: same A and C, ``B = [0; ts]``.
    """
    if method not in COMPLIANCE_METHODS:
        raise InputError(f"method should be one of {COMPLIANCE_METHODS}; got {method!r}.")
    a = np.array([[1.0, ts], [0.0, 1.0]])
    b = np.array([[ts**2 / 2], [ts]]) if method == "zoh" else np.array([[0.0], [ts]])
    c = np.array([[1.0, 0.0]])
    eye = np.eye(p)
    return control.ss(np.kron(eye, a), np.kron(eye, b), np.kron(eye, c), np.zeros((p, p)), ts)


def compliance_from_inertance(model: InertanceModel, *, method: str = "zoh",
                              horizon: int | None = None) -> ComplianceModel:
    """Fit the compliance output matrix from the identified inertance.

    Implements (3.11)–(3.24): build the cascade (3.14)–(3.15), take its Markov parameters F and
    those of ``(A_id, B_id)``, G (3.23), and solve ``C_pos,id G = F`` in the least-squares sense.

    Parameters
    ----------
    model : InertanceModel
        The identified inertance (or anything with ``A, B, C_acc, D_acc, ts``).
    method : {"zoh", "printed"}, keyword-only
        The double integrator, see the module docstring.
    horizon : int, keyword-only
        Number of Markov parameters fitted; the paper uses n + 1 (the default).

    Returns
    -------
    ComplianceModel
    """
    A, B, C, D, ts = model.A, model.B, model.C_acc, model.D_acc, model.ts
    n, m = B.shape
    p = C.shape[0]
    h = n + 1 if horizon is None else as_int(horizon, "horizon", minimum=1)
    if h * m < n:
        raise InputError(f"horizon {h} gives {h * m} columns for {n} states; C_pos is not "
                         f"determined. Use horizon >= {-(-n // m)}.")
    dint = double_integrator(p, ts, method)
    # Cascade (3.14)-(3.15): inertance, then double integrator.
    A_c = np.block([[A, np.zeros((n, 2 * p))], [dint.B @ C, dint.A]])
    B_c = np.vstack([B, dint.B @ D])
    C_c = np.hstack([np.zeros((p, n)), dint.C])
    F = np.empty((p, h * m))
    G = np.empty((n, h * m))
    xc, xg = B_c.copy(), B.copy()
    for i in range(h):
        F[:, i * m:(i + 1) * m] = C_c @ xc
        G[:, i * m:(i + 1) * m] = xg
        xc, xg = A_c @ xc, A @ xg
    # C G = F in the least-squares sense: C = F G^+ (via lstsq on G^T C^T = F^T).
    C_pos = np.linalg.lstsq(G.T, F.T, rcond=None)[0].T
    resid = float(np.linalg.norm(C_pos @ G - F) / np.linalg.norm(F))
    return ComplianceModel(A=A.copy(), B=B.copy(), C_pos=C_pos, ts=ts, method=method, horizon=h,
                           fit_residual=resid, settings=dict(method=method, horizon=h))
