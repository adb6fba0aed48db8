"""One level of the WDLS priority solver as a compiled (numba) kernel.

:func:`wdls_level` does for one priority level what the loop body of
:func:`~studio.solvers.wdls_numpy.numpy_wdls_solve` does (the math is in the module
docstring of :mod:`studio.solvers.wdls`): with ``M = Lq⁻¹ N`` (n × r, the remaining null
space in q-space) and the joint velocities ``q̇`` so far, it forms the scaled level matrix
``B = Ly A M`` of the active rows (``wy > 0``) and ``rhs = Ly (ẏ°d − A q̇)``, decomposes
``B = W Vᵀ`` (``W = U S``) with a one-sided Jacobi SVD, applies the damping rule to
``σmin`` (the k-th singular value, ``k = min(active rows, r)``), adds the damped step
``M Σ_{σ_i > tol} v_i (u_iᵀ rhs) σ_i/(σ_i² + λ²)`` to ``q̇`` and replaces ``M`` by
``M V_⊥`` (the directions at or below the rank tolerance).

The SVD is another algorithm than the NumPy path's LAPACK ``dgesvd``, with the same
accuracy (WDLS is not stiff: the results agree to rounding, ~1e-15 relative on well-conditioned
levels; see docs/solvers.md):
the one-sided Jacobi SVD of :mod:`studio.solvers.compiled_svd`, on the rows of a wide ``B``
(fewer active rows than null-space directions; the null space left is then the Householder
complement of the used right singular vectors) and on the columns of a tall or square one
(accumulating ``V``, r × r, whose columns at or below the tolerance are ``V_⊥``). ``B`` is
scaled by a power of 2 (exact) to a largest entry in [1, 2); the damped gain is computed
as ``1/(σ + λ²/σ)``.

The kernel declines (returns :data:`DECLINED`, the caller runs the NumPy path, which
validates, raises and decides as before) on invalid input (shapes, ``wy < 0`` or NaN, a
``wq`` that is not positive), non-finite values, a level larger than :data:`MAX_ROTATED`
(there LAPACK is faster), or a Jacobi iteration that does not
converge in ``compiled_svd.MAX_SWEEPS`` sweeps. :class:`~studio.solvers.compiled_wdls_solve.
CompiledWDLS` runs the levels of a solve through :func:`wdls_level_kernel`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numba
import numpy as np
from numpy.typing import NDArray

from studio.solvers.compiled_svd import (
    first_columns_times,
    jacobi_svd,
    keep_null_space,
    orthogonal_complement,
    row_dot,
)
from studio.solvers.levels import FloatArray

__all__ = [
    "CTX_D_LAMBDA", "CTX_FIXED", "CTX_HALF_D_LAMBDA", "CTX_R", "CTX_TOL", "DECLINED",
    "MAX_ROTATED", "SOLVED", "WDLS_LEVEL_SIGNATURE", "active_rows", "all_finite",
    "as_equalities", "level_damping", "tall_direction", "unit_rows", "wdls_level_kernel",
    "wide_direction",
]

#: Return value of :func:`wdls_level`: the level is done (``q``, ``M``, ``ctx`` updated).
SOLVED = 0
#: Return value of :func:`wdls_level`: not handled, run the NumPy path for the whole solve.
DECLINED = 1
#: The kernel declines a level whose ``min(active rows, r)`` exceeds this: the Jacobi SVD's
#: cost grows with its square times the sweeps, and beyond ~16–24 LAPACK's ``dgesvd`` is
#: faster (measured: N Pandas side by side, n = 7 N: 3× faster for N = 1, 1.3× for N = 4,
#: 1.7× slower for N = 8 with 24 rows on 56 joints).
MAX_ROTATED = 16
#: ``ctx`` entries: the remaining null-space dimension r, the relative rank tolerance, the
#: fixed damping (< 0: variable), ``dλ/2`` and ``dλ``.
CTX_R, CTX_TOL, CTX_FIXED, CTX_HALF_D_LAMBDA, CTX_D_LAMBDA = range(5)


@numba.njit(cache=True)
def _begin(wq: FloatArray, q: FloatArray, M: FloatArray, ctx: FloatArray) -> bool:
    """``q̇ = 0``, ``M = Lq⁻¹ = diag(1/√wq)`` (identity for an empty ``wq``), ``r = n``;
    False for a ``wq`` of the wrong size or not in ``(0, inf]``."""
    n = q.size
    if wq.size != 0 and wq.size != n:
        return False
    M[:, :] = 0.0
    for j in range(n):
        q[j] = 0.0
        if wq.size == 0:
            M[j, j] = 1.0
        else:
            w = wq[j]
            if not w > 0.0:  # also NaN
                return False
            M[j, j] = 1.0 / math.sqrt(w)  # 0 for inf: the joint is locked
    ctx[CTX_R] = n
    return True


@numba.njit(cache=True)
def _scaled_level(
    A: FloatArray, ydot: FloatArray, wy: FloatArray, q: FloatArray, M: FloatArray, r: int,
    count: int,
) -> tuple[FloatArray, FloatArray]:
    """``(Bt, rhs)``: ``Bt[c]`` is column c of ``B = Ly A M[:, :r]`` (active rows only),
    ``rhs = Ly (ẏ°d − A q̇)``."""
    m, n = A.shape
    Bt = np.empty((r, count))
    rhs = np.empty(count)
    a = 0
    for k in range(m):
        if wy[k] > 0.0:
            ly = math.sqrt(wy[k])
            residual = ydot[k]
            for j in range(n):
                residual -= A[k, j] * q[j]
            rhs[a] = ly * residual
            for c in range(r):
                total = 0.0
                for j in range(n):
                    total += A[k, j] * M[j, c]
                Bt[c, a] = ly * total
            a += 1
    return Bt, rhs


@numba.njit(cache=True)
def level_damping(sigma_min: float, ctx: FloatArray) -> float:
    """λ: the fixed damping, or Maciejewski–Klein's (as ``wdls.variable_damping``)."""
    fixed = float(ctx[CTX_FIXED])
    if fixed >= 0.0:
        return fixed
    half = float(ctx[CTX_HALF_D_LAMBDA])
    d_lambda = float(ctx[CTX_D_LAMBDA])
    if sigma_min <= half:
        return half
    if sigma_min >= d_lambda:
        return 0.0
    return math.sqrt(sigma_min * (d_lambda - sigma_min))


