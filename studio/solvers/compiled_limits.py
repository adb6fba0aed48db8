"""The joint-velocity bounds of :class:`~studio.solvers.limits.JointLimits` as one compiled
(numba) call instead of seven NumPy calls; the same bits (NumPy's ``maximum``/``minimum``
semantics: NaN propagates, ``+0`` is above ``−0``)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numba

from studio.solvers.levels import FloatArray

__all__ = ["BOUNDS_SIGNATURE", "bounds_kernel", "velocity_bounds"]

_VECTOR = numba.float64[::1]
#: The one signature :class:`~studio.solvers.limits.JointLimits` calls the kernel with.
BOUNDS_SIGNATURE = numba.void(numba.float64[:, ::1], _VECTOR, _VECTOR, _VECTOR)


@numba.njit(cache=True)
def _maximum(a: float, b: float) -> float:
    """``np.maximum`` of two floats."""
    if a > b:
        return a
    if b > a:
        return b
    if a != a or b != b:
        return math.nan
    return b if math.copysign(1.0, a) < 0.0 else a  # equal: +0 above −0


@numba.njit(cache=True)
def _minimum(a: float, b: float) -> float:
    """``np.minimum`` of two floats."""
    if a < b:
        return a
    if b < a:
        return b
    if a != a or b != b:
        return math.nan
    return a if math.copysign(1.0, a) < 0.0 else b  # equal: −0 below +0


@numba.njit(cache=True)
def velocity_bounds(params: FloatArray, q: FloatArray, lo: FloatArray, hi: FloatArray) -> None:
    """``lo = clamp(kb_lower − k q, −v, v)``, ``hi = clamp(kb_upper − k q, −v, v)``.

    ``params`` rows: ``−k``, ``kb_lower``, ``kb_upper``, ``−v``, ``v`` (each (n,)); the
    operations are those of :meth:`JointLimits.velocity_bounds`, in its order.
    """
    n = params.shape[1]
    if q.size != n or lo.size != n or hi.size != n:
        raise ValueError("JointLimits.velocity_bounds: q must have one entry per joint")
    for j in range(n):
        kq = params[0, j] * q[j]
        lower = params[1, j] + kq
        upper = params[2, j] + kq
        lo[j] = _minimum(_maximum(lower, params[3, j]), params[4, j])
        hi[j] = _minimum(_maximum(upper, params[3, j]), params[4, j])


def bounds_kernel() -> Callable[[FloatArray, FloatArray, FloatArray, FloatArray], None]:
    """:func:`velocity_bounds` compiled for :data:`BOUNDS_SIGNATURE` (or loaded from the
    cache), further compilation disabled (other argument types raise ``TypeError``)."""
    velocity_bounds.compile(BOUNDS_SIGNATURE)
    velocity_bounds.disable_compile()
    kernel: Callable[[FloatArray, FloatArray, FloatArray, FloatArray], None] = velocity_bounds
    return kernel
