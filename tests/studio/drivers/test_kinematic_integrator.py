"""The kinematic driver's compiled integrator gives the bits of the NumPy rule it replaced."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from studio.drivers.base import DriverSetup, DriverStatus
from studio.drivers.kinematic import KinematicDriver
from studio.sim.robots import SimulatedRobots, saturate_and_integrate


def numpy_step(q: np.ndarray, command: np.ndarray, dt: float, lower: np.ndarray,
               upper: np.ndarray, limit: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                              np.ndarray]:
    """The integrator as it was written in NumPy (the reference)."""
    over = np.abs(command) > limit
    qdot = np.clip(command, -limit, limit) if over.any() else command
    q_next = q + dt * qdot
    outside = (q_next < lower) | (q_next > upper)
    if outside.any():
        q_next = np.clip(q_next, lower, upper)
        qdot = (q_next - q) / dt
    return q_next, np.asarray(qdot, dtype=float), over, outside


def test_the_compiled_integrator_matches_the_numpy_rule_bit_for_bit() -> None:
    rng = np.random.default_rng(7)
    n = 7
    lower, upper = -np.ones(n), np.ones(n)
    limit = np.full(n, 2.0)
    sim = SimulatedRobots(rng.uniform(-0.9, 0.9, n), lower, upper, limit)
    velocity_counts = np.zeros(n, dtype=np.int64)
    position_counts = np.zeros(n, dtype=np.int64)
    for _ in range(2000):
        command = rng.normal(scale=2.0, size=n)  # often beyond the limits of both kinds
        q_before = sim.q
        expected_q, expected_qdot, over, outside = numpy_step(
            q_before, command, 0.05, lower, upper, limit)
        qdot = sim.step(command, 0.05)
        velocity_counts += over
        position_counts += outside
        np.testing.assert_array_equal(sim.q, expected_q)
        np.testing.assert_array_equal(qdot, expected_qdot)
        assert sim.q is not q_before  # a new array each tick: callers may keep the old one
    np.testing.assert_array_equal(sim.velocity_saturations, velocity_counts)
    np.testing.assert_array_equal(sim.position_saturations, position_counts)
    assert velocity_counts.sum() > 0 and position_counts.sum() > 0


def test_a_strided_command_is_taken_without_a_new_compilation() -> None:
    sim = SimulatedRobots(np.zeros(3), -np.ones(3), np.ones(3), np.ones(3))
    signatures = len(saturate_and_integrate.signatures)
    command = np.arange(6.0)[::2] * 0.1  # not contiguous
    sim.step(command, 0.1)
    np.testing.assert_array_equal(sim.q, 0.1 * command)
    assert len(saturate_and_integrate.signatures) == signatures


def test_a_reading_is_immutable_and_q_is_a_new_array_each_tick() -> None:
    """The kinematic driver's readings (named tuples) cannot be changed, and the ``q`` of
    a reading kept by a caller is not written by the next tick."""
    driver = KinematicDriver()
    driver.configure(DriverSetup(
        robot="Robot", model="", project_dir=None, joint_names=["a", "b"],
        q0=np.zeros(2), lower=-np.ones(2), upper=np.ones(2), velocity_limit=np.ones(2),
        T_world_base=pin.SE3.Identity(), period_s=0.1))
    driver.start()
    first = driver.step(np.array([0.5, -0.5]), 0.1)
    kept = first.q.copy()
    with pytest.raises(AttributeError):
        first.q = np.zeros(2)  # type: ignore[misc]
    second = driver.step(np.array([0.5, -0.5]), 0.1)
    np.testing.assert_array_equal(first.q, kept)
    np.testing.assert_array_equal(second.q, [0.1, -0.1])
    assert second.status is DriverStatus.RUNNING and second.stamp == pytest.approx(0.2)
