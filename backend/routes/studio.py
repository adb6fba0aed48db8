"""What the browser studio needs beside the project API: ``/api/studio/*``.

* ``GET /api/studio/catalog``: robot models, ready objects, VKC chains and trajectory types
  to choose from in forms;
* ``GET /api/studio/bodies``: each body's segments (for object frames) and joints, with
  the robots' joint velocity limits (for plots);
* ``GET /api/studio/saved``: the project as saved in its folder (not the running one), so
  the studio can show the saved project, its edited draft and the live session apart;
* ``POST /api/studio/save``: write a given project (the studio's draft) to the project file
  without touching the running session;
* ``GET /api/studio/projects``: the project folders beside the open one.
"""

from __future__ import annotations

import math

from fastapi import APIRouter
from pydantic import BaseModel, ConfigDict, Field
from starlette.concurrency import run_in_threadpool

from backend.commands import CommandError
from backend.errors import ERROR_RESPONSES
from backend.routes import SessionDep
from backend.runner import Runner
from backend.session import confined_path, save_spec
from studio.project.io import PROJECT_FILE, ProjectError, load_project
from studio.project.schema import ProjectSpec
from studio.scene.models import ROBOT_MODELS
from studio.scene.objects import READY_OBJECTS
from studio.tasks.library import CHAINS

router = APIRouter(prefix="/api/studio", tags=["studio"], responses=ERROR_RESPONSES)

#: Trajectory generators and their parameters (``docs/projects.md``): name → keys, with
#: ``[]`` marking a vector with one entry per output.
TRAJECTORIES: dict[str, dict[str, str]] = {
    "setpoint": {"value": "vector"},
    "trapezoidal": {"start": "vector", "goal": "vector", "max_velocity": "number",
                    "max_acceleration": "number"},
    "line": {"start": "vector", "end": "vector", "speed": "number", "repeat": "repeat"},
    "circle": {"center": "vector", "u": "vector", "v": "vector", "radius": "number",
               "speed": "number"},
    "square": {"center": "vector", "side": "number", "u": "vector", "v": "vector",
               "speed": "number"},
    "sine": {"offset": "vector", "amplitude": "vector", "frequency": "number"},
}


class ModelEntry(BaseModel):
    """A model to choose from."""

    name: str
    description: str = ""


class Catalog(BaseModel):
    """What forms offer."""

    robot_models: list[ModelEntry]
    object_models: list[str]
    chains: list[str]
    trajectories: dict[str, dict[str, str]]


class BodyInfo(BaseModel):
    """A robot or object of the running application."""

    kind: str = Field(examples=["robot"])
    segments: list[str]
    joints: list[str] = Field(default_factory=list, description="Robot.joint names")
    velocity_limits: list[float | None] = Field(default_factory=list,
                                                description="[rad/s or m/s], null = none")


class SaveDraft(BaseModel):
    """A project to write to the project file."""

    model_config = ConfigDict(extra="forbid")
    project: ProjectSpec


class ProjectEntry(BaseModel):
    """A project folder."""

    name: str
    open: bool


@router.get("/catalog", summary="Models, chains and trajectories to choose from")
async def catalog() -> Catalog:
    """Robot models (example-robot-data), ready objects, VKC chains, trajectory types."""
    return Catalog(
        robot_models=[ModelEntry(name=k, description=v.description)
                      for k, v in ROBOT_MODELS.items()],
        object_models=list(READY_OBJECTS),
        chains=list(CHAINS),
        trajectories=TRAJECTORIES,
    )


@router.get("/bodies", summary="Segments and joints of every body")
async def bodies(session: SessionDep) -> dict[str, BodyInfo]:
    """Each robot's and object's segments (links and frames) and each robot's joints."""

    def read(runner: Runner) -> dict[str, BodyInfo]:
        scene = runner.app.scene
        out: dict[str, BodyInfo] = {}
        frame_names = {f.name for f in runner.spec.object_frames}
        for name, robot in scene.robots.items():
            limits = [float(v) if math.isfinite(float(v)) else None
                      for v in robot.velocity_limit]
            joints = [j for j in scene.joint_names() if j.startswith(f"{name}.")]
            out[name] = BodyInfo(
                kind="robot",
                segments=[s for s in robot.segments() if s not in frame_names],
                joints=joints,
                velocity_limits=limits[: len(joints)],
            )
        for name, obj in scene.objects.items():
            out[name] = BodyInfo(kind="object", segments=list(obj.segment_names()))
        return out

    return await session.call("bodies", read)


@router.get("/saved", summary="The project as saved in its folder")
async def saved(session: SessionDep) -> ProjectSpec:
    """The project file as it is on disk now (the running project may differ)."""
    try:
        return await run_in_threadpool(load_project, session.project_dir)
    except ProjectError as error:
        message = str(error).replace(f"{session.project_dir}/", "")
        raise CommandError(message, code="invalid_project") from error


@router.post("/save", summary="Save a draft as the project file")
async def save_draft(body: SaveDraft, session: SessionDep) -> dict[str, str]:
    """Write ``project`` to ``project.yaml``, changing only what differs from the file on disk
    (comments and formatting survive; the previous file is kept as ``project.yaml.bak``); the
    running session is not touched."""
    path = confined_path(session.project_dir, PROJECT_FILE)
    await run_in_threadpool(save_spec, session.project_dir, body.project, path)
    return {"path": PROJECT_FILE}


@router.get("/projects", summary="Project folders beside the open one")
async def projects(session: SessionDep) -> list[ProjectEntry]:
    """Folders holding a ``project.yaml`` next to the open project's folder."""
    parent = session.project_dir.parent
    return [
        ProjectEntry(name=p.name, open=p == session.project_dir)
        for p in sorted(parent.iterdir())
        if (p / PROJECT_FILE).is_file()
    ]
