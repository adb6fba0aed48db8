"""The drivers of all robots of a scene as one stacked joint vector.

The application sees its robots as one joint vector (the robots' joints in the order they
were added). :class:`RobotDrivers` splits each command ``q̇d`` into the robots' columns,
writes it to each robot's driver, advances the simulated ones, and stacks their readings
again: ``q`` and ``q̇`` are always what the drivers last read. A driver's new fault is
passed to ``on_fault`` once.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from studio.drivers.base import (
    DriverFault,
    DriverSetup,
    DriverStatus,
    JointReading,
    RobotDriver,
)
from studio.drivers.registry import DriverChoice
from studio.scene.scene import Scene
from studio.spatial import FloatArray


class RobotDrivers:
    """Every robot's driver, stacked (see the module docstring).

    Attributes:
        q, qdot: the stacked joint positions and velocities of the last readings.
        lower, upper, velocity_limit: the stacked joint limits.
        drivers: robot name -> its driver, in the scene's order.
    """

    def __init__(self, parts: list[tuple[str, slice, RobotDriver]], n: int,
                 on_fault: Callable[[DriverFault], None] | None = None) -> None:
        self.parts = parts
        self.drivers: dict[str, RobotDriver] = {name: d for name, _, d in parts}
        self.on_fault = on_fault
        self._single = parts[0][2] if len(parts) == 1 and parts[0][1] == slice(0, n) else None
        self._faulted: set[str] = set()
        self.q: FloatArray = np.zeros(n)
        self.qdot: FloatArray = np.zeros(n)
        setups = [d.setup for _, _, d in parts if d.setup is not None]

        def stacked(attribute: str) -> FloatArray:
            return np.concatenate([getattr(s, attribute) for s in setups]) if setups else (
                np.zeros(0))

        #: the stacked joint position and velocity limits the drivers were configured with
        self.lower, self.upper = stacked("lower"), stacked("upper")
        self.velocity_limit = stacked("velocity_limit")
        self.read()

    @classmethod
    def start(cls, scene: Scene, q0: FloatArray, choices: Mapping[str, DriverChoice],
              dt: float, project_dir: Path | None,
              on_fault: Callable[[DriverFault], None] | None = None) -> RobotDrivers:
        """Configure and start a driver for each robot of ``scene`` at ``q0`` (stacked).

        Raises:
            ValueError: a driver could not be made or configured (named in the message).
        """
        parts: list[tuple[str, slice, RobotDriver]] = []
        objects = list(scene.objects.values())
        for name, robot in scene.robots.items():
            cut = scene.joint_columns(name)
            choice = choices.get(name, DriverChoice())
            try:
                driver = choice.make()
                driver.configure(DriverSetup(
                    robot=name, model=robot.source or "", project_dir=project_dir,
                    joint_names=list(robot.joint_names), q0=np.array(q0[cut]),
                    lower=robot.lower, upper=robot.upper,
                    velocity_limit=robot.velocity_limit, T_world_base=robot.T_world_base,
                    period_s=dt, objects=objects))
                driver.start()
            except ValueError as error:
                for _, _, started in parts:
                    started.stop()
                raise ValueError(f"robot {name!r}: {error}") from error
            parts.append((name, cut, driver))
        return cls(parts, scene.n_joints, on_fault)

    # ------------------------------------------------------------------ the control tick
    def step(self, qdot_command: FloatArray, dt: float) -> FloatArray:
        """Write ``q̇d`` to every driver, move the simulated robots on by ``dt`` [s] and
        read them all; returns the stacked ``q̇`` read.

        Each robot's driver takes its tick in one :meth:`RobotDriver.step` (write, advance
        if lockstep, read): the robots are independent, so one after the other is the
        same as all writes, then all advances, then all reads."""
        single = self._single
        if single is not None:  # one robot: no stacking
            reading = single.step(qdot_command, dt)
            self.q, self.qdot = reading.q, reading.qdot
            if reading.status is DriverStatus.FAULT:
                self._fault(self.parts[0][0], single)
            return self.qdot
        if not self.parts:
            return self.qdot
        readings = [driver.step(qdot_command[cut], dt) for _, cut, driver in self.parts]
        self._stack(readings)
        return self.qdot

    def read(self) -> None:
        """Read every driver into ``q`` and ``q̇``; report new faults."""
        single = self._single
        if single is not None:
            reading = single.read()
            self.q, self.qdot = reading.q, reading.qdot
            if reading.status is DriverStatus.FAULT:
                self._fault(self.parts[0][0], single)
            return
        if self.parts:
            self._stack([driver.read() for _, _, driver in self.parts])

    def _stack(self, readings: list[JointReading]) -> None:
        """``q``, ``q̇`` from the robots' readings; new faults reported."""
        # the parts' columns follow each other in order (start() made them so)
        self.q = np.concatenate([reading.q for reading in readings])
        self.qdot = np.concatenate([reading.qdot for reading in readings])
        for (name, _, driver), reading in zip(self.parts, readings, strict=True):
            if reading.status is DriverStatus.FAULT:
                self._fault(name, driver)

    def _fault(self, name: str, driver: RobotDriver) -> None:
        if name in self._faulted:
            return
        self._faulted.add(name)
        if self.on_fault is not None:
            self.on_fault(DriverFault(name, driver.type_name, driver.fault_message,
                                      driver.fault_time))

    def rename(self, old: str, new: str) -> None:
        """Robot ``old`` is now called ``new`` (its driver goes on)."""
        self.parts = [(new if name == old else name, cut, d) for name, cut, d in self.parts]
        self.drivers = {name: d for name, _, d in self.parts}
        if old in self._faulted:
            self._faulted = (self._faulted - {old}) | {new}

    def hold(self) -> None:
        """Every robot stands still (zero velocity command; ``q̇`` reads 0 until the next
        step)."""
        for _, _, driver in self.parts:
            driver.hold()
        self.qdot = np.zeros_like(self.qdot)

    def stop(self) -> None:
        """Stop every driver (the robots hold)."""
        for _, _, driver in self.parts:
            driver.stop()

    # ----------------------------------------------------------------------- reporting
    def _stacked(self, kind: str) -> NDArray[np.int64]:
        return np.concatenate([np.asarray(d.saturations()[kind], dtype=np.int64)
                               for _, _, d in self.parts]) if self.parts else np.zeros(
            0, dtype=np.int64)

    @property
    def velocity_saturations(self) -> NDArray[np.int64]:
        """Commands limited at a joint's velocity limit, per joint (stacked)."""
        return self._stacked("velocity")

    @property
    def position_saturations(self) -> NDArray[np.int64]:
        """Ticks a joint was held at a position limit, per joint (stacked)."""
        return self._stacked("position")

    @property
    def total_saturations(self) -> int:
        """Velocity plus position saturations of all joints so far."""
        return int(self.velocity_saturations.sum() + self.position_saturations.sum())

    def report(self) -> dict[str, Any]:
        """Per robot: its driver's report."""
        return {name: driver.report() for name, _, driver in self.parts}
