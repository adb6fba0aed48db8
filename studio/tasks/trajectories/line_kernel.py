"""The point of a straight line as one compiled (numba) call.

:class:`~studio.tasks.trajectories.generators.Line` samples ``yd = p_start + s d`` and
``ẏd = ṡ d`` (``d`` the unit direction, ``s`` the arc length of its profile): three small
NumPy operations a tick, each a Python-level call. :func:`line_point` does the same IEEE
operations in the same order (a product, then a sum; numba contracts no multiply-add) in
one call.
"""

from __future__ import annotations

import numba

from studio.tasks.trajectories.base import FloatArray

__all__ = ["line_point"]


@numba.njit("void(float64[::1], float64[::1], float64, float64, float64[:, ::1])", cache=True)
def line_point(
    start: FloatArray, direction: FloatArray, s: float, s_dot: float, out: FloatArray
) -> None:  # pragma: no cover - compiled (tested against the NumPy expressions)
    """``out[0] = start + s · direction`` and ``out[1] = ṡ · direction`` (``out`` 2 × m,
    ``start`` and ``direction`` of size m: the caller's, unchecked)."""
    for i in range(direction.shape[0]):
        out[0, i] = start[i] + s * direction[i]
        out[1, i] = s_dot * direction[i]
