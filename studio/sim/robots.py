"""Velocity-resolved simulation of the scene's robots.

The robots take the solver's joint velocities ``q̇d`` as commands: each tick the command is
saturated at the URDF's velocity limits and integrated at the tick period, and the result is
kept inside the position limits. Every saturation is counted, per joint.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from studio.spatial import FloatArray


class SimulatedRobots:
    """All robots of a scene as one stacked, velocity-controlled joint vector.

    Args:
        q0: initial joint positions (n,) [rad or m].
        lower, upper: joint position limits (n,).
        velocity_limit: joint velocity limits (n,) [rad/s or m/s].
    """

    def __init__(
        self, q0: FloatArray, lower: FloatArray, upper: FloatArray, velocity_limit: FloatArray
    ) -> None:
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.velocity_limit = np.asarray(velocity_limit, dtype=float)
        self.q = np.clip(np.asarray(q0, dtype=float), self.lower, self.upper)
        self.qdot = np.zeros_like(self.q)
        self.velocity_saturations: NDArray[np.int64] = np.zeros(self.q.shape, dtype=np.int64)
        self.position_saturations: NDArray[np.int64] = np.zeros(self.q.shape, dtype=np.int64)

    def step(self, qdot_command: FloatArray, dt: float) -> FloatArray:
        """Apply ``q̇d`` for ``dt`` [s]; returns the joint velocity actually applied."""
        qdot = qdot_command
        over = np.abs(qdot) > self.velocity_limit
        if over.any():
            self.velocity_saturations += over
            qdot = np.clip(qdot, -self.velocity_limit, self.velocity_limit)
        q_next = self.q + dt * qdot
        outside = (q_next < self.lower) | (q_next > self.upper)
        if outside.any():
            self.position_saturations += outside
            q_next = np.clip(q_next, self.lower, self.upper)
            qdot = (q_next - self.q) / dt
        self.q = q_next
        applied: FloatArray = np.asarray(qdot, dtype=float)
        self.qdot = applied
        return applied

    @property
    def total_saturations(self) -> int:
        """Velocity plus position saturations of all joints so far."""
        return int(self.velocity_saturations.sum() + self.position_saturations.sum())
