"""The block structure of a WDLS problem: the scan of its levels (compiled, numba).

The N robots of an application are independent when no constraint couples them: every row
of every level then has its nonzeros in the joints of one robot, and after a permutation
of rows and columns every level matrix ``A_i`` is block diagonal. :func:`scan_level`
finds these blocks from the actual nonzero pattern of a solve: for each *active* row (its
weight ``wy > 0`` after the inequality rows became equalities or were switched off, as in
:func:`~studio.solvers.compiled_wdls.as_equalities`) it joins the columns of its nonzeros
in a union-find forest over the n joints. The blocks are the connected components of the
columns over all levels; an exactly zero entry is a zero (the decomposition is exact by
construction, no tolerance), and the entries of a locked joint (``wq = inf``, whose column
of every scaled level matrix ``Ly A Lq⁻¹`` is zero) are zeros too. A row without a nonzero
belongs to no block (it is a zero row of the scaled level matrix).

While it scans, :func:`scan_level` copies the active rows in compressed sparse row form
(the nonzeros of ``A`` with their column, ``√wy`` and the target ``ẏ°d`` of each row) into
the workspace that :func:`~studio.solvers.compiled_block_wdls.block_solve` reads, so the
solve touches O(nnz) entries. Cost: one pass over each level's ``m × n`` entries, with a
path-halving ``find`` per nonzero.

:func:`blocks_of_columns` numbers the components (in the order of their smallest column)
and lists the columns of each, ascending; :func:`rows_by_block` groups a level's rows.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numba
import numpy as np
from numpy.typing import NDArray

from studio.solvers.compiled_wdls import active_rows, as_equalities
from studio.solvers.levels import FloatArray

__all__ = [
    "SCAN_DECLINED", "SCAN_LEVEL_SIGNATURE", "STATE_BLOCKS", "STATE_NNZ", "STATE_ROWS",
    "IntArray", "blocks_of_columns", "find_root", "rows_by_block", "scan_level_kernel",
]

IntArray = NDArray[np.int64]

#: ``state`` entries: active rows copied so far, nonzeros copied so far, and the number of
#: components that hold a nonzero (the blocks) after the levels scanned so far.
STATE_ROWS, STATE_NNZ, STATE_BLOCKS = range(3)
#: Return value of :func:`scan_level` where it declines (the whole-matrix paths then run).
SCAN_DECLINED = -1


@numba.njit(cache=True)
def find_root(parent: IntArray, j: int) -> int:
    """The root of ``j`` in the union-find forest ``parent`` (with path halving)."""
    while parent[j] != j:
        parent[j] = parent[parent[j]]
        j = parent[j]
    return j


@numba.njit(cache=True)
def _begin(wq: FloatArray, inv_lq: FloatArray, forest: IntArray, state: IntArray) -> bool:
    """``Lq⁻¹ = diag(1/√wq)`` (ones for an empty ``wq``), every column its own component,
    nothing copied; False for a ``wq`` of the wrong size or not in ``(0, inf]``."""
    n = inv_lq.size
    if wq.size != 0 and wq.size != n:
        return False
    for j in range(n):
        forest[0, j] = j
        forest[1, j] = 0
        if wq.size == 0:
            inv_lq[j] = 1.0
        else:
            w = wq[j]
            if not w > 0.0:  # also NaN
                return False
            inv_lq[j] = 1.0 / math.sqrt(w)  # 0 for inf: the joint is locked
    state[:] = 0
    return True


@numba.njit(cache=True)
def _join_row(
    A: FloatArray, k: int, inv_lq: FloatArray, forest: IntArray, state: IntArray,
    columns: IntArray, values: FloatArray,
) -> bool:
    """Copy the nonzeros of row ``k`` (locked joints left out) and join their columns;
    False on a non-finite entry."""
    n = inv_lq.size
    parent = forest[0]
    touched = forest[1]
    nnz = state[STATE_NNZ]
    first = -1
    for j in range(n):
        a = A[k, j]
        if a == 0.0:  # (zeros are finite: only the nonzeros need the check)
            continue
        if not np.isfinite(a):
            return False
        if inv_lq[j] == 0.0:
            continue
        columns[nnz] = j
        values[nnz] = a
        nnz += 1
        root = find_root(parent, j)
        if first < 0:
            first = root
            if not touched[root]:
                touched[root] = 1
                state[STATE_BLOCKS] += 1
        elif root != first:
            parent[root] = first  # first stays a root
            if touched[root]:
                state[STATE_BLOCKS] -= 1  # two blocks merge
    state[STATE_NNZ] = nnz
    return True


@numba.njit(cache=True)
def scan_level(
    A: FloatArray, ydot_in: FloatArray, wy_in: FloatArray, flags: NDArray[np.bool_],
    ydot_min: FloatArray, ydot_max: FloatArray, wq: FloatArray, i: int, inv_lq: FloatArray,
    forest: IntArray, state: IntArray, level_rows: IntArray, row_start: IntArray,
    columns: IntArray, values: FloatArray, row_data: FloatArray,
) -> int:
    """Scan level ``i`` (level 0 first sets ``inv_lq`` from ``wq`` and resets the forest
    (2 × n: parents, whether a root holds a nonzero) and ``state``): its active rows are
    copied (``row_start``, ``columns``, ``values``; ``row_data[row] = (√wy, ẏ°d)``), their
    columns joined, ``level_rows[i + 1]`` is the end of its rows. Returns the number of
    blocks so far, or :data:`SCAN_DECLINED` on invalid input (shapes, ``wy < 0`` or
    NaN, ``wq``), non-finite values of an active row, or too small a workspace."""
    n = inv_lq.size
    if i == 0:
        if not _begin(wq, inv_lq, forest, state):
            return SCAN_DECLINED
        level_rows[0] = 0
        row_start[0] = 0
    m = A.shape[0]
    if A.shape[1] != n or ydot_in.size != m or wy_in.size != m or i + 1 >= level_rows.size:
        return SCAN_DECLINED
    ydot, wy, ok = as_equalities(ydot_in, wy_in, flags, ydot_min, ydot_max)
    count = active_rows(wy)
    if not ok or count < 0:
        return SCAN_DECLINED
    row = state[STATE_ROWS]
    if row + count >= row_start.size or state[STATE_NNZ] + count * n > columns.size:
        return SCAN_DECLINED
    for k in range(m):
        if wy[k] > 0.0:
            if not np.isfinite(ydot[k]):
                return SCAN_DECLINED
            if not _join_row(A, k, inv_lq, forest, state, columns, values):
                return SCAN_DECLINED
            row_data[row, 0] = math.sqrt(wy[k])
            row_data[row, 1] = ydot[k]
            row += 1
            row_start[row] = state[STATE_NNZ]
    state[STATE_ROWS] = row
    level_rows[i + 1] = row
    return int(state[STATE_BLOCKS])


@numba.njit(cache=True)
def blocks_of_columns(parent: IntArray) -> tuple[IntArray, IntArray, IntArray, IntArray]:
    """``(block_of, block_start, block_columns, position)``: the block of each column
    (numbered by their smallest column), block ``b``'s columns ascending in
    ``block_columns[block_start[b]:block_start[b + 1]]``, and each column's index there."""
    n = parent.size
    block_of = np.empty(n, dtype=np.int64)
    number = np.full(n, -1, dtype=np.int64)  # the block of each root
    blocks = 0
    for j in range(n):
        root = find_root(parent, j)
        if number[root] < 0:
            number[root] = blocks
            blocks += 1
        block_of[j] = number[root]
    block_start = np.zeros(blocks + 1, dtype=np.int64)
    for j in range(n):
        block_start[block_of[j] + 1] += 1
    for b in range(blocks):
        block_start[b + 1] += block_start[b]
    fill = block_start[:blocks].copy()
    block_columns = np.empty(n, dtype=np.int64)
    position = np.empty(n, dtype=np.int64)
    for j in range(n):
        b = block_of[j]
        position[j] = fill[b] - block_start[b]
        block_columns[fill[b]] = j
        fill[b] += 1
    return block_of, block_start, block_columns, position


