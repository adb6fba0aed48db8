"""The bodies' models and the start pose, for the studio's forms: ``/api/studio/*``.

* ``GET /api/studio/links?kind=robot|object&model=M``: the links of a robot model (a name
  or a URDF path in the project) or of a ready object, read from the model itself — for a
  body added to the draft that is not running yet — with a robot's joints, their position
  limits and default positions (the start pose's sliders);
* ``POST /api/studio/reach`` ``{"project", "seconds"}``: the start pose's reachability
  check (:mod:`backend.reach`) on a draft, off-line; the session is not touched.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable
from dataclasses import asdict
from pathlib import Path
from typing import Any, Literal

import pinocchio as pin
from fastapi import APIRouter, Query
from pydantic import BaseModel, ConfigDict, Field
from starlette.concurrency import run_in_threadpool

from backend.commands import CommandError
from backend.errors import ERROR_RESPONSES
from backend.reach import DEFAULT_SECONDS, MAX_SECONDS, TOLERANCE, check_reach
from backend.routes import SessionDep
from studio.project.io import ProjectError
from studio.project.schema import ProjectSpec
from studio.scene.objects import READY_OBJECTS, make_ready_object
from studio.scene.robot import Robot

router = APIRouter(prefix="/api/studio", tags=["studio"], responses=ERROR_RESPONSES)


class ModelLinks(BaseModel):
    """The links of a model (what an object frame can be attached to) and, for a robot, its
    joints with their position limits and default positions (for the start pose)."""

    kind: Literal["robot", "object"]
    model: str
    links: list[str]
    joints: list[str] = Field(default_factory=list, description="the joints' own names")
    lower: list[float | None] = Field(default_factory=list, description="[rad or m], null = none")
    upper: list[float | None] = Field(default_factory=list)
    home: list[float] = Field(default_factory=list)


def robot_links(robot: Robot) -> list[str]:
    """The links of a robot (pinocchio's BODY frames): no joints, no operational frames."""
    return [str(f.name) for f in robot.model.frames if f.type == pin.FrameType.BODY]


def finite(values: Iterable[float]) -> list[float | None]:
    """The values as JSON numbers, infinities (no limit) as null."""
    return [float(v) if math.isfinite(float(v)) else None for v in values]


@functools.lru_cache(maxsize=32)
def _model_links(kind: str, model: str, project_dir: Path) -> ModelLinks:
    """The links of robot model ``model`` (a name or a URDF path in ``project_dir``) or of
    ready object ``model``, read from the model (loading a robot takes a few seconds the
    first time: cached)."""
    if kind == "robot":
        robot = Robot.from_model_name("links", model, project_dir=project_dir)
        return ModelLinks(kind="robot", model=model, links=robot_links(robot),
                          joints=list(robot.joint_names), lower=finite(robot.lower),
                          upper=finite(robot.upper), home=[float(v) for v in robot.home])
    return ModelLinks(kind="object", model=model,
                      links=list(make_ready_object(model, "links").segment_names()))


@router.get("/links", summary="The links of a robot model or object, without a session")
async def links(
    session: SessionDep,
    kind: Literal["robot", "object"] = Query(description="robot or object"),
    model: str = Query(min_length=1, max_length=300, description="a robot model (panda) or "
                       "a URDF path in the project; a ready object (table)"),
) -> ModelLinks:
    """The links an object frame can be attached to, read from the model itself: a robot's
    links (no joints) or a ready object's segments, for a body added to the draft and not
    running yet."""
    if kind == "object" and model not in READY_OBJECTS:
        raise CommandError(f"unknown object model {model!r}: one of {', '.join(READY_OBJECTS)}",
                           code="not_found", path="model")
    try:
        return await run_in_threadpool(_model_links, kind, model, session.project_dir)
    except (ValueError, OSError, RuntimeError) as error:
        raise CommandError(f"cannot read the {kind} model {model!r}: {error}",
                           code="not_found", path="model") from error


class ReachRequest(BaseModel):
    """A draft whose start pose to check."""

    model_config = ConfigDict(extra="forbid")
    project: ProjectSpec
    seconds: float = Field(default=DEFAULT_SECONDS, gt=0, le=MAX_SECONDS,
                           description="simulated time [s] the check runs for")


class TaskReachView(BaseModel):
    """One CC: its largest error per unit (m, rad) at the start and after ``seconds``."""

    name: str
    active: bool
    start: dict[str, float]
    end: dict[str, float]
    reached: bool


class ReachView(BaseModel):
    """The reachability check's result."""

    reachable: bool
    seconds: float
    tolerance: dict[str, float]
    tasks: list[TaskReachView]
    outside_limits: list[str] = Field(description="joints whose start value is outside "
                                      "their position limits")


@router.post("/reach", summary="Check that the tasks reach their targets from the start pose")
async def reach(body: ReachRequest, session: SessionDep) -> ReachView:
    """Build the draft ``project`` apart from the session and run it off-line, without
    skills, for ``seconds``: per active CC whether its error is within the tolerances
    (5 mm, 0.05 rad) at the end, and the joints whose start value is outside their limits.
    422: the draft does not build."""
    try:
        report = await run_in_threadpool(check_reach, body.project, session.project_dir,
                                         body.seconds)
    except ProjectError as error:
        message = str(error).replace(f"{session.project_dir}/", "")
        raise CommandError(message, code="invalid_project") from error
    tasks: list[dict[str, Any]] = [asdict(t) for t in report.tasks]
    return ReachView(reachable=report.reachable, seconds=report.seconds, tolerance=TOLERANCE,
                     tasks=[TaskReachView(**t) for t in tasks],
                     outside_limits=report.outside_limits)