@numba.njit(cache=True)
def all_finite(values: FloatArray) -> bool:
    for value in values.ravel():  # noqa: SIM110 (numba compiles no all(generator))
        if not np.isfinite(value):
            return False
    return True


@numba.njit(cache=True)
def as_equalities(
    ydot: FloatArray, wy: FloatArray, flags: NDArray[np.bool_], ydot_min: FloatArray,
    ydot_max: FloatArray,
) -> tuple[FloatArray, FloatArray, bool]:
    """``(ẏ°d, wy, ok)`` with the inequality rows (``flags``; none if empty) as equalities
    toward the nearest bound or switched off, as ``inequality_rows_as_equalities``; ok is
    False for flags or bounds of the wrong size."""
    m = ydot.size
    target = ydot.copy()
    weight = wy.copy()
    if flags.size == 0:
        return target, weight, True
    if flags.size != m or ydot_min.size != m or ydot_max.size != m:
        return target, weight, False
    for k in range(m):
        if flags[k]:
            below = ydot_min[k] > 0.0  # must increase toward ẏmin
            above = ydot_max[k] < 0.0  # must decrease toward ẏmax
            target[k] = ydot_min[k] if below else (ydot_max[k] if above else 0.0)
            if not (below or above):
                weight[k] = 0.0
    return target, weight, True


@numba.njit(cache=True)
def active_rows(wy: FloatArray) -> int:
    """The number of rows with ``wy > 0``; −1 if some ``wy`` is negative or NaN."""
    count = 0
    for w in wy:
        if not w >= 0.0:
            return -1
        if w > 0.0:
            count += 1
    return count


