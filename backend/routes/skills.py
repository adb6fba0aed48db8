"""The skill editor's API: ``/api/skills/*`` (``GET /api/skills``, the run's skill status,
stays in :mod:`backend.routes.run`).

* ``GET /api/skills/model``: the project's skill files as a structured model (the
  composite-task FSM and each task FSM: states with entry/exit/do actions, transitions,
  monitors; :mod:`studio.skills.skill_model`);
* ``GET /api/skills/catalogue``: what an editor may offer, from the engine: the action
  vocabulary with each action's parameters and types, trajectory types, the application and
  iTaSC lifecycle FSMs, the tasks (CCs with their outputs), feature coordinates, joints and
  the events of the saved skills;
* ``POST /api/skills/validate``: every problem of an edited model (engine errors with their
  file positions, editor warnings), each naming its machine/state/transition/monitor, and
  the model's events;
* ``PUT /api/skills/model``: save an edited model into the skill files (comments kept;
  refused with 422 while it has errors), then reload the session's skills (skills that
  were off because of problems in their files turn on).

While skill files with problems keep the session's skills off (``Session.skills_off``),
``GET /api/skills/model`` lists those problems among its ``issues`` (file, line, column).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi import APIRouter
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool

from backend.commands import CommandError
from backend.errors import ERROR_RESPONSES
from backend.routes import SessionDep
from backend.runner import Runner
from backend.session import Session
from studio.skills.catalogue import (
    action_catalogue,
    event_catalogue,
    lifecycle_machines,
    trajectory_catalogue,
)
from studio.skills.errors import Issue, SkillError
from studio.skills.levels import SkillNames
from studio.skills.project import skills_dir
from studio.skills.references import renamed_texts
from studio.skills.skill_checks import SkillIssue, check_model
from studio.skills.skill_document import SkillDocument
from studio.skills.skill_model import MachineModel, SkillModel

router = APIRouter(prefix="/api/skills", tags=["skills"], responses=ERROR_RESPONSES)


class ElementModel(BaseModel):
    """The element an issue is about (state and indexes null: the machine itself)."""

    machine: str = Field(description="the machine's file, relative to the skills folder")
    state: str | None = None
    transition: int | None = Field(default=None, description="index in the state's list")
    monitor: int | None = None


class IssueModel(BaseModel):
    """One problem of the skills."""

    severity: str = Field(examples=["error"], description="error (a run refuses it) or warning")
    message: str
    file: str
    line: int | None = None
    column: int | None = None
    element: ElementModel


class SkillsDocument(BaseModel):
    """The skill files of the project as a model."""

    folder: str = Field(description="the skills folder, relative to the project")
    machines: list[MachineModel]
    issues: list[IssueModel] = Field(description="files that could not be read")


class ValidationAnswer(BaseModel):
    """The problems of an edited model and its events."""

    valid: bool = Field(description="no errors (warnings allowed)")
    issues: list[IssueModel]
    events: dict[str, Any]


class SaveAnswer(BaseModel):
    """What a save wrote."""

    written: list[str] = Field(description="files written, relative to the skills folder")
    machines: list[MachineModel]
    issues: list[IssueModel]
    reloaded: bool = Field(description="the session's skills were reloaded")


class SkillCatalogue(BaseModel):
    """What the skill editor offers, from the engine."""

    actions: list[dict[str, Any]]
    trajectories: dict[str, dict[str, list[str]]]
    lifecycle: list[dict[str, Any]]
    tasks: dict[str, list[str]] = Field(description="constraint-controllers and their outputs")
    features: list[str]
    joints: list[str]
    events: dict[str, Any] = Field(description="the events of the saved skills")


def _folder(session: Session) -> Path:
    return skills_dir(session.project_dir, getattr(session.spec, "skills", None))


def _issue(issue: SkillIssue) -> IssueModel:
    return IssueModel(**issue.to_dict())


async def _names(session: Session) -> SkillNames:
    return await session.call("skill names", lambda runner: _names_of(runner))


def _names_of(runner: Runner) -> SkillNames:
    return SkillNames.from_application(runner.app)


def _load(folder: Path, renames: dict[str, str] | None = None) -> SkillDocument:
    """The skill files of ``folder`` with the session's unsaved reference renames applied
    (``Session.skill_renames``: the editor edits what runs)."""
    return SkillDocument.load(folder, renamed_texts(folder, renames or {}))


@router.get("/model", summary="The skill files as a model")
async def get_model(session: SessionDep) -> SkillsDocument:
    """The composite-task FSM and every task FSM of the project's skills folder."""
    folder = _folder(session)
    document = await run_in_threadpool(_load, folder, session.skill_renames)
    issues = [
        IssueModel(
            severity="error",
            message=i.message,
            file=i.pos.file if i.pos else "",
            line=i.pos.line if i.pos else None,
            column=i.pos.column if i.pos else None,
            element=ElementModel(machine=i.pos.file if i.pos else ""),
        )
        for i in document.issues
    ]
    off = session.skills_off
    if off is not None:  # the problems that keep the skills off, each on its element
        names = await _names(session)
        located = await run_in_threadpool(_check, document.model(), folder, names,
                                          session.skill_renames)
        issues.extend(_issue(i) for i in located if i.severity == "error")
        if not issues:  # the checks of the editor found nothing: show the engine's
            issues.extend(_off_issue(i, folder, session.project_dir) for i in off.issues)
    return SkillsDocument(
        folder=str(folder.relative_to(session.project_dir))
        if folder.is_relative_to(session.project_dir)
        else str(folder),
        machines=document.model().machines,
        issues=issues,
    )


