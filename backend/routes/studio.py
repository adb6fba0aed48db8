"""What the browser studio needs beside the project API: ``/api/studio/*``.

* ``GET /api/studio/catalog``: robot models, ready objects, VKC chains and trajectory types
  to choose from in forms;
* ``GET /api/studio/bodies``: each body's links (for object frames) and joints, with
  the robots' joint velocity limits (for plots);
* ``GET /api/studio/links``, ``POST /api/studio/reach``: see :mod:`backend.routes.start_pose`;
* ``GET /api/studio/saved``: the project as saved in its folder (not the running one), so
  the studio can show the saved project, its edited draft and the live session apart;
* ``POST /api/studio/save``: write a given project (the studio's draft) to the project file
  without touching the running session;
* ``GET /api/studio/projects``: the project folders of the projects root (the folder the
  server's first project was in);
* ``POST /api/studio/open``, ``POST /api/studio/new``: switch the session to another project
  of the projects root, or to a new one made from a template;
* ``POST /api/studio/preview``: what saving a draft would change in ``project.yaml`` (the
  same path as saving, without writing), as before/after text and a unified diff, with the
  skill files whose references to renamed CCs/VKCs the save renames;
* ``POST /api/studio/rename``: rename an object frame, VKC or CC of the running session
  (references follow, in the running skills too), keeping the run and its FSM states.
"""

from __future__ import annotations

import difflib
import shutil
from pathlib import Path
from typing import Literal

from fastapi import APIRouter
from pydantic import BaseModel, ConfigDict, Field
from starlette.concurrency import run_in_threadpool

from backend.commands import CommandError
from backend.errors import ERROR_RESPONSES
from backend.models import NAME_PATTERN
from backend.routes import SessionDep
from backend.routes.start_pose import finite, robot_links
from backend.runner import Runner
from backend.session import confined_path, save_spec, updated_document
from studio.application import SOLVERS
from studio.project.io import PROJECT_FILE, ProjectError, load_project
from studio.project.schema import ProjectSpec
from studio.project.yaml_io import ProjectDocument, dump_yaml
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
    "minimum_jerk": {"start": "vector", "goal": "vector", "duration": "number"},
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
    solvers: dict[str, str] = Field(
        default_factory=dict, description="solver type → its priorities: strict or weighted"
    )


class BodyInfo(BaseModel):
    """A robot or object of the running application."""

    kind: str = Field(examples=["robot"])
    segments: list[str]
    joints: list[str] = Field(default_factory=list, description="Robot.joint names")
    velocity_limits: list[float | None] = Field(default_factory=list,
                                                description="[rad/s or m/s], null = none")
    lower: list[float | None] = Field(default_factory=list,
                                      description="joint position limits [rad or m], null = none")
    upper: list[float | None] = Field(default_factory=list)
    home: list[float] = Field(default_factory=list,
                              description="the model's default joint positions [rad or m]")


class SaveDraft(BaseModel):
    """A project to write to the project file."""

    model_config = ConfigDict(extra="forbid")
    project: ProjectSpec


class ProjectEntry(BaseModel):
    """A project folder."""

    name: str
    open: bool
    description: str = ""


#: Folder names of projects: a letter or digit first, then letters, digits, ``_`` and ``-``.
FOLDER_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_\-]{0,63}$"


class OpenProject(BaseModel):
    """A project folder of the projects root to open."""

    model_config = ConfigDict(extra="forbid")
    path: str = Field(pattern=FOLDER_PATTERN, examples=["laser_tracing"])


class NewProject(BaseModel):
    """A new project folder in the projects root, from a template."""

    model_config = ConfigDict(extra="forbid")
    name: str = Field(pattern=FOLDER_PATTERN, examples=["my_project"])
    template: str = Field(default="empty", pattern=FOLDER_PATTERN,
                          description='"empty", or a project of the root to copy')


class OpenedProject(BaseModel):
    """The project the session switched to."""

    name: str = Field(description="the project folder")
    project: ProjectSpec


class SkillFilePreview(BaseModel):
    """A skill file that saving rewrites (renamed references)."""

    file: str = Field(description="relative to the project folder")
    before: str
    after: str
    diff: str


class SavePreview(BaseModel):
    """What saving would write: the file now, the file after saving, a unified diff."""

    before: str
    after: str
    diff: str = Field(description="unified diff of project.yaml, then of each skill file "
                      "saving rewrites (empty: nothing changes)")
    skill_files: list[SkillFilePreview] = Field(
        default_factory=list, description="skill files whose references saving renames")


