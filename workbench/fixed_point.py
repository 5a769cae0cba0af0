"""Fixed-point arithmetic for a controller implementation: scaling, integer coefficients, and
an integer-emulated step.

:func:`~workbench.realization.implement` with ``dtype="fixedW"`` rounds the coefficients only;
this module runs the controller the way a fixed-point processor would:

1. **Scaling from a simulation** (as fixed-point tools autoscale from simulated ranges): a
   float64 run of the loop on the given commands and bias gives the peak of every state,
   input and output; each is scaled by a power of two so that its peak times `headroom` fits
   in [−1, 1).  The scaling is an exact diagonal similarity (powers of two), so the scaled
   realization is the same controller.
2. **Integer coefficients**: every row of every scaled matrix is rounded to signed W-bit
   words with its own fraction bits (:func:`~workbench.realization.quantize` row by row): each
   state's update, and each output, has its own accumulator format, as on a fixed-point
   processor.  (Per matrix, the scaling would round a slow mode's small row to zero: the
   scaled matrices span many decades.)
3. **Integer arithmetic** (numpy int64, exact): states, inputs and outputs are W-bit integers
   with W − 1 fraction bits (Q0.(W−1)).  Per state, the products of each matrix are summed
   exactly, the sums of the matrices are aligned to the coarsest of their fraction bits
   (rounding), and the new state is rounded to nearest (ties up) and saturated: shift form
   ``x ← sat(round(acc))``; delta form ``x ← sat(x + round(Δ acc))`` with Δ = 2⁻ᵏ a shift;
   delta-compensated: the remainder that rounding drops is kept and added to the next
   step's increment (first-order error feedback, the fixed-point counterpart of compensated
   summation).  The ADC delivers ``round(y 2^(W−1−e))`` saturated, the commands likewise.

The products of two W-bit words summed over up to n_terms entries must fit in int64:
``n_terms 2^(2W−2) < 2^62``; wider words are refused (at most 29 bits for 14 terms).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._results import Result
from ._validation import as_int
from .errors import InputError
from .realization import (
    Implementation,
    implement,
    loop_signals,
    quantize,
    simulate_implementation,
)

__all__ = ["FixedPointController", "fixed_point_controller", "simulate_fixed_point"]


@dataclass(frozen=True, repr=False, eq=False)
class FixedPointController(Result):
    """A controller in W-bit fixed point, ready for :func:`simulate_fixed_point`.

    Attributes
    ----------
    implementation : Implementation
        The coefficients as represented, in the controller's own units (the scaling undone,
        exactly: powers of two), ``dtype == f"fixed{word}"``: what
        :func:`~workbench.realization.loop_radius` analyses.
    word : int
    qA, qB, qC : ndarray of int64
        The integer coefficients of the scaled realization: ``qA 2^-frac["A"]`` is
        ``diag(2^-x_exp) A diag(2^x_exp)`` rounded, and so on.
    frac : dict
        Fraction bits of every row of A, B and C (lists of int).
    x_exp, in_exp, u_exp : ndarray of int
        Power-of-two scaling exponents: state i is ``x_i 2^-x_exp[i]`` in Q0.(W−1), and so on.
    """

    implementation: Implementation
    word: int
    qA: np.ndarray
    qB: np.ndarray
    qC: np.ndarray
    frac: dict
    x_exp: np.ndarray
    in_exp: np.ndarray
    u_exp: np.ndarray

    def __repr__(self) -> str:
        i = self.implementation
        return (f"FixedPointController(form={i.form!r}, word={self.word}, n={i.n_states}, "
                f"frac={self.frac})")


def _exponents(peak: np.ndarray, headroom: float) -> np.ndarray:
    """Smallest e with ``headroom · peak < 2^e`` (0 for a signal that stays at zero)."""
    peak = np.asarray(peak, dtype=float) * headroom
    out = np.zeros(peak.shape, dtype=int)
    pos = peak > 0
    out[pos] = np.floor(np.log2(peak[pos])).astype(int) + 1
    return out


def fixed_point_controller(design, form: str, word: int, plant, r, v, *,
                           headroom: float = 2.0) -> FixedPointController:
    """The controller of `design` in `form`, scaled from a float64 run on (r, v) and rounded to
    `word`-bit integers.

    Parameters
    ----------
    design : LQGDesign or LMIDesign
    form : str
        See :data:`~workbench.realization.FORMS`.
    word : int
        Word length W (4 ≤ W; the int64 emulation bounds it, see the module docstring).
    plant : Plant
        The loop the scaling run closes.
    r, v : (N, p) arrays
        Commands and accelerometer bias of the scaling run.
    headroom : float
        Peaks are scaled to at most ``1 / headroom`` (default 2: one bit of headroom).

    Returns
    -------
    FixedPointController
    """
    w = as_int(word, "word", minimum=4)
    if isinstance(headroom, bool) or not isinstance(headroom, (int, float)) \
            or not np.isfinite(headroom) or headroom < 1:
        raise InputError(f"headroom should be a number >= 1; got {headroom!r}.")
    ideal = implement(design, form, "float64")
    n_terms = ideal.n_states + ideal.B.shape[1]
    _check_int64(w, n_terms, 0)  # before the scaling run: the word alone may be too wide
    run = simulate_implementation(plant, ideal, r, v, exact_order=False, peaks=True)
    x_exp = _exponents(run["x_peak"], headroom)
    in_exp = _exponents(run["in_peak"], headroom)
    u_exp = _exponents(run["u_peak"], headroom)
    if ideal.feedback:  # the fed-back u columns take the output's scaling
        in_exp = np.concatenate([in_exp, u_exp])
    S, Din, Eu = 2.0 ** -x_exp, 2.0 ** -in_exp, 2.0 ** -u_exp
    A = ideal.A * S[:, None] / S[None, :]
    B = ideal.B * S[:, None] / Din[None, :]
    C = ideal.C * Eu[:, None] / S[None, :]
    q, frac = {}, {}
    for name, M in (("A", A), ("B", B), ("C", C)):
        rows = [quantize(row[None, :], f"fixed{w}") for row in M]
        q[name] = np.vstack([vals for vals, _ in rows])
        frac[name] = np.array([f for _, f in rows], dtype=np.int64)
    # the represented values in the controller's units (exact: powers of two)
    impl = Implementation(ideal.form, f"fixed{w}", q["A"] / S[:, None] * S[None, :],
                          q["B"] / S[:, None] * Din[None, :], q["C"] / Eu[:, None] * S[None, :],
                          ideal.delta, ideal.ts, ideal.n_y, ideal.n_r, dict(frac),
                          ideal.feedback)
    # a row whose fraction bits are negative (entries beyond the word) is aligned by a left
    # shift: the sums must still fit in int64 after it
    left = max(0, -int(np.min(np.minimum(frac["A"], frac["B"]) + _delta_shift(impl))),
               -int(np.min(frac["C"])))
    _check_int64(w, n_terms, left)
    ints = {k: np.rint(q[k] * 2.0 ** frac[k][:, None]).astype(np.int64) for k in q}
    return FixedPointController(impl, w, ints["A"], ints["B"], ints["C"],
                                {k: f.tolist() for k, f in frac.items()}, x_exp, in_exp, u_exp)


def _delta_shift(impl: Implementation) -> int:
    """k with Δ = 2⁻ᵏ (0 for the shift forms: no shift)."""
    return 0 if impl.delta is None else int(round(-np.log2(impl.delta)))


def _check_int64(w: int, n_terms: int, left: int) -> None:
    """Sums of `n_terms` products of two W-bit words, shifted left by `left` bits, fit int64."""
    if n_terms * 2.0 ** (2 * w - 2 + left) < 2.0 ** 62:
        return
    widest = int(np.floor((62 - left - np.log2(n_terms)) / 2 + 1))
    raise InputError(f"a {w}-bit word cannot be emulated in int64 for {n_terms} terms per "
                     f"state (products of two words summed"
                     + (f", then shifted left by {left} bits for the largest coefficients"
                        if left else "") + f"); at most {widest} bits.")


def _rshift(a, s):
    """``round(a / 2^s)``, ties up, in integers (a left shift where s < 0); s may be an array
    (one shift per entry)."""
    a = np.asarray(a, dtype=np.int64)
    s = np.asarray(s, dtype=np.int64)
    right = np.maximum(s, 0)
    half = np.where(s > 0, np.left_shift(np.int64(1), np.maximum(s - 1, 0)), 0)
    return np.where(s >= 0, (a + half) >> right, a << np.maximum(-s, 0))


def simulate_fixed_point(plant, fpc: FixedPointController, r, v) -> dict:
    """Run the loop with the controller computing in W-bit integers (module docstring).

    Returns
    -------
    dict
        ``y_pos``, ``u`` (float64, N × p and N × m), and ``saturations``: how many times a
        state, input or output was clipped to the word.
    """
    impl = fpc.implementation
    w = fpc.word
    lo, hi = -(1 << (w - 1)), (1 << (w - 1)) - 1
    one = float(1 << (w - 1))
    r, v = loop_signals(plant, impl, r, v)
    n_steps, p = r.shape
    fA, fB, fC = (np.asarray(fpc.frac[k], dtype=np.int64) for k in "ABC")
    fmin = np.minimum(fA, fB)  # each state's accumulator: the coarser of its two rows
    k_delta = _delta_shift(impl)
    in_scale = 2.0 ** -fpc.in_exp[:impl.n_y + impl.n_r] * one
    u_scale = 2.0 ** fpc.u_exp / one
    X = np.zeros(impl.n_states, dtype=np.int64)
    carry = np.zeros(impl.n_states, dtype=np.int64)
    sat = 0
    xp = np.zeros(plant.A.shape[0])
    Ap, Bp, Ca, Da, Cp = plant.A, plant.B, plant.C_acc, plant.D_acc, plant.C_pos
    y_pos = np.empty((n_steps, p))
    u_out = np.empty((n_steps, Bp.shape[1]))

    def output(X):
        nonlocal sat
        U = _rshift(fpc.qC @ X, fC)
        sat += int(np.count_nonzero((U < lo) | (U > hi)))
        return np.clip(U, lo, hi)

    U = output(X)
    for k in range(n_steps):
        uf = U * u_scale
        y_acc = Ca @ xp + Da @ uf + v[k]
        y_pos[k] = Cp @ xp
        u_out[k] = uf
        IN = np.rint(np.concatenate([y_acc, r[k]]) * in_scale)
        sat += int(np.count_nonzero((IN < lo) | (IN > hi)))
        IN = np.clip(IN, lo, hi).astype(np.int64)
        if impl.feedback:
            IN = np.concatenate([IN, U])
        acc = _rshift(fpc.qA @ X, fA - fmin) + _rshift(fpc.qB @ IN, fB - fmin)
        if impl.delta is None:
            new = _rshift(acc, fmin)
        elif impl.compensated:  # error feedback: the dropped remainder joins the next sum
            total = acc + carry
            inc = _rshift(total, fmin + k_delta)
            carry = total - _rshift(inc, -(fmin + k_delta))
            new = X + inc
        else:
            new = X + _rshift(acc, fmin + k_delta)
        sat += int(np.count_nonzero((new < lo) | (new > hi)))
        X = np.clip(new, lo, hi)
        xp = Ap @ xp + Bp @ uf
        U = output(X)
    return {"y_pos": y_pos, "u": u_out, "saturations": sat}
