"""The compiled joint-velocity bounds against JointLimits' NumPy calls, bit for bit."""

from __future__ import annotations

import pickle

import numpy as np

from studio.solvers.limits import JointLimits


def _numpy_bounds(limits: JointLimits, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The NumPy path (a non-contiguous q is refused by the kernel's signature)."""
    strided = np.repeat(q, 2)[::2]
    lo, hi = limits.velocity_bounds(strided)
    return lo.copy(), hi.copy()


def test_compiled_bounds_equal_the_numpy_calls() -> None:
    rng = np.random.default_rng(0)
    n = 9
    lower = rng.uniform(-3.0, -0.5, n)
    upper = rng.uniform(0.5, 3.0, n)
    lower[0], upper[0] = -np.inf, np.inf  # no position limits
    upper[1] = lower[1] + 0.01  # an empty band (margin reduced)
    velocity = rng.uniform(0.5, 2.5, n)
    velocity[2] = np.inf
    enabled = np.ones(n, dtype=bool)
    enabled[3] = False
    limits = JointLimits(lower, upper, velocity, margin=0.05, gain=rng.uniform(1, 20, n),
                         enabled=enabled)
    for _ in range(300):
        q = rng.uniform(-4.0, 4.0, n)
        q[rng.integers(n)] = upper[4] - 0.05  # on the band's edge: a signed zero
        expected = _numpy_bounds(limits, q)
        lo, hi = limits.velocity_bounds(q)
        for got, want in zip((lo, hi), expected, strict=True):
            np.testing.assert_array_equal(got, want)
            np.testing.assert_array_equal(np.signbit(got), np.signbit(want))
    q = np.full(n, np.nan)
    expected = _numpy_bounds(limits, q)
    for got, want in zip(limits.velocity_bounds(q), expected, strict=True):
        np.testing.assert_array_equal(got, want)


def test_pickled_limits_compute_the_same_bounds() -> None:
    limits = JointLimits([-1.0, -2.0], [1.0, 2.0], [0.5, 3.0])
    copy = pickle.loads(pickle.dumps(limits))
    q = np.array([0.3, -1.99])
    for got, want in zip(copy.velocity_bounds(q), _numpy_bounds(limits, q), strict=True):
        np.testing.assert_array_equal(got, want)
