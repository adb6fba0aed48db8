"""Configuration stages, the configuration error and the joint-limit settings."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

import numpy as np

from studio.scene.scene import Scene, joint_column
from studio.solvers.limits import JointLimits
from studio.spatial import FloatArray
from studio.tasks.trajectories import TrajectoryGenerator
from studio.tasks.vkc import ChainDefinition


class Stage(IntEnum):
    """Configuration stages, in the manual's order."""

    ROBOTS = 0
    OBJECT_FRAMES = 1
    VKCS = 2
    CCS = 3
    SOLVER = 4
    CONFIGURED = 5


STAGE_WORDS = {
    Stage.ROBOTS: "robots and objects",
    Stage.OBJECT_FRAMES: "object frames",
    Stage.VKCS: "virtual kinematic chains",
    Stage.CCS: "constraint-controllers",
    Stage.SOLVER: "the solver",
    Stage.CONFIGURED: "configure()",
}


@dataclass
class VKCCall:
    """The arguments a VKC was added with (to rebuild it when the scene changes)."""

    o1: str
    o2: str
    chain: str | ChainDefinition = "cartesian"
    initial: Sequence[float] | None = None
    parameters: dict[str, float] = field(default_factory=dict)


@dataclass
class CCCall:
    """The arguments a CC was added with (to rebuild it when its VKC or the joints change)."""

    o1: str | None
    o2: str | None
    vkc: str | None
    priority: int
    outputs: Sequence[str] | None = None
    kp: float | Sequence[float] = 1.0
    weights: float | Sequence[float] = 1.0
    active: bool = False
    trajectory: TrajectoryGenerator | None = None
    max_error: float | Sequence[float] | None = None
    ranges: Mapping[str, tuple[float | None, float | None]] | None = None

    def options(self) -> dict[str, Any]:
        """The keyword arguments of ``add_constraint_controller`` after the positional ones."""
        return {"outputs": self.outputs, "kp": self.kp, "weights": self.weights,
                "active": self.active, "trajectory": self.trajectory,
                "max_error": self.max_error, "ranges": self.ranges}


class ConfigurationError(ValueError):
    """A configuration call or an edit is invalid (unknown name, duplicate, wrong order)."""


@dataclass
class JointLimitOverride:
    """Changes of one joint's limits (None: as for all joints). ``enabled=False`` drops the
    joint's position limits; its velocity limit stays (``velocity=inf`` drops that too).
    """

    enabled: bool | None = None
    margin: float | None = None
    gain: float | None = None
    lower: float | None = None
    upper: float | None = None
    velocity: float | None = None


@dataclass
class JointLimitSettings:
    """Joint limits the QP solvers enforce: position limits as velocity bounds
    ``gain (lower + margin − q) ≤ q̇ ≤ gain (upper − margin − q)`` intersected with the
    velocity limits; the URDF's limits unless overridden per joint (``Robot.joint`` or a
    unique bare joint name). ``enabled=False`` passes no bounds at all. Solvers without
    bounds (``wdls``) get none.
    """

    enabled: bool = True
    margin: float = 0.02
    gain: float = 10.0
    overrides: dict[str, JointLimitOverride] = field(default_factory=dict)


def make_joint_limits(scene: Scene, settings: JointLimitSettings) -> JointLimits | None:
    """The joint limits of ``settings`` for the stacked joints of ``scene`` (overrides
    applied); None when the settings switch them off."""
    if not settings.enabled:
        return None
    names = scene.joint_names()
    n = len(names)
    lower = scene.stacked("lower").copy()
    upper = scene.stacked("upper").copy()
    velocity = scene.stacked("velocity_limit").copy()
    margin = np.full(n, float(settings.margin))
    gain = np.full(n, float(settings.gain))
    enabled = np.ones(n, dtype=bool)
    for joint, override in settings.overrides.items():
        column = joint_column(joint, names)
        if column is None:
            raise ConfigurationError(
                f"joint_limits: unknown joint {joint!r} (joints: {', '.join(names)})"
            )
        for values, given in ((lower, override.lower), (upper, override.upper),
                              (velocity, override.velocity), (margin, override.margin),
                              (gain, override.gain)):
            if given is not None:
                values[column] = given
        if override.enabled is not None:
            enabled[column] = override.enabled
        if lower[column] > upper[column]:
            raise ConfigurationError(
                f"joint_limits: joint {joint!r} has lower {lower[column]} > upper "
                f"{upper[column]}"
            )
    try:
        return JointLimits(lower, upper, velocity, margin=margin, gain=gain, enabled=enabled)
    except ValueError as error:
        raise ConfigurationError(f"joint_limits: {error}") from error


def joint_angular(scene: Scene) -> FloatArray:
    """Per stacked joint: 1 for a revolute joint (its errors are wrapped), else 0."""
    flags: list[float] = []
    for robot in scene.robots.values():
        for joint_id in range(1, robot.model.njoints):
            shortname = robot.model.joints[joint_id].shortname()
            flags.append(1.0 if "JointModelR" in shortname else 0.0)
    return np.array(flags)
