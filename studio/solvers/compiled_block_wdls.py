"""The WDLS solve of a block-diagonal problem, block by block (compiled, numba).

When the columns (joints) fall into blocks that no active row of any level couples (found
by :mod:`studio.solvers.compiled_block_scan`), every scaled level matrix
``B_i = Ly_i A_i M`` is block diagonal after a permutation of rows and columns, and so is
``M = Lq⁻¹ N``: it starts as the diagonal ``Lq⁻¹``, and each level replaces a block's
columns by combinations of themselves (``M_b ← M_b V_⊥,b``). The SVD of a block-diagonal
``B = diag(B_1, …, B_p)`` is the union of the blocks' SVDs (``σ`` of ``B`` = the ``σ`` of
all ``B_b`` plus structural zeros, the singular vectors of ``B_b`` padded with zeros), so
the whole-matrix solve of :mod:`studio.solvers.wdls` splits *exactly*: with ONE damping λ
and ONE rank threshold for the level,

* the step ``Σ_{σ > tol} v σ/(σ² + λ²) uᵀ rhs`` is the sum of the blocks' steps, each on
  its own joints (``rhs`` restricted to the block's rows);
* the null space left is the direct sum of the blocks' (each ``M_b ← M_b V_⊥,b``), and
  every later level again only needs each block's own basis.

The level's quantities come from all blocks together, as the whole-matrix solve has them:
``σmax`` is the largest σ of any block (the threshold ``tol · max(1, σmax)``); ``σmin`` is
the k-th singular value of the whole ``B``, ``k = min(m, r)`` (active rows, null-space
dimensions left). The blocks give ``Σ_b min(m_b, r_b) ≤ k`` of them; where that sum is
smaller than k (rows without nonzeros, rows of a block without null space left, a block
with fewer rows than directions next to one with more), the whole ``B`` has structurally
zero singular values and ``σmin = 0`` (the whole-matrix SVD gives 0 or ~1e-17 there: the
same λ = dλ/2); otherwise ``σmin`` is the smallest of the blocks' smallest σ. The rank of
the level is the sum of the blocks' ranks. Each block is decomposed as the whole-matrix
kernel decomposes a level (:mod:`studio.solvers.compiled_wdls`: scaled by a power of 2, the
one-sided Jacobi SVD on the rows of a wide block, on the columns of a tall one), so the
cost of a level is linear in the number of blocks, and a block of a few rows on a robot's
joints is as cheap as the one-robot problem.

A block with more than ``MAX_ROTATED`` rows and directions (robots coupled into one large
block) is decomposed by LAPACK (``np.linalg.svd`` in numba) instead, which is faster there.
:func:`block_solve` declines (the caller runs a whole-matrix path) where the whole-matrix
kernel would for a level: a Jacobi iteration that does not converge, non-finite
intermediate values.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numba
import numpy as np

from studio.solvers.compiled_block_scan import IntArray, blocks_of_columns, rows_by_block
from studio.solvers.compiled_svd import (
    first_columns_times,
    jacobi_svd,
    keep_null_space,
    orthogonal_complement,
    row_dot,
)
from studio.solvers.compiled_wdls import (
    CTX_TOL,
    DECLINED,
    MAX_ROTATED,
    SOLVED,
    all_finite,
    level_damping,
    tall_direction,
    unit_rows,
    wide_direction,
)
from studio.solvers.levels import FloatArray

__all__ = ["BLOCK_SOLVE_SIGNATURE", "block_solve", "block_solve_kernel"]


@numba.njit(cache=True)
def _block_matrix(
    rows: IntArray, row_start: IntArray, columns: IntArray, values: FloatArray,
    row_data: FloatArray, position: IntArray, Mb: FloatArray, r_b: int, q: FloatArray,
    F: FloatArray, rhs: FloatArray, wide: bool,
) -> None:
    """A block's ``B_b = Ly A_b M_b`` (its rows ``rows``) into ``F`` (``B_b`` itself if
    ``wide``, else ``B_bᵀ``) and ``rhs = Ly (ẏ°d − A q̇)`` on its rows."""
    for a in range(rows.size):
        row = rows[a]
        start = row_start[row]
        end = row_start[row + 1]
        ly = row_data[row, 0]
        residual = row_data[row, 1]
        for e in range(start, end):
            residual -= values[e] * q[columns[e]]
        rhs[a] = ly * residual
        for c in range(r_b):
            total = 0.0
            for e in range(start, end):
                total += values[e] * Mb[position[columns[e]], c]
            if wide:
                F[a, c] = ly * total
            else:
                F[c, a] = ly * total


@numba.njit(cache=True)
def _factor(F: FloatArray, R: FloatArray, sigma_hat: FloatArray, order: IntArray) -> tuple[
        float, bool]:
    """``(scale, ok)``: ``F`` scaled by a power of 2 to a largest entry in [1, 2), then its
    rows made orthogonal by the Jacobi SVD (rotations into ``R``, the identity on entry),
    ``σ̂`` their norms and ``order`` them by decreasing ``σ̂``."""
    scale = _power_of_2_scale(F)
    ok = jacobi_svd(F, R)
    for c in range(F.shape[0]):
        sigma_hat[c] = math.sqrt(row_dot(F[c], F[c]))
    for c in range(order.size):  # insertion sort, descending (a few entries)
        t = c
        while t > 0 and sigma_hat[order[t - 1]] < sigma_hat[c]:
            order[t] = order[t - 1]
            t -= 1
        order[t] = c
    return scale, ok


@numba.njit(cache=True)
def _power_of_2_scale(F: FloatArray) -> float:
    """Divide ``F`` by the power of 2 (exact) that brings its largest entry into [1, 2)."""
    largest = 0.0
    for value in F.ravel():
        largest = max(largest, abs(value))
    scale = 1.0
    if largest > 0.0:
        scale = 2.0 ** math.floor(math.log2(largest))
        F /= scale
    return scale


@numba.njit(cache=True)
def _factor_lapack(F: FloatArray, R: FloatArray, sigma_hat: FloatArray, order: IntArray,
                   wide: bool) -> tuple[float, bool]:
    """As :func:`_factor`, for a block beyond ``MAX_ROTATED`` rows and directions: the thin
    SVD ``B = U S Vᵀ`` of LAPACK (``gesdd``, numba's ``np.linalg.svd``) written in the same
    form: wide ``F[c] = σ̂_c v_c``, ``R[c] = u_c``; tall ``F[c] = σ̂_c u_c``, ``R[c] = v_c``
    (all r_b of them); ``σ̂`` already in decreasing order."""
    scale = _power_of_2_scale(F)
    B = F.copy() if wide else np.ascontiguousarray(F.T)
    U, s, Vt = np.linalg.svd(B, full_matrices=False)
    for c in range(s.size):
        sigma_hat[c] = s[c]
        order[c] = c
        if wide:
            F[c] = s[c] * Vt[c]
            R[c] = U[:, c]
        else:
            F[c] = s[c] * U[:, c]
            R[c] = Vt[c]
    return scale, True


@numba.njit(cache=True)
def _block_step(
    F: FloatArray, R: FloatArray, rhs: FloatArray, sigma_hat: FloatArray, scale: float,
    order: IntArray, rank: int, lam: float, Mb: FloatArray, r_b: int, last: bool,
    cols: IntArray, q: FloatArray,
) -> int:
    """Add the block's damped step ``M_b Σ_{t<rank} v_t σ_t/(σ_t² + λ²) u_tᵀ rhs`` to its
    joints of ``q̇`` and, unless ``last``, set ``M_b ← M_b V_⊥`` (its first ``r_b − rank``
    columns); the block's directions left, or −1 on a non-finite step."""
    wide = F.shape[0] < r_b  # F = G B (count × r_b), else (B V)ᵀ (r_b × count)
    if wide:
        dz = wide_direction(F, R, rhs, sigma_hat, scale, order, rank, lam, r_b)
    else:
        dz = tall_direction(F, R, rhs, sigma_hat, scale, order, rank, lam, r_b)
    n_b = cols.size
    step = first_columns_times(Mb, dz, r_b)
    if not all_finite(step):
        return -1
    for p in range(n_b):
        q[cols[p]] += step[p]
    remaining = r_b - rank
    if remaining and not last:
        if wide:
            basis = orthogonal_complement(unit_rows(F, sigma_hat, order, rank))
        else:
            basis = R[order[rank:]]
        keep_null_space(Mb, basis, r_b)
    return remaining


#: Columns of the per-level ``layout`` (one row per block, one more for the totals): the
#: start of the block's F (its m_b × r_b entries), R (k_b² entries), σ̂ and order (k_b),
#: rows and rhs (m_b) in the level's flat buffers.
_F, _R, _K, _ROWS = range(4)


@numba.njit(cache=True)
def _layout(begin: IntArray, r: IntArray) -> tuple[IntArray, IntArray]:
    """``(k_of, layout)``: each block's ``k_b = min(m_b, r_b)`` (0: not decomposed) and the
    offsets of its buffers (see ``_F`` …)."""
    blocks = r.size
    k_of = np.zeros(blocks, dtype=np.int64)
    layout = np.zeros((blocks + 1, 4), dtype=np.int64)
    for b in range(blocks):
        count = begin[b + 1] - begin[b]
        k_b = min(count, r[b])
        k_of[b] = k_b
        size = 1 if k_b > 0 else 0
        layout[b + 1, _F] = layout[b, _F] + size * count * r[b]
        layout[b + 1, _R] = layout[b, _R] + size * k_b * k_b
        layout[b + 1, _K] = layout[b, _K] + k_b
        layout[b + 1, _ROWS] = layout[b, _ROWS] + size * count
    return k_of, layout


@numba.njit(cache=True)
def _view(buffer: FloatArray, start: int, rows: int, columns: int) -> FloatArray:
    """``buffer[start : start + rows·columns]`` as a (rows × columns) matrix."""
    return buffer[start:start + rows * columns].reshape((rows, columns))


@numba.njit(cache=True)
def _decompose(
    workspace: tuple[IntArray, IntArray, FloatArray, FloatArray],
    blocks_info: tuple[IntArray, IntArray, IntArray, IntArray, IntArray], M_flat: FloatArray,
    r: IntArray, q: FloatArray, rows: IntArray, begin: IntArray, k_of: IntArray,
    layout: IntArray, buffers: tuple[FloatArray, FloatArray, FloatArray, IntArray, FloatArray],
    scale_of: FloatArray,
) -> tuple[bool, float, float]:
    """The SVD of every block with rows and directions (into the level's ``buffers``);
    ``(ok, σmax, smallest σmin)`` over the blocks."""
    row_start, columns, values, row_data = workspace
    _, block_start, _, position, M_start = blocks_info
    F_buffer, R_buffer, sigma_buffer, order_buffer, rhs_buffer = buffers
    sigma_max = 0.0
    sigma_min = np.inf
    for b in range(r.size):
        k_b = k_of[b]
        if k_b == 0:
            continue
        count = begin[b + 1] - begin[b]
        wide = count < r[b]
        F = _view(F_buffer, layout[b, _F], count if wide else r[b], r[b] if wide else count)
        R = _view(R_buffer, layout[b, _R], k_b, k_b)
        for c in range(k_b):
            R[c, c] = 1.0
        rhs = rhs_buffer[layout[b, _ROWS]:layout[b + 1, _ROWS]]
        n_b = block_start[b + 1] - block_start[b]
        _block_matrix(rows[begin[b]:begin[b + 1]], row_start, columns, values, row_data,
                      position, _view(M_flat, M_start[b], n_b, n_b), r[b], q, F, rhs, wide)
        if not (all_finite(F) and all_finite(rhs)):
            return False, sigma_max, sigma_min
        sigma_hat = sigma_buffer[layout[b, _K]:layout[b + 1, _K]]
        order = order_buffer[layout[b, _K]:layout[b + 1, _K]]
        if k_b > MAX_ROTATED:  # LAPACK is faster there
            scale, ok = _factor_lapack(F, R, sigma_hat, order, wide)
        else:
            scale, ok = _factor(F, R, sigma_hat, order)
        if not ok:
            return False, sigma_max, sigma_min
        scale_of[b] = scale
        sigma_max = max(sigma_max, scale * sigma_hat[order[0]])
        sigma_min = min(sigma_min, scale * sigma_hat[order[k_b - 1]])
    return True, sigma_max, sigma_min


@numba.njit(cache=True)
def _block_level(
    i: int, last: bool, workspace: tuple[IntArray, IntArray, FloatArray, FloatArray],
    lo: int, hi: int, blocks_info: tuple[IntArray, IntArray, IntArray, IntArray, IntArray],
    M_flat: FloatArray, r: IntArray, q: FloatArray, diagnostics: FloatArray,
    ctx: FloatArray,
) -> int:
    """Level ``i`` (active rows ``lo … hi−1``): every block's SVD, then the level's λ and
    threshold, then every block's step and null space; the diagnostics of the level."""
    row_start, columns, _, _ = workspace
    block_of, block_start, block_columns, _, M_start = blocks_info
    diagnostics[i, 0] = 0.0
    diagnostics[i, 1] = np.nan
    diagnostics[i, 2] = 0.0
    r_total = r.sum()
    if r_total == 0 or hi == lo:  # no rows, all switched off, or no null space left
        return SOLVED
    blocks = r.size
    rows, begin = rows_by_block(lo, hi, row_start, columns, block_of, blocks)
    k_of, layout = _layout(begin, r)
    buffers = (np.empty(layout[blocks, _F]), np.zeros(layout[blocks, _R]),
               np.empty(layout[blocks, _K]), np.empty(layout[blocks, _K], dtype=np.int64),
               np.empty(layout[blocks, _ROWS]))
    F_buffer, R_buffer, sigma_buffer, order_buffer, rhs_buffer = buffers
    scale_of = np.ones(blocks)
    ok, sigma_max, sigma_min = _decompose(workspace, blocks_info, M_flat, r, q, rows, begin,
                                          k_of, layout, buffers, scale_of)
    if not ok:
        return DECLINED
    if k_of.sum() < min(hi - lo, r_total):
        sigma_min = 0.0  # structurally zero singular values of the whole level matrix
    lam = level_damping(sigma_min, ctx)
    threshold = ctx[CTX_TOL] * (sigma_max if sigma_max > 1.0 else 1.0)
    rank_of = np.zeros(blocks, dtype=np.int64)
    for b in range(blocks):
        start = layout[b, _K]
        while rank_of[b] < k_of[b] and \
                scale_of[b] * sigma_buffer[start + order_buffer[start + rank_of[b]]] > threshold:
            rank_of[b] += 1
    diagnostics[i, 0] = lam
    diagnostics[i, 1] = sigma_min
    diagnostics[i, 2] = rank_of.sum()
    for b in range(blocks):
        if rank_of[b] == 0:
            continue
        k_b = k_of[b]
        count = begin[b + 1] - begin[b]
        wide = count < r[b]
        n_b = block_start[b + 1] - block_start[b]
        remaining = _block_step(
            _view(F_buffer, layout[b, _F], count if wide else r[b], r[b] if wide else count),
            _view(R_buffer, layout[b, _R], k_b, k_b),
            rhs_buffer[layout[b, _ROWS]:layout[b + 1, _ROWS]],
            sigma_buffer[layout[b, _K]:layout[b + 1, _K]], scale_of[b],
            order_buffer[layout[b, _K]:layout[b + 1, _K]], rank_of[b], lam,
            _view(M_flat, M_start[b], n_b, n_b), r[b], last,
            block_columns[block_start[b]:block_start[b + 1]], q,
        )
        if remaining < 0:
            return DECLINED
        r[b] = remaining
    return SOLVED


@numba.njit(cache=True)
def block_solve(
    row_start: IntArray, columns: IntArray, values: FloatArray, row_data: FloatArray,
    level_rows: IntArray, count: int, forest: IntArray, inv_lq: FloatArray, q: FloatArray,
    diagnostics: FloatArray, ctx: FloatArray,
) -> int:
    """The WDLS solve of the ``count`` levels that :func:`~studio.solvers.compiled_block_scan.
    scan_level` copied (level i's rows ``level_rows[i] … level_rows[i + 1] − 1``), block by
    block over the components of ``forest``; ``q̇`` into ``q`` and ``(λ, σmin, rank)`` of
    level i into ``diagnostics[i]``. Returns :data:`SOLVED` or :data:`DECLINED`."""
    block_of, block_start, block_columns, position = blocks_of_columns(forest[0])
    blocks = block_start.size - 1
    r = block_start[1:] - block_start[:-1]  # the null-space dimension left in each block
    M_start = np.zeros(blocks + 1, dtype=np.int64)  # M_b (n_b × n_b) in M_flat
    for b in range(blocks):
        M_start[b + 1] = M_start[b] + r[b] * r[b]
    M_flat = np.zeros(M_start[blocks])
    for b in range(blocks):  # M_b = Lq⁻¹ of the block's joints
        for p in range(r[b]):
            M_flat[M_start[b] + p * r[b] + p] = inv_lq[block_columns[block_start[b] + p]]
    q[:] = 0.0
    workspace = (row_start, columns, values, row_data)
    blocks_info = (block_of, block_start, block_columns, position, M_start)
    for i in range(count):
        status = _block_level(i, i == count - 1, workspace, level_rows[i], level_rows[i + 1],
                              blocks_info, M_flat, r, q, diagnostics, ctx)
        if status != SOLVED:
            return DECLINED
    return SOLVED


_INTS = numba.int64[::1]

#: The one signature of :func:`block_solve` (the workspace of the scan).
BLOCK_SOLVE_SIGNATURE = numba.intp(
    _INTS, _INTS, numba.float64[::1], numba.float64[:, ::1], _INTS, numba.intp,
    numba.int64[:, ::1], numba.float64[::1], numba.float64[::1], numba.float64[:, ::1],
    numba.float64[::1],
)


@functools.cache
def block_solve_kernel() -> Callable[..., int]:
    """:func:`block_solve` compiled for :data:`BLOCK_SOLVE_SIGNATURE` (or loaded from the
    cache) once per process, further compilation disabled."""
    block_solve.compile(BLOCK_SOLVE_SIGNATURE)
    block_solve.disable_compile()
    kernel: Callable[..., int] = block_solve
    return kernel
