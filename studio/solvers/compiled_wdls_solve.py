"""The WDLS solve through the compiled level kernel, with buffers reused from tick to tick.

:class:`CompiledWDLS` runs :func:`~studio.solvers.compiled_wdls.wdls_level` for the levels
of one solve and returns the result with the diagnostics, or None where the kernel declines
(then :class:`~studio.solvers.wdls.WDLSPrioritySolver` runs its NumPy path). A problem of
more than ``block_min_columns`` joints first goes to its
:class:`~studio.solvers.block_wdls_solve.BlockWDLS`, which solves it block by block where
its joints fall into two or more decoupled blocks; otherwise the levels run here.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from studio.solvers.block_wdls_solve import BLOCK_MIN_COLUMNS, BlockWDLS
from studio.solvers.compiled_wdls import wdls_level_kernel
from studio.solvers.levels import FloatArray, PriorityLevel, kernel_range_arrays

__all__ = ["CompiledWDLS", "WDLSResult"]

#: ``(q̇, λ per level, σmin per level, rank per level)`` of a compiled solve.
WDLSResult = tuple[FloatArray, list[float], list[float], list[int]]


class CompiledWDLS:
    """The compiled level kernel of one WDLS solver and its buffers (``q̇``, ``M``, the
    parameters and the diagnostics), reused from tick to tick."""

    def __init__(
        self, rank_tolerance: float, fixed_damping: float | None, bound_max: float, *,
        block_min_columns: int = BLOCK_MIN_COLUMNS,
    ) -> None:
        """Compile (or load) the kernels; ``fixed_damping`` None: the variable damping;
        problems of at most ``block_min_columns`` joints are not scanned for blocks."""
        self._kernel = wdls_level_kernel()
        #: The block scan and block solve (its counters: ``blocks.block_solves``, …).
        self.blocks = BlockWDLS(rank_tolerance, fixed_damping, bound_max)
        self.block_min_columns = int(block_min_columns)
        fixed = -1.0 if fixed_damping is None else fixed_damping
        self._ctx = np.array([0.0, rank_tolerance, fixed, 0.5 / bound_max, 1.0 / bound_max])
        self._no_wq = np.empty(0)
        self._no_flags = np.zeros(0, dtype=bool)
        self._q = np.zeros(0)
        self._M = np.zeros((0, 0))
        self._diagnostics = np.zeros((4, 3))

    def solve(
        self, levels: Sequence[PriorityLevel], wq: FloatArray | None
    ) -> WDLSResult | None:
        """The WDLS solution of ``levels`` with joint weights ``wq`` and its diagnostics, or
        None where the kernel declines (invalid input, other dtypes, non-finite values, no
        levels): then the NumPy path must run."""
        count = len(levels)
        if count == 0:
            return None
        shape = levels[0].A.shape
        if len(shape) != 2:
            return None
        n = shape[1]
        if n > self.block_min_columns:
            blocks = self.blocks.solve(levels, wq, n)
            if blocks is not None:
                return blocks
        q = self._q
        if q.size != n:
            q = self._q = np.zeros(n)
            self._M = np.zeros((n, n))
        diagnostics = self._diagnostics
        if diagnostics.shape[0] < count:
            diagnostics = self._diagnostics = np.zeros((count, 3))
        kernel = self._kernel
        M = self._M
        ctx = self._ctx
        weights = self._no_wq if wq is None else wq
        try:
            if count == 1:  # the usual case: one call, no loop
                level = levels[0]
                flags, low, high = kernel_range_arrays(level, self._no_flags, self._no_wq)
                if kernel(level.A, level.ydot, level.wy, flags, low, high, weights, q, M, ctx,
                          diagnostics, 0, True):
                    return None
                damping, sigma_min, rank = diagnostics[0].tolist()
                return q.copy(), [damping], [sigma_min], [int(rank)]
            last = count - 1
            none = self._no_wq
            no_flags = self._no_flags
            for i, level in enumerate(levels):
                flags, low, high = kernel_range_arrays(level, no_flags, none)
                if kernel(
                    level.A, level.ydot, level.wy, flags, low, high, weights, q, M, ctx,
                    diagnostics, i, i == last,
                ):
                    return None
        except TypeError:  # arrays of another dtype or dimension than the signature's
            return None
        dampings, sigmas, ranks = diagnostics[:count].T.tolist()
        return q.copy(), dampings, sigmas, list(map(int, ranks))
