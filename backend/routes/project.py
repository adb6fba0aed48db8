"""The project: read, replace, validate, save, the JSON Schema of its format and the
solvers its ``solver.type`` can name (``GET /api/project/solvers``, from the engine's
registry :data:`studio.solvers.SOLVERS`)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Body
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool

from backend.errors import ERROR_RESPONSES
from backend.models import SaveRequest, SaveResult, Validation
from backend.routes import SessionDep
from studio.project.errors import ProjectError
from studio.project.schema import ProjectSpec
from studio.project.validation import issue_messages, validate_data
from studio.solvers import solver_kinds

router = APIRouter(prefix="/api/project", tags=["project"], responses=ERROR_RESPONSES)


@router.get("", summary="The running project")
async def get_project(session: SessionDep) -> ProjectSpec:
    """The project as it runs now, live edits included."""
    return session.spec


@router.put("", summary="Replace the project")
async def put_project(spec: ProjectSpec, session: SessionDep) -> ProjectSpec:
    """Replace the whole project; the application is rebuilt while the robots hold still.

    An invalid project (422) changes nothing.
    """
    return await session.replace_project(spec)


@router.post("/validate", summary="Check a project without loading it")
async def validate_project(
    session: SessionDep,
    data: dict[str, Any] = Body(examples=[{"name": "empty", "robots": []}]),  # noqa: B008
) -> Validation:
    """Check a project as ``itasc-studio validate`` does (schema, cross-references, skill
    files, building it), against the session's folder and its renames not yet saved; the
    running project is not touched. ``errors`` are ``path: message`` (a skill file's
    problem: ``file:line:column: message``)."""
    project_dir = session.project_dir
    try:
        issues = await run_in_threadpool(validate_data, data, project_dir,
                                        renames=session.skill_renames)
    except ProjectError as error:
        return Validation(valid=False, errors=str(error).splitlines())
    except Exception as error:  # an engine bug on a strange project is still a verdict
        return Validation(valid=False, errors=[f"{type(error).__name__}: {error}"])
    return Validation(valid=not issues, errors=issue_messages(issues, project_dir))


@router.post("/save", summary="Save the project in its folder")
async def save_project(session: SessionDep, body: SaveRequest | None = None) -> SaveResult:
    """Write the running project as YAML (default ``project.yaml``) inside the project
    folder; paths that leave it are refused (403)."""
    path = session.save(body.path if body is not None else "project.yaml")
    return SaveResult(path=str(path.relative_to(session.project_dir)))


@router.get("/schema", summary="JSON Schema of the project format")
async def project_schema() -> dict[str, Any]:
    """The JSON Schema of ``project.yaml`` (pydantic's ``ProjectSpec``)."""
    return ProjectSpec.model_json_schema()


class SolverEntry(BaseModel):
    """A solver a project can use (``solver.type``) and what it supports."""

    name: str = Field(examples=["cascade_qp"])
    summary: str = Field(description="one line on what it solves")
    priorities: str = Field(examples=["strict"], description=(
        "strict: a lower level never disturbs a higher one; weighted: the levels below the "
        "first trade off by their weights"))
    joint_velocity_bounds: bool = Field(description="joint limits are enforced")
    inequalities: bool = Field(description="range outputs and collision pairs kept exactly")


@router.get("/solvers", summary="The solvers a project can use")
async def project_solvers() -> list[SolverEntry]:
    """Every solver of the engine's registry, in the order the studio offers them."""
    return [SolverEntry(name=k.name, summary=k.summary, priorities=k.priorities,
                        joint_velocity_bounds=k.joint_velocity_bounds,
                        inequalities=k.inequalities) for k in solver_kinds()]