class RenameElement(BaseModel):
    """Rename an element of the running session."""

    model_config = ConfigDict(extra="forbid")
    resource: Literal["robots", "objects", "object_frames", "vkcs", "tasks"]
    old: str = Field(alias="from", pattern=NAME_PATTERN)
    new: str = Field(alias="to", pattern=NAME_PATTERN)


@router.get("/catalog", summary="Models, chains and trajectories to choose from")
async def catalog() -> Catalog:
    """Robot models (example-robot-data), ready objects, VKC chains, trajectory types."""
    return Catalog(
        robot_models=[ModelEntry(name=k, description=v.description)
                      for k, v in ROBOT_MODELS.items()],
        object_models=list(READY_OBJECTS),
        chains=list(CHAINS),
        trajectories=TRAJECTORIES,
        solvers={name: solver.priorities for name, solver in SOLVERS.items()},
    )


@router.get("/bodies", summary="Segments and joints of every body")
async def bodies(session: SessionDep) -> dict[str, BodyInfo]:
    """Each robot's links and object's segments (what object frames attach to; a robot's
    joints are listed apart) and each robot's joints."""

    def read(runner: Runner) -> dict[str, BodyInfo]:
        scene = runner.app.scene
        out: dict[str, BodyInfo] = {}
        frame_names = {f.name for f in runner.spec.object_frames}
        for name, robot in scene.robots.items():
            joints = [j for j in scene.joint_names() if j.startswith(f"{name}.")]
            out[name] = BodyInfo(
                kind="robot",
                segments=[s for s in robot_links(robot) if s not in frame_names],
                joints=joints,
                velocity_limits=finite(robot.velocity_limit)[: len(joints)],
                lower=finite(robot.lower), upper=finite(robot.upper),
                home=[float(v) for v in robot.home],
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


class SavedDraft(BaseModel):
    """What a save wrote."""

    path: str = Field(examples=[PROJECT_FILE])
    skill_files: list[str] = Field(
        default_factory=list,
        description="skill files whose references to renamed CCs/VKCs were renamed too")


@router.post("/save", summary="Save a draft as the project file")
async def save_draft(body: SaveDraft, session: SessionDep) -> SavedDraft:
    """Write ``project`` to ``project.yaml``, changing only what differs from the file on disk
    (comments and formatting survive; the previous file is kept as ``project.yaml.bak``); the
    running session is not touched. CCs and VKCs renamed in the session that the skill files
    name are renamed in those files too (only those words change; ``<file>.bak`` kept)."""
    path = confined_path(session.project_dir, PROJECT_FILE)
    await run_in_threadpool(save_spec, session.project_dir, body.project, path)
    written = await run_in_threadpool(session.write_skill_renames, body.project)
    return SavedDraft(path=PROJECT_FILE, skill_files=written)


def _description(project_dir: Path) -> str:
    try:
        document = ProjectDocument.load(project_dir)
        text = document.plain().get("description", "")
    except Exception:  # a broken project is still listed: opening it says what is wrong
        return ""
    return str(text) if isinstance(text, str) else ""


def _list_projects(root: Path, open_dir: Path) -> list[ProjectEntry]:
    return [
        ProjectEntry(name=p.name, open=p == open_dir, description=_description(p))
        for p in sorted(root.iterdir())
        if p.is_dir() and (p / PROJECT_FILE).is_file()
    ]


@router.get("/projects", summary="Project folders of the projects root")
async def projects(session: SessionDep) -> list[ProjectEntry]:
    """Folders holding a ``project.yaml`` in the projects root (the folder the server's first
    project was in), with their descriptions; ``open`` marks the session's project."""
    return await run_in_threadpool(_list_projects, session.projects_root, session.project_dir)


def _project_folder(session: SessionDep, name: str, *, exists: bool) -> Path:
    """``name`` inside the projects root; it must (``exists``) or must not hold a project."""
    folder = confined_path(session.projects_root, name)
    if exists and not (folder / PROJECT_FILE).is_file():
        raise CommandError(f"no project {name!r} in the projects folder", code="not_found",
                           path="path")
    if not exists and folder.exists():
        raise CommandError(f"{name!r} exists already", code="conflict", path="name")
    return folder


@router.post("/open", summary="Open another project")
async def open_project(body: OpenProject, session: SessionDep) -> OpenedProject:
    """Switch the session to project ``path`` of the projects root: the running project is
    stopped (the robots hold still) and the new one is loaded, idle at time 0; the live
    stream and the 3D view follow. Unsaved drafts are the client's to keep or drop. A
    project that does not load leaves the open one running (422)."""
    folder = _project_folder(session, body.path, exists=True)
    spec = await session.switch_to(folder)
    return OpenedProject(name=folder.name, project=spec)


def empty_project(name: str) -> dict[str, object]:
    """The ``empty`` template: one Panda at the world origin, nothing else (a scene needs a
    robot to run)."""
    return {
        "format": ProjectSpec.model_fields["format"].default,
        "name": name,
        "description": "A new project: add objects, object frames, VKCs and CCs.",
        "robots": [{"name": "Robot", "model": "panda"}],
    }


def _make_project(root: Path, folder: Path, name: str, template: str) -> None:
    """Create ``folder``: an empty project named ``name``, or a copy of ``template``."""
    if template == "empty":
        folder.mkdir()
        text = f"# {name}: made in iTaSC Studio\n" + dump_yaml(empty_project(name))
        (folder / PROJECT_FILE).write_text(text, encoding="utf-8")
        return
    source = root / template
    shutil.copytree(source, folder, ignore=shutil.ignore_patterns("*.bak", "__pycache__"))
    try:
        document = ProjectDocument.load(folder)
        document.set(["name"], name)
        document.save(backup=False)
    except Exception:
        shutil.rmtree(folder, ignore_errors=True)
        raise


@router.post("/new", status_code=201, summary="Create a project and open it")
async def new_project(body: NewProject, session: SessionDep) -> OpenedProject:
    """Create folder ``name`` in the projects root, with the ``empty`` project (a Panda) or
    a copy of the project ``template`` (renamed; ``.bak`` files left out), and open it (as
    ``POST /api/studio/open``). A project that does not build is removed again (422)."""
    folder = _project_folder(session, body.name, exists=False)
    if body.template != "empty":
        _project_folder(session, body.template, exists=True)
    try:
        await run_in_threadpool(_make_project, session.projects_root, folder, body.name,
                                body.template)
    except (OSError, ValueError) as error:
        raise CommandError(f"could not create {body.name!r}: {error}",
                           code="invalid_project", path="name") from error
    try:
        spec = await session.switch_to(folder)
    except CommandError:
        await run_in_threadpool(shutil.rmtree, folder, True)
        raise
    return OpenedProject(name=folder.name, project=spec)


def _unified(before: str, after: str, file: str) -> str:
    return "".join(difflib.unified_diff(
        before.splitlines(keepends=True), after.splitlines(keepends=True),
        fromfile=f"{file} (file)", tofile=f"{file} (after saving)", n=2))


def preview_save(
    project_dir: Path, spec: ProjectSpec, skill_texts: dict[str, str] | None = None
) -> SavePreview:
    """The text ``project.yaml`` has and would have after saving ``spec`` (the path of
    :func:`backend.session.save_spec`: :func:`backend.session.updated_document`, nothing
    written), and the skill files ``skill_texts`` (path relative to the project → text
    after saving) that the save rewrites."""
    path = project_dir / PROJECT_FILE
    before = path.read_text(encoding="utf-8") if path.is_file() else ""
    document = updated_document(project_dir, spec)
    if document is not None:
        after = document.dumps()
    else:  # no valid file to edit: it is written afresh
        after = dump_yaml(spec.model_dump(mode="json", exclude_none=True))
    diff = _unified(before, after, PROJECT_FILE)
    skill_files: list[SkillFilePreview] = []
    for file, new in sorted((skill_texts or {}).items()):
        old = (project_dir / file).read_text(encoding="utf-8")
        skill_files.append(SkillFilePreview(file=file, before=old, after=new,
                                            diff=_unified(old, new, file)))
    diff += "".join(f.diff for f in skill_files)
    return SavePreview(before=before, after=after, diff=diff, skill_files=skill_files)


@router.post("/preview", summary="What saving a draft would change in the file")
async def preview(body: SaveDraft, session: SessionDep) -> SavePreview:
    """Run the same path as ``POST /api/studio/save`` without writing: the project file now,
    after saving ``project``, and the unified diff between them, followed by the diffs of
    the skill files whose references to renamed CCs/VKCs the save renames."""
    texts = await run_in_threadpool(session.skill_texts_on_save, body.project)
    return await run_in_threadpool(preview_save, session.project_dir, body.project, texts)


@router.post("/rename", summary="Rename an element of the running session")
async def rename(body: RenameElement, session: SessionDep) -> ProjectSpec:
    """Rename an object frame, VKC or CC of the running project; references follow (in the
    running skills too; the skill files follow when the project is saved). The run goes
    on: state, time, joint positions, trajectory clocks, activations and the skills' FSM
    states are kept, only the names in the live stream change."""
    return await session.rename(body.resource, body.old, body.new)
