"""Tests of the joint position/velocity limits turned into joint-velocity bounds."""

from __future__ import annotations

import numpy as np
import pytest
from qp_helpers import FloatArray

from studio.solvers.limits import JointLimits

LOWER = np.array([-1.0, -2.0, 0.0])
UPPER = np.array([1.0, 2.0, 0.5])
VMAX = np.array([2.0, 1.0, 0.5])


def reference_bounds(
    q: FloatArray, margin: FloatArray, gain: FloatArray, vmax: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The documented formula, written out independently."""
    lo = gain * (LOWER + margin - q)
    hi = gain * (UPPER - margin - q)
    return np.clip(lo, -vmax, vmax), np.clip(hi, -vmax, vmax)


def test_inside_the_band_the_bounds_are_gain_times_the_distance_to_the_margin() -> None:
    limits = JointLimits(LOWER, UPPER, np.full(3, 100.0), margin=0.02, gain=10.0)
    q = np.array([0.5, -1.0, 0.25])
    lo, hi = limits.velocity_bounds(q)
    np.testing.assert_allclose(lo, 10.0 * (LOWER + 0.02 - q), rtol=0, atol=1e-12)
    np.testing.assert_allclose(hi, 10.0 * (UPPER - 0.02 - q), rtol=0, atol=1e-12)
    assert np.all(lo < 0.0) and np.all(hi > 0.0)


def test_velocity_limits_clamp_both_bounds() -> None:
    limits = JointLimits(LOWER, UPPER, VMAX)
    rng = np.random.default_rng(0)
    for _ in range(200):
        q = rng.uniform(LOWER - 0.5, UPPER + 0.5)
        lo, hi = limits.velocity_bounds(q)
        ref_lo, ref_hi = reference_bounds(q, np.full(3, 0.02), np.full(3, 10.0), VMAX)
        np.testing.assert_allclose(lo, ref_lo, rtol=0, atol=1e-12)
        np.testing.assert_allclose(hi, ref_hi, rtol=0, atol=1e-12)
        assert np.all(lo <= hi)
        assert np.all(np.abs(lo) <= VMAX) and np.all(np.abs(hi) <= VMAX)


def test_per_joint_overrides_of_margin_gain_and_enabled() -> None:
    margin = np.array([0.0, 0.1, 0.05])
    gain = np.array([1.0, 5.0, 20.0])
    limits = JointLimits(
        LOWER, UPPER, np.full(3, np.inf), margin=margin, gain=gain, enabled=[True, False, True]
    )
    q = np.array([0.2, 1.5, 0.1])
    lo, hi = limits.velocity_bounds(q)
    np.testing.assert_allclose(lo[[0, 2]], (gain * (LOWER + margin - q))[[0, 2]], atol=1e-12)
    np.testing.assert_allclose(hi[[0, 2]], (gain * (UPPER - margin - q))[[0, 2]], atol=1e-12)
    # joint 1 has its position limits switched off: no bound (its velocity limit is inf)
    assert lo[1] == -np.inf and hi[1] == np.inf


def test_a_disabled_joint_keeps_its_velocity_limit() -> None:
    limits = JointLimits(LOWER, UPPER, VMAX, enabled=False)
    lo, hi = limits.velocity_bounds(np.array([5.0, -5.0, 3.0]))  # far outside: ignored
    np.testing.assert_array_equal(lo, -VMAX)
    np.testing.assert_array_equal(hi, VMAX)


def test_outside_the_band_the_joint_must_come_back_and_the_bounds_stay_consistent() -> None:
    limits = JointLimits(LOWER, UPPER, VMAX, margin=0.02, gain=10.0)
    # slightly above the band of joint 0, far below the lower limit of joint 1
    q = np.array([0.99, -2.5, 0.25])
    lo, hi = limits.velocity_bounds(q)
    assert hi[0] < 0.0 and lo[0] <= hi[0]  # above the band: must move down
    assert lo[1] > 0.0 and lo[1] <= hi[1]  # below the range: must move up
    assert lo[1] == pytest.approx(VMAX[1]) and hi[1] == pytest.approx(VMAX[1])  # at most v
    q_far = np.array([10.0, 10.0, 10.0])
    lo, hi = limits.velocity_bounds(q_far)
    np.testing.assert_allclose(lo, -VMAX)
    np.testing.assert_allclose(hi, -VMAX)


def test_a_band_narrower_than_two_margins_pulls_to_the_middle() -> None:
    limits = JointLimits([0.0], [0.01], [1.0], margin=0.02, gain=10.0)
    lo, hi = limits.velocity_bounds(np.array([0.0]))
    assert lo[0] == pytest.approx(hi[0]) == pytest.approx(10.0 * 0.005)


def test_unlimited_joints_get_only_their_velocity_limit() -> None:
    limits = JointLimits([-np.inf, 0.0], [np.inf, 1.0], [3.0, np.inf])
    lo, hi = limits.velocity_bounds(np.array([1e6, 0.5]))
    assert lo[0] == -3.0 and hi[0] == 3.0
    assert np.isfinite(lo[1]) and np.isfinite(hi[1])


def test_integrating_at_the_bounds_never_leaves_the_position_limits() -> None:
    """With gain · dt ≤ 1 a joint driven at its bound stays within its limits."""
    limits = JointLimits(LOWER, UPPER, VMAX, margin=0.02, gain=10.0)
    dt = 1.0 / 500.0
    for side in (0, 1):
        q = np.array([0.0, 0.0, 0.25])
        for _ in range(5000):
            lo, hi = limits.velocity_bounds(q)
            q = q + dt * (lo if side == 0 else hi)
            assert np.all(q >= LOWER) and np.all(q <= UPPER)
        edge = LOWER + 0.02 if side == 0 else UPPER - 0.02
        np.testing.assert_allclose(q, edge, atol=1e-6)  # converged to the band's edge


def test_the_returned_arrays_are_reused_buffers() -> None:
    limits = JointLimits(LOWER, UPPER, VMAX)
    lo1, hi1 = limits.velocity_bounds(np.zeros(3))
    lo2, hi2 = limits.velocity_bounds(np.full(3, 0.1))
    assert lo1 is lo2 and hi1 is hi2


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"lower": [1.0], "upper": [0.0], "velocity_limit": [1.0]}, "lower must be ≤ upper"),
        ({"lower": [0.0], "upper": [1.0], "velocity_limit": [0.0]}, "velocity_limit"),
        ({"lower": [0.0], "upper": [1.0], "velocity_limit": [1.0], "gain": 0.0}, "gain"),
        ({"lower": [0.0], "upper": [1.0], "velocity_limit": [1.0], "margin": -1.0}, "margin"),
        ({"lower": [0.0], "upper": [1.0, 2.0], "velocity_limit": [1.0]}, "upper"),
        (
            {"lower": [0.0], "upper": [1.0], "velocity_limit": [1.0], "enabled": [True, False]},
            "enabled",
        ),
    ],
)
def test_invalid_limits_are_rejected(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        JointLimits(**kwargs)  # type: ignore[arg-type]
