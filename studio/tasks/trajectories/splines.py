"""Smooth generators: a cubic spline through waypoints under a speed limit, and the
minimum-jerk point-to-point motion.

**Cubic spline** (``spline``): waypoints ``p_0 … p_k`` (k ≥ 1) of the outputs are passed at
times ``t_0 = 0 < t_1 < … < t_k``; between them ``yd`` is the C² piecewise cubic through the
points with zero velocity at both ends (a *clamped* spline, :class:`scipy.interpolate.
CubicSpline`). The knot times follow the chord lengths, ``t_{i+1} − t_i ∝ ‖p_{i+1} − p_i‖``,
and are then scaled by one common factor so that the largest speed ``max_t ‖ẏd(t)‖`` equals
``speed`` (scaling time by ``c`` scales every velocity by ``1/c``). The maximum is exact: on
a segment ``ẏd`` is a quadratic in time, so ``‖ẏd‖²`` is a quartic whose extremes lie at the
segment's ends or at the real roots of its cubic derivative. After ``t_k`` the last waypoint
is held (``ẏd = 0``).

**Minimum jerk** (``minimum_jerk``): from ``start`` to ``goal`` in ``duration`` T, the motion
that minimises ``∫ ‖d³y/dt³‖² dt`` with zero velocity and acceleration at both ends:

    yd(t) = start + (goal − start) s(τ),   s(τ) = 10 τ³ − 15 τ⁴ + 6 τ⁵,   τ = t / T
    ẏd(t) = (goal − start) (30 τ² − 60 τ³ + 30 τ⁴) / T

Its peak velocity is at ``τ = ½``: ``15/8 · |goal − start| / T`` per output; given
``max_velocity`` instead of a duration, ``T = 15/8 · max_i |goal_i − start_i| / max_velocity``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import CubicSpline as _ScipyCubicSpline

from studio.tasks.trajectories.base import (
    FloatArray,
    TrajectoryGenerator,
    as_positive,
    as_vector,
    check_time,
)

__all__ = ["CubicSpline", "MinimumJerk"]

#: Peak of ``ds/dτ`` of the minimum-jerk profile (at τ = ½).
MINIMUM_JERK_PEAK = 15.0 / 8.0


def _segment_max_speed(coefficients: FloatArray, length: float) -> float:
    """``max ‖ẏ(s)‖`` for ``s`` in ``[0, length]`` of one spline segment.

    ``coefficients`` (4, m): ``y(s) = c0 s³ + c1 s² + c2 s + c3`` per output, so
    ``ẏ(s) = 3 c0 s² + 2 c1 s + c2`` and ``‖ẏ‖²`` is a quartic in ``s``.
    """
    speed_squared = np.polynomial.Polynomial([0.0])
    for c0, c1, c2, _ in coefficients.T:
        velocity = np.polynomial.Polynomial([c2, 2.0 * c1, 3.0 * c0])
        speed_squared = speed_squared + velocity * velocity
    candidates = [0.0, length]
    roots: list[complex] = [complex(r) for r in speed_squared.deriv().roots()]
    for root in roots:
        if abs(root.imag) < 1e-12 and 0.0 < root.real < length:
            candidates.append(root.real)
    return math.sqrt(max(0.0, max(float(speed_squared(s)) for s in candidates)))


class CubicSpline(TrajectoryGenerator):
    """A clamped cubic spline through ``waypoints`` whose peak speed is ``speed``.

    Args:
        waypoints: (k + 1, m) points, k ≥ 1, consecutive points distinct.
        speed: the speed limit ``max ‖ẏd‖`` [output units/s] (> 0); it is reached.
    """

    kind = "spline"

    def __init__(self, waypoints: ArrayLike, speed: float) -> None:
        points = np.array(waypoints, dtype=np.float64)
        if points.ndim != 2 or points.shape[0] < 2 or points.shape[1] < 1:
            raise ValueError(
                f"waypoints must be a list of at least 2 points, got shape {points.shape}"
            )
        if not np.all(np.isfinite(points)):
            raise ValueError("waypoints must contain only finite numbers")
        self._speed = as_positive("speed", speed)
        chords = np.linalg.norm(np.diff(points, axis=0), axis=1)
        if np.any(chords <= 0.0):
            raise ValueError("consecutive waypoints must differ")
        knots = np.concatenate([[0.0], np.cumsum(chords)])
        unit = _ScipyCubicSpline(knots, points, bc_type="clamped")
        peak = max(
            _segment_max_speed(unit.c[:, i, :], float(knots[i + 1] - knots[i]))
            for i in range(len(chords))
        )
        # times × (peak / speed): every velocity × speed / peak, so the peak becomes speed
        self._knots = knots * (peak / self._speed)
        self._spline = _ScipyCubicSpline(self._knots, points, bc_type="clamped")
        self._velocity = self._spline.derivative()
        self._end = points[-1].copy()
        self._zero = np.zeros(points.shape[1])
        self._dimension = int(points.shape[1])

    @property
    def dimension(self) -> int:
        return self._dimension

    @property
    def duration(self) -> float:
        """Time [s] at which the last waypoint is reached."""
        return float(self._knots[-1])

    @property
    def knot_times(self) -> FloatArray:
        """The times [s] at which the waypoints are passed (a copy)."""
        knots: FloatArray = np.array(self._knots, dtype=np.float64)
        return knots

    def sample(self, t: float) -> tuple[FloatArray, FloatArray]:
        check_time(t)
        if t >= self._knots[-1]:
            return self._end.copy(), self._zero.copy()
        return (
            np.asarray(self._spline(t), dtype=np.float64),
            np.asarray(self._velocity(t), dtype=np.float64),
        )


class MinimumJerk(TrajectoryGenerator):
    """The minimum-jerk motion from ``start`` to ``goal`` (then it holds ``goal``).

    Args:
        start, goal: (m,) values [output units].
        duration: the motion's time T [s] (> 0); or give ``max_velocity`` instead.
        max_velocity: the peak velocity of the output that moves most [units/s] (> 0).
    """

    kind = "minimum_jerk"

    def __init__(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        duration: float | None = None,
        *,
        max_velocity: float | None = None,
    ) -> None:
        self._start = as_vector("start", start)
        self._goal = as_vector("goal", goal, self._start.size)
        self._delta = self._goal - self._start
        if (duration is None) == (max_velocity is None):
            raise ValueError("give either duration or max_velocity")
        if duration is not None:
            self._duration = as_positive("duration", duration)
        else:
            assert max_velocity is not None
            distance = float(np.max(np.abs(self._delta)))
            peak = as_positive("max_velocity", max_velocity)
            self._duration = MINIMUM_JERK_PEAK * distance / peak if distance > 0 else 0.0

    @property
    def dimension(self) -> int:
        return int(self._start.size)

    @property
    def duration(self) -> float:
        """The motion's time T [s] (0 when start = goal)."""
        return self._duration

    def sample(self, t: float) -> tuple[FloatArray, FloatArray]:
        check_time(t)
        T = self._duration
        if t >= T:
            return self._goal.copy(), np.zeros_like(self._goal)
        tau = t / T
        tau2 = tau * tau
        s = tau2 * tau * (10.0 - 15.0 * tau + 6.0 * tau2)
        ds = 30.0 * tau2 * (1.0 - 2.0 * tau + tau2) / T
        position: FloatArray = self._start + s * self._delta
        velocity: FloatArray = ds * self._delta
        return position, velocity
