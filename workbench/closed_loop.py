"""The closed loop with the true plant and its sensitivities, (4.2)–(4.8), Fig. 2.

The loop is built by interconnecting the *true* plant (bias v added to y_acc), the backward-path
filter G_bp and the controller G_c, with state ``x_cl = [x; x_c; x_bp]`` (4.2).  Its inputs are
``[r; v]``.  With D_bp ≠ I the v column is ``[0; B_c,y D_bp; B_bp]``, not the printed
``[0; B_c,y; B_bp]`` (NOTES §2 item 6); the interconnection gets this right by construction.

- ``G_sens,r`` (4.7): r → z_pos = y_pos − r.
- ``G_sens,v`` (4.8): v → y_pos (with r = 0, equal to v → z_pos).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import control
import numpy as np
import scipy.linalg

from ._results import Result
from ._validation import require_design, require_plant
from .errors import InputError
from .filters import dc_gain
from .lyapunov import eigenvalue_roundoff
from .plant import Plant
from .synthesis import LQGDesign

__all__ = ["ClosedLoop", "SlowMode", "bias_dc_gain", "close_loop", "slowest_modes"]


@dataclass(frozen=True, eq=False)
class SlowMode(Result):
    """One closed-loop eigenvalue and where its eigenvector lives.

    ``shares`` maps state blocks (``"plant"``, ``"controller: plant estimate"``, ...,
    ``"G_bp"``) to the fraction of the (2-norm) eigenvector in that block.
    """

    eigenvalue: complex
    time_constant_s: float
    shares: dict

    @property
    def dominant_block(self) -> str:
        return max(self.shares, key=lambda k: self.shares[k])


@dataclass(frozen=True, repr=False, eq=False)
class ClosedLoop(Result):
    """The loop of Fig. 2 with the true plant.

    Attributes
    ----------
    system : control.StateSpace
        Inputs ``[r; v]``; outputs ``[z_pos; y_pos; y_acc; u; ỹ_acc]``.
    G_sens_r, G_sens_v : control.StateSpace
        (4.7) and (4.8).
    spectral_radius : float
        Of A_cl.
    stability, margin, roundoff : str, float, float
        How far round-off can have moved the modes nearest the unit circle
        (:func:`~workbench.lyapunov.eigenvalue_roundoff`): ``stable`` asks for
        ``|λ| + δ < 1`` of every mode, so a loop that the last digits of its matrix decide is
        not called stable.
    slow_modes : list of SlowMode
        The slowest modes, slowest first.
    blocks : dict
        Slices of x_cl.
    """

    system: control.StateSpace
    G_sens_r: control.StateSpace
    G_sens_v: control.StateSpace
    spectral_radius: float
    slow_modes: list
    blocks: dict
    settings: dict = field(default_factory=dict)

    @cached_property
    def _modes(self) -> tuple[np.ndarray, np.ndarray]:
        return eigenvalue_roundoff(self.A_cl)

    @property
    def margin(self) -> float:
        """``1 − max(|λᵢ| + δᵢ)``: positive when every mode is inside the unit circle by more
        than round-off can move it."""
        lam, delta = self._modes
        return float(1.0 - np.max(np.abs(lam) + delta)) if lam.size else 1.0

    @property
    def roundoff(self) -> float:
        """δ of the mode nearest to deciding the verdict (largest ``|λ| + δ``)."""
        lam, delta = self._modes
        return float(delta[np.argmax(np.abs(lam) + delta)]) if lam.size else 0.0

    @property
    def stability(self) -> str:
        """``"stable"``; ``"unstable"`` (a mode outside the unit circle by more than its δ);
        or ``"undecided"``: a mode within round-off of the unit circle, where the float64
        matrix cannot say which side it is on."""
        lam, delta = self._modes
        if self.margin > 0:
            return "stable"
        return "unstable" if np.any(np.abs(lam) - delta >= 1.0) else "undecided"

    @property
    def A_cl(self) -> np.ndarray:
        return np.asarray(self.system.A)

    @property
    def stable(self) -> bool:
        """Every mode is inside the unit circle by more than round-off can move it."""
        return self.stability == "stable"

    def sensitivity_dc_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """``G_sens,r(1)`` and ``G_sens,v(1)`` (Proposition 2.1 says the latter is 0)."""
        return dc_gain(self.G_sens_r), dc_gain(self.G_sens_v)

    def _repr_html_(self) -> str:
        from .reporting import html_repr

        return html_repr(self)

    def __repr__(self) -> str:
        slow = self.slow_modes[0] if self.slow_modes else None
        s = (f"ClosedLoop(states={self.A_cl.shape[0]}, "
             f"spectral_radius={self.spectral_radius:.12f}, stable={self.stable}")
        if self.stability == "undecided":
            s += f" (undecided: a mode within round-off δ = {self.roundoff:.1e} of |z| = 1)"
        if slow is not None:
            s += (f",\n  slowest mode {slow.eigenvalue:.12f} (tau={slow.time_constant_s:.3g} s) "
                  f"lives in {slow.dominant_block!r} ({slow.shares[slow.dominant_block]:.0%})")
        return s + ")"


def _labels(prefix, n):
    return [f"{prefix}[{i}]" for i in range(n)]


#: Eigenvalues closer than this (relative to max(1, |λ|)) form one cluster in
#: :func:`slowest_modes`: the paper's loop has two channels' W_r estimates at 1 − 2.5e-9,
#: 1e-16 apart, whose computed eigenvectors mix the W_r and G_bp estimates 65/35 or 99/1
#: depending on the BLAS's rounding; their invariant subspace does not.
CLUSTER_TOL = 1e-9


def _invariant_subspace(A: np.ndarray, lam: np.ndarray, center: complex,
                        size: int) -> np.ndarray:
    """Orthonormal basis (n, size) of the invariant subspace of A's `size` eigenvalues nearest
    `center` (leading columns of a complex Schur form ordered for them); `lam` are A's
    eigenvalues."""
    dist = np.sort(np.abs(lam - center))
    # halfway to the next eigenvalue: the Schur form's eigenvalues differ by rounding
    radius = (dist[size - 1] + dist[size]) / 2 if size < dist.size else np.inf
    _, Z, sdim = scipy.linalg.schur(A.astype(complex), output="complex",
                                    sort=lambda z: abs(z - center) <= radius)
    return Z[:, :sdim]


def slowest_modes(A: np.ndarray, blocks: dict, ts: float, count: int = 5) -> list[SlowMode]:
    """The `count` eigenvalues of A with largest modulus and their eigenvector shares by block
    (for a cluster of repeated eigenvalues, :data:`CLUSTER_TOL`, the shares of its invariant
    subspace, the same for each of them)."""
    lam, vec = np.linalg.eig(A)
    order = np.argsort(-np.abs(lam))
    modes = []
    seen = 0
    for i in order:
        if lam[i].imag < 0 and np.any(np.isclose(lam, lam[i].conjugate(), rtol=0, atol=1e-14)):
            continue  # report each complex pair once
        cluster = np.abs(lam - lam[i]) <= CLUSTER_TOL * max(1.0, abs(lam[i]))
        if cluster.sum() > 1:  # a repeated eigenvalue: its eigenvectors are any basis of
            # the eigenspace (rounding picks one), so the shares are the invariant subspace's
            Qc = _invariant_subspace(A, lam, lam[i], int(cluster.sum()))
            w = np.sum(np.abs(Qc) ** 2, axis=1) / Qc.shape[1]
        else:
            v = vec[:, i]
            w = np.abs(v) ** 2 / np.sum(np.abs(v) ** 2)
        shares = {k: float(np.sum(w[s])) for k, s in blocks.items()}
        mag = abs(lam[i])
        tau = float("inf") if mag >= 1 else (-ts / np.log(mag) if mag > 0 else 0.0)
        modes.append(SlowMode(eigenvalue=complex(lam[i]), time_constant_s=float(tau),
                              shares=shares))
        seen += 1
        if seen == count:
            break
    return modes


def close_loop(plant: Plant, design, *, n_slow_modes: int = 5) -> ClosedLoop:
    """Close the loop of Fig. 2 around the *true* plant and form (4.3)–(4.8).

    Parameters
    ----------
    plant : Plant
        The true system (not the identified model).
    design : LQGDesign or LMIDesign
        The controller and its G_bp.
    n_slow_modes : int, keyword-only
        How many of the slowest closed-loop modes to report.

    Returns
    -------
    ClosedLoop
    """
    require_plant(plant, "the true system")
    require_design(design)
    ts = plant.ts
    p, m = plant.n_outputs, plant.n_inputs
    pd, md = design.G_bp.ninputs, design.controller.noutputs
    if (pd, md) != (p, m):
        raise InputError(f"the design is for {md} force(s) and {pd} accelerometer(s); the plant "
                         f"has {m} and {p}. Close the loop around the plant the design's model "
                         "was identified from.")
    if not np.isclose(design.problem.ts, ts, rtol=1e-9, atol=0.0):
        raise InputError(f"the design runs at ts = {design.problem.ts:g} s and the plant is "
                         f"sampled at ts = {ts:g} s; a discrete controller cannot be re-timed "
                         "(sample the plant at the design's rate).")
    u, v, r = _labels("u", m), _labels("v", p), _labels("r", p)
    y_acc, y_pos, y_t = _labels("y_acc", p), _labels("y_pos", p), _labels("y_acc_tilde", p)
    d = _labels("d", m)
    true = control.ss(plant.A, np.hstack([plant.B, np.zeros((plant.n_states, p)), plant.B]),
                      np.vstack([plant.C_acc, plant.C_pos]),
                      np.block([[plant.D_acc, np.eye(p), plant.D_acc],
                                [np.zeros((p, m + p + m))]]), ts,
                      inputs=u + v + d, outputs=y_acc + y_pos, name="plant")
    gc = design.controller
    ctrl = control.ss(gc.A, gc.B, gc.C, gc.D, ts, inputs=y_t + r, outputs=u, name="G_c")
    gbp = design.G_bp
    bp = control.ss(gbp.A, gbp.B, gbp.C, gbp.D, ts, inputs=y_acc, outputs=y_t, name="G_bp")
    err = control.summing_junction(inputs=["y_pos", "-r"], output="z_pos", dimension=p,
                                   name="z_pos", dt=ts)
    sys = control.interconnect([true, ctrl, bp, err], inplist=["r", "v", "d"],
                               outlist=["z_pos", "y_pos", "y_acc", "u", "y_acc_tilde"], dt=ts,
                               inputs=r + v + d,
                               outputs=_labels("z_pos", p) + y_pos + y_acc + u + y_t,
                               name="closed_loop")
    n, nc, nbp = plant.n_states, gc.nstates, gbp.nstates
    blocks = {"plant": slice(0, n)}
    if isinstance(design, LQGDesign):  # the LQG's state estimates x̃ of the standard problem
        for key, sl in design.problem.blocks.items():
            label = {"plant": "plant estimate", "bp": "G_bp estimate", "r": "W_r estimate",
                     "b": "W_b estimate"}[key]
            blocks[f"controller: {label}"] = slice(n + sl.start, n + sl.stop)
    else:  # an LMI controller's state has no such meaning
        blocks["controller"] = slice(n, n + nc)
    blocks["G_bp"] = slice(n + nc, n + nc + nbp)
    A = np.asarray(sys.A)
    rho = float(max(abs(np.linalg.eigvals(A)))) if A.size else 0.0
    G_r = sys[0:p, 0:p]
    G_v = sys[p:2 * p, p:2 * p]
    G_r = control.ss(G_r.A, G_r.B, G_r.C, G_r.D, ts, name="G_sens_r", inputs=r,
                     outputs=_labels("z_pos", p))
    G_v = control.ss(G_v.A, G_v.B, G_v.C, G_v.D, ts, name="G_sens_v", inputs=v, outputs=y_pos)
    return ClosedLoop(system=sys, G_sens_r=G_r, G_sens_v=G_v, spectral_radius=rho,
                      slow_modes=slowest_modes(A, blocks, ts, n_slow_modes), blocks=blocks,
                      settings=dict(variant=design.problem.variant))


def bias_dc_gain(plant: Plant, design) -> dict:
    """The bias-to-position gain G_sens,v(1) two ways: from the closed loop, and from the
    factors of Proposition 2.1.

    With ``u = C_y ỹ + C_r r`` and ``ỹ = G_bp (P_acc u + v)``, the bias reaches the position
    through ``G_sens,v = P_pos (I − C_y G_bp P_acc)⁻¹ C_y G_bp``: each factor is evaluated at
    z = 1 on its own realization, so G_bp's exact zero gives an exact 0 however slow the loop
    is.  The loop's own evaluation (``C(I − A)⁻¹B`` of the whole closed loop) loses digits to
    the modes near z = 1 and is reported beside it, as round-off.

    Returns
    -------
    dict
        ``{"structural": …, "loop": …, "G_bp": ‖G_bp(1)‖, "controller": ‖C_y(1)‖}``, largest
        absolute entries.
    """
    p, m = plant.n_outputs, plant.n_inputs
    ts = plant.ts
    ctrl = design.controller
    Cy = control.ss(ctrl.A, np.asarray(ctrl.B)[:, :p], ctrl.C, np.asarray(ctrl.D)[:, :p], ts)
    p_acc = control.ss(plant.A, plant.B, plant.C_acc, plant.D_acc, ts)
    p_pos = control.ss(plant.A, plant.B, plant.C_pos, np.zeros((p, m)), ts)
    g_bp, c_y = dc_gain(design.G_bp), dc_gain(Cy)
    inner = np.eye(m) - c_y @ g_bp @ dc_gain(p_acc)
    structural = dc_gain(p_pos) @ np.linalg.solve(inner, c_y @ g_bp)
    loop = np.asarray(close_loop(plant, design).G_sens_v(1.0), dtype=complex)
    return {"structural": float(np.abs(structural).max()), "loop": float(np.abs(loop).max()),
            "G_bp": float(np.abs(g_bp).max()), "controller": float(np.abs(c_y).max())}
