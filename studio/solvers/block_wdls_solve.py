"""The compiled WDLS solve, block by block where the problem decouples.

:class:`BlockWDLS` is the first step of the compiled WDLS solve
(:class:`~studio.solvers.compiled_wdls_solve.CompiledWDLS`) for a problem of more than
:data:`BLOCK_MIN_COLUMNS` joints. It scans the levels
(:func:`~studio.solvers.compiled_block_scan.scan_level`, one numba call per level: the
blocks of joints that no active row couples, and the active rows in sparse form); with two
or more blocks it solves them with
:func:`~studio.solvers.compiled_block_wdls.block_solve` (one call; the same math as the
whole-matrix solve, one damping and one rank threshold per level, see that module). With at
most one block (one robot, or robots coupled by a constraint), or where the scan or the
block solve declines, it returns None and the whole-matrix kernel runs, unchanged (itself
declining to the NumPy path where it does).

Problems of at most :data:`BLOCK_MIN_COLUMNS` joints are not scanned: there every level
fits the whole-matrix kernel's Jacobi SVD (at most ``MAX_ROTATED`` rows and directions),
and the scan's numba call per level (~1 µs each) would cost about what the blocks save.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from studio.solvers.compiled_block_scan import scan_level_kernel
from studio.solvers.compiled_block_wdls import block_solve_kernel
from studio.solvers.compiled_wdls import MAX_ROTATED, SOLVED
from studio.solvers.levels import FloatArray, PriorityLevel, kernel_range_arrays

__all__ = ["BLOCK_MIN_COLUMNS", "BlockWDLS"]

#: Problems of at most this many joints take the whole-matrix kernel without a scan.
BLOCK_MIN_COLUMNS = MAX_ROTATED
#: ``(q̇, λ per level, σmin per level, rank per level)`` of a block solve.
BlockResult = tuple[FloatArray, list[float], list[float], list[int]]


class BlockWDLS:
    """The block scan and block solve of one WDLS solver, with their buffers reused from
    tick to tick."""

    def __init__(self, rank_tolerance: float, fixed_damping: float | None,
                 bound_max: float) -> None:
        """Compile (or load) the kernels; ``fixed_damping`` None: the variable damping."""
        self._scan = scan_level_kernel()
        self._block_solve = block_solve_kernel()
        fixed = -1.0 if fixed_damping is None else fixed_damping
        self._ctx = np.array([0.0, rank_tolerance, fixed, 0.5 / bound_max, 1.0 / bound_max])
        self._no_wq = np.empty(0)
        self._no_flags = np.zeros(0, dtype=bool)
        self._allocate(0, 0, 0)
        #: Solves done block by block so far, and the number of blocks the last scan found
        #: (0 also where the scan declined).
        self.block_solves = 0
        self.last_blocks = 0

    def _allocate(self, n: int, rows: int, levels: int) -> None:
        """Buffers for n joints, ``rows`` rows and ``levels`` levels in all."""
        self._inv_lq = np.zeros(n)
        self._q = np.zeros(n)
        self._forest = np.zeros((2, n), dtype=np.int64)
        self._state = np.zeros(3, dtype=np.int64)
        self._level_rows = np.zeros(levels + 1, dtype=np.int64)
        self._row_start = np.zeros(rows + 1, dtype=np.int64)
        self._columns = np.zeros(rows * n, dtype=np.int64)
        self._values = np.zeros(rows * n)
        self._row_data = np.zeros((rows, 2))
        self._diagnostics = np.zeros((levels, 3))

    def solve(
        self, levels: Sequence[PriorityLevel], wq: FloatArray | None, n: int
    ) -> BlockResult | None:
        """The WDLS solution of ``levels`` (n columns, at least one level) with joint
        weights ``wq`` and its diagnostics, solved block by block; None where the problem
        has at most one block or a kernel declines (then the whole-matrix paths must run)."""
        count = len(levels)
        self.last_blocks = blocks = self._scan_levels(levels, wq, n)
        if blocks < 2:
            return None
        try:
            status = self._block_solve(
                self._row_start, self._columns, self._values, self._row_data,
                self._level_rows, count, self._forest, self._inv_lq, self._q,
                self._diagnostics, self._ctx,
            )
        except np.linalg.LinAlgError:  # LAPACK's SVD of a large block did not converge
            return None
        if status != SOLVED:
            return None
        self.block_solves += 1
        damping, sigma_min, ranks = self._diagnostics[:count].T.tolist()
        return self._q.copy(), damping, sigma_min, list(map(int, ranks))

    def _scan_levels(self, levels: Sequence[PriorityLevel], wq: FloatArray | None,
                     n: int) -> int:
        """Scan every level into the buffers; the number of blocks, 0 where it declines."""
        rows = 0
        for level in levels:
            shape = level.A.shape
            if len(shape) != 2:
                return 0
            rows += shape[0]
        count = len(levels)
        if (self._q.size != n or self._row_data.shape[0] < rows
                or self._diagnostics.shape[0] < count):
            self._allocate(n, max(rows, self._row_data.shape[0]),
                           max(count, self._diagnostics.shape[0]))
        scan = self._scan
        weights = self._no_wq if wq is None else wq
        none = self._no_wq
        no_flags = self._no_flags
        buffers = (self._inv_lq, self._forest, self._state, self._level_rows,
                   self._row_start, self._columns, self._values, self._row_data)
        blocks = 0
        try:
            for i, level in enumerate(levels):
                flags, low, high = kernel_range_arrays(level, no_flags, none)
                blocks = scan(level.A, level.ydot, level.wy, flags, low, high, weights, i,
                              *buffers)
                if blocks < 0:
                    return 0
        except TypeError:  # arrays of another dtype or dimension than the signature's
            return 0
        return blocks
