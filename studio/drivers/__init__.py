"""The robot interface: drivers between the engine and its robots (docs/drivers.md).

``kinematic`` (the default, an ideal velocity integrator), ``mujoco`` (the robot's
dynamics in MuJoCo, extra ``sim``) and plug-ins of the entry point group
``itasc_studio.drivers``.
"""

from studio.drivers.base import (
    DriverFault,
    DriverOptions,
    DriverSetup,
    DriverStatus,
    JointReading,
    RobotDriver,
)
from studio.drivers.registry import (
    DEFAULT_DRIVER,
    ENTRY_POINT_GROUP,
    DriverChoice,
    driver_class,
    driver_names,
)
from studio.drivers.stack import RobotDrivers
from studio.drivers.watchdog import ServoThread, Watchdog

__all__ = [
    "DEFAULT_DRIVER",
    "ENTRY_POINT_GROUP",
    "DriverChoice",
    "DriverFault",
    "DriverOptions",
    "DriverSetup",
    "DriverStatus",
    "JointReading",
    "RobotDriver",
    "RobotDrivers",
    "ServoThread",
    "Watchdog",
    "driver_class",
    "driver_names",
]
