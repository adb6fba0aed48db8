"""Point-to-point and straight generators: setpoint, trapezoidal point-to-point and line
(the contract: :mod:`studio.tasks.trajectories.base`; paths: :mod:`.paths`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from studio.tasks.trajectories.base import (
    FloatArray,
    TrajectoryGenerator,
    as_positive,
    as_vector,
    check_time,
)
from studio.tasks.trajectories.line_kernel import line_point

__all__ = ["Line", "Setpoint", "TrapezoidalPointToPoint"]


@dataclass(frozen=True)
class _TrapezoidProfile:
    """Scalar rest-to-rest trapezoidal (or triangular) profile ``s(t)`` over a path length.

    Accelerates at ``a`` to the peak speed ``vp = min(v_max, √(L a))``, cruises, decelerates at
    ``a`` and stops at ``s = L`` after ``duration = L/vp + vp/a`` (``0`` if ``L = 0``).
    """

    length: float
    acceleration: float
    peak_speed: float
    ramp_time: float
    duration: float

    @staticmethod
    def create(length: float, max_speed: float, acceleration: float) -> _TrapezoidProfile:
        if length == 0.0:
            return _TrapezoidProfile(0.0, acceleration, 0.0, 0.0, 0.0)
        peak = min(max_speed, math.sqrt(length * acceleration))
        ramp = peak / acceleration
        cruise = max(0.0, length / peak - ramp)
        return _TrapezoidProfile(length, acceleration, peak, ramp, 2.0 * ramp + cruise)

    def evaluate(self, t: float) -> tuple[float, float]:
        """Return ``(s, ṡ)`` at ``t`` [s]; ``(0, 0)`` before 0 and ``(L, 0)`` after the end."""
        if t <= 0.0:
            return 0.0, 0.0
        if t >= self.duration:
            return self.length, 0.0
        a = self.acceleration
        if t < self.ramp_time:
            return 0.5 * a * t * t, a * t
        remaining = self.duration - t
        if remaining < self.ramp_time:
            return self.length - 0.5 * a * remaining * remaining, a * remaining
        return self.peak_speed * (t - 0.5 * self.ramp_time), self.peak_speed


# --------------------------------------------------------------------------------------------
# Generators
# --------------------------------------------------------------------------------------------


class Setpoint(TrajectoryGenerator):
    """Constant desired output: ``yd(t) = value``, ``ẏd(t) = 0``.

    Args:
        value: The setpoint (m,) in the outputs' units (m, rad, ...).

    Raises:
        ValueError: If ``value`` is not a non-empty finite vector.
    """

    kind = "setpoint"

    def __init__(self, value: ArrayLike) -> None:
        self._value = as_vector("value", value)

    @property
    def dimension(self) -> int:
        return int(self._value.size)

    @property
    def value(self) -> FloatArray:
        """A copy of the setpoint (m,)."""
        return self._value.copy()

    def sample(self, t: float) -> tuple[FloatArray, FloatArray]:
        check_time(t)
        return self._value.copy(), np.zeros_like(self._value)


class TrapezoidalPointToPoint(TrajectoryGenerator):
    """Rest-to-rest straight-line motion from ``start`` to ``goal`` in output space.

    With ``L = ‖goal − start‖`` and ``e = (goal − start)/L``, ``yd(t) = start + s(t) e`` and
    ``ẏd(t) = ṡ(t) e``, where the path coordinate ``s`` [units] follows a trapezoidal velocity
    profile: ``s̈ = ±max_acceleration`` on the ramps, ``ṡ = max_velocity`` while cruising. If
    ``L < max_velocity²/max_acceleration`` the profile is triangular with peak speed
    ``√(L · max_acceleration)``. The motion lasts
    ``duration = L/v_peak + v_peak/max_acceleration`` [s]; from then on ``yd = goal`` exactly
    and ``ẏd = 0``. ``start == goal`` gives ``duration = 0`` (hold).

    Args:
        start: Initial output (m,).
        goal: Final output (m,).
        max_velocity: Path speed limit ``‖ẏd‖`` [units/s], > 0.
        max_acceleration: Path acceleration limit [units/s²], > 0.

    Raises:
        ValueError: For mismatched or non-finite vectors or non-positive limits.
    """

    kind = "trapezoidal"

    def __init__(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        max_velocity: float,
        max_acceleration: float,
    ) -> None:
        self._start = as_vector("start", start)
        self._goal = as_vector("goal", goal, self._start.size)
        self.max_velocity = as_positive("max_velocity", max_velocity)
        self.max_acceleration = as_positive("max_acceleration", max_acceleration)
        delta = self._goal - self._start
        length = float(np.linalg.norm(delta))
        self._direction = delta / length if length > 0.0 else np.zeros_like(delta)
        self._profile = _TrapezoidProfile.create(length, self.max_velocity, self.max_acceleration)

    @property
    def dimension(self) -> int:
        return int(self._start.size)

    @property
    def duration(self) -> float:
        """Time [s] at which ``goal`` is reached."""
        return self._profile.duration

    @property
    def peak_speed(self) -> float:
        """Largest path speed [units/s] of the profile (``≤ max_velocity``)."""
        return self._profile.peak_speed

    def sample(self, t: float) -> tuple[FloatArray, FloatArray]:
        check_time(t)
        if t >= self._profile.duration:
            return self._goal.copy(), np.zeros_like(self._goal)
        s, sd = self._profile.evaluate(t)
        point = np.empty((2, self._direction.shape[0]))  # new arrays each tick: yd, ẏd
        line_point(self._start, self._direction, s, sd, point)  # the same bits, one call
        return point[0], point[1]


class Line(TrajectoryGenerator):
    """Straight line between ``start`` and ``end`` at path speed ``speed``.

    Each leg is a rest-to-rest trapezoidal motion along ``e = (end − start)/L``,
    ``L = ‖end − start‖``: ``yd = start + s(t) e``, ``ẏd = ṡ(t) e`` with ``|s̈| = acceleration``
    on the ramps and ``ṡ = speed`` while cruising. The default ``acceleration = 5 speed²/L``
    makes each ramp cover 10 % of the leg length (ramp time ``L/(5 speed)``, leg time
    ``1.2 L/speed``). With an explicit acceleration below ``speed²/L`` the leg is triangular
    and its peak speed ``√(L · acceleration)`` stays below ``speed``.

    ``repeat="once"`` stops at ``end`` and holds it. ``repeat="back_and_forth"`` goes
    start → end → start → ... forever with period ``2 · leg_duration``; the velocity is
    continuous and zero at each turn.

    Args:
        start: First end point (m,).
        end: Second end point (m,), different from ``start``.
        speed: Cruise path speed [units/s], > 0.
        acceleration: Ramp acceleration [units/s²], > 0; ``None`` for the default above.
        repeat: ``"once"`` or ``"back_and_forth"``.

    Raises:
        ValueError: For mismatched or non-finite vectors, ``start == end``, non-positive
            speed/acceleration or an unknown ``repeat``.
    """

    kind = "line"
    REPEAT_MODES: tuple[str, ...] = ("once", "back_and_forth")

    def __init__(
        self,
        start: ArrayLike,
        end: ArrayLike,
        speed: float,
        acceleration: float | None = None,
        repeat: str = "once",
    ) -> None:
        self._start = as_vector("start", start)
        self._end = as_vector("end", end, self._start.size)
        self.speed = as_positive("speed", speed)
        if repeat not in self.REPEAT_MODES:
            raise ValueError(f"repeat must be one of {self.REPEAT_MODES}, got {repeat!r}")
        self.repeat = repeat
        delta = self._end - self._start
        length = float(np.linalg.norm(delta))
        if length == 0.0:
            raise ValueError("start and end must differ (zero-length line)")
        self.length = length
        if acceleration is None:
            self.acceleration = 5.0 * self.speed**2 / length
        else:
            self.acceleration = as_positive("acceleration", acceleration)
        self._direction = delta / length
        self._profile = _TrapezoidProfile.create(length, self.speed, self.acceleration)
        self._back_and_forth = repeat == "back_and_forth"

    @property
    def dimension(self) -> int:
        return int(self._start.size)

    @property
    def leg_duration(self) -> float:
        """Duration [s] of one leg (start → end)."""
        return self._profile.duration

    @property
    def period(self) -> float | None:
        """``2 · leg_duration`` [s] for ``back_and_forth``; ``None`` for ``once``."""
        return 2.0 * self._profile.duration if self._back_and_forth else None

    def sample(self, t: float) -> tuple[FloatArray, FloatArray]:
        check_time(t)
        leg = self._profile.duration
        if not self._back_and_forth:
            if t >= leg:
                return self._end.copy(), np.zeros_like(self._end)
            s, sd = self._profile.evaluate(t)
        else:
            tau = t % (2.0 * leg)
            if tau < leg:
                s, sd = self._profile.evaluate(tau)
            else:
                s, sd = self._profile.evaluate(tau - leg)
                s, sd = self.length - s, -sd
        point = np.empty((2, self._direction.shape[0]))  # new arrays each tick: yd, ẏd
        line_point(self._start, self._direction, s, sd, point)  # the same bits, one call
        return point[0], point[1]
