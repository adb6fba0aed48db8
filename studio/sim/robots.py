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
        qdot = np.minimum(np.maximum(qdot_command, -self.velocity_limit), self.velocity_limit)
        self.velocity_saturations += qdot != qdot_command
        q_next = self.q + dt * qdot
        q_clipped = np.minimum(np.maximum(q_next, self.lower), self.upper)
        at_limit = q_clipped != q_next
        if at_limit.any():
            self.position_saturations += at_limit
            qdot = (q_clipped - self.q) / dt
        self.q = q_clipped
        self.qdot = qdot
        return np.asarray(qdot, dtype=float)

    @property
    def total_saturations(self) -> int:
        """Velocity plus position saturations of all joints so far."""
        return int(self.velocity_saturations.sum() + self.position_saturations.sum())
