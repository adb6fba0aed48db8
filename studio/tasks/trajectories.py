"""Trajectory generators: desired outputs ``yd(t)`` and their velocities ``ẏd(t)``.

A generator is a pure function of the time ``t`` [s] since it was started; the
constraint-controller owns the clock (start, stop, hold). Outputs are in the SI units of the
constraint-controller's outputs (m for distances and positions, rad for angles).

All generators validate their inputs in the constructor (raising :class:`ValueError` with a
message naming the offending argument) and precompute everything :meth:`sample` needs, because
:meth:`sample` runs in the 500 Hz control tick. Every array :meth:`sample` returns is a new
float64 array the caller may keep or modify. :meth:`sample` raises :class:`ValueError` for a
negative or non-finite ``t``.

:func:`trajectory_from_spec` builds a generator from a plain mapping as read from a project
file; :data:`TRAJECTORY_KINDS` lists the ``type`` names it accepts.
"""

from __future__ import annotations

import math
import numbers
from abc import ABC, abstractmethod
from bisect import bisect_right
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

__all__ = [
    "TRAJECTORY_KINDS",
    "Circle",
    "FloatArray",
    "Line",
    "Polygon",
    "Setpoint",
    "Sine",
    "TrajectoryGenerator",
    "TrapezoidalPointToPoint",
    "square",
    "trajectory_from_spec",
]


class TrajectoryGenerator(ABC):
    """Produces ``(yd, ẏd)`` of a fixed dimension as a function of time."""

    #: Name used in project files (``setpoint``, ``line``, ...).
    kind: str = ""

    @property
    @abstractmethod
    def dimension(self) -> int:
        """Number of outputs m the generator produces."""

    @abstractmethod
    def sample(self, t: float) -> tuple[FloatArray, FloatArray]:
        """Return ``(yd, ẏd)``, each of shape (m,), at time ``t`` [s] since start (t ≥ 0)."""


# --------------------------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------------------------


def _check_time(t: float) -> None:
    """Raise unless ``0 ≤ t < ∞`` (also rejects NaN)."""
    if not 0.0 <= t < math.inf:
        raise ValueError(f"sample time t must be finite and >= 0 s, got {t!r}")


