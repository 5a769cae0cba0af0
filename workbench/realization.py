"""Controller realizations for an implementation, their coefficients in a number format, and
what the quantized loop does.

The implementation takes the *raw* accelerometer samples: G_bp and G_c in series,

.. math::

    \\begin{bmatrix} x_{bp} \\\\ x_c \\end{bmatrix}^+ =
    \\begin{bmatrix} A_{bp} & 0 \\\\ B_{c,y} C_{bp} & A_c \\end{bmatrix}
    \\begin{bmatrix} x_{bp} \\\\ x_c \\end{bmatrix} +
    \\begin{bmatrix} B_{bp} & 0 \\\\ B_{c,y} D_{bp} & B_{c,r} \\end{bmatrix}
    \\begin{bmatrix} y_{acc} \\\\ r \\end{bmatrix},\\qquad u = [0\\;\\; C_c]\\, x,

strictly proper like (4.1).  Forms (:data:`FORMS`):

- ``"as-designed"``: that block form, in the design's own basis;
- ``"balanced"``: the Gramian-balanced realization (square-root method; a stable controller);
- ``"modal"``: real block-diagonal (real Schur form, then SLICOT MB03RD with a bounded
  condition number of the transformation), each block exactly balanced;
- ``"delta"``: the delta operator of Middleton & Goodwin (IEEE TAC 31(11), 1986) on the modal
  basis: ``x⁺ = x + Δ (A_δ x + B_δ y)``, ``A_δ = (A − I)/Δ``, ``B_δ = B/Δ``, with Δ the power of
  two nearest t_s (so that multiplying by Δ is exact in binary arithmetic);
- ``"delta-compensated"``: the same coefficients, with the state update ``x + Δ(…)`` summed by
  Kahan's compensated summation (a second state vector keeps the low-order bits the addition
  drops).  At t_s = 1 ms the increment Δ(…) is 1e-3 to 1e-9 of x, so a float32 addition keeps
  only the first few bits of it: the coefficients are right, but the slow modes integrate the
  dropped bits.  Compensation costs four operations and one word per state.
- ``"observer"`` and ``"observer-delta"`` (LQG designs): the estimator–regulator structure the
  design was built in, kept instead of being collapsed into A_c: ``u = K x_c`` is computed
  first and fed back, ``x_c⁺ = (𝒜 − L𝒞) x_c + (ℬ − L𝒟) u + L [ỹ; r]`` (shift, or delta on
  the same basis).  The collapsed ``A_c = 𝒜 + ℬK − L(𝒞 + 𝒟K)`` of a high-gain design sums
  large terms (``ℬK``) into entries whose rounding then moves the model's slow dynamics;
  kept apart, ``𝒜 − L𝒞`` carries the model and the gain K multiplies the state separately.
  Costs 2 n m operations per step (the products with u).

At t_s = 1 ms every pole of the controller is within 1e-2 of z = 1: in the shift form those
poles are carried by the last digits of entries close to 1 (a float32 coefficient keeps 24
bits, so ``1 − 1e-8`` becomes 1), in the delta form by O(1) entries of A_δ.

Number formats: ``"float64"``, ``"float32"`` and ``"fixedW"`` (a signed W-bit word; the
fraction bits are chosen per matrix from its largest entry, values rounded to nearest and
saturated).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import control
import numpy as np

from ._choices import FORMS
from ._results import Result
from ._validation import as_signal, require_design
from .errors import AssumptionError, InputError
from .lyapunov import balancing_scales_of, gramian_factor, solve_stein

__all__ = ["FORMS", "Implementation", "implementation_system", "implement", "quantize",
           "loop_signals", "loop_matrix", "loop_radius", "run_controller", "stability_margin",
           "simulate_implementation"]



def implementation_system(design) -> control.StateSpace:
    """G_c([G_bp y_acc; r]): the controller with G_bp, inputs ``[y_acc; r]``, output u."""
    require_design(design)
    c, g = design.controller, design.G_bp
    Ac, Bc, Cc, Dc = (np.asarray(M, dtype=float) for M in (c.A, c.B, c.C, c.D))
    Ab, Bb, Cb, Db = (np.asarray(M, dtype=float) for M in (g.A, g.B, g.C, g.D))
    if np.abs(Dc).max(initial=0.0) != 0.0:
        raise InputError("the controller should be strictly proper (D_c = 0), as (4.1).")
    p = Bb.shape[1]
    Bcy, Bcr = Bc[:, :p], Bc[:, p:]
    nb, nc = Ab.shape[0], Ac.shape[0]
    A = np.block([[Ab, np.zeros((nb, nc))], [Bcy @ Cb, Ac]])
    B = np.block([[Bb, np.zeros((nb, Bcr.shape[1]))], [Bcy @ Db, Bcr]])
    C = np.hstack([np.zeros((Cc.shape[0], nb)), Cc])
    return control.ss(A, B, C, np.zeros((C.shape[0], B.shape[1])), float(c.dt))


def _modal_basis(A) -> np.ndarray:
    """Block diagonal (real Schur form, then MB03RD), each block exactly balanced."""
    from .certificates import _block_diagonal_basis

    T = _block_diagonal_basis(A)
    Ab = np.linalg.solve(T, A @ T)
    return T * balancing_scales_of(Ab)[None, :]


#: Relative floor (of each Gramian's mean eigenvalue) added to the Gramians that choose the
#: observer forms' basis: a non-minimal controller's are singular, and with modes at 1 − 1e-9
#: they are computed only to about 1e-9 of their trace; floored, they give a well-conditioned
#: basis in which the states' sizes match their effect on u (the realization is the same
#: controller whatever the floor: a similarity).
OBSERVER_GRAMIAN_FLOOR = 1e-6


def _balanced_basis(A, B, C, *, floor: float = 0.0, form: str = "balanced") -> np.ndarray:
    if not max(abs(np.linalg.eigvals(A))) < 1:
        raise AssumptionError("stable controller", f"the {form} form needs a stable "
                              "controller (its Gramians); use another form.")
    Wc, Wo = solve_stein(A, B @ B.T), solve_stein(A.T, C.T @ C)
    Wc, Wo = (Wc + Wc.T) / 2, (Wo + Wo.T) / 2
    n = A.shape[0]
    if floor:
        Wc, Wo = (W + floor * np.trace(W) / n * np.eye(n) for W in (Wc, Wo))
    Lc, Lo = gramian_factor(Wc), gramian_factor(Wo)
    if Lc is None or Lo is None:
        raise AssumptionError("minimal controller", "the controller's Gramians are not "
                              "positive definite (a mode is uncontrollable or unobservable); "
                              "the balanced form needs a minimal controller.")
    _, S, Vt = np.linalg.svd(Lo.T @ Lc)
    return Lc @ Vt.T / np.sqrt(S)


def _format(dtype: str) -> tuple[str, int | None]:
    if dtype in ("float64", "float32"):
        return dtype, None
    m = re.fullmatch(r"fixed(\d+)", str(dtype))
    if m and 4 <= int(m.group(1)) <= 64:
        return "fixed", int(m.group(1))
    raise InputError(f"dtype should be 'float64', 'float32' or 'fixedW' with 4 <= W <= 64 "
                     f"(e.g. 'fixed16'); got {dtype!r}.")


def quantize(M, dtype: str) -> tuple[np.ndarray, int | None]:
    """M rounded to `dtype`; returns the represented values (float64) and the fraction bits
    (fixed point) or None.

    Fixed point: a signed W-bit word with ``f = W − 1 − e`` fraction bits, ``e`` the smallest
    integer with ``max|M| < 2^e`` (at least 0 integer bits), round to nearest, saturate.
    """
    M = np.asarray(M, dtype=float)
    kind, word = _format(dtype)
    if kind == "float64":
        return M.copy(), None
    if kind == "float32":
        return M.astype(np.float32).astype(np.float64), None
    peak = float(np.abs(M).max(initial=0.0))
    e = max(int(np.floor(np.log2(peak))) + 1, 0) if peak > 0 else 0
    frac = word - 1 - e  # type: ignore[operator]  # word is set for fixed point
    lo, hi = -(2 ** (word - 1)), 2 ** (word - 1) - 1  # type: ignore[operator]
    q = np.clip(np.round(M * 2.0 ** frac), lo, hi)
    return q * 2.0 ** -frac, frac


@dataclass(frozen=True, repr=False, eq=False)
class Implementation(Result):
    """A controller (with G_bp) in one form and one number format.

    Attributes
    ----------
    form, dtype : str
    A, B, C : ndarray
        The stored coefficients as represented in `dtype` (float64 values): A, B, C of the shift
        form, or A_δ, B_δ, C of the delta form.
    delta : float or None
        Δ of the delta form.
    frac_bits : dict
        Fraction bits per matrix (fixed point), else empty.
    ts : float
    n_y, n_r : int
        Accelerometer and command inputs.
    feedback : bool
        The observer forms: B's last ``C.shape[0]`` columns multiply the controller's own
        output ``u = C x`` of the current state (computed before the update, in the order of
        the output), after the ``n_y + n_r`` input columns.
    """

    form: str
    dtype: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    delta: float | None
    ts: float
    n_y: int
    n_r: int
    frac_bits: dict = field(default_factory=dict)
    feedback: bool = False

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def shift_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C) of the shift form that the stored coefficients represent exactly
        (``I + Δ A_δ``, ``Δ B_δ`` for the delta form, evaluated in float64: Δ is a power of
        two, so ``Δ A_δ`` is exact and only the sum with I rounds, at 1e-16; with the output
        fed back, ``A + B_u C`` in float64)."""
        A, B = self.A, self.B
        if self.feedback:  # u = C x fed back: A + B_u C, and B without the u columns
            n_in = self.n_y + self.n_r
            A, B = A + B[:, n_in:] @ self.C, B[:, :n_in]
        if self.delta is None:
            return A, B, self.C
        n = self.n_states
        return np.eye(n) + self.delta * A, self.delta * B, self.C

    @property
    def compensated(self) -> bool:
        return self.form == "delta-compensated"

    @property
    def operations_per_step(self) -> int:
        """Multiplications and additions of one step (state update and output)."""
        n, m, q = self.n_states, self.B.shape[1], self.C.shape[0]
        ops = 2 * n * (n + m) + 2 * q * n
        return ops + (2 * n if self.delta is not None else 0) + (4 * n if self.compensated
                                                                 else 0)

    @property
    def state_bytes(self) -> int:
        width = {"float64": 8, "float32": 4}.get(self.dtype)
        if width is None:
            width = (int(self.dtype[5:]) + 7) // 8
        return self.n_states * width * (2 if self.compensated else 1)

    def __repr__(self) -> str:
        return (f"Implementation(form={self.form!r}, dtype={self.dtype!r}, n={self.n_states}, "
                f"delta={self.delta}, ops/step={self.operations_per_step})")


