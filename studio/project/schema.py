"""The project file format (``PROJECT_DIR/project.yaml``, ``format: 1``), as pydantic models.

The format mirrors the manual's configuration calls: robots and objects, object frames,
virtual kinematic chains, constraint-controllers, one solver; tasks imported from task
packages (``tasks:``, expanded into a VKC and its CCs when the project is built) and the
folder of the skill files (``skills:``, whose format belongs to :mod:`studio.skills`).
Units are SI (m, rad, s); poses are ``{xyz: [x, y, z], rpy: [roll, pitch, yaw]}``.
These models are the only definition of the format: ``itasc-studio schema`` prints their
JSON Schema, and :mod:`studio.project.validation` adds the checks that need the scene.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from studio.project.bounds import (
    FEW,
    MANY,
    MAX_ITEMS,
    MAX_MAGNITUDE,
    MAX_RATE_HZ,
    MAX_TEXT_CHARS,
    Data,
    Name,
    Real,
    check_gain,
)
from studio.project.driver_spec import DriverSpec, known_driver
from studio.project.paths import ProjectPath, is_path_like, path_problem

FORMAT_VERSION = 1


class _Strict(BaseModel):
    # bounds of every value: studio.project.bounds (numbers finite unless a field says so)
    model_config = ConfigDict(extra="forbid", str_max_length=MAX_TEXT_CHARS, allow_inf_nan=False)


class Pose(_Strict):
    """A pose: translation ``xyz`` [m] and URDF roll-pitch-yaw ``rpy`` [rad]."""

    xyz: list[float] = Field(default_factory=lambda: [0.0, 0.0, 0.0], min_length=3, max_length=3)
    rpy: list[float] = Field(default_factory=lambda: [0.0, 0.0, 0.0], min_length=3, max_length=3)

    @field_validator("xyz", "rpy")
    @classmethod
    def _finite(cls, value: list[float]) -> list[float]:
        if not all(math.isfinite(v) and abs(v) <= MAX_MAGNITUDE for v in value):
            raise ValueError(f"must be finite numbers within ±{MAX_MAGNITUDE:g}")
        return value


class RobotSpec(_Strict):
    """A robot: a model by short name (``panda``, ``ur5``) or URDF path, and its base pose."""

    name: Name
    model: str = Field(min_length=1, description="a model of `itasc-studio robots` (panda, "
                       "ur5, xarm7, pr2, ...) or a URDF path in the project")
    base: Pose = Field(default_factory=Pose)
    driver: Name | DriverSpec | None = Field(
        default=None,
        description="the robot's driver (default kinematic: an ideal velocity integrator; "
        "mujoco: its dynamics in MuJoCo; or a plug-in's name), or {type: ..., options} "
        "(docs/drivers.md)",
    )

    @field_validator("driver", mode="before")
    @classmethod
    def _known_driver(cls, value: Any) -> Any:
        return known_driver(value)

    @field_validator("model")
    @classmethod
    def _model_inside(cls, value: str) -> str:
        problem = path_problem(value) if is_path_like(value) else None
        if problem is not None:
            raise ValueError(problem)
        return value

    @field_validator("joint_weights")
    @classmethod
    def _positive_weights(
        cls, value: float | list[float] | dict[str, float] | None
    ) -> float | list[float] | dict[str, float] | None:
        if value is None:
            return value
        values = list(value.values()) if isinstance(value, dict) else (
            value if isinstance(value, list) else [value]
        )
        if not values:
            raise ValueError("must be a number, a non-empty list or a {joint: weight} map")
        for v in values:
            if not (math.isfinite(v) and v > 0):
                raise ValueError(
                    f"joint weights must be finite and > 0 (lock a joint with "
                    f"locked_joints instead), got {v}"
                )
        return value

    q: Annotated[list[Real], MANY] | None = Field(
        default=None, description="initial joint positions [rad, m]"
    )
    joint_weights: Annotated[Real | list[Real] | dict[Name, Real], FEW] | None = Field(
        default=None,
        description="joint weights Wq (cost: larger = the joint moves less; finite, > 0): "
        "one for all joints, one per joint in order, or {joint: weight}; default 1",
    )
    locked_joints: Annotated[list[Name], FEW] = Field(
        default_factory=list,
        description="joints that do not move (the limit Wq → ∞: WDLS drops them exactly, "
        "the QP solvers bound their velocity to 0)",
    )
    uncertainty: UncertaintySpec | None = Field(
        default=None,
        description="uncertain base pose: coordinates χu estimated by an EKF from simulated "
        "sensors; the robot is simulated at the truth, controlled at the estimate "
        "(docs/estimation.md)",
    )


class UncertaintyCoordinateSpec(_Strict):
    """One uncertainty coordinate: a translation of the body's base along a world axis, or
    its yaw about the world z axis through the base origin."""

    name: Name = Field(description="the coordinate's name on the body (x)")
    axis: Literal["x", "y", "z", "yaw"] = Field(
        description="world axis of the translation, or yaw: a rotation about the world z "
        "axis through the base origin"
    )
    initial: float = Field(
        default=0.0, allow_inf_nan=False, description="initial estimate [m, rad]"
    )
    sigma: float = Field(
        default=0.01, ge=0, allow_inf_nan=False, description="initial σ [m, rad]"
    )
    process: Literal["constant", "constant_velocity"] = "constant"
    process_noise: float = Field(
        default=0.0, ge=0, allow_inf_nan=False,
        description="random walk [m/√s] (constant) or acceleration noise [m/s^1.5]",
    )
    velocity: float = Field(default=0.0, allow_inf_nan=False, description="initial rate [m/s]")
    velocity_sigma: float = Field(default=0.0, ge=0, allow_inf_nan=False)


class LaserSensorSpec(_Strict):
    """A simulated laser distance sensor on an object frame (beam along the frame's +z)."""

    name: Name
    type: Literal["laser_distance"] = "laser_distance"
    frame: Name = Field(description="the laser's object frame")
    sigma: float = Field(default=0.001, ge=0, allow_inf_nan=False, description="noise σ [m]")
    rate_hz: float = Field(default=100.0, gt=0, allow_inf_nan=False)
    dropout: float = Field(default=0.0, ge=0, lt=1, description="probability of a lost reading")
    max_range: float = Field(default=2.0, gt=0, allow_inf_nan=False, description="[m]")
    seed: int = 0


class UncertaintySpec(_Strict):
    """Uncertain pose of an object or robot base: coordinates χu, the simulation's truth,
    the sensors."""

    coordinates: Annotated[list[UncertaintyCoordinateSpec], FEW] = Field(min_length=1)
    truth: Annotated[dict[str, float], FEW] = Field(
        default_factory=dict,
        description="simulation only: the true value [m] of each coordinate (default: its "
        "initial estimate)",
    )
    truth_velocity: Annotated[dict[str, float], FEW] = Field(
        default_factory=dict, description="simulation only: true constant rates [m/s]"
    )
    sensors: Annotated[list[LaserSensorSpec], FEW] = Field(
        default_factory=list, description="simulated sensors whose readings correct χu"
    )


class ObjectSpec(_Strict):
    """An object: a ready one (``table``, ``barrel``, ``sphere``, ``box``) and its pose."""

    name: Name
    model: str = Field(min_length=1, description="table, barrel, sphere or box")

    @field_validator("model")
    @classmethod
    def _model_inside(cls, value: str) -> str:  # a mesh or URDF file stays in the project
        problem = path_problem(value) if is_path_like(value) else None
        if problem is not None:
            raise ValueError(problem)
        return value

    base: Pose = Field(default_factory=Pose)
    parameters: Data = Field(
        default_factory=dict, description="size/height/radius of the ready object [m]"
    )
    motion: Data | None = Field(
        default=None,
        description="known motion of the base position: a trajectory (3 values) added to "
        "base.xyz over time, e.g. {type: circle, center: [0, 0, 0], ...}",
    )
    uncertainty: UncertaintySpec | None = Field(
        default=None,
        description="uncertain base position: coordinates χu estimated by an EKF from "
        "simulated sensors (docs/estimation.md)",
    )


class ObjectFrameSpec(_Strict):
    """An object frame on a segment (link or frame) of a robot or object."""

    name: Name
    body: Name = Field(description="robot or object carrying the frame")
    segment: Name = Field(description="link or segment of that body")
    offset: Pose = Field(default_factory=Pose)


#: The ``chain`` of a VKC that defines its own joint list (``joints``).
CUSTOM_CHAIN = "custom"


class VirtualJointSpec(_Strict):
    """One 1-DOF virtual joint of a custom chain: its value is a feature coordinate χf.

    The joint's frame is the previous joint's frame (or o1) moved by ``T_before``; the
    joint then translates along, or rotates about, ``axis`` of that frame.
    """

    name: Name = Field(description="the feature coordinate's name (x, theta, d)")
    kind: Literal["translation", "rotation"] = Field(
        description="translation: the value is a length [m]; rotation: an angle [rad]"
    )
    axis: Literal["x", "y", "z", "-x", "-y", "-z"] = Field(
        description="axis of the joint's frame it moves along or turns about"
    )
    T_before: Pose | None = Field(
        default=None,
        description="fixed offset from the previous joint's frame (or o1) to this joint: "
        "xyz [m], rpy [rad] (omitted: none)",
    )


class VKCSpec(_Strict):
    """A virtual kinematic chain from object frame ``o1`` to ``o2``.

    Either a ready chain (``chain``: a name of studio.tasks.library, with its
    ``parameters``) or a custom chain: ``joints`` (at least 6, o1 → o2) and an optional
    ``tip`` offset, with ``chain: custom`` (``chain`` omitted means custom too).
    """

    name: Name
    o1: Name
    o2: Name
    chain: str = Field(
        default="cartesian",
        description="a ready chain of studio.tasks.library, or custom (with joints); "
        "default: cartesian, or custom when joints are given",
    )
    parameters: Annotated[dict[Name, Real], FEW] = Field(
        default_factory=dict, description="parameters of the ready chain (radius [m])"
    )
    joints: Annotated[list[VirtualJointSpec], FEW] | None = Field(
        default=None,
        description="the virtual joints of a custom chain in order from o1 to o2 (at least "
        "6); their values are the feature coordinates χf [m or rad]",
    )
    tip: Pose | None = Field(
        default=None,
        description="custom chain: fixed offset from the last joint's frame to o2: xyz [m], "
        "rpy [rad]",
    )
    initial: Annotated[list[Real], MANY] | None = Field(
        default=None,
        description="initial guess of the feature coordinates χf [m, rad]",
    )

    @model_validator(mode="before")
    @classmethod
    def _custom_when_joints(cls, data: Any) -> Any:
        """``joints`` without ``chain``: the chain is ``custom``."""
        if isinstance(data, dict) and data.get("joints") is not None and "chain" not in data:
            return {**data, "chain": CUSTOM_CHAIN}
        return data


class CCSpec(_Strict):
    """A constraint-controller on a VKC's feature coordinates and/or joints."""

    # NaN and infinities reach the validators below, which say what is wrong with them
    model_config = ConfigDict(extra="forbid", str_max_length=MAX_TEXT_CHARS, allow_inf_nan=True)

    name: Name
    vkc: Name | None = None
    o1: Name | None = None
    o2: Name | None = None
    priority: int = Field(default=1, ge=1, le=MAX_ITEMS)
    outputs: Annotated[list[str], FEW] | None = None
    kp: Annotated[float | list[float], FEW] = 1.0
    weights: Annotated[float | list[float], FEW] = 1.0
    max_error: Annotated[float | list[float], FEW] | None = None
    active: bool = Field(default=False, description="Wy_global = 1 from the start")
    trajectory: Data | None = Field(
        default=None, description="trajectory generator: {type: line, start: [...], ...}"
    )
    ranges: Annotated[dict[str, Annotated[list[float | None], FEW]], FEW] | None = Field(
        default=None,
        description="range outputs {output: [ymin, ymax]} (null = open side): "
        "ymin ≤ y ≤ ymax instead of tracking yd",
    )
    control_law: Data | None = Field(
        default=None,
        description="instead of ẏd + Kp e: {type: pd, kd: [-], filter_time: [s]} for "
        "ẏd + Kp e + Kd (ẏd − v), v the low-pass filtered output rate",
    )

    @field_validator("kp", "weights", "max_error")
    @classmethod
    def _non_negative(cls, value: float | list[float] | None) -> float | list[float] | None:
        if value is None:
            return value
        values = value if isinstance(value, list) else [value]
        if not values:
            raise ValueError("must be a number or a non-empty list of numbers")
        for v in values:
            check_gain(v)
        return value

    @field_validator("ranges")
    @classmethod
    def _valid_ranges(
        cls, value: dict[str, list[float | None]] | None
    ) -> dict[str, list[float | None]] | None:
        if value is None:
            return value
        for output, bounds in value.items():
            if len(bounds) != 2:
                raise ValueError(f"range of {output!r} must be [ymin, ymax], got {bounds}")
            low, high = bounds
            if low is None and high is None:
                raise ValueError(f"range of {output!r} is open on both sides ([null, null])")
            if any(v is not None and not math.isfinite(v) for v in bounds):
                raise ValueError(f"range of {output!r} must hold numbers or null, got {bounds}")
            if low is not None and high is not None and low > high:
                raise ValueError(f"range of {output!r}: ymin {low} > ymax {high}")
        return value

    @model_validator(mode="after")
    def _ranges_are_outputs(self) -> CCSpec:
        if self.ranges and self.outputs is not None:
            unknown = [output for output in self.ranges if output not in self.outputs]
            if unknown:
                raise ValueError(
                    f"ranges: {', '.join(map(repr, unknown))} not among the outputs "
                    f"({', '.join(self.outputs)})"
                )
        return self


#: Solver types a project may name (``studio.application.SOLVERS``).
SolverType = Literal["wdls", "weighted_qp", "cascade_qp"]
SOLVER_TYPES: tuple[str, ...] = ("wdls", "weighted_qp", "cascade_qp")


class JointLimitOverride(_Strict):
    """Per-joint changes of the joint limits the QP solvers enforce (omitted: as for all)."""

    enabled: bool | None = Field(
        default=None, description="false: no position bounds for this joint (velocity stays)"
    )
    margin: float | None = Field(default=None, ge=0, description="[rad or m] inside the limit")
    gain: float | None = Field(default=None, gt=0, description="[1/s] of the position bound")
    lower: float | None = Field(default=None, description="position limit instead of the URDF's")
    upper: float | None = Field(default=None, description="position limit instead of the URDF's")
    velocity: float | None = Field(
        default=None, gt=0, allow_inf_nan=True,
        description="velocity limit instead of the URDF's [rad/s or m/s]; "
        ".inf: none",
    )

    @model_validator(mode="after")
    def _ordered(self) -> JointLimitOverride:
        if self.lower is not None and self.upper is not None and self.lower > self.upper:
            raise ValueError(f"lower {self.lower} > upper {self.upper}")
        return self


class JointLimitsSpec(_Strict):
    """Joint position limits (as velocity bounds) and velocity limits from the URDF.

    Enforced by the QP solvers (``weighted_qp``, ``cascade_qp``); ``wdls`` cannot.
    """

    enabled: bool = True
    margin: float = Field(default=0.02, ge=0, description="[rad or m] kept from each limit")
    gain: float = Field(default=10.0, gt=0, description="[1/s]: q̇ ≤ gain (upper − margin − q)")
    overrides: Annotated[dict[str, JointLimitOverride], FEW] = Field(
        default_factory=dict, description="per joint (Robot.joint or a unique joint name)"
    )


class SolverSpec(_Strict):
    """The priority solver."""

    name: str = "Solver"
    type: SolverType = "wdls"
    options: Data = Field(default_factory=dict)
    joint_limits: JointLimitsSpec = Field(default_factory=JointLimitsSpec)


class CollisionPairSpec(_Strict):
    """A collision pair kept apart by a distance constraint (docs/collisions.md)."""

    name: str = Field(min_length=1)
    body1: str = Field(min_length=1, description="a robot")
    link1: str | None = Field(default=None, description="one of its links; none: all")
    body2: str = Field(min_length=1, description="an object, another robot or body1 (self)")
    link2: str | None = Field(default=None, description="one of its links; none: all")
    d_s: float = Field(default=0.03, ge=0, allow_inf_nan=False, description="safety distance [m]")
    d_i: float = Field(default=0.10, gt=0, allow_inf_nan=False,
                       description="influence distance [m] (> d_s)")
    priority: int = Field(default=1, ge=1)
    xi: float = Field(default=0.5, gt=0, allow_inf_nan=False,
                      description="approach speed allowed at d_i [m/s]")
    allow: Annotated[list[tuple[str, str]], FEW] = Field(
        default_factory=list, description="self pairs: link couples not checked"
    )


class CollisionsSpec(_Strict):
    """The project's collision pairs and the rows they may take per priority level."""

    pairs: Annotated[list[CollisionPairSpec], FEW] = Field(default_factory=list)
    max_rows: int = Field(default=8, ge=1, description="rows per priority level")


class PackageTaskSpec(_Strict):
    """A task imported from a task package (``itasc-studio import-task``).

    When the project is built it expands into the package's VKC and constraint-controllers
    (named after ``name``, see docs/packages.md), its roles bound to object frames.
    """

    name: Name = Field(description="the task's name in this project (--as)")
    package: ProjectPath = Field(
        min_length=1, description="folder of the unpacked package, relative to the project"
    )
    version: str = Field(min_length=1, description="the package version that was imported")
    bind: Annotated[dict[Name, Name], FEW] = Field(
        default_factory=dict,
        description="role -> its name in this project: o1, o2 -> object frame, robot -> robot",
    )
    set: Data = Field(
        default_factory=dict, description="parameter -> value, instead of the package default"
    )


class ProjectSpec(_Strict):
    """A whole project file."""

    format: int = Field(default=FORMAT_VERSION, description="version of the project format")
    name: Name
    description: str = ""
    rate_hz: float = Field(default=500.0, gt=0, le=MAX_RATE_HZ, allow_inf_nan=False)
    robots: Annotated[list[RobotSpec], FEW] = Field(default_factory=list)
    objects: Annotated[list[ObjectSpec], FEW] = Field(default_factory=list)
    object_frames: Annotated[list[ObjectFrameSpec], FEW] = Field(default_factory=list)
    virtual_kinematic_chains: Annotated[list[VKCSpec], FEW] = Field(default_factory=list)
    constraint_controllers: Annotated[list[CCSpec], FEW] = Field(default_factory=list)
    tasks: Annotated[list[PackageTaskSpec], FEW] = Field(
        default_factory=list,
        description="tasks from task packages (docs/packages.md)",
    )
    solver: SolverSpec = Field(default_factory=SolverSpec)
    collisions: CollisionsSpec = Field(default_factory=CollisionsSpec)
    skills: ProjectPath = Field(
        default="skills",
        min_length=1,
        description="folder of the skill files (skills/composite_task.yaml, "
        "skills/tasks/<task>.yaml; format: docs/skills.md), relative to the project; "
        "used when it exists",
    )
