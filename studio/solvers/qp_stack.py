"""The levels of a QP priority solver stacked into one set of buffers, and the checks of
a solve's input (joint count, joint weights, the velocity box, the structure key).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from studio.solvers.levels import FloatArray, PriorityLevel

_EMPTY: FloatArray = np.zeros(0)

__all__ = ["LevelStack", "StructureKey", "joint_count", "joint_weights", "structure_key",
           "velocity_box"]


class LevelStack:
    """All rows of the priority levels stacked into preallocated buffers.

    The structure (rows per level, which rows are inequalities) is fixed at construction;
    :meth:`fill` copies the current values of the levels in with a few NumPy calls.

    Args:
        n: Number of joints (columns of every ``A``).
        rows: Number of rows ``m_i`` of every level.
        inequality: Per level the (m_i,) inequality flags, or None for an equality-only level.

    Attributes:
        A, ydot, wy, ydot_min, ydot_max: Stacked values (M total rows); ``ydot_min`` /
            ``ydot_max`` are ∓inf on equality rows.
        is_ineq: (M,) whether a stacked row is an inequality.
        offsets: (L + 1,) first stacked row of every level (and M at the end).
        level_of, row_of: (M,) level index and row within the level of every stacked row.
    """

    def __init__(self, n: int, rows: list[int], inequality: list[NDArray[np.bool_] | None]) -> None:
        self.n = n
        self.offsets = np.concatenate([[0], np.cumsum(rows, dtype=np.intp)]).astype(np.intp)
        M = int(self.offsets[-1])
        self.M = M
        self.A = np.zeros((M, n))
        self.ydot = np.zeros(M)
        self.wy = np.zeros(M)
        self.ydot_min = np.full(M, -np.inf)
        self.ydot_max = np.full(M, np.inf)
        self.is_ineq = np.zeros(M, dtype=bool)
        self.level_of = np.zeros(M, dtype=np.intp)
        self.row_of = np.zeros(M, dtype=np.intp)
        self.ineq_levels: list[int] = []
        #: Views of every level's rows in A, ydot and wy (filled by :meth:`fill`).
        bounds = list(zip(self.offsets[:-1].tolist(), self.offsets[1:].tolist(), strict=True))
        self._A_of = [self.A[a:b] for a, b in bounds]
        self._ydot_of = [self.ydot[a:b] for a, b in bounds]
        self._wy_of = [self.wy[a:b] for a, b in bounds]
        #: Whether every ``wy`` was > 0 in the last :meth:`fill`.
        self.wy_positive = True
        for i, (m, flags) in enumerate(zip(rows, inequality, strict=True)):
            start = int(self.offsets[i])
            self.level_of[start : start + m] = i
            self.row_of[start : start + m] = np.arange(m)
            if flags is not None:
                self.is_ineq[start : start + m] = flags
                self.ineq_levels.append(i)

    def copy_values(self, levels: Sequence[PriorityLevel]) -> None:
        """Copy ``A``, ``ydot`` and ``wy`` of ``levels`` (of this structure) in, unchecked
        (:meth:`fill` checks ``wy`` and copies the inequality bounds too)."""
        # (slice assignment costs half of np.copyto per call)
        for level, A, ydot, wy in zip(levels, self._A_of, self._ydot_of, self._wy_of, strict=True):
            A[...] = level.A
            ydot[...] = level.ydot
            wy[...] = level.wy

    def fill(self, levels: Sequence[PriorityLevel]) -> None:
        """Copy the current ``A``, ``ydot``, ``wy`` (and inequality bounds) of ``levels``.

        Raises:
            ValueError: If some ``wy`` is negative or NaN.
        """
        if self.M == 0:
            return
        self.copy_values(levels)
        weights: list[float] = self.wy.tolist()
        wy_min = min(weights)
        total = sum(weights)
        if not (wy_min >= 0.0 and total == total):  # negative, or NaN (which min may skip)
            raise ValueError(f"QP solver: every wy must be ≥ 0, got {self.wy}")
        self.wy_positive = wy_min > 0.0
        offsets = self.offsets
        for i in self.ineq_levels:
            level = levels[i]
            start = offsets[i]
            stop = offsets[i + 1]
            assert level.ydot_min is not None and level.ydot_max is not None
            # Equality rows of a level with inequalities keep ∓inf (their entries are unused).
            flags = self.is_ineq[start:stop]
            self.ydot_min[start:stop] = np.where(flags, level.ydot_min, -np.inf)
            self.ydot_max[start:stop] = np.where(flags, level.ydot_max, np.inf)


StructureKey = tuple[object, ...]


def structure_key(
    levels: Sequence[PriorityLevel], n: int, has_bounds: bool
) -> tuple[StructureKey, list[int], list[NDArray[np.bool_] | None]]:
    """The structure of a solve: n, bounds given, rows and inequality rows of every level.

    Two solves with the same key can share an OSQP problem (only values differ).

    Returns:
        ``(key, rows, inequality)`` with the rows ``m_i`` per level and the inequality flags
        per level (None for a level without inequality rows).

    Raises:
        ValueError: If a level's ``A`` is not (m, n) or its vectors do not match it.
    """
    parts: list[object] = [n, has_bounds]
    rows: list[int] = []
    flags: list[NDArray[np.bool_] | None] = []
    for i, level in enumerate(levels):
        shape = level.A.shape
        if len(shape) != 2 or shape[1] != n:
            raise ValueError(
                f"QP solver: level {i} A has shape {shape}, expected (m, {n}) like level 0"
            )
        m = shape[0]
        if level.ydot.shape != (m,) or level.wy.shape != (m,):
            raise ValueError(
                f"QP solver: level {i} ydot {level.ydot.shape} and wy {level.wy.shape} must "
                f"both have shape ({m},) to match A {shape}"
            )
        inequality = level.inequality
        if inequality is not None and inequality.any():
            if (
                inequality.shape != (m,)
                or level.ydot_min is None
                or level.ydot_max is None
                or level.ydot_min.shape != (m,)
                or level.ydot_max.shape != (m,)
            ):
                raise ValueError(
                    f"QP solver: level {i} inequality, ydot_min and ydot_max must have shape ({m},)"
                )
            parts.append((m, inequality.tobytes()))
            flags.append(inequality.astype(bool))
        else:
            parts.append(m)
            flags.append(None)
        rows.append(m)
    return tuple(parts), rows, flags


def joint_weights(wq: FloatArray | None, n: int, cache: dict[int, FloatArray]) -> FloatArray:
    """``wq`` validated as (n,) finite positive weights, or (cached, read-only) ones if None.

    Raises:
        ValueError: On a wrong shape or a non-positive or non-finite weight.
    """
    if wq is None:
        ones = cache.get(n)
        if ones is None:
            ones = np.ones(n)
            ones.flags.writeable = False
            cache[n] = ones
        return ones
    if wq.shape != (n,):
        raise ValueError(f"QP solver: wq must have shape ({n},), got {wq.shape}")
    if n:
        weights: list[float] = wq.tolist()
        total = sum(weights)  # NaN if any is NaN (Python's min/max may skip a NaN)
        if not (min(weights) > 0.0 and total < np.inf and total == total):
            raise ValueError(f"QP solver: wq must be finite and > 0, got {wq}")
    return wq


def velocity_box(
    lower: FloatArray | None, upper: FloatArray | None, n: int
) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """The joint-velocity box ``[lower, upper]`` made consistent, or None without bounds.

    A missing side is ∓inf. Where ``lower > upper`` both are replaced by their midpoint (the
    returned third array holds ``max(lower − upper, 0)``, the amount the bound gave way;
    it is empty when no bound was crossed).

    Raises:
        ValueError: On a wrong shape or NaN.
    """
    if lower is None and upper is None:
        return None
    lo = np.full(n, -np.inf) if lower is None else lower
    hi = np.full(n, np.inf) if upper is None else upper
    if lo.shape != (n,) or hi.shape != (n,):
        raise ValueError(
            f"QP solver: lower and upper must have shape ({n},), got {lo.shape} and {hi.shape}"
        )
    if all(map(float.__le__, lo.tolist(), hi.tolist())):  # the usual case (rules out NaN)
        return lo, hi, _EMPTY
    crossed = lo - hi
    if np.isnan(crossed).any():
        raise ValueError("QP solver: lower and upper must not be NaN")
    mid = np.where(crossed > 0.0, 0.5 * (lo + hi), 0.0)
    lo = np.where(crossed > 0.0, mid, lo)
    hi = np.where(crossed > 0.0, mid, hi)
    return lo, hi, np.maximum(crossed, 0.0)


def joint_count(
    levels: Sequence[PriorityLevel],
    wq: FloatArray | None,
    lower: FloatArray | None,
    upper: FloatArray | None,
) -> int:
    """Number of joints n from the first level, else from ``wq`` or the bounds."""
    if levels:
        shape = levels[0].A.shape
        if len(shape) != 2:
            raise ValueError(f"QP solver: level 0 A must be 2-D, got shape {shape}")
        return int(shape[1])
    for array in (wq, lower, upper):
        if array is not None and array.ndim == 1:
            return int(array.shape[0])
    raise ValueError("QP solver: no levels and no wq or bounds, n is unknown")
