"""A session: one open project, its application and the runner thread that ticks it.

Request handlers (asyncio) and the 3D view (viser's thread pool) talk to the engine only
through :meth:`Session.call` / :meth:`Session.submit`, i.e. the runner's command queue.
Structural edits and resets build the new application *outside* the control thread (it
takes tens of milliseconds to load models) while the robots hold still, then hand it over
in one command.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from starlette.concurrency import run_in_threadpool

from backend.commands import CommandError
from backend.edits import (
    RenameFinder,
    Renames,
    SpecTransform,
    detect_renames,
    rename_element,
)
from backend.runner import Runner
from backend.state import EventRecord, LiveFrame, RunState
from studio.application import Application
from studio.project.files import atomic_write_text
from studio.project.io import PROJECT_FILE, ProjectError, build_application, load_project
from studio.project.schema import ProjectSpec
from studio.project.sync import apply_spec
from studio.project.yaml_io import ProjectDocument, dump_yaml
from studio.skills.project import ProjectSkills, load_project_skills

T = TypeVar("T")

#: How long a request waits for the runner to take its command [s].
COMMAND_TIMEOUT_S = 15.0


def confined_path(root: Path, relative: str) -> Path:
    """``root / relative``, refusing anything that leaves ``root`` (``..``, absolute, links).

    Raises:
        CommandError: the path is absolute or resolves outside ``root``.
    """
    candidate = Path(relative)
    if not relative or candidate.is_absolute() or "\\" in relative or "\x00" in relative:
        raise CommandError(f"{relative!r}: give a path relative to the project folder",
                           code="forbidden", path="path")
    resolved_root = root.resolve()
    resolved = (resolved_root / candidate).resolve()
    if not resolved.is_relative_to(resolved_root) or resolved == resolved_root:
        raise CommandError(f"{relative!r} leaves the project folder", code="forbidden",
                           path="path")
    return resolved


#: Where each renamable resource's elements are in a project file.
_RENAMED_LISTS = {"object_frames": "object_frames", "vkcs": "virtual_kinematic_chains",
                  "tasks": "constraint_controllers"}


def apply_renames(document: ProjectDocument, spec: ProjectSpec) -> None:
    """Rename, in place, the elements of ``document`` that ``spec`` only renamed
    (:func:`backend.edits.detect_renames`), so that :func:`apply_spec` then edits their
    references and keeps each element's lines and comments instead of removing the old
    element and appending a new one."""
    renames = detect_renames(document.spec, spec)
    for resource, field in _RENAMED_LISTS.items():
        pairs: dict[str, str] = getattr(renames, resource)
        if not pairs:
            continue
        items = document.plain().get(field) or []
        for index, item in enumerate(items):
            if isinstance(item, dict) and item.get("name") in pairs:
                document.set([field, index, "name"], pairs[item["name"]])


def updated_document(project_dir: Path, spec: ProjectSpec) -> ProjectDocument | None:
    """The project file of ``project_dir`` edited to describe ``spec`` (renames in place,
    then :func:`apply_spec`), not written; None when there is no valid file to edit."""
    if not (project_dir / PROJECT_FILE).is_file():
        return None
    try:
        document = ProjectDocument.load(project_dir)
        apply_renames(document, spec)
        apply_spec(document, spec)
    except ValueError:  # the file on disk is not a valid project now: it is written afresh
        return None
    return document


def save_spec(project_dir: Path, spec: ProjectSpec, path: Path) -> Path:
    """Write ``spec`` to ``path`` without losing what the user wrote in the project file.

    The differences between the project file on disk and ``spec`` are applied to the file
    (:func:`studio.project.sync.apply_spec`), so comments, key order and formatting survive;
    the write is atomic and keeps the previous version as ``<file>.bak``. A folder without a
    project file gets a freshly written one.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    document = updated_document(project_dir, spec)
    if document is not None:
        return document.save(path)
    data: dict[str, Any] = spec.model_dump(mode="json", exclude_none=True)
    atomic_write_text(path, dump_yaml(data), backup=True)
    return path


def current_joint_positions(app: Application) -> dict[str, list[float]]:
    """The current joint positions of every robot of ``app``, by robot name."""
    robots_state = app.robots
    if robots_state is None:
        return {}
    return {
        name: robots_state.q[app.scene.joint_columns(name)].tolist() for name in app.scene.robots
    }


def with_joint_positions(spec: ProjectSpec, q_by_robot: dict[str, list[float]]) -> ProjectSpec:
    """A copy of ``spec`` whose robots start at ``q_by_robot`` (where the count matches)."""
    robots = []
    for robot in spec.robots:
        q = q_by_robot.get(robot.name)
        if q is not None and (robot.q is None or len(robot.q) == len(q)):
            robots.append(robot.model_copy(update={"q": q}))
        else:
            robots.append(robot)
    return spec.model_copy(update={"robots": robots})


