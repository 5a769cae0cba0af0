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

Two further methods go beyond the paper (NOTES §3):

- ``"continuous"``: the exact relation.  For force-actuated masses ``C_pos B_ct = 0``, so
  ``C_acc = C_pos A_ct²`` and ``C_pos = C_acc A_ct⁻²`` with ``A_ct = logm(A_id)/t_s``.
- ``"casadi"``: the Markov-parameter fit (3.21) as a constrained least-squares problem in
  CasADi (``Opti('conic')``, qpOASES): exact agreement of the first Markov parameters with the
  ZOH cascade, the continuous-time relation as a hard or weighted constraint, and linear
  constraints the user passes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control
import numpy as np

from ._choices import COMPLIANCE_METHODS
from ._results import Result
from ._validation import as_int
from .errors import AssumptionError, InputError
from .identification import InertanceModel, as_inertance_model

__all__ = ["ComplianceModel", "compliance_from_inertance", "double_integrator",
           "COMPLIANCE_METHODS"]

DOUBLE_INTEGRATORS = ("zoh", "printed")


@dataclass(frozen=True, repr=False, eq=False)
class ComplianceModel(Result):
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

    def _repr_html_(self) -> str:
        from .reporting import html_repr

        return html_repr(self)

    def __repr__(self) -> str:
        return (f"ComplianceModel(method={self.method!r}, horizon={self.horizon}, "
                f"fit_residual={self.fit_residual:.3e}, n={self.A.shape[0]}, ts={self.ts:g} s)")


def double_integrator(p: int, ts: float, method: str = "zoh") -> control.StateSpace:
    """The p×p double integrator G_dint of (3.11)/(3.13), 2p states.

    ``"zoh"`` is (3.13): ``A = [[1, ts], [0, 1]]``, ``B = [ts²/2; ts]``, ``C = [1, 0]`` per channel.
    ``"printed"`` realizes (3.11), ``ts²/(z−1)²``: same A and C, ``B = [0; ts]``.

    Parameters
    ----------
    p : int
        Number of channels.
    ts : float
        Sampling time (s).
    method : {"zoh", "printed"}
        (3.13) or (3.11).

    Returns
    -------
    control.StateSpace
        p decoupled double integrators.
    """
    if method not in DOUBLE_INTEGRATORS:
        raise InputError(f"method should be one of {DOUBLE_INTEGRATORS}; got {method!r}.")
    a = np.array([[1.0, ts], [0.0, 1.0]])
    b = np.array([[ts**2 / 2], [ts]]) if method == "zoh" else np.array([[0.0], [ts]])
    c = np.array([[1.0, 0.0]])
    eye = np.eye(p)
    return control.ss(np.kron(eye, a), np.kron(eye, b), np.kron(eye, c), np.zeros((p, p)), ts)


