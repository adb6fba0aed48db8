"""Which drivers exist: the built-in ones and the plug-ins of the entry point group
``itasc_studio.drivers``, and how a project's ``driver:`` value becomes a driver.

A project names a robot's driver by type (``driver: mujoco``) or gives a mapping with
``type:`` and the driver's options (``driver: {type: mujoco, command_delay: 0.004}``); no
``driver`` is ``kinematic``. A plug-in is a distribution that declares, in its
``pyproject.toml``::

    [project.entry-points."itasc_studio.drivers"]
    my_arm = "my_lab.arm:MyArmDriver"

where ``MyArmDriver`` subclasses :class:`~studio.drivers.base.RobotDriver`
(docs/drivers.md). A plug-in cannot take a built-in driver's name.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any

from pydantic import ValidationError

from studio.drivers.base import DriverOptions, RobotDriver

#: the entry point group of driver plug-ins
ENTRY_POINT_GROUP = "itasc_studio.drivers"
#: the driver of a robot whose project names none
DEFAULT_DRIVER = "kinematic"
#: the built-in drivers: type name -> "module:class" (imported when first used)
BUILTIN_DRIVERS: dict[str, str] = {
    "kinematic": "studio.drivers.kinematic:KinematicDriver",
    "mujoco": "studio.drivers.mujoco_driver:MujocoDriver",
}


def _plugins() -> dict[str, metadata.EntryPoint]:
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)
            if ep.name not in BUILTIN_DRIVERS}


def driver_names() -> list[str]:
    """Every driver's type name: the built-in ones, then the plug-ins (sorted)."""
    return [*BUILTIN_DRIVERS, *sorted(_plugins())]


def driver_class(name: str) -> type[RobotDriver]:
    """The driver class of type ``name``.

    Raises:
        ValueError: no driver of that name, or a plug-in that is not a RobotDriver.
    """
    target = BUILTIN_DRIVERS.get(name)
    if target is not None:
        module, _, attribute = target.partition(":")
        loaded: Any = getattr(importlib.import_module(module), attribute)
    else:
        plugin = _plugins().get(name)
        if plugin is None:
            raise ValueError(f"unknown driver {name!r} (drivers: {', '.join(driver_names())})")
        try:
            loaded = plugin.load()
        except Exception as error:  # a broken plug-in must say which one
            raise ValueError(f"driver plug-in {name!r} ({plugin.value}) failed to load: "
                             f"{error}") from error
    if not (isinstance(loaded, type) and issubclass(loaded, RobotDriver)):
        raise ValueError(f"driver {name!r} ({target or _plugins()[name].value}) is not a "
                         "subclass of studio.drivers.RobotDriver")
    return loaded


@dataclass(frozen=True)
class DriverChoice:
    """A robot's driver as a project gives it: its type and its options (checked)."""

    type: str = DEFAULT_DRIVER
    options: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def parse(cls, value: str | Mapping[str, Any] | DriverChoice | None) -> DriverChoice:
        """``None``, a type name or ``{type: ..., option: value, ...}``, checked against
        the driver's options.

        Raises:
            ValueError: unknown driver or invalid options (the message names them).
        """
        if isinstance(value, DriverChoice):
            return value
        if value is None:
            return cls()
        if isinstance(value, str):
            choice = cls(value, {})
        else:
            options = dict(value)
            kind = options.pop("type", None)
            if not isinstance(kind, str) or not kind:
                raise ValueError("a driver mapping needs a 'type' (drivers: "
                                 f"{', '.join(driver_names())})")
            choice = cls(kind, options)
        choice.checked_options()
        return choice

    def checked_options(self) -> DriverOptions:
        """The options as the driver's options model.

        Raises:
            ValueError: unknown driver, unknown or invalid options.
        """
        options_model = driver_class(self.type).Options
        try:
            return options_model.model_validate(dict(self.options))
        except ValidationError as error:
            problems = "; ".join(
                f"{'.'.join(str(p) for p in e['loc']) or 'options'}: {e['msg']}"
                for e in error.errors())
            known = ", ".join(options_model.model_fields)
            raise ValueError(f"driver {self.type!r}: {problems} (options: {known})") from None

    def make(self) -> RobotDriver:
        """A new, unconfigured driver."""
        return driver_class(self.type)(self.checked_options())
