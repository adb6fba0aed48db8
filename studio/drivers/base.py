"""The robot interface of the application level: what the engine asks of a robot.

A driver stands between the control loop and one robot (real or simulated). Each control
tick the loop :meth:`~RobotDriver.write`\\ s the solver's joint velocities ``q̇d`` and
:meth:`~RobotDriver.read`\\ s the joint state ``(q, q̇, stamp, status)``; a simulated driver's
robot moves on when the loop calls :meth:`~RobotDriver.advance` (lockstep, so a headless run
can go faster than real time), a hardware driver's robot moves on its own clock.

Lifecycle: ``configure(setup)`` (load the model, connect; status ``configured``) →
``start()`` (commands are taken; ``running``) → ``stop()`` (the robot holds; ``stopped``).
A fault (the watchdog, or the driver's own, :meth:`~RobotDriver.fault`) latches the status
``fault``: the robot is stopped and commands are ignored until the driver is started again.
The application reports each new fault to the skills as ``e_emergency``.

The watchdog (:class:`~studio.drivers.watchdog.Watchdog`) counts the robot's servo ticks
that found no new command; at ``watchdog_ticks`` of them in a row the driver faults.
"""

from __future__ import annotations

import enum
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, NamedTuple

import numpy as np
import pinocchio as pin
from pydantic import BaseModel, ConfigDict, Field

from studio.drivers.watchdog import Watchdog
from studio.spatial import FloatArray


class DriverStatus(enum.Enum):
    """Where a driver is in its lifecycle."""

    IDLE = "idle"
    CONFIGURED = "configured"
    RUNNING = "running"
    STOPPED = "stopped"
    FAULT = "fault"


class JointReading(NamedTuple):
    """One reading of a robot's joints (immutable; a named tuple: made every tick, and a
    tuple is made in a fraction of a frozen dataclass's time).

    Attributes:
        q: joint positions (n,) [rad or m] (as measured: with the sensor noise, if any).
        qdot: joint velocities (n,) [rad/s or m/s].
        stamp: the robot's time of the reading [s].
        status: the driver's status at the reading.
    """

    q: FloatArray
    qdot: FloatArray
    stamp: float
    status: DriverStatus


@dataclass(frozen=True)
class DriverFault:
    """A fault of a robot's driver, as the application reports it.

    Attributes:
        robot: the robot's name in the scene.
        driver: the driver's type name.
        message: what happened.
        time: the robot's time of the fault [s].
    """

    robot: str
    driver: str
    message: str
    time: float

    @property
    def source(self) -> str:
        """The event source the skills see: ``driver:ROBOT``."""
        return f"driver:{self.robot}"

    def to_dict(self) -> dict[str, Any]:
        return {"robot": self.robot, "driver": self.driver, "message": self.message,
                "time": self.time}


@dataclass
class DriverSetup:
    """What a driver is configured with: the robot of the scene and the control period.

    Attributes:
        robot: the robot's name in the scene.
        model: its model as the project names it (short name or URDF path).
        project_dir: where relative URDF paths are resolved (None: the working directory).
        joint_names: the controlled joints, in the order of ``q``.
        q0: initial joint positions (n,).
        lower, upper: joint position limits (n,) (±inf: none).
        velocity_limit: joint velocity limits (n,) (inf: none).
        T_world_base: the robot's base pose in the world.
        period_s: the control period [s].
        objects: the scene's objects (:class:`~studio.scene.objects.SceneObject`: pose and
            shapes), for simulators that place them.
    """

    robot: str
    model: str
    project_dir: Path | None
    joint_names: list[str]
    q0: FloatArray
    lower: FloatArray
    upper: FloatArray
    velocity_limit: FloatArray
    T_world_base: pin.SE3
    period_s: float
    objects: list[Any] = field(default_factory=list)