@numba.njit(cache=True)
def rows_by_block(
    lo: int, hi: int, row_start: IntArray, columns: IntArray, block_of: IntArray, blocks: int
) -> tuple[IntArray, IntArray]:
    """The rows ``lo … hi−1`` grouped by block (in order): block b's are
    ``rows[begin[b]:begin[b + 1]]``; a row without a nonzero is in none."""
    block_of_row = np.full(hi - lo, -1, dtype=np.int64)
    begin = np.zeros(blocks + 1, dtype=np.int64)
    for row in range(lo, hi):
        if row_start[row + 1] > row_start[row]:
            b = block_of[columns[row_start[row]]]
            block_of_row[row - lo] = b
            begin[b + 1] += 1
    for b in range(blocks):
        begin[b + 1] += begin[b]
    fill = begin[:blocks].copy()
    rows = np.empty(begin[blocks], dtype=np.int64)
    for row in range(lo, hi):
        b = block_of_row[row - lo]
        if b >= 0:
            rows[fill[b]] = row
            fill[b] += 1
    return rows, begin


_ANY = numba.float64[:]
_INTS = numba.int64[::1]

#: The one signature of :func:`scan_level`: the level's arrays of any layout (float64).
SCAN_LEVEL_SIGNATURE = numba.intp(
    numba.float64[:, :], _ANY, _ANY, numba.boolean[:], _ANY, _ANY, _ANY, numba.intp,
    numba.float64[::1], numba.int64[:, ::1], _INTS, _INTS, _INTS, _INTS, numba.float64[::1],
    numba.float64[:, ::1],
)


@functools.cache
def scan_level_kernel() -> Callable[..., int]:
    """:func:`scan_level` compiled for :data:`SCAN_LEVEL_SIGNATURE` (or loaded from the
    cache) once per process, further compilation disabled (another argument type raises
    ``TypeError`` instead of compiling inside a tick)."""
    scan_level.compile(SCAN_LEVEL_SIGNATURE)
    scan_level.disable_compile()
    kernel: Callable[..., int] = scan_level
    return kernel
