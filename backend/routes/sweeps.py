"""Sweeps over the API (the Sweep workspace): many headless runs of the draft on Ray.

* ``POST /api/sweeps/parameters`` ``{"project"}``: what a sweep can vary in that project
  (``GET``, or without a body: the session's), with units and bounds
  (:func:`studio.sweep.catalog.sweep_parameters`).
* ``POST /api/sweeps`` ``{"project", "params": ["NAME=VALUES", ...], "samples", "seed",
  "duration", "objective", "workers"}``: checks everything (422 with the message of
  ``itasc-studio sweep``) and starts the sweep (202; 409 while another one runs). The
  runs use the session's project folder (skills, packages) with ``project`` as its spec.
* ``GET /api/sweeps/{id}``: state, progress, the rows so far, the best run, the summary.
* ``POST /api/sweeps/{id}/cancel``: stop it; the rows so far are kept.

The service (:mod:`backend.sweeps`) keeps one Ray for the server's life.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Request
from fastapi import Path as PathParam
from pydantic import BaseModel, Field, StringConstraints, ValidationError
from starlette.concurrency import run_in_threadpool

from backend.commands import CommandError
from backend.errors import ERROR_RESPONSES
from backend.routes import SessionDep
from backend.sweeps import SweepService
from studio.project.bounds import MAX_TEXT_CHARS
from studio.project.errors import ProjectError, ProjectValidationError
from studio.project.schema import ProjectSpec
from studio.sweep.catalog import sweep_parameters
from studio.sweep.paths import ParameterError
from studio.sweep.runner import prepare_sweep

router = APIRouter(prefix="/api/sweeps", tags=["sweeps"], responses=ERROR_RESPONSES)


def get_service(request: Request) -> SweepService:
    """The app's sweep service (made on first use)."""
    state = request.app.state
    if getattr(state, "sweeps", None) is None:
        state.sweeps = SweepService()
    service: SweepService = state.sweeps
    return service


ServiceDep = Annotated[SweepService, Depends(get_service)]


class ProjectBody(BaseModel):
    """A project spec (the draft); omitted: the session's."""

    project: dict[str, Any] | None = None


class SweepRequest(ProjectBody):
    """A sweep, as ``itasc-studio sweep`` takes it."""

    params: list[Annotated[str, StringConstraints(max_length=MAX_TEXT_CHARS)]] = Field(
        min_length=1, max_length=8, examples=[["CC_TraceLine.kp=1,3,10,30"]])
    samples: int | None = Field(default=None, ge=1, le=10_000)
    seed: int = 0
    duration: float = Field(default=10.0, gt=0, le=3600, description="[s] per run")
    objective: str | None = Field(default=None, max_length=500)
    workers: int | None = Field(default=None, ge=1, le=256)


@router.get("/parameters")
async def session_parameters(session: SessionDep) -> dict[str, Any]:
    """What a sweep can vary in the session's project, with units and bounds."""
    spec = session.spec.model_dump(mode="json")
    return {"parameters": await run_in_threadpool(sweep_parameters, spec)}


@router.post("/parameters")
async def parameters(session: SessionDep, body: ProjectBody | None = None) -> dict[str, Any]:
    """What a sweep can vary in the project, with units and bounds."""
    spec = session.spec
    if body is not None and body.project is not None:
        try:
            spec = ProjectSpec.model_validate(body.project)
        except ValidationError as error:
            raise CommandError(f"the project is not valid: {error}", path="project") from error
    return {"parameters": await run_in_threadpool(sweep_parameters, spec.model_dump(mode="json"))}


@router.post("", status_code=202)
async def start_sweep(
    body: SweepRequest, session: SessionDep, service: ServiceDep
) -> dict[str, Any]:
    """Check the sweep and start it (its status at once)."""
    spec = body.project or session.spec.model_dump(mode="json")

    def prepare() -> Any:
        return prepare_sweep(
            session.project_dir, body.params, duration_s=body.duration, samples=body.samples,
            seed=body.seed, objective=body.objective or None, spec=spec,
        )

    try:
        setup = await run_in_threadpool(prepare)
    except (ParameterError, ProjectError, ProjectValidationError) as error:
        raise CommandError(str(error), path="params") from error
    except ValueError as error:  # the spec does not pass the schema
        raise CommandError(f"the project is not valid: {error}", path="project") from error
    try:
        job = service.start(setup, body.workers)
    except RuntimeError as error:
        raise CommandError(str(error), code="conflict") from error
    return job.status()


@router.get("/{sweep_id}")
async def sweep_status(
    service: ServiceDep, sweep_id: Annotated[int, PathParam(ge=1)]
) -> dict[str, Any]:
    """State, progress, rows so far, best run and summary of a sweep."""
    job = service.job(sweep_id)
    if job is None:
        raise CommandError(f"no sweep {sweep_id}", code="not_found")
    return job.status()


@router.post("/{sweep_id}/cancel")
async def cancel_sweep(
    service: ServiceDep, sweep_id: Annotated[int, PathParam(ge=1)]
) -> dict[str, Any]:
    """Stop a sweep (the rows so far are kept)."""
    job = service.job(sweep_id)
    if job is None:
        raise CommandError(f"no sweep {sweep_id}", code="not_found")
    job.stop.set()
    return job.status()