def _off_issue(issue: Issue, folder: Path, project_dir: Path) -> IssueModel:
    """A problem that keeps the skills off as an editor issue (``issue.pos.file`` is
    relative to the project folder; the editor names machines relative to ``folder``)."""
    pos = issue.pos
    machine = ""
    if pos is not None:
        path = (project_dir / pos.file).resolve()
        machine = str(path.relative_to(folder.resolve())) if path.is_relative_to(
            folder.resolve()) else pos.file
    return IssueModel(
        severity="error",
        message=issue.message,
        file=pos.file if pos else "",
        line=pos.line if pos else None,
        column=pos.column if pos else None,
        element=ElementModel(machine=machine),
    )


@router.get("/catalogue", summary="Actions, events, tasks and trajectories to choose from")
async def get_catalogue(session: SessionDep) -> SkillCatalogue:
    """The action vocabulary (parameters and types), trajectory types, the lifecycle FSMs of
    the application and iTaSC levels, the tasks with their outputs, feature coordinates,
    joints, and the events of the saved skills — all from the engine."""
    names = await _names(session)
    document = await run_in_threadpool(_load, _folder(session), session.skill_renames)
    model = document.model()
    tasks = [m.name for m in model.machines if m.kind == "task"]
    return SkillCatalogue(
        actions=action_catalogue(),
        trajectories=trajectory_catalogue(),
        lifecycle=lifecycle_machines(tasks),
        tasks={k: list(v) for k, v in (names.ccs or {}).items()},
        features=sorted(names.features or ()),
        joints=sorted(names.joints or ()),
        events=event_catalogue(model),
    )


def _check(model: SkillModel, folder: Path, names: SkillNames,
           renames: dict[str, str] | None = None) -> list[SkillIssue]:
    try:
        return check_model(model, folder, names, renamed_texts(folder, renames or {}))
    except SkillError as error:
        raise CommandError(str(error), path="machines") from error


@router.post("/validate", summary="Check an edited skill model")
async def validate(body: SkillModel, session: SessionDep) -> ValidationAnswer:
    """Every problem of the model as it would be saved: the engine's errors (file, line,
    column) and the editor's warnings, each naming the element at fault."""
    names = await _names(session)
    issues = await run_in_threadpool(_check, body, _folder(session), names,
                                     session.skill_renames)
    return ValidationAnswer(
        valid=not any(i.severity == "error" for i in issues),
        issues=[_issue(i) for i in issues],
        events=event_catalogue(body),
    )


def _save(model: SkillModel, folder: Path, renames: dict[str, str]) -> list[str]:
    document = _load(folder, renames)
    try:
        written = document.save(model)
    except SkillError as error:
        raise CommandError(str(error), path="machines") from error
    return [str(p.relative_to(folder)) for p in written]


@router.put("/model", summary="Save the skill files and reload the session's skills")
async def put_model(body: SkillModel, session: SessionDep) -> SaveAnswer:
    """Write the model into the skill files (only the changed ones; comments, key order and
    style kept; previous versions as ``<file>.bak``), then reload the session's skills: a
    running session goes on with the new FSMs from their initial states. A model with
    errors is refused (422) and nothing is written."""
    if not body.machines:
        raise CommandError("the model has no machines", path="machines")
    folder = _folder(session)
    names = await _names(session)
    issues = await run_in_threadpool(_check, body, folder, names, session.skill_renames)
    errors = [i for i in issues if i.severity == "error"]
    if errors:
        shown = "; ".join(
            f"{e.element.machine}:{e.line or '?'}: {e.message}" for e in errors[:5]
        )
        more = f" (and {len(errors) - 5} more)" if len(errors) > 5 else ""
        raise CommandError(
            f"the skills have {len(errors)} error(s), nothing was saved: {shown}{more}",
            path="machines",
        )
    written = await run_in_threadpool(_save, body, folder, session.skill_renames)
    reloaded = False
    if written:
        await session.reload_skills()
        reloaded = True
    document = await run_in_threadpool(_load, folder, session.skill_renames)
    return SaveAnswer(
        written=written,
        machines=document.model().machines,
        issues=[_issue(i) for i in issues],
        reloaded=reloaded,
    )
