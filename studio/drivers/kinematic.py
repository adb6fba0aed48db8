"""The ``kinematic`` driver (the default): an ideal velocity-resolved robot.

Each tick the commanded ``q̇d`` is saturated at the URDF's velocity limits and integrated
over the tick, and the result is kept inside the position limits
(:class:`~studio.sim.robots.SimulatedRobots`): ``q`` follows the command exactly, so the
task error only decays at the rate the constraint-controllers ask for.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from studio.drivers.base import DriverSetup, DriverStatus, JointReading, RobotDriver
from studio.sim.robots import SimulatedRobots
from studio.spatial import FloatArray


class KinematicDriver(RobotDriver):
    """An ideal velocity integrator behind the robot interface."""

    type_name = "kinematic"

    def __init__(self, options: Any = None) -> None:
        super().__init__(options)
        self.sim: SimulatedRobots | None = None
        self.time = 0.0
        self._command_now: FloatArray = np.zeros(0)
        self._zero: FloatArray = np.zeros(0)

    def _configure(self, setup: DriverSetup) -> None:
        self.sim = SimulatedRobots(setup.q0, setup.lower, setup.upper, setup.velocity_limit)
        self._zero = np.zeros(len(setup.joint_names))
        self._command_now = self._zero

    def _command(self, qdot_desired: FloatArray) -> None:
        self._command_now = qdot_desired

    def _hold(self) -> None:
        self._command_now = self._zero
        if self.sim is not None:
            self.sim.qdot = np.zeros_like(self.sim.qdot)

    def advance(self, dt: float) -> None:
        """Integrate the last command over ``dt`` [s] (zero unless running)."""
        sim = self.sim
        assert sim is not None
        self.servo_tick(self.time)
        command = self._command_now if self.status is DriverStatus.RUNNING else self._zero
        sim.step(command, dt)
        self.time += dt

    def step(self, qdot_desired: FloatArray, dt: float) -> JointReading:
        """:meth:`write`, :meth:`advance` and :meth:`read` in one call (the tick's path for
        a lone robot): the command feeds the watchdog, the servo tick that follows finds
        it, and the integrator moves on by ``dt`` [s]."""
        sim = self.sim
        assert sim is not None
        self.watchdog.feed_and_tick()
        running = self.status is DriverStatus.RUNNING
        if running:
            self._command_now = qdot_desired
        sim.step(qdot_desired if running else self._zero, dt)
        self.time += dt
        return JointReading(sim.q, sim.qdot, self.time, self.status)

    def read(self) -> JointReading:
        sim = self.sim
        assert sim is not None
        return JointReading(sim.q, sim.qdot, self.time, self.status)

    def saturations(self) -> dict[str, Any]:
        sim = self.sim
        assert sim is not None
        return {"velocity": sim.velocity_saturations, "position": sim.position_saturations}
