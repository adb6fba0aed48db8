"""The compiled default law, line point and level rows of a CC give the bits of the NumPy
expressions they replace (tests/studio/tick_bits.py checks whole runs; here each kernel on
its own)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from studio.tasks.cc_rows import gather_rows
from studio.tasks.control_laws import tracking_rates
from studio.tasks.trajectories.generators import Line
from studio.tasks.trajectories.line_kernel import line_point


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal shapes and bits, signs of zeros included; NaN where NaN (its sign and payload
    follow the operand order of the hardware's operation, which no tick result keeps)."""
    if a.shape != b.shape:
        return False
    nan = np.isnan(a)
    return bool(np.array_equal(nan, np.isnan(b))) and a[~nan].tobytes() == b[~nan].tobytes()


def law(y: np.ndarray, yd: np.ndarray, yd_dot: np.ndarray, kp: np.ndarray,
        check_angles: bool) -> np.ndarray:
    """The kernel's ``out`` (2 × m), or (0 × m) where it declines."""
    out = np.full((2, y.shape[0]), 7.0)
    if not tracking_rates(y, yd, yd_dot, kp, check_angles, out):
        return np.empty((0, y.shape[0]))
    return out


def line(start: np.ndarray, direction: np.ndarray, s: float, s_dot: float) -> np.ndarray:
    out = np.full((2, direction.shape[0]), 7.0)
    line_point(start, direction, s, s_dot, out)
    return out


def numpy_law(y: np.ndarray, yd: np.ndarray, yd_dot: np.ndarray, kp: np.ndarray):
    error = yd - y
    return error, yd_dot + kp * error


def random_vectors(rng: np.random.Generator, m: int, count: int) -> list[np.ndarray]:
    """Vectors over many magnitudes, with signed zeros, infinities and NaN mixed in."""
    vectors = []
    specials = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 1e-308, -5e-324, 1e308])
    for _ in range(count):
        v = rng.standard_normal(m) * 10.0 ** rng.integers(-12, 12, m)
        mask = rng.random(m) < 0.1
        v[mask] = rng.choice(specials, int(mask.sum()))
        vectors.append(v)
    return vectors


@pytest.mark.parametrize("m", [1, 3, 6, 11])
def test_tracking_rates_bits_of_numpy(m: int) -> None:
    rng = np.random.default_rng(m)
    ys, yds, rates, gains = (random_vectors(rng, m, 3000) for _ in range(4))
    for y, yd, yd_dot, kp in zip(ys, yds, rates, gains, strict=True):
        out = law(y, yd, yd_dot, kp, False)
        with np.errstate(all="ignore"):  # (inf − inf, 0 · inf: NaN as the kernel's)
            error, ydot = numpy_law(y, yd, yd_dot, kp)
        assert out.shape == (2, m)
        assert same_bits(out[0], error) and same_bits(out[1], ydot)


def test_tracking_rates_declines_angles_to_wrap_as_python_max_finds_them() -> None:
    rng = np.random.default_rng(7)
    for _ in range(20000):
        m = int(rng.integers(1, 7))
        y = rng.uniform(-4.0, 4.0, m)
        if rng.random() < 0.2:
            y[rng.integers(m)] = np.nan
        yd = rng.uniform(-4.0, 4.0, m)
        error = yd - y
        wrap = max(map(abs, error.tolist())) > math.pi
        out = law(y, yd, np.zeros(m), np.ones(m), True)
        assert out.shape == ((0, m) if wrap else (2, m))
        if not wrap:  # the check does not change the result
            assert same_bits(out, law(y, yd, np.zeros(m), np.ones(m), False))


def test_tracking_rates_declines_what_numpy_must_decide() -> None:
    three = np.ones(3)
    assert law(np.ones(0), np.ones(0), np.ones(0), np.ones(0), True).shape == (0, 0)
    assert law(three, three, np.ones(2), three, False).shape == (0, 3)
    assert law(three, np.ones(4), three, three, False).shape == (0, 3)
    assert law(three, three, three, np.ones(1), False).shape == (0, 3)
    assert not tracking_rates(three, three, three, three, False, np.empty((2, 4)))
    with pytest.raises(TypeError):  # another layout: the caller's NumPy path
        law(np.ones(6)[::2], three, three, three, False)
    with pytest.raises(TypeError):  # another dtype
        law(np.ones(3, dtype=np.float32), three, three, three, False)


@pytest.mark.parametrize("m", [1, 3, 6])
def test_line_point_bits_of_numpy(m: int) -> None:
    rng = np.random.default_rng(100 + m)
    for start, direction in zip(random_vectors(rng, m, 3000), random_vectors(rng, m, 3000),
                                strict=True):
        s, s_dot = (float(x) for x in rng.standard_normal(2) * 10.0 ** rng.integers(-9, 9, 2))
        out = line(start, direction, s, s_dot)
        with np.errstate(all="ignore"):
            point, rate = start + s * direction, s_dot * direction
        assert same_bits(out[0], point) and same_bits(out[1], rate)


def test_line_samples_the_numpy_expressions() -> None:
    line = Line([0.1, -0.2, 0.3], [0.4, 0.5, -0.6], speed=0.2, repeat="back_and_forth")
    start, end = np.array([0.1, -0.2, 0.3]), np.array([0.4, 0.5, -0.6])
    delta = end - start
    length = float(np.linalg.norm(delta))
    direction = delta / length
    for t in np.linspace(0.0, 3.0 * line.leg_duration, 1001):
        yd, yd_dot = line.sample(float(t))
        tau = float(t) % (2.0 * line.leg_duration)
        s, s_dot = line._profile.evaluate(tau if tau < line.leg_duration
                                          else tau - line.leg_duration)
        if tau >= line.leg_duration:
            s, s_dot = length - s, -s_dot
        assert same_bits(yd, start + s * direction) and same_bits(yd_dot, s_dot * direction)


@pytest.mark.parametrize(("m", "n"), [(1, 7), (3, 7), (6, 14), (2, 1)])
def test_gather_rows_bits_of_numpy(m: int, n: int) -> None:
    rng = np.random.default_rng(10 * m + n)
    for _ in range(2000):
        H = random_vectors(rng, 6 * n, 1)[0].reshape(6, n)
        index = rng.integers(-2, 8, m).astype(np.intp)  # out of range: clipped, as take's
        ydot_desired, wy_local = random_vectors(rng, m, 2)
        wy_global = float(rng.choice([0.0, 1.0, 0.37, 1e300]))
        A, ydot, wy = np.full((m, n), 7.0), np.full(m, 7.0), np.full(m, 7.0)
        assert gather_rows(H, index, ydot_desired, wy_local, wy_global, A, ydot, wy)
        with np.errstate(all="ignore"):
            wy_numpy = np.multiply(wy_local, wy_global)
        assert same_bits(A, H.take(index, axis=0, mode="clip"))
        assert same_bits(ydot, ydot_desired) and same_bits(wy, wy_numpy)


def test_gather_rows_declines_sizes_that_disagree() -> None:
    H, index = np.ones((6, 7)), np.arange(3, dtype=np.intp)
    three, A = np.ones(3), np.full((3, 7), 7.0)
    assert not gather_rows(H, index, np.ones(2), three, 1.0, A, three.copy(), three.copy())
    assert not gather_rows(H, index, three, three, 1.0, np.ones((3, 6)), three.copy(),
                           three.copy())
    assert not gather_rows(H, index, three, three, 1.0, A, np.ones(4), three.copy())
    assert (A == 7.0).all()  # nothing written
