"""The project file format (``PROJECT_DIR/project.yaml``), as pydantic models.

A first, deliberately simple format that mirrors the manual's configuration calls: robots
and objects, object frames, virtual kinematic chains, constraint-controllers, one solver.
Units are SI (m, rad, s); poses are ``{xyz: [x, y, z], rpy: [roll, pitch, yaw]}``.
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

FORMAT_VERSION = 1


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Pose(_Strict):
    """A pose: translation ``xyz`` [m] and URDF roll-pitch-yaw ``rpy`` [rad]."""

    xyz: list[float] = Field(default_factory=lambda: [0.0, 0.0, 0.0], min_length=3, max_length=3)
    rpy: list[float] = Field(default_factory=lambda: [0.0, 0.0, 0.0], min_length=3, max_length=3)

    @field_validator("xyz", "rpy")
    @classmethod
    def _finite(cls, value: list[float]) -> list[float]:
        if not all(math.isfinite(v) for v in value):
            raise ValueError("must be finite numbers")
        return value


class RobotSpec(_Strict):
    """A robot: a model by short name (``panda``, ``ur5``) or URDF path, and its base pose."""

    name: str = Field(min_length=1)
    model: str = Field(min_length=1, description="short name (panda, ur5, ...) or URDF path")
    base: Pose = Field(default_factory=Pose)
    q: list[float] | None = Field(default=None, description="initial joint positions [rad, m]")


class ObjectSpec(_Strict):
    """An object: a ready one (``table``, ``barrel``, ``sphere``, ``box``) and its pose."""

    name: str = Field(min_length=1)
    model: str = Field(min_length=1, description="table, barrel, sphere or box")
    base: Pose = Field(default_factory=Pose)
    parameters: dict[str, Any] = Field(
        default_factory=dict, description="size/height/radius of the ready object [m]"
    )


class ObjectFrameSpec(_Strict):
    """An object frame on a segment (link or frame) of a robot or object."""

    name: str = Field(min_length=1)
    body: str = Field(min_length=1, description="robot or object carrying the frame")
    segment: str = Field(min_length=1, description="link or segment of that body")
    offset: Pose = Field(default_factory=Pose)


class VKCSpec(_Strict):
    """A virtual kinematic chain from object frame ``o1`` to ``o2``."""

    name: str = Field(min_length=1)
    o1: str
    o2: str
    chain: str = Field(default="cartesian", description="a ready chain of studio.tasks.library")
    parameters: dict[str, float] = Field(default_factory=dict)
    initial: list[float] | None = None


class CCSpec(_Strict):
    """A constraint-controller on a VKC's feature coordinates and/or joints."""

    name: str = Field(min_length=1)
    vkc: str | None = None
    o1: str | None = None
    o2: str | None = None
    priority: int = Field(default=1, ge=1)
    outputs: list[str] | None = None
    kp: float | list[float] = 1.0
    weights: float | list[float] = 1.0
    max_error: float | list[float] | None = None
    active: bool = Field(default=False, description="Wy_global = 1 from the start")
    trajectory: dict[str, Any] | None = Field(
        default=None, description="trajectory generator: {type: line, start: [...], ...}"
    )


class SolverSpec(_Strict):
    """The priority solver."""

    name: str = "Solver"
    type: Literal["wdls"] = "wdls"
    options: dict[str, Any] = Field(default_factory=dict)


class ProjectSpec(_Strict):
    """A whole project file."""

    format: int = FORMAT_VERSION
    name: str = Field(min_length=1)
    description: str = ""
    rate_hz: float = Field(default=500.0, gt=0)
    robots: list[RobotSpec] = Field(default_factory=list)
    objects: list[ObjectSpec] = Field(default_factory=list)
    object_frames: list[ObjectFrameSpec] = Field(default_factory=list)
    virtual_kinematic_chains: list[VKCSpec] = Field(default_factory=list)
    constraint_controllers: list[CCSpec] = Field(default_factory=list)
    solver: SolverSpec = Field(default_factory=SolverSpec)
