"""The standard problem (2.14)–(2.18), Fig. 1, built by interconnection.

Signals (p accelerometers/positions, m forces):

- plant: ``x⁺ = A x + B u``, ``y_acc = C_acc x + D_acc u + v``, ``y_pos = C_pos x``;
- command model W_r: ``w_r → r``; bias model W_b: ``w_b → v``;
- backward-path filter G_bp: ``y_acc → ỹ_acc`` (2.6)–(2.8);
- performance ``z = [y_pos − r; E_u u]`` (2.10)–(2.11);
- measurement ``y = [ỹ_acc + ε w_ε,acc; r + ε w_ε,r]`` (2.9), (2.18).

The state is ``x̃ = [x; x_bp; x_r; x_b]`` and the exogenous input ``w = [w_r; w_b; w_ε]``
(2.13), with an optional force disturbance ``w_d`` appended (``force_noise``). The blocks of
(2.15) are read off the interconnection, not copied from the paper:

- ``variant="consistent"`` (default): the interconnection as it is (NOTES §2 items 1–2): the
  bias reaches x_bp through ``B_bp C_b`` and ``B_bp D_b``, and ε noise enters *both* measurement
  channels, so that the estimator Riccati equation has a stabilizing solution although
  G_bp(1) = 0 makes the ỹ_acc channel blind at z = 1.
- ``variant="as-printed"``: (2.16)–(2.18) as printed: those two blocks are zero and ε enters the
  r channel only.  The bias model then reaches ỹ_acc only through ``D_bp C_b`` and ``D_bp D_b``,
  bypassing G_bp's zero at z = 1, so this (inconsistent) model happens to keep the ỹ_acc channel
  noisy at z = 1 and its estimator is stabilizing.
- ``variant="printed-eps"``: the interconnection with item 1 corrected but ε on the r channel
  only, as printed in (2.18).  The ỹ_acc channel is then noise-free at z = 1 and the estimator
  Riccati equation has a closed-loop pole on the unit circle (NOTES §2 item 2).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control
import numpy as np

from ._choices import DEFAULT_E_U, DEFAULT_EPS, VARIANTS
from ._results import Result
from ._validation import as_discrete_system, as_matrix, as_positive_scalar
from .errors import InputError

__all__ = ["StandardProblem", "standard_problem", "VARIANTS", "DEFAULT_E_U", "DEFAULT_EPS"]



def _labels(prefix: str, n: int) -> list[str]:
    return [f"{prefix}[{i}]" for i in range(n)]


def _named(sys: control.StateSpace, name: str, inputs: list[str], outputs: list[str]
           ) -> control.StateSpace:
    return control.ss(sys.A, sys.B, sys.C, sys.D, sys.dt, inputs=inputs, outputs=outputs,
                      name=name)


@dataclass(frozen=True, repr=False, eq=False)
class StandardProblem(Result):
    """The augmented plant 𝒢 of (2.15) with its blocks and the LQG weights.

    Attributes
    ----------
    A, D1, B : ndarray
        𝒜, 𝒟₁, ℬ of (2.16)–(2.17).
    E1, E2 : ndarray
        ℰ₁, ℰ₂: performance ``z = ℰ₁ x̃ + ℰ₂ u`` (2.17).
    C, D2, D : ndarray
        𝒞, 𝒟₂, 𝒟: measurement ``y = 𝒞 x̃ + 𝒟₂ w + 𝒟 u`` (2.18).
    blocks : dict
        State slices ``{"plant", "bp", "r", "b"}`` of x̃.
    variant : str
    system : control.StateSpace
        𝒢 with named inputs ``[w; u]`` and outputs ``[z; y]``.
    """

    A: np.ndarray
    D1: np.ndarray
    B: np.ndarray
    E1: np.ndarray
    E2: np.ndarray
    C: np.ndarray
    D2: np.ndarray
    D: np.ndarray
    blocks: dict
    variant: str
    ts: float
    system: control.StateSpace
    settings: dict = field(default_factory=dict)

    @property
    def Q(self) -> np.ndarray:
        """State weight ℰ₁ᵀℰ₁ of the control Riccati equation."""
        return self.E1.T @ self.E1

    @property
    def R(self) -> np.ndarray:
        """Input weight ℰ₂ᵀℰ₂."""
        return self.E2.T @ self.E2

    @property
    def S(self) -> np.ndarray:
        """Cross weight ℰ₁ᵀℰ₂."""
        return self.E1.T @ self.E2

    @property
    def V(self) -> np.ndarray:
        """Process-noise intensity 𝒟₁𝒟₁ᵀ of the estimator Riccati equation."""
        return self.D1 @ self.D1.T

    @property
    def W(self) -> np.ndarray:
        """Measurement-noise intensity 𝒟₂𝒟₂ᵀ."""
        return self.D2 @ self.D2.T

    @property
    def N(self) -> np.ndarray:
        """Cross intensity 𝒟₁𝒟₂ᵀ."""
        return self.D1 @ self.D2.T

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def __repr__(self) -> str:
        sizes = ", ".join(f"{k}={v.stop - v.start}" for k, v in self.blocks.items())
        return (f"StandardProblem(variant={self.variant!r}, states={self.n_states} ({sizes}), "
                f"w={self.D1.shape[1]}, u={self.B.shape[1]}, z={self.E1.shape[0]}, "
                f"y={self.C.shape[0]})")


def standard_problem(A, B, C_acc, D_acc, C_pos, ts: float, *, G_bp, W_r, W_b,
                     E_u=DEFAULT_E_U, eps: float = DEFAULT_EPS, variant: str = "consistent",
                     force_noise: float = 0.0) -> StandardProblem:
    """Build the standard problem (2.14)–(2.18) by interconnecting plant, filters and weights.

    Parameters
    ----------
    A, B, C_acc, D_acc, C_pos : array_like
        The (true or identified) inertance and compliance realization in one state basis.
    ts : float
        Sampling time.
    G_bp, W_r, W_b : control.StateSpace
        p×p backward-path filter (2.5), command model and bias model (2.12).
    E_u : float or (q, m) array_like
        Control weighting of full column rank; a scalar means ``E_u I_m``.
    eps : float
        The fictitious measurement-noise level ε of (2.18), > 0.
    variant : {"consistent", "as-printed", "printed-eps"}
        See the module docstring.
    force_noise : float
        Intensity σ_d of a white force disturbance ``σ_d w_d`` added to u at the plant (an
        extension; 0, the default, is the paper's problem).  In the paper's problem the plant
        states receive no process noise, so the Kalman gain on the plant-state estimate is zero
        and the controller does not feed back the accelerometers at all; ``force_noise > 0``
        makes the estimator use them.

    Returns
    -------
    StandardProblem
    """
    if variant not in VARIANTS:
        raise InputError(f"variant should be one of {VARIANTS}; got {variant!r}.")
    A = as_matrix(A, "A", square=True)
    n = A.shape[0]
    B = as_matrix(B, "B", shape=(n, None))
    m = B.shape[1]
    C_acc = as_matrix(C_acc, "C_acc", shape=(None, n))
    p = C_acc.shape[0]
    D_acc = as_matrix(D_acc, "D_acc", shape=(p, m))
    C_pos = as_matrix(C_pos, "C_pos", shape=(p, n))
    ts = as_positive_scalar(ts, "ts")
    eps = as_positive_scalar(eps, "eps")
    G_bp = as_discrete_system(G_bp, "G_bp", ts=ts, inputs=p, outputs=p)
    W_r = as_discrete_system(W_r, "W_r", ts=ts, inputs=p, outputs=p)
    W_b = as_discrete_system(W_b, "W_b", ts=ts, inputs=p, outputs=p)
    if np.ndim(E_u) == 0:
        E_u = as_positive_scalar(E_u, "E_u") * np.eye(m)
    E_u = as_matrix(E_u, "E_u", shape=(None, m))
    if np.linalg.matrix_rank(E_u) < m:
        raise InputError(f"E_u should have full column rank {m}; its rank is "
                         f"{np.linalg.matrix_rank(E_u)}.")
    q = E_u.shape[0]
    n_eps = 2 * p if variant == "consistent" else p
    force_noise = as_positive_scalar(force_noise, "force_noise", allow_zero=True)
    n_d = m if force_noise > 0 else 0

    u, v, y_acc, y_pos = (_labels(s, k) for s, k in
                          (("u", m), ("v", p), ("y_acc", p), ("y_pos", p)))
    d = _labels("d", n_d)
    B_in = np.hstack([B, B[:, :n_d], np.zeros((n, p))])
    D_in = np.block([[D_acc, D_acc[:, :n_d], np.eye(p)], [np.zeros((p, m + n_d + p))]])
    plant = control.ss(A, B_in, np.vstack([C_acc, C_pos]), D_in, ts, inputs=u + d + v,
                       outputs=y_acc + y_pos, name="plant")
    disturbance = control.ss(np.zeros((0, 0)), np.zeros((0, n_d)), np.zeros((n_d, 0)),
                             force_noise * np.eye(n_d), ts, inputs=_labels("w_d", n_d),
                             outputs=d, name="force_noise")
    bp = _named(G_bp, "G_bp", y_acc, _labels("y_tilde", p))
    wr = _named(W_r, "W_r", _labels("w_r", p), _labels("r", p))
    wb = _named(W_b, "W_b", _labels("w_b", p), v)
    weight = control.ss(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((q, 0)), E_u, ts,
                        inputs=u, outputs=_labels("z_u", q), name="E_u")
    noise = control.ss(np.zeros((0, 0)), np.zeros((0, n_eps)), np.zeros((n_eps, 0)),
                       eps * np.eye(n_eps), ts, inputs=_labels("w_eps", n_eps),
                       outputs=_labels("n_eps", n_eps), name="eps")
    z_pos = control.summing_junction(inputs=["y_pos", "-r"], output="z_pos", dimension=p,
                                     name="z_pos", dt=ts)
    if variant == "consistent":
        meas_acc = control.ss(np.zeros((0, 0)), np.zeros((0, 3 * p)), np.zeros((p, 0)),
                              np.hstack([np.eye(p), np.eye(p), np.zeros((p, p))]), ts,
                              inputs=_labels("y_tilde", p) + _labels("n_eps", 2 * p),
                              outputs=_labels("y_meas_acc", p), name="meas_acc")
        meas_r = control.ss(np.zeros((0, 0)), np.zeros((0, 3 * p)), np.zeros((p, 0)),
                            np.hstack([np.eye(p), np.zeros((p, p)), np.eye(p)]), ts,
                            inputs=_labels("r", p) + _labels("n_eps", 2 * p),
                            outputs=_labels("y_meas_r", p), name="meas_r")
    else:
        meas_acc = control.ss(np.zeros((0, 0)), np.zeros((0, p)), np.zeros((p, 0)), np.eye(p), ts,
                              inputs=_labels("y_tilde", p), outputs=_labels("y_meas_acc", p),
                              name="meas_acc")
        meas_r = control.summing_junction(inputs=["r", "n_eps"], output="y_meas_r", dimension=p,
                                          name="meas_r", dt=ts)
    inputs = ["w_r", "w_b", "w_eps"] + (["w_d"] if n_d else []) + ["u"]
    outputs = ["z_pos", "z_u", "y_meas_acc", "y_meas_r"]
    subsystems = [plant, bp, wr, wb, weight, noise, z_pos, meas_acc, meas_r]
    if n_d:
        subsystems.append(disturbance)
    sys = control.interconnect(subsystems,
                               inplist=inputs, outlist=outputs, dt=ts,
                               inputs=_labels("w_r", p) + _labels("w_b", p)
                               + _labels("w_eps", n_eps) + _labels("w_d", n_d) + u,
                               outputs=_labels("z_pos", p) + _labels("z_u", q)
                               + _labels("y_acc_tilde", p) + _labels("r", p),
                               name="standard_problem")
    n_bp, n_r, n_b = G_bp.nstates, W_r.nstates, W_b.nstates
    offsets = np.cumsum([0, n, n_bp, n_r, n_b])
    blocks = {k: slice(int(a), int(b)) for k, a, b in
              zip(("plant", "bp", "r", "b"), offsets[:-1], offsets[1:], strict=True)}
    if sys.nstates != offsets[-1]:  # interconnect keeps subsystem order; guard against changes
        raise InputError(f"interconnection produced {sys.nstates} states; expected {offsets[-1]}.")
    nw = 2 * p + n_eps + n_d
    Aa, Ba, Ca, Da = (np.array(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
    if variant == "as-printed":
        # (2.16)-(2.17) as printed: no path from the bias model into x_bp.
        Aa[blocks["bp"], blocks["b"]] = 0.0
        Ba[blocks["bp"], p:2 * p] = 0.0
        sys = control.ss(Aa, Ba, Ca, Da, ts, inputs=sys.input_labels, outputs=sys.output_labels,
                         name="standard_problem")
    nz = p + q
    return StandardProblem(
        A=Aa, D1=Ba[:, :nw], B=Ba[:, nw:], E1=Ca[:nz], E2=Da[:nz, nw:], C=Ca[nz:],
        D2=Da[nz:, :nw], D=Da[nz:, nw:], blocks=blocks, variant=variant, ts=ts, system=sys,
        settings=dict(E_u=E_u.tolist(), eps=eps, variant=variant, n_eps=n_eps,
                      force_noise=force_noise,
                      z_feedthrough=float(np.linalg.norm(Da[:nz, :nw]))))