@numba.njit(cache=True)
def wdls_level(
    A: FloatArray, ydot_in: FloatArray, wy_in: FloatArray, flags: NDArray[np.bool_],
    ydot_min: FloatArray, ydot_max: FloatArray, wq: FloatArray, q: FloatArray,
    M: FloatArray, ctx: FloatArray, diagnostics: FloatArray, i: int, last: bool,
) -> int:
    """Level ``i`` (``last``: the final one) of the WDLS solve, its inequality rows
    ``flags`` with ``ydot_min``/``ydot_max`` (all (0,) for none); level 0 first initialises
    ``q`` (n,), ``M`` (n × n) and ``ctx`` from ``wq`` ((n,) or (0,) for unit weights).
    Writes ``(λ, σmin, rank)`` into ``diagnostics[i]``; returns :data:`SOLVED` or
    :data:`DECLINED`."""
    n = q.size
    if i == 0 and not _begin(wq, q, M, ctx):
        return DECLINED
    m = A.shape[0]
    if A.shape[1] != n or ydot_in.size != m or wy_in.size != m or i >= diagnostics.shape[0]:
        return DECLINED
    ydot, wy, ok = as_equalities(ydot_in, wy_in, flags, ydot_min, ydot_max)
    if not ok:
        return DECLINED
    count = active_rows(wy)
    if count < 0:
        return DECLINED
    r = int(ctx[CTX_R])
    diagnostics[i, 0] = 0.0
    diagnostics[i, 1] = np.nan
    diagnostics[i, 2] = 0.0
    if r == 0 or count == 0:  # no rows, all switched off, or no null space left
        return SOLVED
    if min(count, r) > MAX_ROTATED:
        return DECLINED  # LAPACK's SVD is faster there
    Bt, rhs = _scaled_level(A, ydot, wy, q, M, r, count)
    if not (all_finite(Bt) and all_finite(rhs)):
        return DECLINED
    largest = np.abs(Bt).max()
    scale = 1.0
    if largest > 0.0:  # scaled by a power of 2 (exact): no square under- or overflows
        scale = 2.0 ** math.floor(math.log2(largest))
        Bt /= scale
    if count < r:  # wide: rotate the rows of B (count of them, no structural zeros)
        X = Bt.T.copy()
        G = np.eye(count)
        if not jacobi_svd(X, G):
            return DECLINED
        sigma_hat, order, rank, lam = _spectrum(X, scale, count, ctx, diagnostics, i)
        if rank == 0:
            return SOLVED
        dz = wide_direction(X, G, rhs, sigma_hat, scale, order, rank, lam, r)
        if last:
            basis = np.empty((0, r))
        else:
            basis = orthogonal_complement(unit_rows(X, sigma_hat, order, rank))
    else:  # tall or square: rotate the columns of B, accumulating V (r × r)
        V = np.eye(r)
        if not jacobi_svd(Bt, V):
            return DECLINED
        sigma_hat, order, rank, lam = _spectrum(Bt, scale, r, ctx, diagnostics, i)
        if rank == 0:
            return SOLVED
        dz = tall_direction(Bt, V, rhs, sigma_hat, scale, order, rank, lam, r)
        basis = V[order[rank:]]
    return _advance(q, M, dz, basis, r, r - rank, last, ctx)


@numba.njit(cache=True)
def _spectrum(
    X: FloatArray, scale: float, k: int, ctx: FloatArray, diagnostics: FloatArray, i: int
) -> tuple[FloatArray, np.ndarray, int, float]:
    """From the orthogonal rows of ``X`` (scaled by ``1/scale``): their norms ``σ̂``, the
    order by decreasing σ, the rank among the first ``k`` and λ; the diagnostics of level
    ``i``."""
    rows = X.shape[0]
    sigma_hat = np.empty(rows)
    for c in range(rows):
        sigma_hat[c] = math.sqrt(row_dot(X[c], X[c]))
    order = np.argsort(-sigma_hat)
    sigma_max = scale * sigma_hat[order[0]]
    sigma_min = scale * sigma_hat[order[k - 1]]
    lam = level_damping(sigma_min, ctx)
    threshold = ctx[CTX_TOL] * (sigma_max if sigma_max > 1.0 else 1.0)
    rank = 0
    while rank < k and scale * sigma_hat[order[rank]] > threshold:
        rank += 1
    diagnostics[i, 0] = lam
    diagnostics[i, 1] = sigma_min
    diagnostics[i, 2] = rank
    return sigma_hat, order, rank, lam


