"""Closed and periodic paths: circle, polygon (square) and sine (the contract:
:mod:`studio.tasks.trajectories.base`)."""

from __future__ import annotations

import math
from bisect import bisect_right

import numpy as np
from numpy.typing import ArrayLike

from studio.tasks.trajectories.base import (
    FloatArray,
    TrajectoryGenerator,
    as_positive,
    as_scalar,
    as_vector,
    check_time,
)

__all__ = ["Circle", "Polygon", "Sine", "square"]


def _plane_basis(u: ArrayLike, v: ArrayLike, dimension: int) -> tuple[FloatArray, FloatArray]:
    """Orthonormalise the plane directions ``u``, ``v`` by Gram–Schmidt.

    The rule: ``û = u/‖u‖`` and ``v̂ = w/‖w‖`` with ``w = v − (v·û) û``. ``u`` must be non-zero
    and ``v`` must not be (nearly) parallel to it: ``‖w‖ > 1e-9 ‖v‖``.
    """
    u_arr = as_vector("u", u, dimension)
    v_arr = as_vector("v", v, dimension)
    nu = float(np.linalg.norm(u_arr))
    if nu == 0.0:
        raise ValueError("u must be a non-zero vector")
    u_hat = u_arr / nu
    w = v_arr - float(v_arr @ u_hat) * u_hat
    nw = float(np.linalg.norm(w))
    if nw <= 1e-9 * float(np.linalg.norm(v_arr)) or nw == 0.0:
        raise ValueError("v must be non-zero and not parallel to u")
    return u_hat, w / nw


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
        self._center = as_vector("center", center)
        self._u, self._v = _plane_basis(u, v, self._center.size)
        self.radius = as_positive("radius", radius)
        self.speed = as_positive("speed", speed)
        self.phase = as_scalar("phase", phase)
        self.ramp_time = as_scalar("ramp_time", ramp_time)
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
        check_time(t)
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
        self.speed = as_positive("speed", speed)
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
        check_time(t)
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
    c = as_vector("center", center)
    u_hat, v_hat = _plane_basis(u, v, c.size)
    h = 0.5 * as_positive("side", side)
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
        self._offset = as_vector("offset", offset)
        m = self._offset.size
        self._amplitude = as_vector("amplitude", amplitude, m)
        self.frequency = as_positive("frequency", frequency)
        if np.ndim(phase) == 0:
            self._phase = np.full(m, as_scalar("phase", np.asarray(phase, dtype=np.float64).item()))
        else:
            self._phase = as_vector("phase", phase, m)
        self._omega = 2.0 * math.pi * self.frequency
        self._amplitude_omega = self._amplitude * self._omega

    @property
    def dimension(self) -> int:
        return int(self._offset.size)

    def sample(self, t: float) -> tuple[FloatArray, FloatArray]:
        check_time(t)
        arg = self._omega * t + self._phase
        return (
            self._offset + self._amplitude * np.sin(arg),
            self._amplitude_omega * np.cos(arg),
        )


# --------------------------------------------------------------------------------------------
# Project-file specs
# --------------------------------------------------------------------------------------------