def implement(design, form: str = "as-designed", dtype: str = "float64") -> Implementation:
    """The controller of `design` (with its G_bp) in `form`, coefficients rounded to `dtype`.

    Parameters
    ----------
    design : LQGDesign or LMIDesign
    form : str
        One of :data:`FORMS` (module docstring); the observer forms need an LQG design.
    dtype : {"float64", "float32", "fixedW"}
        ``"fixedW"`` rounds the coefficients only (for the eigenvalue analysis); integer
        arithmetic is :mod:`workbench.fixed_point`.

    Returns
    -------
    Implementation
    """
    if form not in FORMS:
        raise InputError(f"form should be one of {FORMS}; got {form!r}.")
    _format(dtype)
    sys = implementation_system(design)
    A, B, C = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C))
    ts = float(sys.dt)
    p = design.G_bp.ninputs
    feedback = form in ("observer", "observer-delta")
    if feedback:
        A, B, C = _observer_form(design)
        # the observer's own dynamics (G_bp and 𝒜 − L𝒞, stable whenever the estimator is,
        # even when the controller A + B_u C is not), driven by [ỹ; r] and u, seen through K
        T = _balanced_basis(A, B, C, floor=OBSERVER_GRAMIAN_FLOOR, form=form)
    elif form == "balanced":
        T = _balanced_basis(A, B, C)
    elif form in ("modal", "delta", "delta-compensated"):
        T = _modal_basis(A)
    else:
        T = np.eye(A.shape[0])
    delta = None
    if form in ("delta", "delta-compensated", "observer-delta"):
        # A − I in the design's basis, before the change of basis: its entries near 1 subtract
        # exactly there, while T⁻¹AT − I would keep only the digits of T⁻¹AT beyond 1
        delta = float(2.0 ** np.round(np.log2(ts)))
        A, B = (A - np.eye(A.shape[0])) / delta, B / delta
    if form != "as-designed":
        A, B, C = np.linalg.solve(T, A @ T), np.linalg.solve(T, B), C @ T
    mats, frac = {}, {}
    for name, M in (("A", A), ("B", B), ("C", C)):
        mats[name], f = quantize(M, dtype)
        if f is not None:
            frac[name] = f
    n_r = B.shape[1] - p - (C.shape[0] if feedback else 0)
    return Implementation(form, dtype, mats["A"], mats["B"], mats["C"], delta, ts, p, n_r, frac,
                          feedback)