def cascade(model, method: str = "zoh") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A_c, B_c, C_c)`` of (3.14)–(3.15): the inertance, then the double integrator.

    Parameters
    ----------
    model : InertanceModel or Plant
        Anything with ``A, B, C_acc, D_acc, ts``.
    method : {"zoh", "printed"}
        The double integrator, (3.13) or (3.11).
    """
    A, B, C, D, ts = model.A, model.B, model.C_acc, model.D_acc, model.ts
    n, p = A.shape[0], C.shape[0]
    dint = double_integrator(p, ts, method)
    A_c = np.block([[A, np.zeros((n, 2 * p))], [dint.B @ C, dint.A]])
    B_c = np.vstack([B, dint.B @ D])
    C_c = np.hstack([np.zeros((p, n)), dint.C])
    return A_c, B_c, C_c


def _markov_data(model, method: str, h: int):
    """F (cascade Markov parameters) and G (those of (A_id, B_id)), (3.21)–(3.23)."""
    A, B, C = model.A, model.B, model.C_acc
    n, m = B.shape
    p = C.shape[0]
    A_c, B_c, C_c = cascade(model, method)
    F = np.empty((p, h * m))
    G = np.empty((n, h * m))
    xc, xg = B_c.copy(), B.copy()
    for i in range(h):
        F[:, i * m:(i + 1) * m] = C_c @ xc
        G[:, i * m:(i + 1) * m] = xg
        xc, xg = A_c @ xc, A @ xg
    return F, G


def continuous_model(model) -> tuple[np.ndarray, np.ndarray]:
    """``(A_ct, B_ct)`` of the identified inertance: ``logm(A)/t_s`` and the inverse of ZOH.

    Raises :class:`AssumptionError` when A has an eigenvalue on the closed negative real axis
    (no real logarithm) or at 1 (the ZOH relation cannot be inverted).

    Parameters
    ----------
    model : InertanceModel
        Anything with ``A``, ``B`` and ``ts`` (an identified model or a `Plant`).

    Returns
    -------
    tuple of ndarray
        ``(A_ct, B_ct)``.
    """
    import scipy.linalg

    A, B, ts = np.asarray(model.A, float), np.asarray(model.B, float), float(model.ts)
    lam = np.linalg.eigvals(A)
    bad = lam[(np.abs(lam.imag) <= 1e-12 * np.maximum(1, np.abs(lam))) & (lam.real <= 0)]
    if bad.size:
        raise AssumptionError(
            "no eigenvalue of A_id on the closed negative real axis",
            f"A has eigenvalue(s) {np.round(bad.real, 6).tolist()} on the closed negative real "
            "axis: it is not the sample of a real continuous-time system at this rate, so "
            "logm(A) has no real value (identify at a slower rate or with another order).")
    if np.min(np.abs(lam - 1)) < 1e-14:
        raise AssumptionError("no eigenvalue of A_id at 1",
                              "A has an eigenvalue at 1: the zero-order-hold relation "
                              "B = A_ct⁻¹(A − I) B_ct cannot be inverted.")
    L = scipy.linalg.logm(A)
    if np.abs(np.imag(L)).max() > 1e-9 * max(1.0, np.abs(L).max()):
        raise AssumptionError("real matrix logarithm", "logm(A) is not real.")
    A_ct = np.real(L) / ts
    B_ct = np.linalg.solve(A - np.eye(A.shape[0]), A_ct @ B)
    return A_ct, B_ct


def _continuous_c_pos(model, structure_tol: float):
    A_ct, B_ct = continuous_model(model)
    C_acc = np.asarray(model.C_acc, float)
    C_pos = np.linalg.solve((A_ct @ A_ct).T, C_acc.T).T
    # Structure check: C_pos B_ct = 0 for force-actuated masses (then D_acc = C_pos A_ct B_ct).
    scale = max(float(np.linalg.norm(C_pos) * np.linalg.norm(B_ct)), 1e-300)
    structure = float(np.linalg.norm(C_pos @ B_ct) / scale)
    if structure > structure_tol:
        raise AssumptionError(
            "C_pos B_ct = 0",
            f"C_pos B_ct = 0 fails: ‖C_pos B_ct‖ is {structure:.2e} of ‖C_pos‖‖B_ct‖ (> "
            f"{structure_tol:g}); the force does not act through accelerations alone in this "
            "model (a force-actuated mass system has C_pos B_ct = 0).")
    d_resid = float(np.linalg.norm(C_pos @ A_ct @ B_ct - model.D_acc)
                    / max(float(np.linalg.norm(model.D_acc)), 1e-300))
    return C_pos, {"structure_residual": structure, "D_acc_residual": d_resid}


def compliance_from_inertance(model: InertanceModel, *, method: str = "zoh",
                              horizon: int | None = None, structure_tol: float = 1e-6,
                              exact_markov: int = 0, continuous: str | None = "hard",
                              continuous_weight: float = 1.0, weights=None,
                              linear_constraints=(), qp_solver: str = "qpoases"
                              ) -> ComplianceModel:
    """Fit the compliance output matrix from the identified inertance.

    Implements (3.11)–(3.24): build the cascade (3.14)–(3.15), take its Markov parameters F and
    those of ``(A_id, B_id)``, G (3.23), and solve ``C_pos,id G = F`` in the least-squares sense.

    Parameters
    ----------
    model : InertanceModel, Plant or control.StateSpace
        The identified inertance (anything with ``A, B, C_acc, D_acc, ts``, or a discrete
        `control.StateSpace` force → acceleration).
    method : {"zoh", "printed", "continuous", "casadi"}, keyword-only
        The double integrator of the paper's fit, the exact continuous relation, or the
        CasADi constrained fit (see the module docstring).
    horizon : int, keyword-only
        Number of Markov parameters fitted; the paper uses n + 1 (the default).
    structure_tol : float, keyword-only
        ``"continuous"``: largest accepted ``‖C_pos B_ct‖ / (‖C_pos‖ ‖B_ct‖)``.
    exact_markov : int, keyword-only
        ``"casadi"``: number of leading Markov parameters matched exactly (default 0).  The
        cascade's first Markov parameter ``t_s² D_acc / 2`` differs from the true
        ``C_pos B`` by O(t_s³), so matching it exactly costs accuracy (measured: error 5.3e-5
        with it, the same as the unconstrained fit).
    continuous : {"hard", "weighted", None}, keyword-only
        ``"casadi"``: the relation ``C_pos A_ct² = C_acc`` as an equality (default; it fixes
        C_pos alone, measured error 1e-10 on the paper's noise-free data against 5e-5 for the
        plain fit), as a penalty with `continuous_weight`, or not at all (then the fit equals
        the closed-form least squares, to 1e-15).
    weights : (horizon,) array_like, keyword-only
        ``"casadi"``: weight of each Markov parameter in the residual (default ones).
    linear_constraints : sequence of (M, N, sense, b), keyword-only
        ``"casadi"``: constraints ``M @ C_pos @ N  sense  b`` with sense ``"=="``, ``"<="`` or
        ``">="``; for example the sign of the static compliance
        ``C_pos (I − A)⁻¹ B`` (``N = inv(I − A) @ B``).
    qp_solver : str, keyword-only
        ``"casadi"``: the conic solver plugin: ``"qpoases"`` (default), ``"highs"``,
        ``"osqp"``.  ``"daqp"`` returned success while ignoring an active inequality in the
        tests, so it is not the default.

    Returns
    -------
    ComplianceModel
    """
    if method not in COMPLIANCE_METHODS:
        raise InputError(f"method should be one of {COMPLIANCE_METHODS}; got {method!r}.")
    if isinstance(model, control.StateSpace):
        model = as_inertance_model(model)
    A, B, ts = model.A, model.B, model.ts
    n, m = B.shape
    h = n + 1 if horizon is None else as_int(horizon, "horizon", minimum=1)
    if h * m < n and method in DOUBLE_INTEGRATORS + ("casadi",):
        raise InputError(f"horizon {h} gives {h * m} columns for {n} states; C_pos is not "
                         f"determined. Use horizon >= {-(-n // m)}.")
    F, G = _markov_data(model, "printed" if method == "printed" else "zoh", h)
    extra = {}
    if method in DOUBLE_INTEGRATORS:
        # C G = F in the least-squares sense: C = F G^+ (via lstsq on G^T C^T = F^T).
        C_pos = np.linalg.lstsq(G.T, F.T, rcond=None)[0].T
    elif method == "continuous":
        C_pos, extra = _continuous_c_pos(model, structure_tol)
    else:
        from .compliance_fit import casadi_fit

        C_pos, extra = casadi_fit(model, F, G, exact_markov=exact_markov, continuous=continuous,
                                  continuous_weight=continuous_weight, weights=weights,
                                  linear_constraints=linear_constraints, qp_solver=qp_solver)
    resid = float(np.linalg.norm(C_pos @ G - F) / np.linalg.norm(F))
    settings = dict(method=method, horizon=h, **extra)
    return ComplianceModel(A=A.copy(), B=B.copy(), C_pos=C_pos, ts=ts, method=method, horizon=h,
                           fit_residual=resid, settings=settings)
