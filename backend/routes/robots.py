"""The robot models a project can use: the catalogue, thumbnails, uploads.

* ``GET /api/robots``: every model of the installed example-robot-data
  (:mod:`studio.robots.entries`: name, category, DOF, end-effector candidates, source URDF,
  why it cannot be loaded) with the address of its thumbnail;
* ``GET /api/robots/{name}/thumbnail.png``: a shaded view of the model at home
  (:mod:`studio.robots.thumbnail`, rendered on the CPU, cached on disk);
* ``POST /api/robots/upload`` (``multipart/form-data``: the zip as ``file``, the field
  ``name``, optional ``urdf``): a URDF with its meshes, checked completely and installed
  as ``robots/NAME/`` of the session's project (:mod:`studio.robots.upload`); a refusal
  (422, 413 for an oversized upload) leaves the project folder unchanged. The robot is
  then added like any other (``robots[].model``: the returned ``model`` path).

Loading and rendering run in the thread pool, never on the event loop.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, File, Form, UploadFile
from fastapi import Path as PathParam
from fastapi.responses import Response
from pydantic import BaseModel
from starlette.concurrency import run_in_threadpool

from backend.commands import CommandError
from backend.errors import ERROR_RESPONSES
from backend.routes import SessionDep
from studio.robots.upload import MAX_UPLOAD_BYTES, UploadError, install_robot_zip

router = APIRouter(prefix="/api/robots", tags=["robots"], responses=ERROR_RESPONSES)
MODEL_NAME = r"^[A-Za-z0-9_.-]{1,100}$"


class RobotModel(BaseModel):
    """A model of the catalogue."""

    name: str
    category: str
    dof: int
    end_effectors: list[str]
    joints: list[str]
    source: str
    description: str
    mobile_base: bool
    error: str
    thumbnail: str


class RobotList(BaseModel):
    """The catalogue, by category then name."""

    robots: list[RobotModel]


class InstalledRobotModel(BaseModel):
    """A robot installed into the project by an upload."""

    folder: str
    model: str
    dof: int
    joints: list[str]


@router.get("", summary="The robot models of example-robot-data")
async def list_robots() -> RobotList:
    """Every model with its DOF and end-effector candidates (loaded once, then cached)."""
    from studio.robots.entries import catalogue

    entries = await run_in_threadpool(catalogue)
    return RobotList(robots=[
        RobotModel(**e.as_dict(), thumbnail=f"/api/robots/{e.name}/thumbnail.png")
        for e in entries
    ])


@router.get("/{name}/thumbnail.png", summary="A thumbnail of a robot model",
            response_class=Response,
            responses={200: {"content": {"image/png": {}}, "description": "PNG image"}})
async def robot_thumbnail(name: Annotated[str, PathParam(pattern=MODEL_NAME)]) -> Response:
    """The model's visual meshes at home, shaded (404: not in the catalogue; 422: it
    cannot be loaded)."""
    from studio.robots.catalogue import find_source
    from studio.robots.thumbnail import thumbnail_png

    if find_source(name) is None:
        raise CommandError(f"no robot model {name!r} in the catalogue", code="not_found",
                           path="name")
    try:
        png = await run_in_threadpool(thumbnail_png, name)
    except ValueError as error:
        raise CommandError(str(error), path="name") from None
    return Response(content=png, media_type="image/png",
                    headers={"Cache-Control": "max-age=86400"})


@router.post("/upload", status_code=201, summary="Upload a robot (URDF and meshes, a zip)")
async def upload_robot(
    session: SessionDep,
    file: Annotated[UploadFile, File(description="a zip of the URDF and its meshes")],
    name: Annotated[str, Form(pattern=r"^[A-Za-z_][A-Za-z0-9_-]{0,63}$",
                              description="the folder robots/NAME/ in the project")],
    urdf: Annotated[str | None, Form(max_length=500,
                                     description="the URDF inside the zip, if several")] = None,
) -> InstalledRobotModel:
    """Check the zip completely (size, paths inside the upload, one URDF that pinocchio
    loads, every mesh inside the upload and readable), then move it to ``robots/NAME/``."""
    data = await file.read(MAX_UPLOAD_BYTES + 1)
    if len(data) > MAX_UPLOAD_BYTES:
        raise CommandError(f"a robot upload is limited to {MAX_UPLOAD_BYTES >> 20} MB",
                           code="too_large", path="body.file")
    try:
        installed = await run_in_threadpool(install_robot_zip, session.project_dir, data,
                                            name, urdf)
    except UploadError as error:
        raise CommandError(str(error), path="body.file") from None
    return InstalledRobotModel(folder=installed.folder, model=installed.model,
                               dof=installed.dof, joints=list(installed.joints))