def _observer_form(design) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, [B_in, B_u], C) of the observer forms: G_bp, then ``x_c⁺ = (𝒜 − L𝒞) x_c +
    (ℬ − L𝒟) u + L [ỹ; r]``, ``u = K x_c``; A + B_u C is :func:`implementation_system`'s A."""
    from .synthesis import LQGDesign

    if not isinstance(design, LQGDesign):
        raise InputError(f"the observer forms need an LQG design (its gains K and L); got "
                         f"{type(design).__name__}. Use another form.")
    prob, K, L, g = design.problem, design.K, design.L, design.G_bp
    Ab, Bb, Cb, Db = (np.asarray(M, dtype=float) for M in (g.A, g.B, g.C, g.D))
    p, nb, nc, m = Bb.shape[1], Ab.shape[0], prob.A.shape[0], K.shape[0]
    Ly, Lr = L[:, :p], L[:, p:]
    A = np.block([[Ab, np.zeros((nb, nc))], [Ly @ Cb, prob.A - L @ prob.C]])
    B = np.block([[Bb, np.zeros((nb, Lr.shape[1])), np.zeros((nb, m))],
                  [Ly @ Db, Lr, prob.B - L @ prob.D]])
    return A, B, np.hstack([np.zeros((m, nb)), K])


def loop_matrix(plant, impl: Implementation) -> np.ndarray:
    """A of the loop of the true plant with the implemented controller (shift form)."""
    Ak, Bk, Ck = impl.shift_matrices()
    return loop_a(plant.A, plant.B, plant.C_acc, plant.D_acc, Ak, Bk[:, :impl.n_y], Ck)


