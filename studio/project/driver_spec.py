"""A robot's ``driver:`` in the project file: a driver name or ``{type: ..., options}``
(docs/drivers.md), checked against the drivers the engine knows (built-in and plug-ins)."""

from __future__ import annotations

import math
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

from studio.drivers.registry import DriverChoice
from studio.project.bounds import MAX_TEXT_CHARS, Name

__all__ = ["DriverSpec", "driver_value", "known_driver"]


class DriverSpec(BaseModel):
    """A robot's driver with options: ``{type: mujoco, command_delay: 0.004, ...}``; the
    options are the driver's own (docs/drivers.md), checked against it."""

    model_config = ConfigDict(extra="allow", str_max_length=MAX_TEXT_CHARS, allow_inf_nan=False)

    type: Name = Field(description="the driver: kinematic, mujoco or a plug-in's name")

    @model_validator(mode="after")
    def _scalar_options(self) -> DriverSpec:
        for key, value in (self.model_extra or {}).items():
            if not isinstance(value, bool | int | float | str) or (
                    isinstance(value, float) and not math.isfinite(value)):
                raise ValueError(f"driver option {key!r} must be a finite number, a "
                                 "boolean or a text")
        return self

    def choice_value(self) -> dict[str, Any]:
        """``{type: ..., option: value, ...}``, as :class:`~studio.drivers.DriverChoice`
        takes it."""
        return {"type": self.type, **(self.model_extra or {})}


def driver_value(driver: str | DriverSpec | None) -> str | dict[str, Any] | None:
    """A robot spec's ``driver`` as the application's ``add_robot(driver=...)`` takes it."""
    return driver.choice_value() if isinstance(driver, DriverSpec) else driver


def known_driver(value: Any) -> Any:
    """``value`` unchanged if it is a driver name or ``{type, options}`` the registry knows
    (else a ValueError naming the drivers or the driver's options); other shapes are left
    to the field's type check."""
    if isinstance(value, str | dict):
        DriverChoice.parse(value)
    return value