class DriverOptions(BaseModel):
    """Options every driver takes (a driver's own options model extends this one)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    watchdog_ticks: int = Field(
        default=10, ge=1, le=100_000,
        description="servo ticks in a row without a new command after which the driver "
        "stops the robot and faults",
    )


class RobotDriver(ABC):
    """One robot behind the engine's robot interface (see the module docstring).

    A subclass names itself (``type_name``), gives its options model (``Options``, a
    :class:`DriverOptions`) and implements :meth:`_configure`, :meth:`_command`,
    :meth:`_hold` and :meth:`read`; a simulated one also :meth:`advance`.
    """

    #: the name projects use in ``driver:``
    type_name: ClassVar[str] = ""
    #: the options model; unknown or invalid options are refused with its messages
    Options: ClassVar[type[DriverOptions]] = DriverOptions
    #: whether the robot moves on when the loop calls :meth:`advance` (a simulation)
    lockstep: ClassVar[bool] = True

    def __init__(self, options: DriverOptions | None = None) -> None:
        self.options = options if options is not None else self.Options()
        self.status = DriverStatus.IDLE
        self.fault_message = ""
        self.fault_time = 0.0
        self.watchdog = Watchdog(self.options.watchdog_ticks)
        self.setup: DriverSetup | None = None

    # ---------------------------------------------------------------------- lifecycle
    def configure(self, setup: DriverSetup) -> None:
        """Load the robot's model or connect to it (status ``configured``).

        Raises:
            ValueError: the robot cannot be driven (the message says why).
        """
        self.setup = setup
        self._configure(setup)
        self.status = DriverStatus.CONFIGURED

    def start(self) -> None:
        """Take commands from now (status ``running``; a fault is cleared)."""
        if self.status is DriverStatus.IDLE:
            raise ValueError(f"{self.type_name} driver: configure() before start()")
        self.fault_message = ""
        self.watchdog.reset()
        self.status = DriverStatus.RUNNING

    def stop(self) -> None:
        """Stop the robot (it holds where it is) and take no more commands."""
        self._hold()
        if self.status is not DriverStatus.FAULT:
            self.status = DriverStatus.STOPPED

    def fault(self, message: str, time: float) -> None:
        """Stop the robot and latch the status ``fault`` (the first message is kept)."""
        self._hold()
        if self.status is not DriverStatus.FAULT:
            self.status = DriverStatus.FAULT
            self.fault_message = message
            self.fault_time = time

    # ----------------------------------------------------------------------- commands
    def write(self, qdot_desired: FloatArray) -> None:
        """Command the joint velocities ``q̇d`` (n,) [rad/s or m/s]; ignored unless running."""
        self.watchdog.feed()
        if self.status is DriverStatus.RUNNING:
            self._command(qdot_desired)

    def hold(self) -> None:
        """Stand still now (zero velocity command) without leaving ``running``."""
        self._hold()

    def servo_tick(self, time: float) -> None:
        """One tick of the robot's servo clock: the watchdog counts it and faults the
        driver at ``watchdog_ticks`` ticks in a row without a new command."""
        if self.watchdog.servo_tick() and self.status is DriverStatus.RUNNING:
            self.fault(f"watchdog: {self.watchdog.missed} servo ticks without a command "
                       f"(limit {self.watchdog.limit}); the robot was stopped", time)

    def step(self, qdot_desired: FloatArray, dt: float) -> JointReading:
        """One control tick of this robot alone: :meth:`write` ``q̇d``, :meth:`advance` by
        ``dt`` [s] if lockstep, then :meth:`read` (what :class:`~studio.drivers.stack.
        RobotDrivers` does for a lone robot; a driver may do it in fewer calls)."""
        self.write(qdot_desired)
        if self.lockstep:
            self.advance(dt)
        return self.read()

    def advance(self, dt: float) -> None:  # noqa: B027 - a hardware driver has nothing to do
        """Move the simulation on by ``dt`` [s] (lockstep drivers); a hardware robot moves
        on its own clock and ignores this."""

    @abstractmethod
    def read(self) -> JointReading:
        """The robot's current joint state."""

    # ------------------------------------------------------------------ for subclasses
    @abstractmethod
    def _configure(self, setup: DriverSetup) -> None:
        """Load or connect (see :meth:`configure`)."""

    @abstractmethod
    def _command(self, qdot_desired: FloatArray) -> None:
        """Take a new velocity command (running only)."""

    @abstractmethod
    def _hold(self) -> None:
        """Command zero velocity: the robot stands where it is."""

    # ------------------------------------------------------------------------- report
    def saturations(self) -> dict[str, Any]:
        """Counts of limited commands per joint (``velocity``, ``position``: arrays (n,))."""
        n = len(self.setup.joint_names) if self.setup is not None else 0
        zeros = np.zeros(n, dtype=np.int64)
        return {"velocity": zeros, "position": zeros.copy()}

    def report(self) -> dict[str, Any]:
        """The driver's state for a run's report (JSON-ready)."""
        return {"type": self.type_name, "status": self.status.value,
                "fault": self.fault_message or None,
                "fault_time": self.fault_time if self.fault_message else None}
