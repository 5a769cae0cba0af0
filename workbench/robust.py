"""Robust stability of a designed loop over a plant family: a parameter-dependent Lyapunov
certificate over the vertices, and a dense grid of the physical parameter box.

Two different statements, kept apart on purpose:

- **Certificate (matrix polytope).**  The loop closed around each vertex plant (every chosen
  mass and spring at its ±x % bound) gives a matrix A_i.  The extended LMI of de Oliveira,
  Bernussou & Geromel (Systems & Control Letters 37, 1999),

  .. math::

      \\begin{bmatrix} P_i & A_i G \\\\ G^T A_i^T & G + G^T − P_i \\end{bmatrix} ≻ 0
      \\quad (i = 1 … N),

  proves that every matrix of the *convex hull* co{A_i} is Schur stable (with the
  parameter-dependent Lyapunov matrix P(α) = Σ αᵢPᵢ), which the common quadratic test
  (one P for all vertices) is a special case of (G = P).  The closed loop depends on the masses
  and springs nonlinearly (1/m, the matrix exponential of the sampling), so the physical family
  is **not** inside that hull in general: the certificate is about the matrix polytope.
- **Grid (physical family).**  The closed-loop eigenvalues for every point of a grid of the
  physical box: a falsification check that can find an unstable plant, never a proof.
- **Hull sample (matrix polytope).**  The eigenvalues of random members of co{A_i}
  (:func:`sample_hull`): when the certificate is rejected, an unstable member found there shows
  that no certificate of the hull can exist; finding none proves nothing.

Conditioning: at t_s = 1 ms the vertex loops have eigenvalues within 1e-4 of z = 1; the LMI is
posed after the exact congruence ``[a; b] ↦ [a − b; b]`` and a 1/√t_s scaling (delta form), in
the basis that whitens the nominal loop's Lyapunov solution, and the returned P_i, G are checked
in numpy (eigenvalues of every block matrix), not taken from the solver's status.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field

import numpy as np

from ._results import Result
from ._validation import as_int, as_positive_scalar, require_design, require_plant
from .errors import InputError
from .lyapunov import balancing_scales_of, solve_stein

__all__ = ["RobustStabilityCertificate", "GridCheck", "HullSample", "certify_robust_stability",
           "grid_stability", "sample_hull", "loop_matrix", "common_block", "COMMON_BLOCK_TOL"]


def loop_matrix(plant, design) -> np.ndarray:
    """A of the loop of Fig. 2 closed around `plant` (plant, controller, G_bp)."""
    from .closed_loop import close_loop

    return close_loop(plant, design).A_cl


@dataclass(frozen=True, repr=False, eq=False)
class RobustStabilityCertificate(Result):
    """The parameter-dependent Lyapunov test over the vertex loops.

    Attributes
    ----------
    certified : bool
        The LMI's P_i and G pass the independent check: every block matrix positive definite.
    verdict : str
    n_vertices : int
    margin : float
        The LMI's margin t (block matrices ⪰ t I in the scaled basis); > 0 is needed.
    min_eig : float
        Smallest eigenvalue over the vertices of the checked block matrices, relative to their
        norm (the independent check).
    vertex_radii : list of float
        Spectral radius of each vertex loop.
    status : str
        Solver status.
    solve_s : float
    scope : str
        What is certified (the matrix polytope, not the physical family).
    common_states : int
        States split off before the LMI: a block that every vertex loop shares and that no
        other state drives (see :func:`certify_robust_stability`); 0 when there is none.
    common_radius : float or None
        Spectral radius of that common block (its eigenvalues are eigenvalues of every vertex
        loop, whose radii are checked < 1 first).
    dropped_coupling : float
        Largest coupling into that block, or difference of it between vertices, that the split
        treated as zero, relative to the largest vertex loop's norm (at most
        :data:`COMMON_BLOCK_TOL`).
    """

    certified: bool
    verdict: str
    n_vertices: int
    margin: float
    min_eig: float
    vertex_radii: list
    status: str
    solve_s: float
    scope: str = ("every matrix in the convex hull of the vertex closed loops is Schur stable "
                  "(parameter-dependent Lyapunov function); the physical family is not inside "
                  "that hull in general, see the grid check")
    settings: dict = field(default_factory=dict)
    common_states: int = 0
    common_radius: float | None = None
    dropped_coupling: float = 0.0

    def __repr__(self) -> str:
        return (f"RobustStabilityCertificate({self.verdict}; {self.n_vertices} vertices, "
                f"margin={self.margin:.3g}, min_eig={self.min_eig:.3g}, "
                f"max vertex radius={max(self.vertex_radii):.9f})")


#: Relative size (of the largest vertex loop's norm) below which a coupling is round-off: the
#: common block of :func:`certify_robust_stability` is split off only when every coupling into
#: it and every difference of it between vertices is below this.
COMMON_BLOCK_TOL = 1e-12


def common_block(mats, A0, tol: float = COMMON_BLOCK_TOL):
    """An orthonormal split ``[Q1, Q2]`` in which every matrix of `mats` is block upper
    triangular with the same lower-right block.

    Q1 spans the smallest A0-invariant subspace that contains the ranges of the differences
    ``A_i − A0`` (the controllable subspace of ``(A0, [A_1 − A0, …])``): whatever the vertices
    change, and whatever that drives.  Its complement Q2 carries states that evolve on their own,
    identically at every vertex (for example an LQG's estimate of the command model, which the
    accelerometers never reach).  Returns ``(Q1, Q2, dropped)``, dropped being the largest
    ``‖Q2ᵀA_iQ1‖`` and ``‖Q2ᵀ(A_i − A0)Q2‖`` relative to the largest ``‖A_i‖``.
    """
    n = A0.shape[0]
    scale = max(float(np.linalg.norm(M, 2)) for M in mats)
    thresh = tol * scale

    def new_directions(Z, W):
        if W.shape[1]:
            Z = Z - W @ (W.T @ Z)
            Z = Z - W @ (W.T @ Z)  # twice: Gram-Schmidt loses orthogonality once
        if not Z.size:
            return Z[:, :0]
        U, sv, _ = np.linalg.svd(Z, full_matrices=False)
        return U[:, sv > thresh]

    W = new_directions(np.hstack([M - A0 for M in mats]), np.zeros((n, 0)))
    while W.shape[1] < n:
        Z = new_directions(A0 @ W, W)
        if not Z.shape[1]:
            break
        W = np.hstack([W, Z])
    Qfull, _ = np.linalg.qr(np.hstack([W, np.eye(n)]))
    Q1, Q2 = W, Qfull[:, W.shape[1]:n]
    if not Q2.shape[1]:
        return Q1, Q2, 0.0
    A22 = Q2.T @ A0 @ Q2
    dropped = max(max(float(np.linalg.norm(Q2.T @ M @ Q1, 2)) if Q1.shape[1] else 0.0,
                      float(np.linalg.norm(Q2.T @ M @ Q2 - A22, 2))) for M in mats)
    return Q1, Q2, dropped / scale


def certify_robust_stability(vertex_loops, *, nominal=None, ts: float = 1e-3,
                             tol: float = 1e-9, solver: str = "CLARABEL",
                             split_common: bool = True) -> RobustStabilityCertificate:
    """Certify Schur stability of the matrix polytope co{A_i} by the extended LMI (1999).

    A block that every vertex loop shares and that no other state drives (found by
    :func:`common_block`; couplings below :data:`COMMON_BLOCK_TOL`, round-off, count as none)
    is split off first: every matrix of the hull is then block triangular with that block on
    its diagonal, so its eigenvalues are the block's (checked directly) and those of the hull of
    the remaining blocks (certified by the LMI).  The split is exact for the loops with the
    dropped couplings set to zero (``dropped_coupling`` reports the largest, relative to the
    loops' norm); it matters because such a block can hold a mode within 1e-8 of the unit
    circle (an LQG's estimate of a command model with a zero at z = 1), which no SDP solver
    resolves inside the whole loop.

    Parameters
    ----------
    vertex_loops : sequence of (n, n) array_like
        The closed-loop matrices at the vertices (see :func:`loop_matrix`).
    nominal : (n, n) array_like, optional
        The nominal loop, which fixes the basis (default: the mean of the vertices).
    ts : float
        Sampling time, for the delta-form scaling.
    tol : float
        Solver tolerances.
    solver : str
        cvxpy solver.
    split_common : bool
        Split off the common block first (default); False poses the LMI on the whole loops.

    Returns
    -------
    RobustStabilityCertificate
    """


    try:
        mats = [np.asarray(M, dtype=float) for M in vertex_loops]
    except (TypeError, ValueError):
        raise InputError("vertex_loops should be a sequence of square real matrices (the "
                         "closed-loop A of each vertex plant).") from None
    if not mats:
        raise InputError("vertex_loops should hold at least one closed-loop matrix.")
    n = mats[0].shape[0] if mats[0].ndim == 2 else -1
    for k, M in enumerate(mats):
        if M.ndim != 2 or M.shape != (n, n) or not np.all(np.isfinite(M)):
            raise InputError(f"vertex loop {k} should be a finite ({n}, {n}) matrix; got "
                             f"{M.shape}.")
    radii = [float(max(abs(np.linalg.eigvals(M)))) for M in mats]
    if max(radii) >= 1:
        bad = int(np.argmax(radii))
        return RobustStabilityCertificate(False, f"rejected: vertex {bad} is not stable "
                                          f"(spectral radius {radii[bad]:.12f})", len(mats),
                                          float("nan"), float("nan"), radii, "not run", 0.0)
    A0 = np.mean(mats, axis=0) if nominal is None else np.asarray(nominal, dtype=float)
    if A0.shape != (n, n) or max(abs(np.linalg.eigvals(A0))) >= 1:
        A0 = mats[int(np.argmin(radii))]  # the basis only needs a stable member
    if split_common:
        Q1, Q2, dropped = common_block(mats, A0)
        if Q2.shape[1] and dropped <= COMMON_BLOCK_TOL:
            # its eigenvalues are eigenvalues of every vertex loop, checked < 1 above
            r22 = float(max(abs(np.linalg.eigvals(Q2.T @ A0 @ Q2))))
            if not Q1.shape[1]:
                # one matrix (to round-off), stable by the radii above: no LMI to solve
                return RobustStabilityCertificate(
                    True, "certified (every vertex loop is the same matrix, and it is stable)",
                    len(mats), float("nan"), float("nan"), radii, "not run", 0.0,
                    common_states=Q2.shape[1], common_radius=r22, dropped_coupling=dropped)
            sub = certify_robust_stability([Q1.T @ M @ Q1 for M in mats],
                                           nominal=Q1.T @ A0 @ Q1, ts=ts, tol=tol,
                                           solver=solver, split_common=False)
            verdict = sub.verdict + (f" (after splitting off a block of {Q2.shape[1]} states "
                                     f"common to every vertex, spectral radius {r22:.12f}; "
                                     f"couplings dropped ≤ {dropped:.1e} relative)")
            return RobustStabilityCertificate(
                sub.certified, verdict, len(mats), sub.margin, sub.min_eig, radii, sub.status,
                sub.solve_s, common_states=Q2.shape[1], common_radius=r22,
                dropped_coupling=dropped)
    S, Si = whitening_basis(A0)
    h = float(ts)
    sq = np.sqrt(h)
    lmi = extended_lmi(mats, S, Si, h, solver=solver, tol=tol)
    status, solve_s, G, Ps, Fs = lmi["status"], lmi["solve_s"], lmi["G"], lmi["Ps"], lmi["Fs"]
    if G.value is None:
        return RobustStabilityCertificate(False, f"rejected: the LMI returned no solution "
                                          f"({status})", len(mats), float("nan"),
                                          float("nan"), radii, status, solve_s)
    # Independent check: the congruent (delta-form) block matrices rebuilt in numpy from the
    # returned P_i and G (positive definite iff the extended matrices of the docstring are).
    Gv = np.asarray(G.value)
    min_eig = np.inf
    for F, P in zip(Fs, Ps, strict=True):
        Pv = _sym(np.asarray(P.value))
        off = (Gv - Pv) / sq + sq * (F @ Gv)
        Md = np.block([[Pv, off], [off.T, -(F @ Gv + (F @ Gv).T)]])
        Md = (Md + Md.T) / 2
        min_eig = min(min_eig, float(np.linalg.eigvalsh(Md)[0] / np.linalg.norm(Md, 2)))
    margin = float(lmi["t"].value)
    ok = bool(margin > 0 and min_eig > 0)
    verdict = ("certified" if ok else
               f"rejected: no parameter-dependent Lyapunov function found (margin {margin:.2e}, "
               f"independent check λmin = {min_eig:.2e}; solver status {status!r})")
    return RobustStabilityCertificate(ok, verdict, len(mats), margin, min_eig, radii, status,
                                      solve_s)


def _sym(M: np.ndarray) -> np.ndarray:
    return (M + M.T) / 2


def whitening_basis(A0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``S, S⁻¹`` with ``S⁻¹A0S`` exactly balanced (powers of two) and its Lyapunov (Stein)
    solution the identity: the basis the extended LMIs are posed in."""
    d = balancing_scales_of(A0)
    Ab = A0 * d[None, :] / d[:, None]
    X0 = solve_stein(Ab.T, np.eye(A0.shape[0]))
    w, U = np.linalg.eigh((X0 + X0.T) / 2)
    return d[:, None] * (U / np.sqrt(w)), (U * np.sqrt(w)).T / d[None, :]


def extended_lmi(loops, S, Si, h: float, G=None, extra=(), *, solver: str = "CLARABEL",
                 tol: float = 1e-9) -> dict:
    """Maximize t subject to the extended LMIs of de Oliveira, Bernussou & Geromel (1999),
    ``[[P_i, A_i G], [(A_i G)ᵀ, G + Gᵀ − P_i]] ⪰ t I``, over the `loops` A_i.

    The loops (arrays, or cvxpy expressions affine in other variables) are taken to the basis
    `S`, and every block is posed after the congruence ``[a; b] ↦ [a − b; b]`` and a 1/√h
    scaling (delta form).  `G` is a fixed slack (array) or None: a variable normalized by
    ``trace(G + Gᵀ) = 2n``.  `extra` are further constraints.  Returns the cvxpy objects
    ``t``, ``G``, ``Ps`` and the delta-form loops ``Fs``, with ``status`` and ``solve_s``.
    """
    import cvxpy as cp

    from .certificates import solve_problem

    n = S.shape[0]
    sq = np.sqrt(h)
    free_G = G is None
    Gv = cp.Variable((n, n)) if free_G else G
    t = cp.Variable()
    Fs, Ps, cons = [], [], []
    for Acl in loops:
        F = (Si @ Acl @ S - np.eye(n)) / h
        P = cp.Variable((n, n), symmetric=True)
        Fs.append(F)
        Ps.append(P)
        # [[P, AG], [(AG)ᵀ, G + Gᵀ − P]] ≻ 0 after [a; b] ↦ [a − b; b] and 1/√h on block 2.
        FG = F @ Gv
        off = (Gv - P) / sq + sq * FG
        Bm = cp.bmat([[P, off], [off.T, -(FG + FG.T)]])
        cons.append((Bm + Bm.T) / 2 - t * np.eye(2 * n) >> 0)
    cons += [t <= 1.0, *extra]
    if free_G:
        cons.append(cp.trace(Gv + Gv.T) == 2 * n)
    opts = (dict(tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol, max_iter=400)
            if solver == "CLARABEL" else {})
    status, solve_s = solve_problem(cp.Problem(cp.Maximize(t), cons), solver, **opts)
    return {"t": t, "G": Gv, "Ps": Ps, "Fs": Fs, "status": status, "solve_s": solve_s}


@dataclass(frozen=True, repr=False, eq=False)
class GridCheck(Result):
    """Closed-loop spectral radius on a grid of the physical parameter box.

    Attributes
    ----------
    stable : bool
        Every grid point gives a stable loop (a falsification check, not a proof).
    n_points : int
    max_radius : float
        Largest closed-loop spectral radius over the grid.
    worst : dict
        The parameter factors of the worst point.
    worst_eigenvalue : complex
        The eigenvalue of largest modulus there.
    n_unstable : int
    spread : float
    vary : list of str
    elapsed_s : float
    """

    stable: bool
    n_points: int
    max_radius: float
    worst: dict
    worst_eigenvalue: complex
    n_unstable: int
    spread: float
    vary: list
    elapsed_s: float

    def __repr__(self) -> str:
        return (f"GridCheck(stable={self.stable}, {self.n_points} points of ±{self.spread:.0%} "
                f"on {self.vary}, max radius={self.max_radius:.9f}, unstable={self.n_unstable})")


_GRID_CACHE: dict = {}


def _grid_plant(plant, factors: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C_acc, D_acc) of a perturbed plant, cached: a study closes many designs around
    the same grid, and building a plant (matrix exponential, checks) costs more than the
    eigenvalues of its loop."""
    from .plant import perturbed_plant

    key = (repr(sorted(plant.parameters.items())), plant.ts, tuple(sorted(factors.items())))
    if key not in _GRID_CACHE:
        if len(_GRID_CACHE) > 200_000:
            _GRID_CACHE.clear()
        pl = perturbed_plant(plant, factors)
        _GRID_CACHE[key] = (pl.A, pl.B, pl.C_acc, pl.D_acc)
    return _GRID_CACHE[key]


def grid_stability(design, plant, spread: float, *, vary=None, points: int = 10) -> GridCheck:
    """Close the loop around every plant of a `points`-per-axis grid of ±`spread` and report
    the spectral radii.

    Parameters
    ----------
    design : LQGDesign or LMIDesign
    plant : Plant
        The nominal plant (built by :func:`~workbench.plant.two_mass_plant`,
        :func:`~workbench.plant.chain_plant` or :func:`~workbench.plant.mechanical_plant`).
    spread : float
        Relative half-width of the box, in [0, 1).
    vary : sequence of str, optional
        The parameters that vary (default: as :func:`~workbench.stability.plant_polytope`).
    points : int
        Grid points per parameter (the ends included); 10 points on 4 parameters are 10⁴ loops.

    Returns
    -------
    GridCheck
    """

    require_plant(plant)
    require_design(design)
    spread = as_positive_scalar(spread, "spread", allow_zero=True)
    if not 0 <= spread < 1:
        raise InputError(f"spread should be in [0, 1); got {spread}.")
    points = as_int(points, "points", minimum=2)
    from .stability import default_vary

    vary = default_vary(plant) if vary is None else list(vary)
    if points ** len(vary) > 10 ** 6:
        raise InputError(f"{points}^{len(vary)} grid points are too many (at most 10⁶).")
    t0 = time.perf_counter()
    from .realization import implementation_system, loop_a

    k_sys = implementation_system(design)  # controller with G_bp, inputs [y_acc; r]
    Ak, Ck = np.asarray(k_sys.A), np.asarray(k_sys.C)
    Bky = np.asarray(k_sys.B)[:, :design.G_bp.ninputs]
    axis = np.linspace(1 - spread, 1 + spread, points)
    worst, worst_ev, max_r, n_bad, count = {}, 0j, -1.0, 0, 0
    for vals in itertools.product(axis, repeat=len(vary)):
        f = dict(zip(vary, (float(v) for v in vals), strict=True))
        Acl = loop_a(*_grid_plant(plant, f), Ak, Bky, Ck)
        ev = np.linalg.eigvals(Acl)
        k = int(np.argmax(abs(ev)))
        r = float(abs(ev[k]))
        count += 1
        n_bad += r >= 1
        if r > max_r:
            max_r, worst, worst_ev = r, f, complex(ev[k])
    return GridCheck(bool(n_bad == 0), count, max_r, worst, worst_ev, int(n_bad), spread, vary,
                     time.perf_counter() - t0)


@dataclass(frozen=True, repr=False, eq=False)
class HullSample(Result):
    """Spectral radii of random members of the convex hull of the vertex loops.

    Attributes
    ----------
    stable : bool
        Every sampled member is Schur stable (a falsification check, not a proof).
    n_samples : int
    max_radius : float
        Largest spectral radius over the samples (the vertices included).
    worst_weights : list of float
        The convex weights of the worst member.
    n_unstable : int
    seed : int
    elapsed_s : float
    scope : str
    """

    stable: bool
    n_samples: int
    max_radius: float
    worst_weights: list
    n_unstable: int
    seed: int
    elapsed_s: float
    scope: str = ("random members of the convex hull of the vertex closed loops (the matrix "
                  "polytope the certificate is about); an unstable member shows that no "
                  "certificate of that hull exists, none found proves nothing")

    def __repr__(self) -> str:
        return (f"HullSample(stable={self.stable}, {self.n_samples} members, "
                f"max radius={self.max_radius:.9f}, unstable={self.n_unstable})")


def sample_hull(vertex_loops, *, samples: int = 4000, seed: int = 0,
                batch: int = 500) -> HullSample:
    """Spectral radii of the vertices and of `samples` random members of their convex hull.

    Half of the members lie on edges (two vertices, a uniform weight between them), where the
    hull of stable vertices most often leaves the unit disk; the other half have Dirichlet(0.3)
    weights over every vertex (sparse, spread over the faces and the interior).

    Parameters
    ----------
    vertex_loops : sequence of (n, n) array_like
        The closed-loop matrices at the vertices (see :func:`loop_matrix`).
    samples : int
        Random members besides the vertices.
    seed : int
        Seed of the weights (numpy's default generator).
    batch : int
        Members whose eigenvalues are computed in one call.

    Returns
    -------
    HullSample
    """
    try:
        mats = np.asarray([np.asarray(M, dtype=float) for M in vertex_loops])
    except (TypeError, ValueError):
        raise InputError("vertex_loops should be a sequence of square real matrices of one "
                         "size (the closed-loop A of each vertex plant).") from None
    if mats.ndim != 3 or mats.shape[0] < 1 or mats.shape[1] != mats.shape[2]:
        raise InputError(f"vertex_loops should hold (n, n) matrices of one size; got an array "
                         f"of shape {mats.shape}.")
    if not np.all(np.isfinite(mats)):
        raise InputError("vertex_loops should be finite.")
    samples = as_int(samples, "samples", minimum=0)
    seed = as_int(seed, "seed", minimum=0)
    batch = as_int(batch, "batch", minimum=1)
    t0 = time.perf_counter()
    N = mats.shape[0]
    rng = np.random.default_rng(seed)
    n_edge = samples // 2 if N > 1 else 0
    W = np.zeros((N + samples, N))
    W[np.arange(N), np.arange(N)] = 1.0
    if n_edge:
        pairs = np.array([rng.choice(N, 2, replace=False) for _ in range(n_edge)])
        lam = rng.random(n_edge)
        rows = N + np.arange(n_edge)
        W[rows, pairs[:, 0]] = lam
        W[rows, pairs[:, 1]] += 1 - lam
    W[N + n_edge:] = rng.dirichlet(np.full(N, 0.3), size=samples - n_edge)
    radii = np.empty(W.shape[0])
    flat = mats.reshape(N, -1)
    for k in range(0, W.shape[0], batch):
        members = (W[k:k + batch] @ flat).reshape(-1, *mats.shape[1:])
        radii[k:k + batch] = np.abs(np.linalg.eigvals(members)).max(axis=1)
    worst = int(np.argmax(radii))
    n_bad = int(np.count_nonzero(radii >= 1))
    return HullSample(n_bad == 0, int(W.shape[0]), float(radii[worst]), W[worst].tolist(), n_bad,
                      seed, time.perf_counter() - t0)