def loop_a(A, B, C_acc, D_acc, Ak, Bky, Ck) -> np.ndarray:
    """``[[A, B C_k], [B_k,y C_acc, A_k + B_k,y D_acc C_k]]``: the plant closed by a strictly
    proper controller (with G_bp) fed by the raw accelerometers."""
    return np.block([[A, B @ Ck], [Bky @ C_acc, Ak + Bky @ D_acc @ Ck]])


def loop_radius(plant, impl: Implementation) -> float:
    """Spectral radius of :func:`loop_matrix`."""
    return float(max(abs(np.linalg.eigvals(loop_matrix(plant, impl)))))


def stability_margin(plant, impl: Implementation, *, seed: int = 0, trials: int = 20) -> dict:
    """How much relative perturbation of the stored coefficients the loop tolerates.

    First-order estimate: for each closed-loop eigenvalue λ with left/right eigenvectors
    (w, v), a relative perturbation δ of every stored coefficient c moves λ by at most
    ``δ Σ_c |∂λ/∂c| |c|``; the margin is the smallest ``(1 − |λ|) / Σ_c |∂λ/∂c||c|`` over the
    eigenvalues.  It is then checked: random sign perturbations of that size (``trials`` of
    them, seeded) must leave the loop stable, and perturbations 10× larger usually do not.

    Returns
    -------
    dict
        ``margin`` (relative), ``bits`` (≈ −log2 margin: the fraction bits a coefficient needs
        beyond its leading one), ``checked_stable`` (all trials at the margin stable),
        ``radius_at_10x`` (largest radius with 10× the margin).
    """
    Acl = loop_matrix(plant, impl)
    lam, V = np.linalg.eig(Acl)
    W = np.linalg.inv(V)  # rows: left eigenvectors, scaled so that w v = 1
    n_p = plant.A.shape[0]
    Ak, Bk, Ck = impl.A, impl.B, impl.C
    d = 1.0 if impl.delta is None else impl.delta  # effective A, B_y = I + d A_δ, d B_δ
    Bky = d * Bk[:, :impl.n_y]
    n_in = impl.n_y + impl.n_r
    # the fed-back output's columns (observer forms), else zero
    Bku = d * Bk[:, n_in:] if impl.feedback else np.zeros((Ak.shape[0], Ck.shape[0]))
    B_p, C_p, D_p = plant.B, plant.C_acc, plant.D_acc
    best = np.inf
    for k in range(lam.size):
        w, v = W[k, :], V[:, k]
        wp, wc, vp, vc = w[:n_p], w[n_p:], v[:n_p], v[n_p:]
        # dλ = w dA_cl v, with A_cl = [[A_p, B_p C], [B_y C_p, A + B_u C + B_y D_p C]]
        sA = d * np.abs(np.outer(wc, vc)) * np.abs(Ak)
        sB = d * np.abs(np.outer(wc, C_p @ vp + D_p @ (Ck @ vc))) * np.abs(Bk[:, :impl.n_y])
        sBu = np.abs(np.outer(wc, Ck @ vc)) * np.abs(Bku)
        sC = np.abs(np.outer(wp @ B_p + wc @ (Bky @ D_p + Bku), vc)) * np.abs(Ck)
        total = sA.sum() + sB.sum() + sBu.sum() + sC.sum()
        slack = 1.0 - abs(lam[k])
        if slack <= 0:  # unstable as stored: no perturbation is tolerated
            best = 0.0
        elif total > 0:  # a mode no stored coefficient moves sets no bound
            best = min(best, slack / total)
    margin = float(max(best, 0.0))
    rng = np.random.default_rng(seed)

    def perturbed(scale):
        radii = []
        for _ in range(trials):
            sA, sB, sC = (rng.choice([-1.0, 1.0], size=M.shape) for M in (Ak, Bk, Ck))
            q = Implementation(impl.form, "float64", Ak * (1 + scale * sA),
                               Bk * (1 + scale * sB), Ck * (1 + scale * sC), impl.delta,
                               impl.ts, impl.n_y, impl.n_r, feedback=impl.feedback)
            radii.append(loop_radius(plant, q))
        return max(radii)

    at = perturbed(margin) if margin > 0 else float("nan")
    return {"margin": margin, "bits": float(-np.log2(margin)) if margin > 0 else float("inf"),
            "checked_stable": bool(margin > 0 and at < 1), "radius_at_margin": at,
            "radius_at_10x": perturbed(10 * margin) if margin > 0 else float("nan")}


