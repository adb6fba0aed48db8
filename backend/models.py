"""Request and response bodies of the REST API (pydantic, with examples for OpenAPI).

Project elements on the wire are the project format's own models
(:mod:`studio.project.schema`); these are the API's additions around them.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from studio.project.bounds import FEW, Data, Gains, Real
from studio.project.schema import (
    CCSpec,
    ObjectFrameSpec,
    ObjectSpec,
    PackageTaskSpec,
    Pose,
    RobotSpec,
    VKCSpec,
)

NAME_PATTERN = r"^[A-Za-z0-9_.\-]{1,100}$"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Health(BaseModel):
    """The server is up."""

    status: str = Field(examples=["ok"])
    version: str = Field(examples=["0.1.0"])
    project: str = Field(examples=["trace_line"])
    state: str = Field(examples=["idle"], description="idle, running, paused or error")


class ErrorInfoModel(BaseModel):
    """Why the session is in the ``error`` state."""

    message: str = Field(examples=["CC_TraceLine: injected fault"])
    tick: int = Field(examples=[1234])
    time: float = Field(examples=[2.468])
    kind: str = Field(examples=["RuntimeError"])


class TickStatisticsModel(BaseModel):
    """Deadline statistics of the real-time runner since the session was loaded or reset."""

    ticks: int = Field(examples=[30000])
    late_ticks: int = Field(examples=[12], description="ticks that finished after their deadline")
    late_fraction: float = Field(examples=[0.0004], description="late ticks / ticks")
    missed_fraction: float = Field(
        examples=[0.0005], description="(late ticks + skipped slots) / deadlines due"
    )
    worst_lateness_ms: float = Field(examples=[1.7])
    skipped_periods: int = Field(examples=[0], description="slots skipped after a stall")
    tick_mean_us: float = Field(examples=[180.0])
    tick_max_us: float = Field(examples=[950.0])


class RunStatus(BaseModel):
    """The session's run state."""

    state: str = Field(examples=["running"])
    time: float = Field(examples=[12.5], description="simulated time [s]")
    steps: int = Field(examples=[6250])
    rate_hz: float = Field(examples=[500.0])
    error: ErrorInfoModel | None = None
    stats: TickStatisticsModel


class StepRequest(_Strict):
    """How many ticks to run at once."""

    count: int = Field(default=1, ge=1, le=1000, examples=[1])


class EventRequest(_Strict):
    """An event for the skills (logged and streamed until skills exist)."""

    name: str = Field(min_length=1, max_length=200, examples=["e_start"])


class EventModel(BaseModel):
    """An event as the session took it."""

    seq: int = Field(examples=[1])
    name: str = Field(examples=["e_start"])
    time: float = Field(examples=[3.2], description="simulated time [s]")
    tick: int = Field(examples=[1600])
    wall_time: float = Field(examples=[1765540000.0], description="UNIX time [s]")
    source: str = Field(examples=["api"])


class SkillsStatus(BaseModel):
    """The project's skills (FSMs), if it has any."""

    present: bool = Field(examples=[True])
    active_states: list[str] = Field(
        default_factory=list, examples=[["application:Running", "itasc:Running"]],
        description="machine:state, outermost first per machine",
    )
    events: list[str] = Field(default_factory=list, examples=[["e_next"]],
                              description="events some transition waits for")
    off: str | None = Field(default=None, examples=["skills off: 2 problems in skills/x.yaml"],
                            description="set while skill files with problems keep the skills "
                            "off (the session runs without a supervisor)")
    problems: list[str] = Field(default_factory=list,
                                description="the skill files' problems, file:line:column: …")


class Validation(BaseModel):
    """Whether a project is valid, and why not."""

    valid: bool
    errors: list[str] = Field(default_factory=list, examples=[["robots.0.model: field required"]])


class SaveRequest(_Strict):
    """Where to save the project, relative to the project folder."""

    path: str = Field(default="project.yaml", min_length=1, max_length=255,
                      examples=["project.yaml"])


class SaveResult(BaseModel):
    """Where the project was saved (relative to the project folder)."""

    path: str = Field(examples=["project.yaml"])


class ObjectFrameView(BaseModel):
    """An object frame: its spec and its current pose in the world."""

    spec: ObjectFrameSpec
    pose: Pose = Field(description="T_world_frame now")


class SceneView(BaseModel):
    """Robots, objects and object frames of the running project."""

    robots: list[RobotSpec]
    objects: list[ObjectSpec]
    object_frames: list[ObjectFrameView]


class TaskLive(BaseModel):
    """A CC's values at the last published frame."""

    y: list[float] = Field(examples=[[0.0, -0.1, 0.05, 3.14159, 0.0, 0.0]])
    yd: list[float]
    error: list[float]
    weight: list[float] = Field(description="Wy = Wy_global · Wy_local")
    kp: list[float]
    active: bool
    outputs: list[str] = Field(default_factory=list, examples=[["x", "y", "z", "rx", "ry", "rz"]],
                               description="the output names, in the order of y, yd, error")
    units: list[str] = Field(default_factory=list, examples=[["m", "m", "m", "rad", "rad", "rad"]],
                             description="the SI unit of each output: m or rad")
    error_by_unit: dict[str, float] = Field(
        default_factory=dict, examples=[{"m": 0.0012, "rad": 0.004}],
        description="‖yd − y‖ over the outputs of each unit (never summed across units)",
    )


class TaskView(BaseModel):
    """A constraint-controller: its spec and its live values."""

    spec: CCSpec
    live: TaskLive | None = None


class TaskPatch(_Strict):
    """Live changes of a CC, effective on the next tick (omitted fields stay).

    ``setpoint`` replaces the trajectory by constant desired values; ``trajectory`` is
    merged into the CC's trajectory spec (a different ``type`` replaces it) and restarts.
    """

    kp: Gains | None = Field(default=None, examples=[20.0])
    weights: Gains | None = Field(default=None, examples=[1.0])
    active: bool | None = Field(default=None, examples=[True])
    global_weight: float | None = Field(default=None, ge=0, examples=[1.0])
    setpoint: Annotated[list[Real], FEW] | None = None
    trajectory: Data | None = Field(default=None, examples=[{"speed": 0.2}])

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={"examples": [{"kp": 20.0}, {"trajectory": {"speed": 0.05}}]},
    )


class ImportedTask(BaseModel):
    """A task imported from a package: its ``tasks:`` entry and what it expanded into."""

    entry: PackageTaskSpec = Field(description="the project's new (or updated) tasks: entry")
    updated_from: str | None = Field(
        default=None, examples=[None], description="the version replaced (with update)"
    )
    vkc: VKCSpec | None = Field(description="the VKC the package expanded into (null: a "
                                "task on a robot's joints only)")
    tasks: list[TaskView] = Field(description="its constraint-controllers, with live values")
    fsm: str | None = Field(
        default=None, examples=["packages/Line/fsm/line.yaml"],
        description="the package's task FSM (unpacked, not wired into the skills)",
    )

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "entry": {
                        "name": "Line", "package": "packages/Line", "version": "1.0.0",
                        "bind": {"o1": "endEffector_robot", "o2": "top_table"},
                        "set": {"trajectory.speed": 0.05},
                    },
                    "updated_from": None,
                    "vkc": {"name": "VKC_Line", "o1": "endEffector_robot", "o2": "top_table",
                            "chain": "cartesian"},
                    "tasks": [],
                    "fsm": None,
                }
            ]
        }
    )
