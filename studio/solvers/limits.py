"""Joint position and velocity limits as joint-velocity bounds for the QP solvers.

A velocity-resolved controller cannot bound ``q`` directly, only ``q̇``. Joint ``j`` with
position limits ``[lower_j, upper_j]``, a safety margin ``m_j`` and a gain ``k_j`` [1/s]
gets the velocity bounds

    k_j (lower_j + m_j − q_j)  ≤  q̇_j  ≤  k_j (upper_j − m_j − q_j)          (position)
    −v_j                       ≤  q̇_j  ≤  v_j                                (velocity)

i.e. the joint may approach the inner edge of its margin band ``[lower + m, upper − m]``
at most exponentially with time constant ``1/k``: integrated with a period ``dt`` and
``k·dt ≤ 1`` (e.g. the default 10 1/s at 500 Hz: ``k·dt = 0.02``), a joint inside the band
never leaves it. A joint *outside* the band (started there, or pushed by the simulation)
gets a bound that makes it move back at the same rate: below the band the lower bound is
positive, above it the upper bound is negative.

The intersection with ``±v_j`` is done by clamping *both* position bounds into
``[−v_j, v_j]``; since the position bounds satisfy ``lo ≤ hi`` (below) and clamping is
monotone, the result always has ``lower ≤ upper``: far outside the band the joint is asked
to return at its velocity limit, never to do the impossible. Where the band is empty
(``upper − lower < 2 m``) the margin is reduced to half the range, so the band is the middle
of the range and ``lo = hi`` pulls the joint there. Joints with infinite limits (continuous
or prismatic joints without limits) get infinite position bounds.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from studio.solvers.levels import FloatArray

__all__ = ["JointLimits"]


@functools.cache
def _bounds_kernel() -> Callable[[FloatArray, FloatArray, FloatArray, FloatArray], None]:
    """The compiled bounds (compiled or loaded from numba's cache on the first call, when a
    :class:`JointLimits` is built: never in a control tick)."""
    # deferred: numba is imported only where joint limits are built
    from studio.solvers.compiled_limits import bounds_kernel

    return bounds_kernel()


def _per_joint(value: ArrayLike, n: int, name: str) -> FloatArray:
    """``value`` (a scalar or an (n,) array) as a fresh (n,) float array."""
    array = np.array(value, dtype=np.float64)
    if array.ndim == 0:
        return np.full(n, float(array))
    if array.shape != (n,):
        raise ValueError(
            f"JointLimits: {name} must be a scalar or have shape ({n},), got {array.shape}"
        )
    return array


class JointLimits:
    """Joint position limits (with margin and gain) and velocity limits → velocity bounds.

    Args:
        lower: (n,) lower joint position limits [rad or m] (−inf: none).
        upper: (n,) upper joint position limits [rad or m] (+inf: none).
        velocity_limit: (n,) joint velocity limits [rad/s or m/s] (> 0, inf: none).
        margin: Safety margin [rad or m] inside each position limit, scalar or (n,) (≥ 0).
        gain: Gain ``k`` [1/s] that turns the distance to the margin band into a velocity
            bound, scalar or (n,) (> 0). Keep ``gain · dt ≤ 1`` for the discrete-time
            guarantee of the module docstring.
        enabled: Whether the *position* limits of a joint are turned into bounds, scalar or
            (n,) booleans; a disabled joint keeps only its velocity limit (pass
            ``velocity_limit = inf`` for it to have no bound at all).

    Raises:
        ValueError: On mismatching shapes, ``lower > upper``, a negative margin, a
            non-positive gain or a non-positive velocity limit.
    """

    def __init__(
        self,
        lower: ArrayLike,
        upper: ArrayLike,
        velocity_limit: ArrayLike,
        *,
        margin: ArrayLike = 0.02,
        gain: ArrayLike = 10.0,
        enabled: ArrayLike = True,
    ) -> None:
        low = np.array(lower, dtype=np.float64)
        if low.ndim != 1:
            raise ValueError(f"JointLimits: lower must be a 1-D array, got shape {low.shape}")
        n = low.shape[0]
        self.n = n
        self.lower = low
        self.upper = _per_joint(upper, n, "upper")
        self.velocity_limit = _per_joint(velocity_limit, n, "velocity_limit")
        self.margin = _per_joint(margin, n, "margin")
        self.gain = _per_joint(gain, n, "gain")
        flags = np.array(enabled, dtype=bool)
        if flags.ndim == 0:
            flags = np.full(n, bool(flags))
        elif flags.shape != (n,):
            raise ValueError(
                f"JointLimits: enabled must be a bool or have shape ({n},), got {flags.shape}"
            )
        self.enabled: NDArray[np.bool_] = flags
        if np.any(np.isnan(self.lower)) or np.any(np.isnan(self.upper)):
            raise ValueError("JointLimits: position limits must not be NaN")
        if np.any(self.lower > self.upper):
            raise ValueError(
                f"JointLimits: lower must be ≤ upper, got lower={self.lower}, upper={self.upper}"
            )
        if not np.all(self.margin >= 0.0) or not np.all(np.isfinite(self.margin)):
            raise ValueError(f"JointLimits: margin must be finite and ≥ 0, got {self.margin}")
        if not np.all(self.gain > 0.0) or not np.all(np.isfinite(self.gain)):
            raise ValueError(f"JointLimits: gain must be finite and > 0, got {self.gain}")
        if not np.all(self.velocity_limit > 0.0):
            raise ValueError(
                f"JointLimits: velocity_limit must be > 0 (inf: none), got {self.velocity_limit}"
            )
        self._prepare()

    def _prepare(self) -> None:
        """Precompute the band edges so that :meth:`velocity_bounds` is a few ufunc calls."""
        n = self.n
        with np.errstate(invalid="ignore"):
            half_range = 0.5 * (self.upper - self.lower)  # inf for unlimited joints
        margin = np.minimum(self.margin, half_range)
        band_lower = np.where(self.enabled, self.lower + margin, -np.inf)
        band_upper = np.where(self.enabled, self.upper - margin, np.inf)
        # k (band_lower − q) = kb_lower − k q with kb_lower = k band_lower.
        self._kb_lower = self.gain * band_lower
        self._kb_upper = self.gain * band_upper
        self._neg_gain = -self.gain
        self._vmax = self.velocity_limit.copy()
        self._vmin = -self.velocity_limit
        self._kq = np.empty(n)
        self._lo = np.empty(n)
        self._hi = np.empty(n)
        #: The rows of the compiled bounds (studio.solvers.compiled_limits), and the kernel.
        self._params = np.ascontiguousarray(
            np.stack([self._neg_gain, self._kb_lower, self._kb_upper, self._vmin, self._vmax])
        )
        self._kernel = _bounds_kernel()

    def __getstate__(self) -> dict[str, object]:
        """Pickled without the kernel: :meth:`__setstate__` takes the unpickling process's."""
        return {**self.__dict__, "_kernel": None}

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self._kernel = _bounds_kernel()

    def velocity_bounds(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Joint-velocity bounds ``(q̇_lower, q̇_upper)`` [rad/s or m/s] at positions ``q``.

        ``q̇_lower = clamp(k (lower + m − q), −v, v)`` and
        ``q̇_upper = clamp(k (upper − m − q), −v, v)``, so ``q̇_lower ≤ q̇_upper`` always.

        Args:
            q: (n,) joint positions [rad or m].

        Returns:
            Two (n,) arrays owned by this object and overwritten by the next call (copy them
            to keep them).
        """
        try:
            self._kernel(self._params, q, self._lo, self._hi)
            return self._lo, self._hi
        except TypeError:  # q of another type or layout: the NumPy calls below
            pass
        kq = np.multiply(self._neg_gain, q, out=self._kq)  # −k q
        lo = np.add(self._kb_lower, kq, out=self._lo)
        hi = np.add(self._kb_upper, kq, out=self._hi)
        # clamp into [−v, v] (np.maximum/np.minimum: np.clip costs twice as much per call)
        np.maximum(lo, self._vmin, out=lo)
        np.minimum(lo, self._vmax, out=lo)
        np.maximum(hi, self._vmin, out=hi)
        np.minimum(hi, self._vmax, out=hi)
        return lo, hi

    def __repr__(self) -> str:
        return (
            f"JointLimits(n={self.n}, margin={self.margin.tolist()}, gain={self.gain.tolist()}, "
            f"enabled={self.enabled.tolist()})"
        )