class _Stepper:
    """One controller step in `dtype`, with the operation order of the generated C code:
    for every state i, ``acc = Σ_j A[i, j] x[j] + Σ_j B[i, j] in[j]`` summed in j order from
    zero (vectorized over i, so each partial sum rounds exactly as C's does), then the delta
    update ``x[i] + Δ acc``, then ``u = C x`` the same way.  No BLAS: its blocked sums would
    round differently."""

    def __init__(self, impl: Implementation):
        if impl.dtype.startswith("fixed"):
            raise InputError("a fixed-point implementation has no state scaling to compute in: "
                             "build it with workbench.fixed_point.fixed_point_controller and "
                             "run simulate_fixed_point (implement(..., 'fixedW') rounds the "
                             "coefficients only, for the eigenvalue analysis).")
        t: type = np.float32 if impl.dtype == "float32" else np.float64
        self.t = t
        self.A: np.ndarray = np.asarray(impl.A).astype(t)
        self.B: np.ndarray = np.asarray(impl.B).astype(t)
        self.C: np.ndarray = np.asarray(impl.C).astype(t)
        self.delta = None if impl.delta is None else t(impl.delta)
        self.x: np.ndarray = np.zeros(impl.n_states, dtype=t)
        self.c: np.ndarray = np.zeros(impl.n_states, dtype=t)  # Kahan (delta-compensated)
        self.compensated = impl.compensated
        self.feedback = impl.feedback
        self.zero_x: np.ndarray = np.zeros(impl.n_states, dtype=t)
        self.zero_u: np.ndarray = np.zeros(self.C.shape[0], dtype=t)

    def output(self) -> np.ndarray:
        acc = self.zero_u.copy()
        for j in range(self.x.size):
            acc = acc + self.C[:, j] * self.x[j]
        return acc

    def update(self, inp) -> None:
        inp = np.asarray(inp).astype(self.t)
        if self.feedback:  # u = C x of the current state, summed as the output is
            inp = np.concatenate([inp, self.output()])
        acc = self.zero_x.copy()
        for j in range(self.x.size):
            acc = acc + self.A[:, j] * self.x[j]
        for j in range(inp.size):
            acc = acc + self.B[:, j] * inp[j]
        self._add(acc)

    def update_fast(self, inp) -> None:
        inp = np.asarray(inp).astype(self.t)
        if self.feedback:
            inp = np.concatenate([inp, np.dot(self.C, self.x)])
        self._add(np.dot(self.A, self.x) + np.dot(self.B, inp))

    def _add(self, acc) -> None:
        if self.delta is None:
            self.x = acc
        elif not self.compensated:
            self.x = self.x + self.delta * acc
        else:  # Kahan: y = Δ acc − c; s = x + y; c = (s − x) − y; x = s
            y = self.delta * acc - self.c
            s = self.x + y
            self.c = (s - self.x) - y
            self.x = s


