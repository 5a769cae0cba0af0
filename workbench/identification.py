"""Subspace identification of the inertance with the bias as a constant input, (3.1)–(3.6).

The data obey (3.1)–(3.4): ``x(k+1) = A x + B u``, ``y_acc = C_acc x + D_acc u + v`` with
``ũ = [u; 1]``, ``B̃ = [B, 0]`` and ``D̃ = [D_acc, v]``.  The algorithm is PO-MOESP
(Verhaegen, 1994) in two steps, following NOTES §3:

1. **A and C_acc** from the column space of the extended observability matrix.  The constant
   input is *not* put into the block-Hankel input matrix (s identical rows of ones make it
   rank-deficient and, with noisy data, wreck the estimate).  Instead the single ones row is
   projected out of every Hankel matrix, which is the same as centering each Hankel row.
2. **B, D_acc, x0 and v** by one linear least-squares fit of the output,
   ``y(k) = C A^k x0 + Σ_t C A^(k-1-t) B u(t) + D u(k) + v``, in which the ones column enters
   only through D̃'s last column; B̃'s last column is fixed at zero, which is what makes v
   identifiable.

References
----------
M. Verhaegen, "Identification of the deterministic part of MIMO state space models given in
innovations form from input-output data", Automatica 30(1), 61–74, 1994.
doi:10.1016/0005-1098(94)90229-1
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field

import control
import numpy as np
import scipy.fft
import scipy.linalg

from ._results import Result
from ._validation import as_int, as_positive_scalar, as_record
from .errors import AssumptionError, InputError, NumericalError
from .resources import check_memory

__all__ = ["InertanceModel", "identify_inertance", "hankel_singular_values", "markov_parameters",
           "relative_markov_error", "continuous_poles", "pole_error", "output_regressors",
           "fit_output_parameters"]


@dataclass(frozen=True, repr=False, eq=False)
class InertanceModel(Result):
    """An identified inertance (3.5)–(3.6).

    Attributes
    ----------
    A, B, C_acc, D_acc : ndarray
        The identified realization (in the basis subspace identification chose).
    v : (p,) ndarray
        The bias estimate v_id (reported; the design does not use it, the bias drifts).
    x0 : (n,) ndarray
        Estimated initial state of the record.
    ts : float
        Sampling time.
    singular_values : ndarray
        Singular values of the projected Hankel matrix, for order selection.
    settings : dict
        Order, block rows, samples used.
    fit_percent : (p,) ndarray
        Per-channel NRMSE fit (100 is perfect) of the model's simulated output, with x0 and v,
        against the identification record.
    residual_rms : (p,) ndarray
        RMS of that simulation error.
    elapsed_s : float
        Wall time of the identification.
    K : (n, p) ndarray or None
        Kalman gain of the innovations form (the noise model), if estimated.
    """

    A: np.ndarray
    B: np.ndarray
    C_acc: np.ndarray
    D_acc: np.ndarray
    v: np.ndarray
    x0: np.ndarray
    ts: float
    singular_values: np.ndarray
    settings: dict = field(default_factory=dict)
    fit_percent: np.ndarray = field(default_factory=lambda: np.zeros(0))
    residual_rms: np.ndarray = field(default_factory=lambda: np.zeros(0))
    elapsed_s: float = 0.0
    K: np.ndarray | None = None

    @property
    def order(self) -> int:
        return self.A.shape[0]

    @property
    def inertance(self) -> control.StateSpace:
        """The identified inertance (3.10) as a `control.StateSpace`."""
        return control.ss(self.A, self.B, self.C_acc, self.D_acc, self.ts)

    def _repr_html_(self) -> str:
        from .reporting import html_repr

        return html_repr(self)

    def __repr__(self) -> str:
        fit = ", ".join(f"{f:.6g}" for f in self.fit_percent)
        v = ", ".join(f"{x:.6g}" for x in self.v)
        return (f"InertanceModel(order={self.order}, ts={self.ts:g} s, v_id=[{v}], "
                f"fit=[{fit}] %, block_rows={self.settings.get('block_rows')}, "
                f"N={self.settings.get('n_samples')}, {self.elapsed_s * 1e3:.0f} ms)")


def _block_hankel(x: np.ndarray, start: int, rows: int, out: np.ndarray) -> None:
    """Write into `out` (``rows · channels`` × cols) the block-Hankel matrix with `rows` block
    rows from samples ``start..start+rows+cols-2``."""
    n_ch, cols = x.shape[1], out.shape[1]
    for i in range(rows):
        out[i * n_ch:(i + 1) * n_ch, :] = x[start + i:start + i + cols, :].T


def _projected_svd(u: np.ndarray, y: np.ndarray, s: int,
                   resolve: int) -> tuple[np.ndarray, np.ndarray]:
    """PO-MOESP: left singular vectors and singular values of L32, the projected block of the
    LQ factor of centered [U_f; U_p; Y_p; Y_f].

    The triangular factor comes from the Cholesky factor of the Gram matrix ``H Hᵀ`` built
    from lagged products of the record (the block-Hankel structure, as SLICOT's IB01MD with
    ALG = 'C'), which needs O(N (m + p)² s) operations instead of the QR's O(N (m + p)² s²).
    Squaring the matrix squares its condition number: the Cholesky factor is refused when it
    is ill-conditioned (reciprocal condition number below :data:`GRAM_RCOND`), and even when
    it is accepted the squared singular values carry an absolute error of about eps σ₀², so a
    singular value r σ₀ is known only to a relative eps / r².  When singular value `resolve`
    (1-based: the model order, where the rank decision is made) lies below
    :data:`GRAM_SV_FLOOR` σ₀, the decision would rest on rounding, and the QR of the Hankel
    matrix is used instead, as on noise-free records (SLICOT also falls back to the QR).
    """
    m = u.shape[1]
    i1, i2 = m * s, m * s + (m + y.shape[1]) * s
    R = _gram_factor(u, y, s)
    if R is not None:
        U, sv = _left_singular(R.T[i2:, i1:i2])
        if sv[resolve - 1] >= GRAM_SV_FLOOR * sv[0]:
            return U, sv
    return _left_singular(_qr_factor(u, y, s).T[i2:, i1:i2])


#: Hankel matrices up to this many entries are built for the first block row of the Gram
#: matrix (one product); larger ones are not (:func:`_lagged_gram`).
SMALL_HANKEL = 1 << 21

#: Output least squares with up to this many regressor entries are solved whole (as they
#: stand, Φ of :func:`output_regressors`); larger ones are separated (see
#: :func:`fit_output_parameters`).  Both give the same solution up to round-off.
WHOLE_LS_ENTRIES = 1 << 21

#: Smallest reciprocal condition number (LAPACK dtrcon, 1-norm) of the Gram matrix's Cholesky
#: factor that :func:`_projected_svd` accepts; below it the QR of the Hankel matrix is used.
GRAM_RCOND = 1e-10

#: Smallest singular value of L32 (relative to the largest) at the model order that the Gram
#: route resolves (:func:`_projected_svd`): its relative error is up to eps / r², 2e-4 at
#: r = 1e-6 (measured on a one-mass record: 3.7e-7 at r = 7.5e-6, 3 % at r = 7.5e-8).
GRAM_SV_FLOOR = 1e-6


@functools.lru_cache(maxsize=8)
def _hankel_order(m: int, p: int, s: int) -> np.ndarray:
    """Rows of [U_f; U_p; Y_p; Y_f] in the 2s-block Hankel matrix of z = [u, y] (cached,
    read-only)."""
    c = m + p
    past, future = np.arange(s)[:, None] * c, np.arange(s, 2 * s)[:, None] * c
    u_ch, y_ch = np.arange(m), m + np.arange(p)
    order = np.concatenate([(future + u_ch).ravel(), (past + u_ch).ravel(),
                            (past + y_ch).ravel(), (future + y_ch).ravel()])
    order.flags.writeable = False
    return order


def _gram_factor(u: np.ndarray, y: np.ndarray, s: int) -> np.ndarray | None:
    """Upper Cholesky factor R of the centered, scaled Gram matrix (Rᵀ R = H Hᵀ), or None."""
    m = u.shape[1]
    z = np.empty((u.shape[0], m + y.shape[1]))
    # centered: the Hankel rows are centered anyway, and this keeps the sums small
    np.subtract(u, u.sum(axis=0) / u.shape[0], out=z[:, :m])
    np.subtract(y, y.sum(axis=0) / y.shape[0], out=z[:, m:])
    rows, cols = 2 * s, z.shape[0] - 2 * s + 1
    gram = _lagged_gram(z, rows, cols, inputs=m) / cols
    R, info = scipy.linalg.lapack.dpotrf(gram, lower=0, clean=1)
    if info != 0:  # not numerically positive definite
        return None
    rcond, info = scipy.linalg.lapack.dtrcon(R, norm="1", uplo="U", diag="N")
    if info != 0 or not rcond >= GRAM_RCOND:
        return None
    return R


def _lagged_gram(z: np.ndarray, rows: int, cols: int, *, inputs: int | None = None) -> np.ndarray:
    """``H Hᵀ`` of the centered `rows`-block Hankel matrix of z, from its lagged products.

    O(N c² rows) operations: the first block row ``G[0, d] = Σ_{t<cols} z(t) z(t + d)ᵀ`` (one
    product with the Hankel matrix when it is small, one per lag otherwise, so that a long
    record never builds it), then along each block diagonal the window slides by one sample,
    ``G[i, i + d] = G[i − 1, i − 1 + d] + P[i − 1, i − 1 + d]`` with
    ``P[l, k] = z(l + cols) z(k + cols)ᵀ − z(l) z(k)ᵀ``.  A small Gram matrix (at most
    :data:`SMALL_GRAM` rows) takes those sums as one cumulative sum over the block diagonals
    (gathered and scattered with cached indices, :func:`_diagonal_indices`); a larger one one
    slice update per block row.  Block (i, j) is in rows i·c … of the result; with `inputs`
    (the first `inputs` columns of z are forces), the rows are in the order
    [U_f; U_p; Y_p; Y_f] of :func:`_hankel_order` instead.
    """
    c = z.shape[1]
    n = rows * c
    if n * cols <= SMALL_HANKEL:
        z = np.ascontiguousarray(z)
        # W[i c + α, t] = z[i + t, α]: the Hankel matrix as a view (sliding_window_view's
        # Python overhead was a fifth of this function on short records)
        W = np.lib.stride_tricks.as_strided(z, (rows, c, cols), (z.strides[0], z.strides[1],
                                            z.strides[0]), writeable=False).reshape(n, cols)
        first = W[:c] @ W.T
    else:
        head = z[:cols].T
        first = np.hstack([head @ z[d:d + cols] for d in range(rows)])
    a, b = z[cols:cols + rows - 1].ravel(), z[:rows - 1].ravel()
    # block (l, k) of P: z(l + cols) z(k + cols)ᵀ − z(l) z(k)ᵀ; one zero after it (the small
    # route's gather points there past the block triangle)
    P_flat = np.empty(a.size ** 2 + 1)
    P = P_flat[:-1].reshape(a.size, a.size)
    np.multiply.outer(a, a, out=P)
    P -= np.multiply.outer(b, b)
    P_flat[-1] = 0.0
    order = None if inputs is None else _hankel_order(inputs, c - inputs, rows // 2)
    if n <= SMALL_GRAM:
        skew, full = _diagonal_indices(rows, c, inputs)
        V = np.empty((rows, rows * c * c))  # V[i, (d, α, β)] = G[i, i + d][α, β]
        V[0] = first.reshape(c, rows, c).transpose(1, 0, 2).ravel()
        np.cumsum(P_flat.take(skew), axis=0, out=V[1:])
        V[1:] += V[0]
        G = V.ravel().take(full)
    else:
        G = np.empty((n, n))
        G[:c] = first
        for i in range(1, rows):  # the upper block triangle, one block row at a time
            r, q = i * c, (i - 1) * c
            G[r:r + c, r:] = G[q:r, q:n - c] + P[q:r, q:]
        G = np.triu(G) + np.triu(G, 1).T
        if order is not None:
            G = G[np.ix_(order, order)]
    # Center every Hankel row: subtract the product of the window means.
    csum = np.empty((z.shape[0] + 1, c))
    csum[0] = 0.0
    np.cumsum(z, axis=0, out=csum[1:])
    mu = ((csum[cols:cols + rows] - csum[:rows]) / cols).reshape(-1)  # window means
    if order is not None:
        mu = mu[order]
    return G - cols * np.outer(mu, mu)


#: Gram matrices of at most this many rows are summed along their block diagonals at once
#: (:func:`_lagged_gram`); the cached indices take 16 n² bytes.
SMALL_GRAM = 400


@functools.lru_cache(maxsize=8)
def _diagonal_indices(rows: int, c: int, inputs: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Flat indices for :func:`_lagged_gram`'s small route.

    ``skew`` gathers P's block (k, k + d) into row k, column (d, α, β) of a (rows − 1, rows c²)
    array, pointing past P's end (at an appended zero) where k + d > rows − 2; ``full`` gathers
    the symmetric Gram matrix from ``V[i, (d, α, β)] = G[i, i + d][α, β]``, block (j, i) below
    the diagonal being block (i, j) transposed; its rows and columns in the Hankel order of
    :func:`_hankel_order` when `inputs` is given.
    """
    r1 = rows - 1
    k, d, al, be = np.ogrid[:r1, :rows, :c, :c]
    skew = np.where(k + d < r1, (k * c + al) * (r1 * c) + (k + d) * c + be, (r1 * c) ** 2)
    i, al, j, be = np.ogrid[:rows, :c, :rows, :c]
    upper = i <= j
    full = ((np.minimum(i, j) * rows + np.abs(j - i)) * c + np.where(upper, al, be)) * c \
        + np.where(upper, be, al)
    full = full.reshape(rows * c, rows * c)
    if inputs is not None:
        order = _hankel_order(inputs, c - inputs, rows // 2)
        full = full[np.ix_(order, order)]
    return skew.reshape(r1, rows * c * c), full


def _qr_factor(u: np.ndarray, y: np.ndarray, s: int) -> np.ndarray:
    """Upper triangular factor of the QR of the centered, scaled Hankel matrix's transpose."""
    n_samples, m = u.shape
    p = y.shape[1]
    # one copy of the Hankel data, factored in place (measured peak: 1.03 copies), and the
    # margin of the other estimates (≥ 1.5× the measured peak) for the allocator and platform
    check_memory(1.75 * 8.0 * (2 * m + 2 * p) * s * n_samples,
                 f"the QR of the Hankel matrices of {n_samples} samples of {m} force(s) and {p} "
                 f"acceleration(s) with block_rows={s} (the record's Gram matrix is too "
                 f"ill-conditioned for the faster Cholesky route)",
                 "Use fewer samples (a shorter record), decimate it (identify_decimated, "
                 "--decimate), or fewer block rows.")
    cols = n_samples - 2 * s + 1
    # [U_f; U_p; Y_p; Y_f] written into one array (one copy of the Hankel data; stacking
    # separate blocks held two), factored in place (mode="r" copied it and returned a
    # cols × rows R: three copies at its peak); the same LAPACK call, the same R to the bit
    k = (2 * m + 2 * p) * s
    H = np.empty((k, cols))
    row = 0
    for x, start in ((u, s), (u, 0), (y, 0), (y, s)):
        _block_hankel(x, start, s, H[row:row + x.shape[1] * s])
        row += x.shape[1] * s
    # Projecting out the single ones row of the constant input = centering every Hankel row.
    H -= H.mean(axis=1, keepdims=True)
    H /= np.sqrt(cols)
    return scipy.linalg.qr(H.T, mode="raw", overwrite_a=True, check_finite=False)[1]


def hankel_singular_values(u, y_acc, *, block_rows: int = 20) -> np.ndarray:
    """Singular values of the PO-MOESP projected Hankel matrix, largest first (order selection).

    Parameters
    ----------
    u : (N, m) array_like
        Force samples.
    y_acc : (N, p) array_like
        Biased acceleration samples.
    block_rows : int
        Block rows of the Hankel matrices.

    Returns
    -------
    ndarray
        Singular values of the projected block-Hankel matrix, descending.
    """
    s = as_int(block_rows, "block_rows", minimum=2)
    u, y = as_record(u, y_acc)
    _check_record_length(u, y, s)
    return _projected_svd(u, y, s, resolve=s * y.shape[1])[1]


def _check_record_length(u: np.ndarray, y: np.ndarray, s: int) -> None:
    n_samples, m = u.shape
    need = (2 * m + 2 * y.shape[1]) * s + 1
    if n_samples - 2 * s + 1 < need:
        raise InputError(f"{n_samples} samples are too few for block_rows={s}: need at least "
                         f"{need + 2 * s - 1}.")


def _powers(A: np.ndarray, first: np.ndarray, n_samples: int) -> np.ndarray:
    """``first A^k`` for k < N by doubling: log₂ N vectorized products."""
    q, n = first.shape
    out = np.empty((n_samples * q, n))  # rows (k, r): one 2-D product per doubling
    out[:q] = first
    length, A_pow = 1, np.asarray(A, dtype=float)
    while length < n_samples:
        k = min(length, n_samples - length)
        out[length * q:(length + k) * q] = out[:k * q] @ A_pow
        length *= 2
        if length < n_samples:
            A_pow = A_pow @ A_pow
    return out.reshape(n_samples, q, n)


def _shared_regressors(A: np.ndarray, C: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Regressors of x0 and vec(B), shape (N, p, n + n·m): the columns every output shares.

    ``[k, r, :n]`` is ``C_r A^k`` and column i of the B[:, j] block is
    ``Σ_{t<k} C_r A^(k-1-t) e_i u_j(t)``, the FFT convolution of the impulse responses with
    u_j, or on long records the modal recursions of :func:`_modal_forced` where they are as
    accurate.  `C` may be any (q, n) matrix: the fit uses the triangular factor of C when there are
    more outputs than states.
    """
    n_samples, m = u.shape
    p, n = C.shape
    out = np.empty((n_samples, p, n + m * n))
    out[:, :, :n] = H = _powers(A, np.asarray(C, dtype=float), n_samples)
    # [k, r, j, i]: response of y_r to B[i, j]; vec(B) column-major is index i + n*j.
    forced = out[:, :, n:].reshape(n_samples, p, m, n)
    forced[0] = 0.0
    if n_samples >= MODAL_SAMPLES and _modal_forced(A, np.asarray(C, dtype=float), u,
                                                    forced[1:]):
        return out
    # One FFT convolution of every impulse response with every input (linear: length 2N - 1).
    length = scipy.fft.next_fast_len(2 * n_samples - 1, real=True)
    spec = (scipy.fft.rfft(H, n=length, axis=0)[:, :, None, :]
            * scipy.fft.rfft(u, n=length, axis=0)[:, None, :, None])
    forced[1:] = scipy.fft.irfft(spec, n=length, axis=0)[:n_samples - 1]
    return out


#: Records at least this long take the modal route for the forced response
#: (:func:`_modal_forced`, O(N n m) first-order recursions) when it is as accurate; shorter
#: ones the FFT convolution (measured, order 6 with poles at 0.97: 5 000 samples, one input
#: and output, FFT 1.0 against modal 1.5 ms; 20 000 samples, 2 inputs, 4 outputs, 37
#: against 12 ms; 100 000 samples, 2 inputs, 4 outputs, 0.45 against 0.16 s).
MODAL_SAMPLES = 10_000

#: Largest a-priori error of the modal route, ``eps cond(V) / (1 − ρ(A))``, that it is taken
#: with: the recursions accumulate rounding over about 1 / (1 − |λ|) samples and V amplifies
#: it.  At this bound its error is the FFT route's (measured against a long-double recursion:
#: poles at 0.97, 1e-15 for both; the paper's model at 1 kHz, ρ = 1 − 1.9e-5: modal 1.2e-11,
#: FFT 1.7e-13, so that model keeps the FFT).
MODAL_ERROR = 1e-13


def _modal_forced(A: np.ndarray, C: np.ndarray, u: np.ndarray, out: np.ndarray) -> bool:
    """``out[k - 1, r, j, i] = Σ_{t<k} C_r A^(k-1-t) e_i u_j(t)`` for k = 1 … N − 1, through
    A = V Λ V⁻¹: each mode's response to u_j is the first-order recursion
    ``s(k) = λ s(k − 1) + u_j(k − 1)`` (``scipy.signal.lfilter``), and
    ``out[k − 1, r, j, i] = Σ_l (C V)[r, l] s_l(k) (V⁻¹)[l, i]``.  Returns False (and writes
    nothing) when that would be less accurate than the FFT route (:data:`MODAL_ERROR`)."""
    import scipy.signal

    lam, V = np.linalg.eig(A)
    decay = 1.0 - np.abs(lam).max()
    if not (decay > 0 and np.finfo(float).eps * np.linalg.cond(V) <= MODAL_ERROR * decay):
        return False
    Vinv = np.linalg.inv(V)
    q, n = C.shape
    W = ((C @ V).T[:, :, None] * Vinv[:, None, :]).reshape(n, q * n)  # W[l, (r, i)]
    S = np.empty((u.shape[0] - 1, n), dtype=complex)
    for j in range(u.shape[1]):
        for l in range(n):
            S[:, l] = scipy.signal.lfilter([1.0], [1.0, -lam[l]], u[:-1, j])
        out[:, :, j, :] = (S @ W).real.reshape(-1, q, n)
    return True


def output_regressors(A: np.ndarray, C: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Regressor Φ of shape (N·p, n + n·m + p·m + p) with ``vec(y) = Φ θ``.

    ``θ = [x0; vec(B); vec(D); v]`` (column-major vec), for the model
    ``y(k) = C A^k x0 + Σ_{t<k} C A^(k-1-t) B u(t) + D u(k) + v``.

    The impulse responses ``C A^k`` come from doubling (``C A^(k+L) = (C A^k) A^L``, log₂ N
    vectorized products) and the forced part is their FFT convolution with each input
    (``scipy.signal.fftconvolve``).  Against a long-double recursion the columns agree to
    2e-13 relative on a 20 000-sample two-mass record; the state-space simulation this
    replaced was 4.6× (two-mass, 60 000 samples) to 24× (20 states, 10 inputs) slower.
    """
    n_samples, m = u.shape
    p = C.shape[0]
    D_cols = np.zeros((n_samples, p, p * m))
    for j in range(m):
        for r in range(p):
            D_cols[:, r, r + p * j] = u[:, j]
    cols = [_shared_regressors(A, C, u), D_cols, np.broadcast_to(np.eye(p), (n_samples, p, p))]
    return np.concatenate(cols, axis=2).reshape(n_samples * p, -1)


def fit_output_parameters(A, C, u, y, *, estimate_bias: bool = True) -> dict:
    """Step 2 of the module docstring: x0, B, D_acc and v by linear least squares, A and C fixed.

    A small problem ``vec(y) = Φ θ`` (:func:`output_regressors`, at most
    :data:`WHOLE_LS_ENTRIES` entries) is solved as it stands.  A large one is separated: row r
    of D_acc and v_r multiply the same regressor ``W = [u, 1]`` in every output, so they are
    projected out (Frisch–Waugh–Lovell), x0 and B come from the projected problem of n + n·m
    unknowns (with p > n on the rows ``Q_cᵀ y`` of the QR ``C = Q_c R_c``, which carry all
    that x0 and B explain), and then D_acc and v from W.  The solution is the whole problem's;
    the work is O(N min(p, n) (n + n m)²) instead of O(N p (n + n m + p m + p)²), which on
    28 outputs was 90 % of the identification time.

    Parameters
    ----------
    A : (n, n) ndarray
        State matrix at the sampling time of the record.
    C : (p, n) ndarray
        Output matrix.
    u : (N, m) ndarray
        Force samples.
    y : (N, p) ndarray
        Biased acceleration samples.
    estimate_bias : bool, keyword-only
        Fit the constant v; otherwise v = 0.

    Returns
    -------
    dict
        ``x0, B, D_acc, v, fit_percent, residual_rms`` (keywords of :class:`InertanceModel`)
        and ``residual``, the simulation error (N, p).

    Raises
    ------
    NumericalError
        If the least-squares problem is rank-deficient (non-exciting input).
    """
    n_samples, m = u.shape
    p, n = C.shape
    if estimate_bias:
        W = np.ones((n_samples, m + 1))
        W[:, :m] = u
    else:
        W = u
    n_total = n + n * m + p * W.shape[1]
    if n_samples * p * n_total <= WHOLE_LS_ENTRIES or p == 1:
        theta, coef, shared, rank = _whole_fit(A, C, u, y, W, estimate_bias)
    else:
        theta, coef, shared, rank = _separated_fit(A, C, u, y, W)
    if rank < n_total:
        raise NumericalError(f"the final least-squares step for B, D, x0, v is rank-deficient "
                             f"(rank {rank} of {n_total}): the input does not excite the "
                             f"system enough.")
    D = coef[:m].T
    v = coef[m] if estimate_bias else np.zeros(p)
    y_hat = shared + W @ coef
    return dict(x0=theta[:n], B=theta[n:].reshape((n, m), order="F"), D_acc=D, v=v,
                residual=y - y_hat, **fit_statistics(y, y_hat))


def _whole_fit(A, C, u, y, W, estimate_bias):
    """``vec(y) = Φ θ`` as it stands: (θ_shared, coef of W (n_w, p), shared part, rank)."""
    n_samples, m = u.shape
    p, n = C.shape
    Psi = _shared_regressors(A, C, u)  # (N, p, n_s)
    n_s = Psi.shape[2]
    if p == 1:  # Φ is [Ψ, W] itself
        sol, rank = _scaled_lstsq(np.hstack([Psi[:, 0, :], W]), y[:, 0])
        return sol[:n_s], sol[n_s:, None], Psi[:, 0, :] @ sol[:n_s, None], rank
    Phi = output_regressors(A, C, u)
    sol, rank = _scaled_lstsq(Phi if estimate_bias else Phi[:, :-p], y.ravel())
    theta = sol[:n_s]
    D = sol[n_s:n_s + p * m].reshape((p, m), order="F")
    coef = np.vstack([D.T, sol[n_s + p * m:][None, :]]) if estimate_bias else D.T
    return theta, coef, (Psi.reshape(n_samples * p, n_s) @ theta).reshape(n_samples, p), rank


def _separated_fit(A, C, u, y, W):
    """The separated route of :func:`fit_output_parameters`; same returns as :func:`_whole_fit`."""
    n_samples = u.shape[0]
    p, n = C.shape
    if p > n:  # C = Q_c R_c: the rows Q_cᵀ y(k) carry everything x0 and B explain
        Q_c, F = np.linalg.qr(C)
        target = y @ Q_c
    else:
        Q_c, F, target = None, C, y
    Psi = _shared_regressors(A, F, u)  # (N, q, n_s), q = min(p, n)
    q, n_s = Psi.shape[1:]
    Q_w, R_w = np.linalg.qr(W)
    sv_w = np.linalg.svd(R_w, compute_uv=False)  # the singular values of W
    rank_w = int(np.sum(sv_w > sv_w[0] * max(W.shape) * np.finfo(float).eps))
    flat = Psi.reshape(n_samples, q * n_s)
    proj = (flat - Q_w @ (Q_w.T @ flat)).reshape(n_samples * q, n_s)
    theta, rank_s = _scaled_lstsq(proj, (target - Q_w @ (Q_w.T @ target)).ravel())
    shared = (flat.reshape(n_samples * q, n_s) @ theta).reshape(n_samples, q)
    if Q_c is not None:
        shared = shared @ Q_c.T
    coef = scipy.linalg.solve_triangular(R_w, Q_w.T @ (y - shared))  # (n_w, p)
    return theta, coef, shared, rank_s + p * rank_w


#: Tall least squares with more entries than this and a scaled condition number below
#: :data:`NORMAL_COND` are solved by the normal equations and one refinement step (one pass
#: over the matrix, BLAS-3) instead of the SVD-based ``lstsq``.
NORMAL_ENTRIES = 1 << 20
NORMAL_COND = 1e4


def _scaled_lstsq(M: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, int]:
    """Least squares with unit-norm columns (x0, B, D, v differ in scale); solution and rank.

    A large, well-conditioned problem goes through the normal equations with one step of
    iterative refinement: the error is then about ``eps · cond²`` of one more solve, below
    1e-12 relative for the accepted ``cond ≤ 1e4`` (and the same matrix, scaled, is what the
    SVD would see).  Any other tall problem whose triangular factor is well conditioned
    (:data:`QR_RCOND`) is solved by Householder QR, the same solution as the SVD's to
    ``eps · cond``; whatever is ill-conditioned or rank-deficient goes to ``lstsq``.
    """
    scale = np.sqrt(np.einsum("ij,ij->j", M, M))
    scale[scale == 0] = 1.0
    Ms = M / scale
    rows, cols = Ms.shape
    if Ms.size > NORMAL_ENTRIES and rows > 20 * cols:
        gram = Ms.T @ Ms
        eig = np.linalg.eigvalsh(gram)
        if eig[0] > 0 and eig[-1] / eig[0] < NORMAL_COND**2:
            cho = scipy.linalg.cho_factor(gram)
            x = scipy.linalg.cho_solve(cho, Ms.T @ b)
            x = x + scipy.linalg.cho_solve(cho, Ms.T @ (b - Ms @ x))
            return x / scale, Ms.shape[1]
    x = _qr_solve(Ms, b[:, None])
    if x is not None:
        return x[:, 0] / scale, cols
    x, _, rank, _ = np.linalg.lstsq(Ms, b, rcond=None)  # SVD: rank-revealing, minimum norm
    return x / scale, int(rank)


def _qr_solve(M: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """Least-squares solution of a tall ``M x = b`` (b of shape (rows, k)) by Householder QR
    (LAPACK dgeqrf, dormqr, dtrtrs), or None when M's triangular factor is ill-conditioned
    (:data:`QR_RCOND`) or M is wide: then the caller's rank-revealing SVD decides."""
    rows, cols = M.shape
    if not rows >= cols > 0:
        return None
    lapack = scipy.linalg.lapack
    qr, tau, _, info = lapack.dgeqrf(M)
    R = qr[:cols]  # dtrcon and dtrtrs read only the upper triangle
    rcond, info_c = lapack.dtrcon(R, norm="1", uplo="U", diag="N")
    if info != 0 or info_c != 0 or not rcond >= QR_RCOND:
        return None
    qtb, _, info = lapack.dormqr("L", "T", qr, tau, b, lwork=max(64, 64 * b.shape[1]))
    x, info_t = lapack.dtrtrs(R, qtb[:cols])
    return x if info == 0 and info_t == 0 else None


#: Smallest reciprocal condition number (dtrcon, 1-norm) of the scaled regressors' triangular
#: factor that :func:`_scaled_lstsq` solves by QR; below it (cond₂ could exceed 1e10 · columns,
#: near lstsq's rank threshold eps · rows) the SVD-based ``lstsq`` decides the rank.
QR_RCOND = 1e-10


def fit_statistics(y, y_hat) -> dict:
    """Per-channel NRMSE fit and residual RMS of a simulated output against a record.

    Parameters
    ----------
    y, y_hat : (N, p) ndarray
        Measured and simulated output.

    Returns
    -------
    dict
        ``fit_percent`` (100 is perfect; ``100 (1 − ‖y − ŷ‖ / ‖y − ȳ‖)``) and
        ``residual_rms``, each of shape (p,).
    """
    err = y - y_hat
    dev = y - y.sum(axis=0) / y.shape[0]
    denom = np.sqrt(np.einsum("ij,ij->j", dev, dev))
    denom[denom == 0] = 1.0
    sq = np.einsum("ij,ij->j", err, err)
    return dict(fit_percent=100.0 * (1.0 - np.sqrt(sq) / denom),
                residual_rms=np.sqrt(sq / y.shape[0]))


def simulate_output(A, B, C, D, v, x0, u) -> np.ndarray:
    """The model's acceleration ``y(k) = C A^k x0 + Σ C A^(k-1-t) B u(t) + D u(k) + v``.

    Parameters
    ----------
    A, B, C, D : ndarray
        The realization.
    v : (p,) ndarray
        Constant bias.
    x0 : (n,) ndarray
        Initial state.
    u : (N, m) ndarray
        Force samples.

    Returns
    -------
    (N, p) ndarray
    """
    B, C, D = (np.asarray(M, dtype=float) for M in (B, C, D))
    theta = np.concatenate([np.asarray(x0, float), B.ravel(order="F")])
    shared = _shared_regressors(A, C, u) @ theta
    return shared + u @ D.T + np.asarray(v, float)


def identify_inertance(u, y_acc, ts: float, order: int, *, block_rows: int = 20,
                       estimate_bias: bool = True, noise_model: bool = False) -> InertanceModel:
    """Identify the inertance and the constant bias from force and biased acceleration data.

    Implements (3.1)–(3.6) by PO-MOESP with the constant input handled as described in the
    module docstring.

    Parameters
    ----------
    u : (N, m) array_like
        Force samples.
    y_acc : (N, p) array_like
        Biased acceleration samples.
    ts : float
        Sampling time of the record (s).
    order : int
        Model order n.
    block_rows : int, keyword-only
        Number s of block rows of the Hankel matrices; needs ``s * p > order``.
    estimate_bias : bool, keyword-only
        Fit the constant v (the paper's ũ = [u; 1]).  Without it the data are taken as unbiased.
    noise_model : bool, keyword-only
        Also estimate the Kalman gain K of the innovations form from the residual
        (:func:`workbench.noise_model.kalman_gain`), for one-step prediction; stored as
        ``model.K`` (None, with the reason in ``settings["noise_model"]``, if there is none).

    Returns
    -------
    InertanceModel

    Raises
    ------
    InputError
        On malformed data, mismatched lengths, or an order the data cannot support.
    NumericalError
        If the shift-invariance or least-squares step is rank-deficient (non-exciting input).
    """
    start = time.perf_counter()
    ts = as_positive_scalar(ts, "ts")
    order = as_int(order, "order")
    s = as_int(block_rows, "block_rows", minimum=2)
    u, y = as_record(u, y_acc)
    n_samples, m = u.shape
    p = y.shape[1]
    if s * p <= order:
        raise InputError(f"order {order} needs block_rows * p > order; got block_rows={s}, p={p}. "
                         f"Increase block_rows to at least {order // p + 1}.")
    _check_record_length(u, y, s)
    constant = np.flatnonzero(np.all(u == u[0], axis=0))  # (std == 0 misses 0.1, 0.1, …)
    if constant.size:
        held = ", ".join(f"u[:, {j}] = {u[0, j]:.6g}" for j in constant)
        raise InputError(f"u has a constant channel ({held} throughout); the input must excite "
                         "the system (white noise, as in Sec. 5).")

    _check_identification_memory(n_samples, m, p, s, order)
    U, sv = _projected_svd(u, y, s, resolve=order)
    if sv[order - 1] <= sv[0] * 1e-14:
        raise NumericalError(f"the data support fewer than {order} states: singular value "
                             f"{order} is {sv[order - 1]:.3g} against {sv[0]:.3g} for the first. "
                             f"Lower the order or excite the system better.")
    Gamma = U[:, :order] * np.sqrt(sv[:order])
    C = Gamma[:p, :]
    A = _qr_solve(Gamma[:-p, :], Gamma[p:, :])
    rank = order
    if A is None:  # ill-conditioned: the SVD's rank decides
        A, _, rank, _ = np.linalg.lstsq(Gamma[:-p, :], Gamma[p:, :], rcond=None)
    if rank < order:
        raise NumericalError(f"shift-invariance step is rank-deficient (rank {rank} < {order}).")
    rho = _spectral_radius(A)
    growth = n_samples * np.log10(rho) if rho > 0 else -np.inf  # decades over the record
    if not growth <= MAX_FREE_RESPONSE_GROWTH:
        # The output least squares simulates A's free response over the whole record: growing
        # by more than 10⁶ its regressors are meaningless (and overflow further on). A model
        # just outside the unit circle (noise on a lightly damped mode) is left to the checks
        # downstream; one that explodes over the record is no model of a stable plant.
        raise AssumptionError(
            "stable plant",
            f"the identified A of order {order} has spectral radius {rho:.6g}: its free "
            f"response grows by 10^{growth:.3g} over the {n_samples} samples, and the method "
            "assumes a stable plant. The record is not the response of one (no system in it, "
            "a drifting or saturated sensor) or the order is too high for it. Lower the order "
            "(suggest_order) or check the record.")

    fit_out = fit_output_parameters(A, C, u, y, estimate_bias=estimate_bias)
    arrays = [(k, val) for k, val in (("A", A), ("C_acc", C), *fit_out.items())
              if isinstance(val, np.ndarray)]
    finite = np.isfinite(np.concatenate([val.ravel() for _, val in arrays]))
    if not finite.all():
        bad = [k for k, val in arrays if not np.all(np.isfinite(val))]
        raise NumericalError(f"the identified model has non-finite entries in {bad}: the data "
                             "overflow double precision or do not determine the model; rescale "
                             "the units or check the record.")
    residual = fit_out.pop("residual")
    settings = dict(order=order, block_rows=s, n_samples=n_samples, estimate_bias=estimate_bias,
                    algorithm="PO-MOESP, constant input projected out, bias in final LS")
    K = None
    if noise_model:
        from .noise_model import kalman_gain

        try:
            K, R_e = kalman_gain(A, C, residual)
            settings["noise_model"] = {"innovation_cov": R_e.tolist()}
        except NumericalError as err:
            settings["noise_model"] = {"none": str(err)}
    return InertanceModel(A=A, C_acc=C, ts=ts, singular_values=sv, settings=settings,
                          elapsed_s=time.perf_counter() - start, K=K, **fit_out)


def _left_singular(L32: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Left singular vectors and singular values of the wide L32, from LAPACK's dgesdd on its
    transpose (tall, the layout of the Cholesky factor it is cut from: a third faster on short
    records than ``np.linalg.svd`` of the wide matrix, same routine)."""
    _, sv, vt, info = scipy.linalg.lapack.dgesdd(L32.T, compute_uv=1, full_matrices=0)
    if info != 0:
        raise NumericalError(f"the SVD of the projected Hankel factor did not converge (LAPACK "
                             f"dgesdd info {info}); the record may contain extreme values.")
    return vt.T, sv


def _spectral_radius(A: np.ndarray) -> float:
    """max |λ(A)| by LAPACK's dgeev without eigenvectors (inf for a non-finite A)."""
    if not np.isfinite(A).all():
        return np.inf
    wr, wi, *_, info = scipy.linalg.lapack.dgeev(A, compute_vl=0, compute_vr=0)
    return float(np.hypot(wr, wi).max()) if info == 0 else np.inf


#: Largest growth (decades) of the identified A's free response over the record that the
#: output least squares accepts (see identify_inertance).
MAX_FREE_RESPONSE_GROWTH = 6.0


def _check_identification_memory(n_samples, m, p, s, order):
    """The Gram route's lagged products and the output least squares' regressors and spectra.

    (The QR route, taken on ill-conditioned records, checks its Hankel matrices itself.)
    """
    c, q, n_s = m + p, min(p, order), order * (1 + m)
    gram = 4.0 * (2 * s * c) ** 2 + 2.0 * (2 * s) ** 2 * c * c
    # Ψ, its projection and scaled copy; the FFT spectra (padded to up to 4N) and product
    regress = float(n_samples) * (3 * q * n_s + 8 * q * m * order + 4 * q * order + 4 * p)
    check_memory(8.0 * max(gram, regress),
                 lambda: f"identifying order {order} from {n_samples} samples of {m} force(s) "
                         f"and {p} acceleration(s) with block_rows={s}",
                 "Use fewer samples (a shorter record), decimate it (identify_decimated, "
                 "--decimate), or fewer block rows.")


def as_inertance_model(model) -> InertanceModel:
    """An :class:`InertanceModel` from a `control.StateSpace` (force → acceleration), a `Plant`
    or an InertanceModel (returned as is); bias and initial state zero for the first two.

    Parameters
    ----------
    model : InertanceModel, Plant or control.StateSpace
        The inertance; a StateSpace must be discrete-time.

    Returns
    -------
    InertanceModel
        With zero bias and initial state when built from a system.
    """
    if isinstance(model, InertanceModel):
        _check_channels(model.B.shape[1], model.C_acc.shape[0])
        return model
    if isinstance(model, control.StateSpace):
        if not model.isdtime(strict=True):
            raise InputError("the inertance should be a discrete-time control.StateSpace.")
        A, B, C, D = (np.asarray(M, dtype=float) for M in (model.A, model.B, model.C, model.D))
        ts = float(model.dt)
    elif all(hasattr(model, k) for k in ("A", "B", "C_acc", "D_acc", "ts")):
        A, B, C, D, ts = model.A, model.B, model.C_acc, model.D_acc, float(model.ts)
    else:
        raise InputError("expected an InertanceModel, a Plant or a discrete-time "
                         f"control.StateSpace; got {type(model).__name__}.")
    _check_channels(np.shape(B)[1], np.shape(C)[0])
    return InertanceModel(A=A, B=B, C_acc=C, D_acc=D, v=np.zeros(C.shape[0]),
                          x0=np.zeros(A.shape[0]), ts=ts, singular_values=np.zeros(0))


def _check_channels(m: int, p: int) -> None:
    if m == 0 or p == 0:
        raise InputError(f"the inertance has {m} force input(s) and {p} acceleration output(s); "
                         "the method needs at least one of each.")


def markov_parameters(system, n: int) -> np.ndarray:
    """First `n` Markov parameters ``D, CB, CAB, ..., CA^(n-2)B`` of a discrete system.

    Parameters
    ----------
    system : control.StateSpace, Plant or InertanceModel
        The system.
    n : int
        Number of Markov parameters (samples of the impulse response).

    Returns an array of shape (n, p, m): entry k is the response at sample k to a unit impulse
    at sample 0.  `system` is a `control.StateSpace` or anything with ``A, B, D`` and ``C`` or
    ``C_acc`` (a `Plant`, an `InertanceModel`).  The powers ``A^k B`` are formed by doubling
    (log2(n) matrix products of growing blocks), so 10^5–10^6 samples take milliseconds.

    Returns
    -------
    (n, p, m) ndarray
        Entry k is the response at sample k to a unit impulse at sample 0.
    """
    n = as_int(n, "n")
    if isinstance(system, control.StateSpace):
        A, B, C, D = (np.asarray(M, dtype=float) for M in (system.A, system.B, system.C, system.D))
    else:
        A, B, C, D = system.A, system.B, system.C_acc, system.D_acc
    check_memory(8.0 * n * B.shape[1] * (2.0 * A.shape[0] + C.shape[0]),
                 f"{n} Markov parameters of an order-{A.shape[0]} system",
                 "Ask for fewer Markov parameters.")
    blocks = B[None, :, :]
    A_pow = A.copy()
    while blocks.shape[0] < n - 1:
        blocks = np.concatenate([blocks, A_pow @ blocks], axis=0)
        A_pow = A_pow @ A_pow
    out = np.empty((n, C.shape[0], B.shape[1]))
    out[0] = D
    out[1:] = (C @ blocks[: n - 1])
    return out


def relative_markov_error(model, truth, n: int) -> float:
    """``‖h_model − h_truth‖_F / ‖h_truth‖_F`` over the first `n` Markov parameters.

    Parameters
    ----------
    model, truth : control.StateSpace, Plant or InertanceModel
        The two systems, same size and sampling time.
    n : int
        Number of Markov parameters compared.

    Returns
    -------
    float
    """
    h_m, h_t = markov_parameters(model, n), markov_parameters(truth, n)
    if h_m.shape != h_t.shape:
        raise InputError(f"the systems differ in size: {h_m.shape[1:]} against {h_t.shape[1:]}.")
    return float(np.linalg.norm(h_m - h_t) / np.linalg.norm(h_t))


def continuous_poles(A, ts: float) -> np.ndarray:
    """Eigenvalues of a sampled A mapped to continuous time, ``log(λ)/ts`` (rad/s), sorted.

    Parameters
    ----------
    A : (n, n) array_like
        Sampled state matrix.
    ts : float
        Its sampling time (s).

    Returns
    -------
    (n,) complex ndarray
        In rad/s, sorted.
    """
    return np.sort_complex(np.log(np.linalg.eigvals(np.asarray(A, dtype=float)).astype(complex))
                           / ts)


def pole_error(model, truth, ts: float | None = None) -> float:
    """Largest distance (rad/s) between matched continuous-time poles of a model and the truth.

    The poles are matched one to one by the assignment that minimizes the total distance
    (``scipy.optimize.linear_sum_assignment``); the error is the worst matched pair.

    Parameters
    ----------
    model : InertanceModel, Plant, discrete control.StateSpace or (n, n) array_like
        The model; a bare array is its sampled state matrix and needs `ts`.
    truth : Plant, continuous control.StateSpace or (n, n) array_like
        The truth; a bare array is its continuous-time state matrix ``A_ct``.
    ts : float, optional
        The model's sampling time (s), when `model` is a bare array.

    Returns
    -------
    float
        In rad/s.
    """
    from scipy.optimize import linear_sum_assignment

    if isinstance(model, control.StateSpace):
        A_model, ts_model = np.asarray(model.A, float), model.dt
    elif hasattr(model, "A") and hasattr(model, "ts"):
        A_model, ts_model = np.asarray(model.A, float), model.ts
    else:
        A_model, ts_model = np.asarray(model, dtype=float), None
    if ts_model is None or ts_model is True or ts_model == 0:  # (1.0 == True: not `in`)
        if ts is None:
            raise InputError("pole_error needs ts for a bare model matrix.")
        ts_model = ts
    elif ts is not None and not np.isclose(ts, ts_model, rtol=1e-12, atol=0):
        raise InputError(f"ts = {ts:g} s contradicts the model's own ts = {ts_model:g} s.")
    if hasattr(truth, "A_ct"):
        A_true = np.asarray(truth.A_ct, float)
    elif isinstance(truth, control.StateSpace):
        if not truth.isctime(strict=True):
            raise InputError("truth should be continuous-time (or a Plant).")
        A_true = np.asarray(truth.A, float)
    else:
        A_true = np.asarray(truth, dtype=float)
    est = continuous_poles(A_model, float(ts_model))
    true = np.linalg.eigvals(A_true)
    if est.size != true.size:
        raise InputError(f"model order {est.size} differs from the true order {true.size}.")
    cost = np.abs(est[:, None] - true[None, :])
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].max())