@numba.njit(cache=True)
def _gain(sigma: float, lam: float) -> float:
    """``σ/(σ² + λ²)``, without overflow of σ²."""
    return 1.0 / sigma if lam == 0.0 else 1.0 / (sigma + lam * lam / sigma)


@numba.njit(cache=True)
def tall_direction(
    Bt: FloatArray, V: FloatArray, rhs: FloatArray, sigma_hat: FloatArray, scale: float,
    order: np.ndarray, rank: int, lam: float, r: int,
) -> FloatArray:
    """``Σ_{t < rank} v_t σ_t/(σ_t² + λ²) u_tᵀ rhs`` with ``u_t = B v_t/σ_t = Bt[c]/σ̂_c``."""
    dz = np.zeros(r)
    for t in range(rank):
        c = order[t]
        coefficient = row_dot(Bt[c], rhs) / sigma_hat[c] * _gain(scale * sigma_hat[c], lam)
        for a in range(r):
            dz[a] += coefficient * V[c, a]
    return dz


@numba.njit(cache=True)
def wide_direction(
    X: FloatArray, G: FloatArray, rhs: FloatArray, sigma_hat: FloatArray, scale: float,
    order: np.ndarray, rank: int, lam: float, r: int,
) -> FloatArray:
    """The same step for ``B = Σ g_c σ_c v_cᵀ`` (``v_c = X[c]/σ̂_c``, ``u_c = G[c]``)."""
    dz = np.zeros(r)
    for t in range(rank):
        c = order[t]
        coefficient = row_dot(G[c], rhs) / sigma_hat[c] * _gain(scale * sigma_hat[c], lam)
        for a in range(r):
            dz[a] += coefficient * X[c, a]
    return dz


@numba.njit(cache=True)
def unit_rows(X: FloatArray, sigma_hat: FloatArray, order: np.ndarray, rank: int) -> FloatArray:
    """The right singular vectors ``v_t = X[c]/σ̂_c`` of the first ``rank`` σ, as rows."""
    P = np.empty((rank, X.shape[1]))
    for t in range(rank):
        c = order[t]
        P[t] = X[c] / sigma_hat[c]
    return P


@numba.njit(cache=True)
def _advance(
    q: FloatArray, M: FloatArray, dz: FloatArray, basis: FloatArray, r: int, remaining: int,
    last: bool, ctx: FloatArray,
) -> int:
    """``q̇ += M[:, :r] dz`` and, unless ``last``, ``M ← M[:, :r] basisᵀ`` (the remaining
    null space, ``basis`` rows (remaining × r)); :data:`DECLINED` on a non-finite step."""
    step = first_columns_times(M, dz, r)
    if not all_finite(step):
        return DECLINED
    q += step
    if remaining and not last:
        keep_null_space(M, basis, r)
    ctx[CTX_R] = remaining
    return SOLVED


_MATRIX_ANY = numba.float64[:, :]
_VECTOR_ANY = numba.float64[:]
_VECTOR = numba.float64[::1]
_MATRIX = numba.float64[:, ::1]

#: The one signature of :func:`wdls_level`: A, ẏ°d and wy of any layout (float64).
WDLS_LEVEL_SIGNATURE = numba.intp(
    _MATRIX_ANY, _VECTOR_ANY, _VECTOR_ANY, numba.boolean[:], _VECTOR_ANY, _VECTOR_ANY,
    _VECTOR_ANY, _VECTOR, _MATRIX, _VECTOR, _MATRIX, numba.intp, numba.boolean,
)


@functools.cache
def wdls_level_kernel() -> Callable[..., int]:
    """:func:`wdls_level` compiled for :data:`WDLS_LEVEL_SIGNATURE` (or loaded from the
    cache) once per process, further compilation disabled: a call with other argument types
    raises ``TypeError`` instead of compiling inside a tick."""
    wdls_level.compile(WDLS_LEVEL_SIGNATURE)
    wdls_level.disable_compile()
    kernel: Callable[..., int] = wdls_level
    return kernel