def loop_signals(plant, impl: Implementation, r, v) -> tuple[np.ndarray, np.ndarray]:
    """Commands r (N × n_r) and bias v (N × n_y) checked against the implementation, and the
    plant's forces and accelerometers against the controller's."""
    if getattr(plant, "B", None) is None or getattr(plant, "C_acc", None) is None:
        raise InputError(f"plant should be a Plant (with B and C_acc); got "
                         f"{type(plant).__name__}.")
    if plant.B.shape[1] != impl.C.shape[0] or plant.C_acc.shape[0] != impl.n_y:
        raise InputError(f"the plant has {plant.B.shape[1]} force(s) and {plant.C_acc.shape[0]} "
                         f"accelerometer(s); the controller drives {impl.C.shape[0]} and reads "
                         f"{impl.n_y}.")
    r = as_signal(r, "r", channels=impl.n_r)
    v = as_signal(v, "v", channels=impl.n_y)
    if r.shape[0] != v.shape[0]:
        raise InputError(f"r and v should have the same number of samples; got {r.shape[0]} "
                         f"and {v.shape[0]}.")
    return r, v


def simulate_implementation(plant, impl: Implementation, r, v, *, x0=None,
                            step=None, exact_order: bool = True, peaks: bool = False) -> dict:
    """Run the loop with the controller computing in its own arithmetic.

    The plant is simulated in float64; the controller's state, coefficients and operations are
    in ``impl.dtype`` (numpy float32 operations for ``"float32"``; float64 for ``"float64"``;
    fixed point is refused here: :mod:`workbench.fixed_point` emulates its integer
    arithmetic).  The accelerometer samples ``y_acc + v`` are rounded to the controller's type
    before use, as an ADC would deliver them.

    Parameters
    ----------
    plant : Plant
    impl : Implementation
    r, v : (N, p) arrays
        Commands and accelerometer bias.
    step : callable, optional
        ``step(y_acc, r) -> u``: another implementation of the same controller (the generated
        C code through ctypes), run in the loop instead of the numpy one.
    exact_order : bool
        True (default): the operation order of the generated C code, bit for bit.  False:
        numpy's matrix–vector products in the same type (BLAS sums in its own order; about
        ten times faster, for hour-long runs).

    peaks : bool
        Also return the largest magnitude of every controller state (``x_peak``), input
        (``in_peak``: accelerometer samples, then commands) and output (``u_peak``): the
        ranges :func:`workbench.fixed_point.fixed_point_controller` scales from.

    Returns
    -------
    dict
        ``y_pos``, ``u`` (N × p and N × m, float64), and the peaks if asked.
    """
    r, v = loop_signals(plant, impl, r, v)
    n_steps, p = r.shape
    ctrl = _Stepper(impl)
    t = ctrl.t
    xp = np.zeros(plant.A.shape[0]) if x0 is None else np.asarray(x0, dtype=float)
    Ap, Bp, Ca, Da, Cp = plant.A, plant.B, plant.C_acc, plant.D_acc, plant.C_pos
    y_pos = np.empty((n_steps, p))
    u_out = np.empty((n_steps, Bp.shape[1]))
    uf = ctrl.output().astype(np.float64)  # u(0) = C x(0)
    x_peak = np.zeros(impl.n_states)
    in_peak = np.zeros(impl.n_y + impl.n_r)
    for k in range(n_steps):
        # u(k) comes from the controller's state only (strictly proper); y_acc(k) sees it
        y_acc = Ca @ xp + Da @ uf + v[k]
        y_pos[k] = Cp @ xp
        u_out[k] = uf
        if step is None and exact_order:
            ctrl.update(np.concatenate([y_acc, r[k]]))
            u_next = ctrl.output().astype(np.float64)
        elif step is None:
            ctrl.update_fast(np.concatenate([y_acc, r[k]]))
            u_next = np.asarray(np.dot(ctrl.C, ctrl.x), dtype=np.float64)
        else:
            u_next = np.asarray(step(y_acc.astype(t), r[k].astype(t)), dtype=np.float64)
        xp = Ap @ xp + Bp @ uf
        uf = u_next
        if peaks:
            np.maximum(x_peak, np.abs(ctrl.x), out=x_peak)
            np.maximum(in_peak, np.abs(np.concatenate([y_acc, r[k]])), out=in_peak)
    out = {"y_pos": y_pos, "u": u_out}
    if peaks:
        out.update(x_peak=x_peak, in_peak=in_peak, u_peak=np.abs(u_out).max(axis=0))
    return out


def run_controller(impl: Implementation, y_acc, r) -> np.ndarray:
    """The controller alone on recorded inputs, in its own arithmetic: the forces, N × m.

    The reference the generated C code is compared with (:func:`~workbench.codegen.export_c`):
    the same step as the C one (state update with sample k, then ``u = C x``, the forces of
    sample k + 1), with numpy's float32 or float64 operations.
    """
    y_acc = as_signal(y_acc, "y_acc", channels=impl.n_y)
    r = as_signal(r, "r", channels=impl.n_r)
    if r.shape[0] != y_acc.shape[0]:
        raise InputError(f"y_acc and r should have the same number of samples; got "
                         f"{y_acc.shape[0]} and {r.shape[0]}.")
    ctrl = _Stepper(impl)
    out = np.empty((y_acc.shape[0], impl.C.shape[0]))
    inputs = np.hstack([y_acc, r])
    for k in range(y_acc.shape[0]):
        ctrl.update(inputs[k])
        out[k] = ctrl.output()
    return out
