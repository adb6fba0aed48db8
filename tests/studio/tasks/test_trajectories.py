"""Tests for the trajectory generators in :mod:`studio.tasks.trajectories`."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from studio.tasks.trajectories import (
    TRAJECTORY_KINDS,
    Circle,
    CubicSpline,
    FloatArray,
    Line,
    MinimumJerk,
    Polygon,
    Setpoint,
    Sine,
    TrajectoryGenerator,
    TrapezoidalPointToPoint,
    square,
    trajectory_from_spec,
)

H = 1e-6  # finite-difference step [s]


def finite_difference(gen: TrajectoryGenerator, t: float, h: float = H) -> FloatArray:
    """Central difference of ``yd`` at ``t``."""
    y_plus, _ = gen.sample(t + h)
    y_minus, _ = gen.sample(t - h)
    return (y_plus - y_minus) / (2.0 * h)


def assert_velocity_is_derivative(gen: TrajectoryGenerator, times: FloatArray) -> None:
    for t in times:
        _, yd_dot = gen.sample(float(t))
        np.testing.assert_allclose(
            yd_dot, finite_difference(gen, float(t)), rtol=1e-6, atol=1e-6, err_msg=f"t={t}"
        )


def grid(end: float, n: int = 201) -> FloatArray:
    """Sample times in [2H, end]."""
    return np.linspace(2 * H, end, n)


def away_from(times: FloatArray, corners: FloatArray, margin: float) -> FloatArray:
    """Drop the times closer than ``margin`` to any corner time."""
    keep = np.min(np.abs(times[:, None] - corners[None, :]), axis=1) > margin
    kept: FloatArray = times[keep]
    return kept


# --------------------------------------------------------------------------------------------
# ẏd is the derivative of yd, for every generator
# --------------------------------------------------------------------------------------------


def _trapezoid_case() -> tuple[TrajectoryGenerator, FloatArray]:
    gen = TrapezoidalPointToPoint([0.1, -0.2, 0.3], [0.5, 0.4, -0.1], 0.3, 0.8)
    ta = 0.3 / 0.8
    T = gen.duration
    special = [ta - 1e-3, ta, ta + 1e-3, T / 2, T - ta, T - 1e-3, T, T + 1e-3]
    return gen, np.concatenate((grid(T + 1.0), special))


def _triangle_case() -> tuple[TrajectoryGenerator, FloatArray]:
    gen = TrapezoidalPointToPoint([1.0, 2.0], [1.02, 1.99], 0.5, 2.0)
    T = gen.duration
    return gen, np.concatenate((grid(T + 0.1), [T / 2 - 1e-4, T / 2, T / 2 + 1e-4, T]))


def _line_once_case() -> tuple[TrajectoryGenerator, FloatArray]:
    gen = Line([0.0, 0.1, 0.2], [0.3, -0.1, 0.25], speed=0.2)
    T = gen.leg_duration
    ta = gen.speed / gen.acceleration
    return gen, np.concatenate((grid(T + 1.0), [ta, ta + 1e-3, T - ta, T - 1e-3, T]))


def _line_back_and_forth_case() -> tuple[TrajectoryGenerator, FloatArray]:
    gen = Line([0.0, 0.0], [0.4, 0.3], speed=0.25, acceleration=1.5, repeat="back_and_forth")
    T = gen.leg_duration
    ta = 0.25 / 1.5
    special = [ta, T - ta, T - 1e-3, T, T + 1e-3, T + ta, 2 * T - 1e-3, 2 * T, 2 * T + 1e-3]
    special += [5 * T + 1e-3, 6 * T - 1e-3]
    return gen, np.concatenate((grid(4.5 * T, 301), special))


def _line_triangular_back_and_forth_case() -> tuple[TrajectoryGenerator, FloatArray]:
    gen = Line([0.5], [0.3], speed=1.0, acceleration=0.5, repeat="back_and_forth")
    T = gen.leg_duration
    return gen, np.concatenate((grid(3 * T), [T / 2, T, 1.5 * T, 2 * T]))


def _circle_case() -> tuple[TrajectoryGenerator, FloatArray]:
    gen = Circle([0.4, 0.0, 0.3], [0.0, 2.0, 0.0], [1.0, 1.0, 1.0], 0.15, 0.1, phase=0.7)
    return gen, grid(2.5 * gen.period)


def _circle_ramp_case() -> tuple[TrajectoryGenerator, FloatArray]:
    gen = Circle([0.0, 0.0, 1.0], [1, 0, 0], [0, 0, 1], 0.1, 0.3, phase=-1.0, ramp_time=1.5)
    special = [1e-3, 0.75, 1.5 - 1e-3, 1.5, 1.5 + 1e-3]
    return gen, np.concatenate((grid(1.5 + 2 * gen.period), special))


def _circle_6d_case() -> tuple[TrajectoryGenerator, FloatArray]:
    rng = np.random.default_rng(3)
    gen = Circle(rng.normal(size=6), rng.normal(size=6), rng.normal(size=6), 2.0, 1.5, 0.2, 0.4)
    return gen, grid(0.4 + gen.period)


def _polygon_case() -> tuple[TrajectoryGenerator, FloatArray]:
    vertices = [
        [0.0, 0.0, 0.0],
        [0.3, 0.0, 0.1],
        [0.4, 0.2, 0.1],
        [0.1, 0.35, -0.1],
        [-0.1, 0.1, 0],
    ]
    gen = Polygon(vertices, speed=0.2)
    assert isinstance(gen, Polygon)
    corners = np.concatenate([gen.vertex_times + lap * gen.period for lap in range(4)])
    return gen, away_from(grid(3 * gen.period, 401), corners, 1e-4)


def _square_case() -> tuple[TrajectoryGenerator, FloatArray]:
    gen = square([0.2, 0.1, 0.5], 0.1, [1.0, 1.0, 0.0], [0.0, 0.0, 1.0], speed=0.05)
    corners = np.concatenate([gen.vertex_times + lap * gen.period for lap in range(4)])
    return gen, away_from(grid(2.5 * gen.period, 301), corners, 1e-4)


def _sine_case() -> tuple[TrajectoryGenerator, FloatArray]:
    gen = Sine([0.1, -0.2, 0.0], [0.05, 0.2, -0.1], frequency=0.7, phase=0.3)
    return gen, grid(5.0)


def _sine_vector_phase_case() -> tuple[TrajectoryGenerator, FloatArray]:
    gen = Sine([1.0, 2.0], [0.5, 0.25], frequency=2.5, phase=[0.0, -2.0])
    return gen, grid(2.0)


def _setpoint_case() -> tuple[TrajectoryGenerator, FloatArray]:
    return Setpoint([0.1, 0.2, -0.3]), grid(3.0, 21)


CASES: dict[str, Callable[[], tuple[TrajectoryGenerator, FloatArray]]] = {
    "setpoint": _setpoint_case,
    "trapezoid": _trapezoid_case,
    "triangle": _triangle_case,
    "line_once": _line_once_case,
    "line_back_and_forth": _line_back_and_forth_case,
    "line_triangular_back_and_forth": _line_triangular_back_and_forth_case,
    "circle": _circle_case,
    "circle_ramp": _circle_ramp_case,
    "circle_6d": _circle_6d_case,
    "polygon": _polygon_case,
    "square": _square_case,
    "sine": _sine_case,
    "sine_vector_phase": _sine_vector_phase_case,
    "spline": lambda: (
        CubicSpline([[0, 0, 0], [0.1, 0.05, 0.0], [0.2, -0.02, 0.1], [0.1, 0.1, 0.1]], 0.1),
        grid(6.0),
    ),
    "minimum_jerk": lambda: (MinimumJerk([0, 1, -0.5], [0.3, 0.5, -0.5], 2.0), grid(2.5)),
}


@pytest.mark.parametrize("case", list(CASES))
def test_velocity_is_finite_difference_of_position(case: str) -> None:
    gen, times = CASES[case]()
    assert_velocity_is_derivative(gen, times)


@pytest.mark.parametrize("case", list(CASES))
def test_sample_returns_fresh_float64_arrays(case: str) -> None:
    gen, times = CASES[case]()
    t = float(times[len(times) // 3])
    yd, yd_dot = gen.sample(t)
    for arr in (yd, yd_dot):
        assert arr.dtype == np.float64
        assert arr.shape == (gen.dimension,)
    expected_yd, expected_yd_dot = yd.copy(), yd_dot.copy()
    yd += 100.0
    yd_dot -= 100.0
    again_yd, again_yd_dot = gen.sample(t)
    np.testing.assert_array_equal(again_yd, expected_yd)
    np.testing.assert_array_equal(again_yd_dot, expected_yd_dot)


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("t", [-1e-3, math.nan, math.inf])
def test_sample_rejects_bad_times(case: str, t: float) -> None:
    gen, _ = CASES[case]()
    with pytest.raises(ValueError, match="sample time t must be finite and >= 0"):
        gen.sample(t)


# --------------------------------------------------------------------------------------------
# Setpoint
# --------------------------------------------------------------------------------------------


def test_setpoint_is_constant_with_zero_velocity() -> None:
    gen = Setpoint([0.1, 0.2, -0.3])
    assert gen.kind == "setpoint"
    assert gen.dimension == 3
    for t in (0.0, 0.37, 1e4):
        yd, yd_dot = gen.sample(t)
        np.testing.assert_array_equal(yd, [0.1, 0.2, -0.3])
        np.testing.assert_array_equal(yd_dot, np.zeros(3))


def test_setpoint_copies_its_input() -> None:
    value = np.array([1.0, 2.0])
    gen = Setpoint(value)
    value[0] = 5.0
    np.testing.assert_array_equal(gen.sample(0.0)[0], [1.0, 2.0])


# --------------------------------------------------------------------------------------------
# Trapezoidal point-to-point
# --------------------------------------------------------------------------------------------


def _speed_and_accel(gen: TrajectoryGenerator, end: float) -> tuple[FloatArray, FloatArray]:
    """Path speeds on a dense grid and accelerations from finite differences of ẏd."""
    times = np.linspace(2e-4, end, 4001)
    speeds = np.array([np.linalg.norm(gen.sample(float(t))[1]) for t in times])
    h = 1e-4
    accels = np.array(
        [
            np.linalg.norm(gen.sample(float(t) + h)[1] - gen.sample(float(t) - h)[1]) / (2 * h)
            for t in times
        ]
    )
    return speeds, accels


def test_trapezoidal_reaches_goal_exactly_at_duration_and_holds() -> None:
    start, goal = np.array([0.1, -0.2, 0.3]), np.array([0.5, 0.4, -0.1])
    vmax, amax = 0.3, 0.8
    gen = TrapezoidalPointToPoint(start, goal, vmax, amax)
    assert gen.kind == "trapezoidal"
    length = float(np.linalg.norm(goal - start))
    assert gen.duration == pytest.approx(length / vmax + vmax / amax, rel=1e-12)
    assert gen.peak_speed == pytest.approx(vmax)
    yd0, yd_dot0 = gen.sample(0.0)
    np.testing.assert_array_equal(yd0, start)
    np.testing.assert_array_equal(yd_dot0, np.zeros(3))
    for t in (gen.duration, gen.duration + 1e-9, gen.duration + 10.0):
        yd, yd_dot = gen.sample(t)
        np.testing.assert_array_equal(yd, goal)
        np.testing.assert_array_equal(yd_dot, np.zeros(3))
    yd, _ = gen.sample(gen.duration - 1e-3)
    assert np.linalg.norm(yd - goal) < 1e-6  # continuous arrival


def test_trapezoidal_respects_velocity_and_acceleration_limits() -> None:
    vmax, amax = 0.3, 0.8
    gen = TrapezoidalPointToPoint([0.1, -0.2, 0.3], [0.5, 0.4, -0.1], vmax, amax)
    speeds, accels = _speed_and_accel(gen, gen.duration + 0.5)
    assert speeds.max() <= vmax * (1 + 1e-12)
    assert speeds.max() == pytest.approx(vmax)  # cruise phase reached
    assert accels.max() <= amax * (1 + 1e-6)
    assert accels.max() == pytest.approx(amax, rel=1e-6)


def test_trapezoidal_stays_on_the_straight_line() -> None:
    start, goal = np.array([0.1, -0.2, 0.3]), np.array([0.5, 0.4, -0.1])
    gen = TrapezoidalPointToPoint(start, goal, 0.3, 0.8)
    e = (goal - start) / np.linalg.norm(goal - start)
    previous = -1.0
    for t in np.linspace(0.0, gen.duration, 50):
        yd, yd_dot = gen.sample(float(t))
        offset = yd - start
        np.testing.assert_allclose(offset - (offset @ e) * e, 0.0, atol=1e-14)
        np.testing.assert_allclose(yd_dot - (yd_dot @ e) * e, 0.0, atol=1e-14)
        assert offset @ e >= previous  # monotone progress
        previous = offset @ e


def test_trapezoidal_short_distance_is_triangular() -> None:
    start, goal = np.array([1.0, 2.0]), np.array([1.02, 1.99])
    vmax, amax = 0.5, 2.0
    length = float(np.linalg.norm(goal - start))
    assert length < vmax**2 / amax  # precondition: the triangular case
    gen = TrapezoidalPointToPoint(start, goal, vmax, amax)
    peak = math.sqrt(length * amax)
    assert gen.peak_speed == pytest.approx(peak)
    assert gen.duration == pytest.approx(2.0 * math.sqrt(length / amax))
    speeds, accels = _speed_and_accel(gen, gen.duration + 0.05)
    assert speeds.max() == pytest.approx(peak, rel=1e-3)
    assert speeds.max() < vmax
    assert np.linalg.norm(gen.sample(gen.duration / 2)[1]) == pytest.approx(peak)
    assert accels.max() <= amax * (1 + 1e-6)
    np.testing.assert_array_equal(gen.sample(gen.duration)[0], goal)


def test_trapezoidal_zero_distance_holds_goal() -> None:
    gen = TrapezoidalPointToPoint([0.3, 0.3], [0.3, 0.3], 1.0, 1.0)
    assert gen.duration == 0.0
    yd, yd_dot = gen.sample(0.0)
    np.testing.assert_array_equal(yd, [0.3, 0.3])
    np.testing.assert_array_equal(yd_dot, [0.0, 0.0])


# --------------------------------------------------------------------------------------------
# Line
# --------------------------------------------------------------------------------------------


def test_line_starts_at_start_at_rest_and_once_holds_end() -> None:
    start, end = np.array([0.0, 0.1, 0.2]), np.array([0.3, -0.1, 0.25])
    gen = Line(start, end, speed=0.2)
    assert gen.kind == "line"
    assert gen.period is None
    length = float(np.linalg.norm(end - start))
    # Default acceleration: each ramp covers 10 % of the length; leg lasts 1.2 L/speed.
    assert gen.acceleration == pytest.approx(5 * 0.2**2 / length)
    assert gen.leg_duration == pytest.approx(1.2 * length / 0.2)
    ramp = 0.2 / gen.acceleration
    np.testing.assert_allclose(gen.sample(ramp)[0], start + 0.1 * (end - start), atol=1e-15)
    yd, yd_dot = gen.sample(0.0)
    np.testing.assert_array_equal(yd, start)
    np.testing.assert_array_equal(yd_dot, np.zeros(3))
    for t in (gen.leg_duration, gen.leg_duration + 7.0):
        yd, yd_dot = gen.sample(t)
        np.testing.assert_array_equal(yd, end)
        np.testing.assert_array_equal(yd_dot, np.zeros(3))


def test_line_cruise_speed_equals_speed() -> None:
    start, end = np.array([0.0, 0.0]), np.array([0.4, 0.3])
    gen = Line(start, end, speed=0.25, acceleration=1.5, repeat="back_and_forth")
    e = (end - start) / 0.5
    leg = gen.leg_duration
    assert leg == pytest.approx(0.5 / 0.25 + 0.25 / 1.5)
    np.testing.assert_allclose(gen.sample(leg / 2)[1], 0.25 * e, rtol=1e-12)
    np.testing.assert_allclose(gen.sample(1.5 * leg)[1], -0.25 * e, rtol=1e-12)
    speeds = [np.linalg.norm(gen.sample(float(t))[1]) for t in np.linspace(0, 2 * leg, 500)]
    assert max(speeds) == pytest.approx(0.25)


def test_line_back_and_forth_turns_and_period() -> None:
    start, end = np.array([0.0, 0.0]), np.array([0.4, 0.3])
    gen = Line(start, end, speed=0.25, acceleration=1.5, repeat="back_and_forth")
    T = gen.leg_duration
    assert gen.period == pytest.approx(2 * T)
    for lap in range(3):
        yd, yd_dot = gen.sample(lap * 2 * T + T)
        np.testing.assert_allclose(yd, end, atol=1e-12)
        np.testing.assert_allclose(yd_dot, 0.0, atol=1e-12)
        yd, yd_dot = gen.sample((lap + 1) * 2 * T)
        np.testing.assert_allclose(yd, start, atol=1e-12)
        np.testing.assert_allclose(yd_dot, 0.0, atol=1e-12)
    for t in np.linspace(0.0, 2 * T, 37):
        a, b = gen.sample(float(t)), gen.sample(float(t) + 3 * 2 * T)
        np.testing.assert_allclose(b[0], a[0], atol=1e-12)
        np.testing.assert_allclose(b[1], a[1], atol=1e-12)
        # Always on the segment.
        s = (a[0] - start) @ (end - start) / 0.25
        assert -1e-12 <= s <= 1 + 1e-12
        np.testing.assert_allclose(a[0], start + s * (end - start), atol=1e-12)


def test_line_triangular_when_acceleration_is_low() -> None:
    gen = Line([0.5], [0.3], speed=1.0, acceleration=0.5)
    assert gen.leg_duration == pytest.approx(2 * math.sqrt(0.2 / 0.5))
    peak = np.abs(gen.sample(gen.leg_duration / 2)[1])
    np.testing.assert_allclose(peak, [math.sqrt(0.2 * 0.5)])


# --------------------------------------------------------------------------------------------
# Circle
# --------------------------------------------------------------------------------------------


def _plane_coords(gen: Circle, c: FloatArray, t: float) -> tuple[float, float, float, float]:
    yd, yd_dot = gen.sample(t)
    return (
        float((yd - c) @ gen.u),
        float((yd - c) @ gen.v),
        float(yd_dot @ gen.u),
        float(yd_dot @ gen.v),
    )


@pytest.mark.parametrize("ramp_time", [0.0, 1.5])
def test_circle_radius_speed_and_plane(ramp_time: float) -> None:
    c = np.array([0.4, 0.0, 0.3])
    gen = Circle(c, [0.0, 2.0, 0.0], [1.0, 1.0, 1.0], 0.15, 0.1, phase=0.7, ramp_time=ramp_time)
    assert gen.kind == "circle"
    assert gen.period == pytest.approx(2 * math.pi * 0.15 / 0.1)
    normal = np.cross(gen.u, gen.v)
    for t in np.linspace(0.0, ramp_time + 2 * gen.period, 300):
        yd, yd_dot = gen.sample(float(t))
        assert np.linalg.norm(yd - c) == pytest.approx(0.15, rel=1e-12)
        assert abs((yd - c) @ normal) < 1e-14
        speed = np.linalg.norm(yd_dot)
        if t >= ramp_time:
            assert speed == pytest.approx(0.1, rel=1e-12)
        else:
            assert speed < 0.1


def test_circle_orthonormalises_u_v_by_gram_schmidt() -> None:
    gen = Circle([0, 0, 0], [0.0, 2.0, 0.0], [1.0, 1.0, 1.0], 1.0, 1.0)
    np.testing.assert_allclose(gen.u, [0.0, 1.0, 0.0])
    np.testing.assert_allclose(gen.v, np.array([1.0, 0.0, 1.0]) / math.sqrt(2))


def test_circle_starts_at_phase_and_runs_counter_clockwise() -> None:
    c = np.array([0.0, 0.0, 1.0])
    u, v = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    for phase in (0.0, 1.0, -2.5):
        gen = Circle(c, u, v, 0.1, 0.3, phase=phase)
        yd, yd_dot = gen.sample(0.0)
        np.testing.assert_allclose(yd, c + 0.1 * (math.cos(phase) * u + math.sin(phase) * v))
        np.testing.assert_allclose(
            yd_dot, 0.3 * (-math.sin(phase) * u + math.cos(phase) * v), atol=1e-15
        )
    gen = Circle(c, u, v, 0.1, 0.3)
    x, y, _, _ = _plane_coords(gen, c, 0.1 * (math.pi / 2) / 0.3)  # quarter turn later
    assert x == pytest.approx(0.0, abs=1e-12)
    assert y == pytest.approx(0.1)  # reached +v: counter-clockwise from u to v
    for t in np.linspace(0.0, 5.0, 40):
        x, y, xd, y_dot = _plane_coords(gen, c, float(t))
        assert x * y_dot - y * xd > 0  # positive angular momentum about u × v
    swapped = Circle(c, v, u, 0.1, 0.3)  # swapping u and v reverses the direction
    for t in np.linspace(0.0, 5.0, 40):
        p, p_dot = swapped.sample(float(t))
        px, py = float((p - c) @ u), float((p - c) @ v)
        assert px * float(p_dot @ v) - py * float(p_dot @ u) < 0


def test_circle_ramp_starts_at_rest_and_lags_half_the_ramp() -> None:
    c, u, v = np.zeros(2), np.array([1.0, 0.0]), np.array([0.0, 1.0])
    ramped = Circle(c, u, v, 0.2, 0.4, phase=0.3, ramp_time=2.0)
    plain = Circle(c, u, v, 0.2, 0.4, phase=0.3)
    yd, yd_dot = ramped.sample(0.0)
    np.testing.assert_allclose(yd, plain.sample(0.0)[0])
    np.testing.assert_array_equal(yd_dot, np.zeros(2))
    # The angular speed reaches full speed at ramp_time, with continuous acceleration.
    assert np.linalg.norm(ramped.sample(2.0 - 1e-9)[1]) == pytest.approx(0.4, rel=1e-8)
    assert np.linalg.norm(ramped.sample(1.0)[1]) == pytest.approx(0.2)  # half way: half speed
    for t in (2.0, 3.3, 10.0):
        np.testing.assert_allclose(ramped.sample(t)[0], plain.sample(t - 1.0)[0], atol=1e-12)
        np.testing.assert_allclose(ramped.sample(t)[1], plain.sample(t - 1.0)[1], atol=1e-12)


# --------------------------------------------------------------------------------------------
# Polygon and square
# --------------------------------------------------------------------------------------------

PENTAGON = np.array(
    [[0.0, 0.0, 0.0], [0.3, 0.0, 0.1], [0.4, 0.2, 0.1], [0.1, 0.35, -0.1], [-0.1, 0.1, 0.0]]
)


def test_polygon_visits_vertices_at_arc_length_times() -> None:
    speed = 0.2
    gen = Polygon(PENTAGON, speed)
    assert gen.kind == "polygon"
    lengths = np.linalg.norm(np.roll(PENTAGON, -1, axis=0) - PENTAGON, axis=1)
    assert gen.perimeter == pytest.approx(lengths.sum())
    assert gen.period == pytest.approx(lengths.sum() / speed)
    arrival = np.concatenate(([0.0], np.cumsum(lengths))) / speed
    np.testing.assert_allclose(gen.vertex_times, arrival[:-1])
    for lap in range(3):
        for i in range(len(PENTAGON) + 1):
            t = lap * gen.period + arrival[i]
            np.testing.assert_allclose(gen.sample(t)[0], PENTAGON[i % 5], atol=1e-12)


def test_polygon_uses_outgoing_edge_at_corner_and_stays_on_edges() -> None:
    speed = 0.2
    gen = Polygon(PENTAGON, speed)
    nxt = np.roll(PENTAGON, -1, axis=0)
    directions = (nxt - PENTAGON) / np.linalg.norm(nxt - PENTAGON, axis=1)[:, None]
    for i, t in enumerate(gen.vertex_times):
        np.testing.assert_allclose(gen.sample(float(t))[1], speed * directions[i])
    times = gen.vertex_times
    for t in np.linspace(0.0, 2 * gen.period, 333):
        yd, yd_dot = gen.sample(float(t))
        i = int(np.searchsorted(times, float(t) % gen.period, side="right")) - 1
        a, b = PENTAGON[i], nxt[i]
        s = (yd - a) @ (b - a) / ((b - a) @ (b - a))
        assert -1e-12 <= s <= 1 + 1e-12
        np.testing.assert_allclose(yd, a + s * (b - a), atol=1e-12)
        np.testing.assert_allclose(yd_dot, speed * directions[i], rtol=1e-12)


def test_polygon_period_repeats() -> None:
    gen = Polygon(PENTAGON, 0.2)
    for t in np.linspace(0.01, gen.period, 17):
        np.testing.assert_allclose(
            gen.sample(float(t) + 4 * gen.period)[0], gen.sample(float(t))[0], atol=1e-12
        )


def test_square_vertices_and_order() -> None:
    c = np.array([1.0, 2.0, 3.0])
    gen = square(c, 0.2, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], speed=0.05)
    expected = c + np.array(
        [[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]]
    )
    np.testing.assert_allclose(gen.vertices, expected, atol=1e-15)
    assert gen.perimeter == pytest.approx(0.8)
    assert gen.period == pytest.approx(0.8 / 0.05)
    np.testing.assert_allclose(gen.sample(0.0)[0], expected[0])
    # Non-orthonormal inputs are Gram-Schmidt orthonormalised: same square.
    again = square(c, 0.2, [3.0, 0.0, 0.0], [1.0, 2.0, 0.0], speed=0.05)
    np.testing.assert_allclose(again.vertices, expected, atol=1e-15)


def test_square_in_tilted_plane_has_equal_orthogonal_sides() -> None:
    gen = square([0.2, 0.1, 0.5], 0.1, [1.0, 1.0, 0.0], [0.0, 0.0, 1.0], speed=0.05)
    p = gen.vertices
    edges = np.roll(p, -1, axis=0) - p
    np.testing.assert_allclose(np.linalg.norm(edges, axis=1), 0.1)
    for i in range(4):
        assert abs(edges[i] @ edges[(i + 1) % 4]) < 1e-15
    np.testing.assert_allclose(p.mean(axis=0), [0.2, 0.1, 0.5])
    u = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    np.testing.assert_allclose(edges[0], 0.1 * u, atol=1e-15)  # first edge runs along +u


# --------------------------------------------------------------------------------------------
# Sine
# --------------------------------------------------------------------------------------------


def test_sine_values_at_known_times() -> None:
    offset, amp = np.array([0.1, -0.2]), np.array([0.05, 0.2])
    f = 0.5
    gen = Sine(offset, amp, frequency=f)
    assert gen.kind == "sine"
    yd, yd_dot = gen.sample(0.0)
    np.testing.assert_allclose(yd, offset)
    np.testing.assert_allclose(yd_dot, amp * 2 * math.pi * f)
    np.testing.assert_allclose(gen.sample(0.5)[0], offset + amp)  # quarter period
    np.testing.assert_allclose(gen.sample(0.5)[1], 0.0, atol=1e-15)
    np.testing.assert_allclose(gen.sample(1.5)[0], offset - amp)
    np.testing.assert_allclose(gen.sample(2.0)[0], offset, atol=1e-15)


def test_sine_phase_scalar_and_vector() -> None:
    gen = Sine([0.0, 0.0], [1.0, 2.0], frequency=1.0, phase=math.pi / 2)
    np.testing.assert_allclose(gen.sample(0.0)[0], [1.0, 2.0])
    gen = Sine([0.0, 1.0], [1.0, 2.0], frequency=1.0, phase=[0.0, -math.pi / 2])
    np.testing.assert_allclose(gen.sample(0.0)[0], [0.0, -1.0])
    np.testing.assert_allclose(gen.sample(0.25)[0], [1.0, 1.0], atol=1e-15)


# --------------------------------------------------------------------------------------------
# Constructor validation
# --------------------------------------------------------------------------------------------

C3 = [0.0, 0.0, 0.0]
X3, Y3 = [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: Setpoint([]), "value must be a non-empty 1-D vector"),
        (lambda: Setpoint([[1.0, 2.0]]), "value must be a non-empty 1-D vector"),
        (lambda: Setpoint([1.0, math.inf]), "value must contain only finite numbers"),
        (lambda: Setpoint(["a"]), "value must be a vector of numbers"),
        (lambda: TrapezoidalPointToPoint([0, 0], [1, 1, 1], 1, 1), "goal must have 2 entries"),
        (lambda: TrapezoidalPointToPoint([0], [1], 0, 1), "max_velocity must be > 0"),
        (lambda: TrapezoidalPointToPoint([0], [1], 1, -2), "max_acceleration must be > 0"),
        (
            lambda: TrapezoidalPointToPoint([0], [1], math.nan, 1),
            "max_velocity must be a finite number",
        ),
        (lambda: Line([0, 0], [0, 0], 1.0), "start and end must differ"),
        (lambda: Line([0, 0], [1, 0], 0.0), "speed must be > 0"),
        (lambda: Line([0, 0], [1, 0], 1.0, acceleration=0.0), "acceleration must be > 0"),
        (lambda: Line([0, 0], [1, 0], 1.0, repeat="loop"), "repeat must be one of"),
        (lambda: Line([0, 0], [1, 0, 0], 1.0), "end must have 2 entries"),
        (lambda: Circle(C3, X3, Y3, 0.0, 1.0), "radius must be > 0"),
        (lambda: Circle(C3, X3, Y3, -1.0, 1.0), "radius must be > 0"),
        (lambda: Circle(C3, X3, Y3, 1.0, -0.1), "speed must be > 0"),
        (lambda: Circle(C3, X3, [2.0, 0.0, 0.0], 1.0, 1.0), "v must be non-zero and not parallel"),
        (lambda: Circle(C3, C3, Y3, 1.0, 1.0), "u must be a non-zero vector"),
        (lambda: Circle(C3, X3, [0.0, 1.0], 1.0, 1.0), "v must have 3 entries"),
        (lambda: Circle(C3, X3, Y3, 1.0, 1.0, ramp_time=-1.0), "ramp_time must be >= 0"),
        (lambda: Circle(C3, X3, Y3, 1.0, 1.0, phase=math.nan), "phase must be a finite number"),
        (lambda: Polygon([[0, 0], [1, 0]], 1.0), "at least 3 vertices, got 2"),
        (lambda: Polygon([0, 1, 2], 1.0), r"vertices must be a \(k, m\) array"),
        (lambda: Polygon([[0, 0], [1, 0], [1, 0]], 1.0), "vertices 1 and 2 coincide"),
        (lambda: Polygon([[0, 0], [1, 0], [0, 0]], 1.0), "vertices 2 and 0 coincide"),
        (lambda: Polygon([[0.0, 0.0], [1.0, 0.0], [0.0, math.nan]], 1.0), "only finite numbers"),
        (lambda: Polygon([[0, 0], [1, 0], [0, 1]], 0.0), "speed must be > 0"),
        (lambda: square([0, 0], 0.0, [1, 0], [0, 1], 1.0), "side must be > 0"),
        (lambda: square([0, 0], 1.0, [1, 0], [1, 0], 1.0), "not parallel to u"),
        (lambda: Sine([0, 0], [1, 1], 0.0), "frequency must be > 0"),
        (lambda: Sine([0, 0], [1], 1.0), "amplitude must have 2 entries"),
        (lambda: Sine([0, 0], [1, 1], 1.0, phase=[0, 0, 0]), "phase must have 2 entries"),
    ],
)
def test_constructors_reject_bad_input(build: Callable[[], object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        build()


# --------------------------------------------------------------------------------------------
# trajectory_from_spec
# --------------------------------------------------------------------------------------------

SPECS: dict[str, tuple[dict[str, object], int, TrajectoryGenerator]] = {
    "setpoint": ({"type": "setpoint", "value": [0.1, 0.2]}, 2, Setpoint([0.1, 0.2])),
    "trapezoidal": (
        {
            "type": "trapezoidal",
            "start": [0, 0, 0],
            "goal": [0.3, 0.1, 0.0],
            "max_velocity": 0.2,
            "max_acceleration": 1,
        },
        3,
        TrapezoidalPointToPoint([0, 0, 0], [0.3, 0.1, 0.0], 0.2, 1.0),
    ),
    "line": (
        {
            "type": "line",
            "start": [0, 0, 0],
            "end": [0.2, 0, 0.1],
            "speed": 0.1,
            "repeat": "back_and_forth",
        },
        3,
        Line([0, 0, 0], [0.2, 0, 0.1], 0.1, repeat="back_and_forth"),
    ),
    "line_acceleration": (
        {"type": "line", "start": [0], "end": [1], "speed": 0.5, "acceleration": 2.0},
        1,
        Line([0], [1], 0.5, acceleration=2.0),
    ),
    "circle": (
        {
            "type": "circle",
            "center": [0.4, 0, 0.3],
            "u": [1, 0, 0],
            "v": [0, 1, 0],
            "radius": 0.1,
            "speed": 0.05,
            "phase": 0.5,
            "ramp_time": 1.0,
        },
        3,
        Circle([0.4, 0, 0.3], [1, 0, 0], [0, 1, 0], 0.1, 0.05, phase=0.5, ramp_time=1.0),
    ),
    "square": (
        {"type": "square", "center": [0, 0], "side": 0.1, "u": [1, 0], "v": [0, 1], "speed": 0.05},
        2,
        square([0, 0], 0.1, [1, 0], [0, 1], 0.05),
    ),
    "polygon": (
        {"type": "polygon", "vertices": [[0, 0], [1, 0], [0, 1]], "speed": 0.5},
        2,
        Polygon([[0, 0], [1, 0], [0, 1]], 0.5),
    ),
    "sine": (
        {
            "type": "sine",
            "offset": [0, 1],
            "amplitude": [0.1, 0.2],
            "frequency": 0.5,
            "phase": [0.0, 1.0],
        },
        2,
        Sine([0, 1], [0.1, 0.2], 0.5, phase=[0.0, 1.0]),
    ),
    "sine_scalar_phase": (
        {"type": "sine", "offset": [0, 1], "amplitude": [0.1, 0.2], "frequency": 2, "phase": 1},
        2,
        Sine([0, 1], [0.1, 0.2], 2.0, phase=1.0),
    ),
    "spline": (
        {"type": "spline", "waypoints": [[0, 0], [0.1, 0.05], [0.2, 0]], "speed": 0.1},
        2,
        CubicSpline([[0, 0], [0.1, 0.05], [0.2, 0]], 0.1),
    ),
    "minimum_jerk": (
        {"type": "minimum_jerk", "start": [0, 1], "goal": [0.3, 0.5], "max_velocity": 0.2},
        2,
        MinimumJerk([0, 1], [0.3, 0.5], max_velocity=0.2),
    ),
}


def test_trajectory_kinds_lists_every_spec_type() -> None:
    assert set(TRAJECTORY_KINDS) == {spec["type"] for spec, _, _ in SPECS.values()}
    assert len(set(TRAJECTORY_KINDS)) == len(TRAJECTORY_KINDS)


@pytest.mark.parametrize("name", list(SPECS))
def test_trajectory_from_spec_round_trips(name: str) -> None:
    spec, dimension, expected = SPECS[name]
    gen = trajectory_from_spec(spec, dimension)
    assert type(gen) is type(expected)
    assert gen.kind == expected.kind
    assert gen.dimension == dimension
    for t in (0.0, 0.3, 1.7, 4.2, 11.0):
        np.testing.assert_array_equal(gen.sample(t)[0], expected.sample(t)[0])
        np.testing.assert_array_equal(gen.sample(t)[1], expected.sample(t)[1])


def test_trajectory_from_spec_optional_keys_default() -> None:
    gen = trajectory_from_spec(
        {"type": "line", "start": [0], "end": [1], "speed": 0.5, "acceleration": None}, 1
    )
    assert isinstance(gen, Line)
    assert gen.repeat == "once"
    assert gen.acceleration == pytest.approx(5 * 0.25)


def _circle_spec(**changes: object) -> dict[str, object]:
    spec: dict[str, object] = {
        "type": "circle",
        "center": [0, 0, 0],
        "u": [1, 0, 0],
        "v": [0, 1, 0],
        "radius": 0.1,
        "speed": 0.05,
    }
    spec.update(changes)
    return spec


LINE = {"type": "line", "start": [0, 0, 0], "end": [1, 0, 0], "speed": 0.1}


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ({"type": "spiral"}, "unknown trajectory type 'spiral'"),
        ({"type": 3}, "unknown trajectory type 3"),
        ({"start": [0, 0, 0]}, "missing the key 'type'"),
        ({"type": "line", "start": [0, 0, 0], "end": [1, 0, 0]}, "'line': missing key.*'speed'"),
        (
            {k: v for k, v in _circle_spec().items() if k not in ("u", "radius")},
            "'circle': missing key\\(s\\) 'u', 'radius'",
        ),
        (_circle_spec(radiu=0.2), "'circle': unknown key\\(s\\) 'radiu'"),
        ({**LINE, "start": [0, 0]}, "'line': 'start' must be a list of 3 numbers"),
        ({**LINE, "end": [[1, 0, 0]]}, "'line': 'end' must be a list of 3 numbers"),
        ({**LINE, "end": "1, 0, 0"}, "'line': 'end' must be a list of numbers"),
        ({**LINE, "speed": 0}, "'line': speed must be > 0"),
        ({**LINE, "speed": "fast"}, "'line': 'speed' must be a number"),
        ({**LINE, "speed": True}, "'line': 'speed' must be a number"),
        ({**LINE, "speed": math.nan}, "'line': speed must be a finite number"),
        ({**LINE, "repeat": "forever"}, "'line': repeat must be one of"),
        ({**LINE, "repeat": 2}, "'line': 'repeat' must be a string"),
        (_circle_spec(radius=-1), "'circle': radius must be > 0, got -1"),
        (_circle_spec(center=[0, math.nan, 0]), "'circle': center must contain only finite"),
        (_circle_spec(v=[2, 0, 0]), "'circle': v must be non-zero and not parallel to u"),
        (_circle_spec(u=[1, 0]), "'circle': 'u' must be a list of 3 numbers"),
        (
            {"type": "polygon", "vertices": [[0, 0], [1, 0], [0, 1]], "speed": 1},
            "'polygon': 'vertices' must be a list of points with 3 numbers each",
        ),
        (
            {"type": "polygon", "vertices": [[0, 0, 0], [1, 0, 0]], "speed": 1},
            "'polygon': .*at least 3 vertices",
        ),
        (
            {"type": "square", "center": C3, "side": -0.1, "u": X3, "v": Y3, "speed": 1},
            "'square': side must be > 0",
        ),
        (
            {"type": "sine", "offset": C3, "amplitude": C3, "frequency": 0},
            "'sine': frequency must be > 0",
        ),
        (
            {"type": "trapezoidal", "start": C3, "goal": X3, "max_velocity": 1},
            "'trapezoidal': missing key\\(s\\) 'max_acceleration'",
        ),
    ],
)
def test_trajectory_from_spec_rejects(spec: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        trajectory_from_spec(spec, 3)


def test_trajectory_from_spec_rejects_wrong_dimension_and_bad_arguments() -> None:
    spec = {"type": "setpoint", "value": [0.0, 1.0]}
    with pytest.raises(ValueError, match="'setpoint': 'value' must be a list of 3 numbers"):
        trajectory_from_spec(spec, 3)
    with pytest.raises(ValueError, match="dimension must be a positive integer"):
        trajectory_from_spec(spec, 0)
    with pytest.raises(ValueError, match="trajectory spec must be a mapping"):
        trajectory_from_spec([("type", "setpoint")], 2)  # type: ignore[arg-type]


WAYPOINTS = [[0.0, 0.0, 0.0], [0.1, 0.05, 0.0], [0.2, -0.02, 0.1], [0.1, 0.1, 0.1]]


def test_spline_passes_every_waypoint_at_its_knot_and_starts_and_ends_at_rest() -> None:
    spline = CubicSpline(WAYPOINTS, 0.1)
    for t, point in zip(spline.knot_times, WAYPOINTS, strict=True):
        np.testing.assert_allclose(spline.sample(float(t))[0], point, atol=1e-12)
    np.testing.assert_allclose(spline.sample(0.0)[1], 0.0, atol=1e-15)
    np.testing.assert_allclose(spline.sample(spline.duration - 1e-12)[1], 0.0, atol=1e-9)
    held = spline.sample(spline.duration + 5.0)
    np.testing.assert_array_equal(held[0], WAYPOINTS[-1])
    np.testing.assert_array_equal(held[1], np.zeros(3))


@pytest.mark.parametrize("speed", [0.05, 0.1, 0.4])
def test_spline_peak_speed_is_the_speed_limit(speed: float) -> None:
    spline = CubicSpline(WAYPOINTS, speed)
    times = np.linspace(0.0, spline.duration, 20001)
    speeds = np.array([np.linalg.norm(spline.sample(float(t))[1]) for t in times])
    assert speeds.max() <= speed * (1 + 1e-12)
    assert speeds.max() >= speed * (1 - 1e-6)  # reached, not just respected
    # halving the speed limit doubles the duration (time scaling)
    assert CubicSpline(WAYPOINTS, speed / 2).duration == pytest.approx(2 * spline.duration)


def test_minimum_jerk_profile() -> None:
    start, goal, T = np.array([0.0, 1.0]), np.array([0.3, 0.5]), 2.0
    motion = MinimumJerk(start, goal, T)
    np.testing.assert_array_equal(motion.sample(0.0)[0], start)
    np.testing.assert_allclose(motion.sample(T / 2)[0], (start + goal) / 2, atol=1e-15)
    np.testing.assert_allclose(motion.sample(T / 2)[1], 15 / 8 * (goal - start) / T)
    np.testing.assert_array_equal(motion.sample(T)[0], goal)
    h = 1e-5  # zero acceleration at both ends: the velocity is flat there
    for t in (h, T - h):
        np.testing.assert_allclose(motion.sample(t)[1], 0.0, atol=1e-8)
    # τ = 0.25: s = 10/64 − 15/256 + 6/1024
    s = 10 / 64 - 15 / 256 + 6 / 1024
    np.testing.assert_allclose(motion.sample(T / 4)[0], start + s * (goal - start))
    fast = MinimumJerk(start, goal, max_velocity=0.25)
    assert fast.duration == pytest.approx(15 / 8 * 0.5 / 0.25)
    peak = np.abs(fast.sample(fast.duration / 2)[1]).max()
    assert peak == pytest.approx(0.25)


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: CubicSpline([[0, 0]], 0.1), "at least 2 points"),
        (lambda: CubicSpline([[0, 0], [0, 0]], 0.1), "consecutive waypoints must differ"),
        (lambda: CubicSpline([[0, 0], [1, 0]], 0.0), "speed must be > 0"),
        (lambda: MinimumJerk([0], [1]), "either duration or max_velocity"),
        (lambda: MinimumJerk([0], [1], 1.0, max_velocity=1.0), "either duration"),
        (lambda: MinimumJerk([0], [1, 2], 1.0), "goal must have 1 entries"),
        (lambda: MinimumJerk([0], [1], -1.0), "duration must be > 0"),
    ],
)
def test_smooth_generators_reject_bad_input(build: Callable[[], object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        build()
