"""The WDLS solver's approximation of inequality rows (shared by its NumPy and compiled paths)."""

from __future__ import annotations

import numpy as np

from studio.solvers.levels import FloatArray, PriorityLevel

__all__ = ["inequality_rows_as_equalities"]


def inequality_rows_as_equalities(
    level: PriorityLevel, ydot: FloatArray, wy: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """``(ydot, wy)`` of a level with its inequality rows replaced by equalities or switched off.

    WDLS cannot express ``ẏmin ≤ a q̇ ≤ ẏmax``. As an approximation, an inequality row whose
    range excludes 0 (the output is outside its range: ``ẏmin > 0`` or ``ẏmax < 0``) becomes
    the equality ``a q̇ = ẏmin`` resp. ``a q̇ = ẏmax`` toward the nearest bound, with its
    weight; a row whose range contains 0 (the output is inside its range) is switched off
    (``wy = 0``). So the output is brought back when it is out of range, but nothing keeps
    it from leaving the range in the tick it is inside (use a QP solver for that).
    """
    inequality = level.inequality
    ydot_min = level.ydot_min
    ydot_max = level.ydot_max
    if inequality is None or ydot_min is None or ydot_max is None or not inequality.any():
        return ydot, wy
    below = ydot_min > 0.0  # must increase toward ẏmin
    above = ydot_max < 0.0  # must decrease toward ẏmax
    target = np.where(below, ydot_min, np.where(above, ydot_max, 0.0))
    ydot = np.where(inequality, target, ydot)
    wy = np.where(inequality & ~(below | above), 0.0, wy)
    return ydot, wy