def build_parts(spec: ProjectSpec, project_dir: Path) -> tuple[Application, ProjectSkills | None]:
    """The application a project describes and its skills (None when it has none).

    Raises:
        ProjectError: the project or its skill files are invalid.
    """
    app = build_application(spec, project_dir)
    try:
        supervisor = load_project_skills(project_dir, app, folder=getattr(spec, "skills", None))
    except ValueError as error:  # SkillFileError lists every problem
        raise ProjectError(str(error)) from error
    return app, ProjectSkills(app, supervisor) if supervisor is not None else None


class Session:
    """One open project with its runner.

    Args:
        project_dir: the project folder (every file path a client gives stays inside it).
        spec: the project as loaded.
        app: the application built from ``spec``.
    """

    def __init__(
        self,
        project_dir: Path,
        spec: ProjectSpec,
        app: Application,
        *,
        skills: ProjectSkills | None = None,
        realtime: bool = False,
    ) -> None:
        self.project_dir = project_dir.resolve()
        #: the folder whose project folders the session may switch to (fixed at start)
        self.projects_root = self.project_dir.parent
        self.realtime = realtime
        self.runner = Runner(app, spec, realtime=realtime, skills=skills)
        self._structure_lock = asyncio.Lock()

    @classmethod
    def open(cls, project_dir: Path, *, realtime: bool = False) -> Session:
        """Load and build the project in ``project_dir`` (raises ``ProjectError``).

        ``realtime`` asks the OS for real-time scheduling of the runner thread.
        """
        spec = load_project(project_dir)
        app, skills = build_parts(spec, project_dir)
        return cls(project_dir, spec, app, skills=skills, realtime=realtime)

    # ------------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        """Start the runner thread."""
        self.runner.start_thread()

    def close(self) -> None:
        """Stop the runner thread."""
        self.runner.shutdown()

    # ---------------------------------------------------------------------- the queue
    def submit(self, name: str, action: Callable[[Runner], T]) -> concurrent.futures.Future[T]:
        """Queue ``action`` for the runner from any thread; returns its future."""
        return self.runner.commands.submit(name, action)

    async def call(self, name: str, action: Callable[[Runner], T]) -> T:
        """Queue ``action`` and wait (asynchronously) for its result."""
        if not self.runner.alive:
            raise CommandError("the session's runner is not running", code="unavailable")
        future = self.submit(name, action)
        try:
            return await asyncio.wait_for(asyncio.wrap_future(future), COMMAND_TIMEOUT_S)
        except TimeoutError:
            future.cancel()
            raise CommandError(f"the runner did not take {name!r} in time",
                               code="unavailable") from None

    # --------------------------------------------------------------------- read access
    @property
    def spec(self) -> ProjectSpec:
        """The project as it runs now (live edits included); immutable by convention."""
        return self.runner.spec

    @property
    def frame(self) -> LiveFrame:
        """The latest published live frame."""
        frame = self.runner.latest
        assert frame is not None
        return frame

    # --------------------------------------------------------------------- run control
    async def start_run(self) -> None:
        """Run in real time."""
        await self.call("start", Runner.start)

    async def stop_run(self) -> None:
        """Stop running."""
        await self.call("stop", Runner.stop)

    async def pause_run(self) -> None:
        """Pause a run."""
        await self.call("pause", Runner.pause)

    async def step_run(self, count: int) -> None:
        """Run ``count`` ticks now and stay paused."""
        await self.call("step", lambda runner: runner.step(count))

    async def post_event(self, name: str, source: str = "api") -> EventRecord:
        """Send an event (logged, streamed, and delivered to the skills when they exist)."""
        return await self.call("event", lambda runner: runner.post_event(name, source))

    async def reset(self) -> None:
        """Rebuild the application from the current project: time 0, initial ``q``, no error."""
        async with self._structure_lock:
            spec = self.spec
            app, skills = await self._build(spec)
            await self.call("reset", lambda runner: runner.reset_run(app, spec, skills))

    # ------------------------------------------------------------------ project edits
    async def _build(self, spec: ProjectSpec) -> tuple[Application, ProjectSkills | None]:
        try:
            return await run_in_threadpool(build_parts, spec, self.project_dir)
        except ProjectError as error:
            # name files relative to the project folder: clients need not see server paths
            message = str(error).replace(f"{self.project_dir}/", "")
            raise CommandError(message, code="invalid_project") from error
        except Exception as error:  # the engine choked on a strange project: still bad input
            message = f"{type(error).__name__}: {error}"
            raise CommandError(message, code="invalid_project") from error

    async def restructure(
        self, transform: SpecTransform, *, renames: RenameFinder | None = None
    ) -> ProjectSpec:
        """Apply a structural edit: the robots hold still while the application is rebuilt.

        The new application starts at the robots' current joint positions; CCs whose spec
        did not change keep their trajectory clock; the run state is restored. The skills
        are reloaded for the new application: their FSMs start again from their initial
        states.

        ``renames`` tells, from the old and the new project, which CCs were only renamed
        (old name → new name): those keep their trajectory clock and activation too.

        Raises:
            CommandError: the transformation or the rebuilt project is invalid (nothing
                changes then).
        """
        async with self._structure_lock:

            def hold(runner: Runner) -> tuple[RunState, ProjectSpec, dict[str, list[float]]]:
                previous = runner.state
                if previous is RunState.RUNNING:
                    runner.pause()
                return previous, runner.spec, current_joint_positions(runner.app)

            previous, spec, q_now = await self.call("hold", hold)

            def resume(runner: Runner) -> None:
                if previous is RunState.RUNNING and runner.state is RunState.PAUSED:
                    runner.start()

            try:
                new_spec = transform(spec)
                app, skills = await self._build(with_joint_positions(new_spec, q_now))
            except Exception:
                await self.call("resume", resume)
                raise

            renamed = renames(spec, new_spec) if renames is not None else Renames()
            was_named = {new: old for old, new in renamed.tasks.items()}

            def swap(runner: Runner) -> None:
                old = runner.app
                old_specs = {cc.name: cc for cc in spec.constraint_controllers}
                for cc_spec in new_spec.constraint_controllers:
                    cc = app.ccs[cc_spec.name]
                    old_name = was_named.get(cc_spec.name, cc_spec.name)
                    previous_spec = old_specs.get(old_name)
                    if (previous_spec is not None and old_name in old.ccs
                            and renamed.cc_renamed(previous_spec) == cc_spec):
                        previous_cc = old.ccs[old_name]
                        cc.trajectory_start_time = previous_cc.trajectory_start_time
                        cc.wy_global = previous_cc.wy_global
                    else:
                        cc.trajectory_start_time = old.time
                runner.install(app, new_spec, keep_time=True, skills=skills)
                resume(runner)

            await self.call("swap", swap)
            return new_spec

    async def replace_project(self, spec: ProjectSpec) -> ProjectSpec:
        """Replace the whole project (a structural edit).

        CCs that were only renamed (:func:`backend.edits.detect_renames`) keep their
        trajectory clock and activation, like unchanged ones.
        """
        return await self.restructure(lambda _old: spec, renames=detect_renames)

    async def rename(self, resource: str, old_name: str, new_name: str) -> ProjectSpec:
        """Rename an object frame, VKC or CC of the running project (references follow).

        A rename changes no behaviour: the run keeps its state, time and joint positions,
        and the renamed CC (or the CCs of a renamed VKC or frame) its trajectory clock and
        activation; only the labels of the live stream change.
        """
        return await self.restructure(
            rename_element(resource, old_name, new_name),
            renames=lambda _old, _new: Renames.of(resource, old_name, new_name),
        )

    async def reload_skills(self) -> None:
        """Load the skill files again (after the skill editor saved them).

        A structural edit that keeps the project: the application is rebuilt with the new
        skills at the robots' current joint positions and time; a running session goes on
        running with the new FSMs from their initial states, an idle one starts them with
        its next start.

        Raises:
            CommandError: the skill files are invalid (the old skills keep running).
        """
        await self.restructure(lambda spec: spec)

    # ---------------------------------------------------------------- other projects
    async def switch_to(self, project_dir: Path) -> ProjectSpec:
        """Make the project in ``project_dir`` the session's project.

        The new application is built first (while the old one keeps running); then the old
        runner is stopped cleanly (its robots hold still, pending commands are refused) and
        the new one takes over, idle at time 0. Everything that reads the session's
        ``runner``, ``spec`` or ``frame`` (REST routes, the live stream, the 3D view)
        follows: the live stream's next message is a ``hello`` of the new project.

        Raises:
            CommandError: the project cannot be loaded or built (the old one stays open).
        """
        async with self._structure_lock:
            project_dir = project_dir.resolve()
            try:
                spec = await run_in_threadpool(load_project, project_dir)
                app, skills = await run_in_threadpool(build_parts, spec, project_dir)
            except ProjectError as error:
                message = str(error).replace(f"{self.projects_root}/", "")
                raise CommandError(message, code="invalid_project") from error
            old = self.runner
            runner = Runner(app, spec, realtime=self.realtime, skills=skills)
            # live clients compare scene versions: make the new one differ from the old one's
            runner.scene_version = old.scene_version + 1
            runner.publish()
            was_alive = old.alive
            await run_in_threadpool(old.shutdown)
            self.runner = runner
            self.project_dir = project_dir
            if was_alive:
                runner.start_thread()
            return spec

    def save(self, relative_path: str = PROJECT_FILE) -> Path:
        """Write the running project into the project folder; returns the path.

        The edits are applied to the project file as it is on disk
        (:func:`studio.project.sync.apply_spec`), so comments, key order and formatting the
        user wrote survive; the write is atomic and the previous version is kept as
        ``<file>.bak``. A project folder without a file gets a freshly written one.
        """
        path = confined_path(self.project_dir, relative_path)
        if path.suffix not in {".yaml", ".yml"}:
            raise CommandError("the project file must end in .yaml or .yml", path="path")
        return save_spec(self.project_dir, self.spec, path)