def _vector(name: str, value: ArrayLike, dimension: int | None = None) -> FloatArray:
    """Return ``value`` as a new, finite, non-empty 1-D float64 array."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a vector of numbers, got {value!r}") from exc
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D vector, got shape {arr.shape}")
    if dimension is not None and arr.size != dimension:
        raise ValueError(f"{name} must have {dimension} entries, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must contain only finite numbers, got {arr.tolist()}")
    return arr


def _scalar(name: str, value: float) -> float:
    """Return ``value`` as a finite float."""
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(x):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return x


def _positive(name: str, value: float) -> float:
    """Return ``value`` as a finite float > 0."""
    x = _scalar(name, value)
    if x <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return x


def _plane_basis(u: ArrayLike, v: ArrayLike, dimension: int) -> tuple[FloatArray, FloatArray]:
    """Orthonormalise the plane directions ``u``, ``v`` by Gram–Schmidt.

    The rule: ``û = u/‖u‖`` and ``v̂ = w/‖w‖`` with ``w = v − (v·û) û``. ``u`` must be non-zero
    and ``v`` must not be (nearly) parallel to it: ``‖w‖ > 1e-9 ‖v‖``.
    """
    u_arr = _vector("u", u, dimension)
    v_arr = _vector("v", v, dimension)
    nu = float(np.linalg.norm(u_arr))
    if nu == 0.0:
        raise ValueError("u must be a non-zero vector")
    u_hat = u_arr / nu
    w = v_arr - float(v_arr @ u_hat) * u_hat
    nw = float(np.linalg.norm(w))
    if nw <= 1e-9 * float(np.linalg.norm(v_arr)) or nw == 0.0:
        raise ValueError("v must be non-zero and not parallel to u")
    return u_hat, w / nw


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
        self._value = _vector("value", value)

    @property
    def dimension(self) -> int:
        return int(self._value.size)

    @property
    def value(self) -> FloatArray:
        """A copy of the setpoint (m,)."""
        return self._value.copy()

    def sample(self, t: float) -> tuple[FloatArray, FloatArray]:
        _check_time(t)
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
        self._start = _vector("start", start)
        self._goal = _vector("goal", goal, self._start.size)
        self.max_velocity = _positive("max_velocity", max_velocity)
        self.max_acceleration = _positive("max_acceleration", max_acceleration)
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
        _check_time(t)
        if t >= self._profile.duration:
            return self._goal.copy(), np.zeros_like(self._goal)
        s, sd = self._profile.evaluate(t)
        return self._start + s * self._direction, sd * self._direction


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
        self._start = _vector("start", start)
        self._end = _vector("end", end, self._start.size)
        self.speed = _positive("speed", speed)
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
            self.acceleration = _positive("acceleration", acceleration)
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
        _check_time(t)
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
        return self._start + s * self._direction, sd * self._direction


class Circle(TrajectoryGenerator):
    """Circle in the plane spanned by ``u`` and ``v`` in output space.

    ``yd = c + r (cos φ û + sin φ v̂)`` and ``ẏd = r φ̇ (−sin φ û + cos φ v̂)``, so the circle
    is traversed counter-clockwise from ``û`` towards ``v̂`` (swap ``u`` and ``v`` for the
    other direction). ``û, v̂`` are ``u, v`` orthonormalised by Gram–Schmidt: ``û = u/‖u‖``,
    ``v̂ ∝ v − (v·û) û`` (``v`` must not be parallel to ``u``).

    The angle is ``φ(t) = phase + ω t`` with ``ω = speed/r`` when ``ramp_time = 0``. With
    ``ramp_time = T > 0`` the angular speed rises as a smoothstep,
    ``φ̇ = ω (3x² − 2x³)`` with ``x = t/T`` (continuous angular acceleration, zero at both
    ends), so ``φ = phase + ω T (x³ − x⁴/2)`` for ``t < T`` and ``φ = phase + ω (t − T/2)``
    afterwards; ``ẏd`` is the exact derivative of ``yd`` throughout.

    Args:
        center: Centre ``c`` (m,), m ≥ 2.
        u: First plane direction (m,), non-zero (``φ = 0`` points along it).
        v: Second plane direction (m,), not parallel to ``u``.
        radius: ``r`` [units], > 0.
        speed: Path speed ``‖ẏd‖`` after the ramp [units/s], > 0.
        phase: Start angle [rad] measured from ``û`` towards ``v̂``.
        ramp_time: Duration ``T`` [s] ≥ 0 of the speed ramp.

    Raises:
        ValueError: For mismatched or non-finite vectors, parallel ``u``/``v``, non-positive
            radius or speed, or negative ramp time.
    """

    kind = "circle"

    def __init__(
        self,
        center: ArrayLike,
        u: ArrayLike,
        v: ArrayLike,
        radius: float,
        speed: float,
        phase: float = 0.0,
        ramp_time: float = 0.0,
    ) -> None:
        self._center = _vector("center", center)
        self._u, self._v = _plane_basis(u, v, self._center.size)
        self.radius = _positive("radius", radius)
        self.speed = _positive("speed", speed)
        self.phase = _scalar("phase", phase)
        self.ramp_time = _scalar("ramp_time", ramp_time)
        if self.ramp_time < 0.0:
            raise ValueError(f"ramp_time must be >= 0 s, got {ramp_time!r}")
        self._omega = self.speed / self.radius

    @property
    def dimension(self) -> int:
        return int(self._center.size)

    @property
    def u(self) -> FloatArray:
        """The orthonormalised first plane direction ``û`` (copy)."""
        return self._u.copy()

    @property
    def v(self) -> FloatArray:
        """The orthonormalised second plane direction ``v̂`` (copy)."""
        return self._v.copy()

    @property
    def period(self) -> float:
        """Time [s] for one revolution at full speed, ``2π r / speed``."""
        return 2.0 * math.pi / self._omega

    def sample(self, t: float) -> tuple[FloatArray, FloatArray]:
        _check_time(t)
        w = self._omega
        ramp = self.ramp_time
        if t < ramp:
            x = t / ramp
            phi = self.phase + w * ramp * x**3 * (1.0 - 0.5 * x)
            phi_dot = w * x * x * (3.0 - 2.0 * x)
        else:
            phi = self.phase + w * (t - 0.5 * ramp)
            phi_dot = w
        c = math.cos(phi)
        s = math.sin(phi)
        r = self.radius
        yd = self._center + (r * c) * self._u + (r * s) * self._v
        rv = r * phi_dot
        yd_dot = (-rv * s) * self._u + (rv * c) * self._v
        return yd, yd_dot


class Polygon(TrajectoryGenerator):
    """Closed polygon through ``vertices`` traversed at constant path speed, forever.

    Starting at vertex 0 at ``t = 0``, edge ``i`` runs from vertex ``i`` to vertex
    ``(i+1) mod k`` and is entered at ``t_i = (ℓ_0 + … + ℓ_{i−1})/speed`` (ℓ_j the edge
    lengths). With ``τ = t mod period``, ``period = perimeter/speed``, on edge ``i``:
    ``yd = p_i + (τ − t_i) ẏd_i`` and ``ẏd_i = speed (p_{i+1} − p_i)/ℓ_i``. ``yd`` is
    continuous and piecewise linear; ``ẏd`` is constant per edge and jumps at corners, where
    the outgoing edge is used.

    Args:
        vertices: (k, m) array of vertices, k ≥ 3, consecutive ones (including the closing
            pair k−1, 0) distinct.
        speed: Path speed ``‖ẏd‖`` [units/s], > 0.

    Raises:
        ValueError: For a wrong shape, fewer than 3 vertices, non-finite entries, zero-length
            edges, or non-positive speed.
    """

    kind = "polygon"

    def __init__(self, vertices: ArrayLike, speed: float) -> None:
        try:
            pts = np.array(vertices, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"vertices must be a (k, m) array of numbers: {exc}") from exc
        if pts.ndim != 2 or pts.shape[1] == 0:
            raise ValueError(f"vertices must be a (k, m) array with m >= 1, got shape {pts.shape}")
        k = pts.shape[0]
        if k < 3:
            raise ValueError(f"vertices: a polygon needs at least 3 vertices, got {k}")
        if not np.all(np.isfinite(pts)):
            raise ValueError("vertices must contain only finite numbers")
        self.speed = _positive("speed", speed)
        edges = np.roll(pts, -1, axis=0) - pts
        lengths = np.linalg.norm(edges, axis=1)
        degenerate = np.flatnonzero(lengths == 0.0)
        if degenerate.size:
            i = int(degenerate[0])
            raise ValueError(f"vertices {i} and {(i + 1) % k} coincide (zero-length edge)")
        self._vertices = pts
        self._velocities = edges * (self.speed / lengths)[:, None]
        cumulative = np.concatenate(([0.0], np.cumsum(lengths)))
        self.perimeter = float(cumulative[-1])
        self.period = self.perimeter / self.speed
        self._edge_start_times: list[float] = (cumulative[:-1] / self.speed).tolist()

    @property
    def dimension(self) -> int:
        return int(self._vertices.shape[1])

    @property
    def vertices(self) -> FloatArray:
        """A copy of the (k, m) vertex array."""
        return self._vertices.copy()

    @property
    def vertex_times(self) -> FloatArray:
        """Times [s] (k,) at which each vertex is reached in the first lap."""
        return np.array(self._edge_start_times, dtype=np.float64)

    def sample(self, t: float) -> tuple[FloatArray, FloatArray]:
        _check_time(t)
        tau = t % self.period
        i = bisect_right(self._edge_start_times, tau) - 1
        vel = self._velocities[i]
        return self._vertices[i] + (tau - self._edge_start_times[i]) * vel, vel.copy()


def square(
    center: ArrayLike,
    side: float,
    u: ArrayLike,
    v: ArrayLike,
    speed: float,
) -> Polygon:
    """Return a :class:`Polygon` tracing a square of side ``side`` centred at ``center``.

    ``u, v`` are orthonormalised as for :class:`Circle` (``û = u/‖u‖``, ``v̂`` the unit part
    of ``v`` orthogonal to ``û``). With ``h = side/2`` the vertices, in this (counter-clockwise
    from ``û`` towards ``v̂``) order, are ``c + h(−û − v̂)``, ``c + h(û − v̂)``,
    ``c + h(û + v̂)``, ``c + h(−û + v̂)``; the motion starts at the first one.

    Args:
        center: Centre ``c`` (m,), m ≥ 2.
        side: Side length [units], > 0.
        u: First plane direction (m,), non-zero.
        v: Second plane direction (m,), not parallel to ``u``.
        speed: Path speed [units/s], > 0.

    Raises:
        ValueError: For invalid vectors, parallel ``u``/``v`` or non-positive side/speed.
    """
    c = _vector("center", center)
    u_hat, v_hat = _plane_basis(u, v, c.size)
    h = 0.5 * _positive("side", side)
    corners = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    vertices = c + h * (corners[:, :1] * u_hat + corners[:, 1:] * v_hat)
    return Polygon(vertices, speed)


class Sine(TrajectoryGenerator):
    """Elementwise sinusoid ``yd = offset + amplitude · sin(2π f t + phase)``.

    ``ẏd = amplitude · 2π f · cos(2π f t + phase)``.

    Args:
        offset: Mean value (m,) [units].
        amplitude: Amplitude (m,) [units] (any finite values, including 0 or negative).
        frequency: ``f`` [Hz], > 0, shared by all outputs.
        phase: Phase [rad], a scalar applied to all outputs or a vector (m,).

    Raises:
        ValueError: For mismatched or non-finite vectors or non-positive frequency.
    """

    kind = "sine"

    def __init__(
        self,
        offset: ArrayLike,
        amplitude: ArrayLike,
        frequency: float,
        phase: ArrayLike = 0.0,
    ) -> None:
        self._offset = _vector("offset", offset)
        m = self._offset.size
        self._amplitude = _vector("amplitude", amplitude, m)
        self.frequency = _positive("frequency", frequency)
        if np.ndim(phase) == 0:
            self._phase = np.full(m, _scalar("phase", np.asarray(phase, dtype=np.float64).item()))
        else:
            self._phase = _vector("phase", phase, m)
        self._omega = 2.0 * math.pi * self.frequency
        self._amplitude_omega = self._amplitude * self._omega

    @property
    def dimension(self) -> int:
        return int(self._offset.size)

    def sample(self, t: float) -> tuple[FloatArray, FloatArray]:
        _check_time(t)
        arg = self._omega * t + self._phase
        return (
            self._offset + self._amplitude * np.sin(arg),
            self._amplitude_omega * np.cos(arg),
        )


# --------------------------------------------------------------------------------------------
# Project-file specs
# --------------------------------------------------------------------------------------------


class _SpecError(ValueError):
    """A spec error whose message already names the trajectory type."""


class _SpecReader:
    """Reads and checks the values of one trajectory spec."""

    def __init__(self, kind: str, spec: Mapping[str, object], dimension: int) -> None:
        self.kind = kind
        self.spec = spec
        self.dimension = dimension

    def error(self, message: str) -> _SpecError:
        return _SpecError(f"trajectory {self.kind!r}: {message}")

    def _array(self, key: str) -> FloatArray:
        value = self.spec[key]
        if isinstance(value, str | bytes) or value is None:
            raise self.error(f"{key!r} must be a list of numbers, got {value!r}")
        try:
            return np.array(value, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise self.error(f"{key!r} must be a list of numbers, got {value!r}") from exc

    def vector(self, key: str) -> FloatArray:
        arr = self._array(key)
        if arr.ndim != 1 or arr.size != self.dimension:
            raise self.error(
                f"{key!r} must be a list of {self.dimension} numbers (one per output of the "
                f"constraint-controller), got shape {arr.shape}"
            )
        return arr

    def vector_or_scalar(self, key: str, default: float) -> FloatArray | float:
        if key not in self.spec or self.spec[key] is None:
            return default
        if isinstance(self.spec[key], numbers.Real):
            return self.scalar(key)
        return self.vector(key)

    def points(self, key: str) -> FloatArray:
        arr = self._array(key)
        if arr.ndim != 2 or arr.shape[1] != self.dimension:
            raise self.error(
                f"{key!r} must be a list of points with {self.dimension} numbers each (one per "
                f"output of the constraint-controller), got shape {arr.shape}"
            )
        return arr

    def scalar(self, key: str) -> float:
        value = self.spec[key]
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise self.error(f"{key!r} must be a number, got {value!r}")
        return float(value)

    def optional_scalar(self, key: str, default: float) -> float:
        if key not in self.spec or self.spec[key] is None:
            return default
        return self.scalar(key)

    def nullable_scalar(self, key: str) -> float | None:
        if key not in self.spec or self.spec[key] is None:
            return None
        return self.scalar(key)

    def string(self, key: str, default: str) -> str:
        if key not in self.spec:
            return default
        value = self.spec[key]
        if not isinstance(value, str):
            raise self.error(f"{key!r} must be a string, got {value!r}")
        return value


@dataclass(frozen=True)
class _SpecFormat:
    required: tuple[str, ...]
    optional: tuple[str, ...]
    build: Callable[[_SpecReader], TrajectoryGenerator]


def _build_circle(r: _SpecReader) -> TrajectoryGenerator:
    return Circle(
        r.vector("center"),
        r.vector("u"),
        r.vector("v"),
        r.scalar("radius"),
        r.scalar("speed"),
        phase=r.optional_scalar("phase", 0.0),
        ramp_time=r.optional_scalar("ramp_time", 0.0),
    )


_SPEC_FORMATS: dict[str, _SpecFormat] = {
    "setpoint": _SpecFormat(("value",), (), lambda r: Setpoint(r.vector("value"))),
    "trapezoidal": _SpecFormat(
        ("start", "goal", "max_velocity", "max_acceleration"),
        (),
        lambda r: TrapezoidalPointToPoint(
            r.vector("start"),
            r.vector("goal"),
            r.scalar("max_velocity"),
            r.scalar("max_acceleration"),
        ),
    ),
    "line": _SpecFormat(
        ("start", "end", "speed"),
        ("acceleration", "repeat"),
        lambda r: Line(
            r.vector("start"),
            r.vector("end"),
            r.scalar("speed"),
            acceleration=r.nullable_scalar("acceleration"),
            repeat=r.string("repeat", "once"),
        ),
    ),
    "circle": _SpecFormat(
        ("center", "u", "v", "radius", "speed"), ("phase", "ramp_time"), _build_circle
    ),
    "square": _SpecFormat(
        ("center", "side", "u", "v", "speed"),
        (),
        lambda r: square(
            r.vector("center"), r.scalar("side"), r.vector("u"), r.vector("v"), r.scalar("speed")
        ),
    ),
    "polygon": _SpecFormat(
        ("vertices", "speed"),
        (),
        lambda r: Polygon(r.points("vertices"), r.scalar("speed")),
    ),
    "sine": _SpecFormat(
        ("offset", "amplitude", "frequency"),
        ("phase",),
        lambda r: Sine(
            r.vector("offset"),
            r.vector("amplitude"),
            r.scalar("frequency"),
            phase=r.vector_or_scalar("phase", 0.0),
        ),
    ),
}

#: The ``type`` names accepted by :func:`trajectory_from_spec`.
TRAJECTORY_KINDS: tuple[str, ...] = tuple(_SPEC_FORMATS)


def trajectory_from_spec(spec: Mapping[str, object], dimension: int) -> TrajectoryGenerator:
    """Build a trajectory generator from a project-file mapping.

    ``spec["type"]`` is one of :data:`TRAJECTORY_KINDS`; the other keys are the constructor
    arguments of that generator, spelt exactly as in Python (``max_velocity``, ``ramp_time``,
    ...). Vectors are lists of numbers, polygon ``vertices`` a list of such lists. Example::

        {"type": "line", "start": [0, 0, 0], "end": [0.1, 0, 0], "speed": 0.05,
         "repeat": "back_and_forth"}

    Args:
        spec: The mapping, e.g. as loaded from YAML.
        dimension: Number of outputs m of the constraint-controller the trajectory feeds;
            every vector must have m entries.

    Returns:
        The generator, whose ``dimension`` equals ``dimension``.

    Raises:
        ValueError: For a non-mapping spec, a missing or unknown ``type``, missing or unknown
            keys, wrongly sized or typed values, or values the constructor rejects; the
            message names the type and the offending key.
    """
    if isinstance(dimension, bool) or not isinstance(dimension, int) or dimension < 1:
        raise ValueError(f"dimension must be a positive integer, got {dimension!r}")
    if not isinstance(spec, Mapping):
        raise ValueError(f"trajectory spec must be a mapping, got {type(spec).__name__}")
    if "type" not in spec:
        raise ValueError(f"trajectory spec is missing the key 'type' (one of {TRAJECTORY_KINDS})")
    kind = spec["type"]
    if not isinstance(kind, str) or kind not in _SPEC_FORMATS:
        raise ValueError(f"unknown trajectory type {kind!r}; expected one of {TRAJECTORY_KINDS}")
    fmt = _SPEC_FORMATS[kind]
    missing = [key for key in fmt.required if key not in spec]
    if missing:
        names = ", ".join(repr(key) for key in missing)
        raise ValueError(f"trajectory {kind!r}: missing key(s) {names}")
    allowed = {"type", *fmt.required, *fmt.optional}
    unknown = sorted(str(key) for key in spec if key not in allowed)
    if unknown:
        names = ", ".join(repr(key) for key in unknown)
        raise ValueError(
            f"trajectory {kind!r}: unknown key(s) {names}; allowed keys are "
            f"{', '.join(repr(key) for key in (*fmt.required, *fmt.optional))}"
        )
    reader = _SpecReader(kind, spec, dimension)
    try:
        generator = fmt.build(reader)
    except _SpecError:
        raise
    except ValueError as exc:
        raise ValueError(f"trajectory {kind!r}: {exc}") from exc
    if generator.dimension != dimension:
        raise ValueError(
            f"trajectory {kind!r}: produces {generator.dimension} outputs, expected {dimension}"
        )
    return generator


def spec_formats() -> dict[str, _SpecFormat]:
    """Each trajectory ``type`` of the file format with its required and optional keys."""
    return dict(_SPEC_FORMATS)
