"""A session: one open project, its application and the runner thread that ticks it.

Request handlers (asyncio) and the 3D view (viser's thread pool) talk to the engine only
through :meth:`Session.call` / :meth:`Session.submit`, i.e. the runner's command queue.
A structural edit is planned outside the control thread (the difference of two project
specs as edits of the application, new models loaded there) and applied by the runner
between two ticks; a reset builds a new application outside the control thread and hands
it over in one command.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import functools
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from starlette.concurrency import run_in_threadpool

from backend.commands import CommandError
from backend.edits import SpecTransform, rename_element
from backend.project_files import (
    apply_renames,
    confined_path,
    save_spec,
    saved_renames,
    updated_document,
)
from backend.runner import Runner
from backend.session_skills import (
    SkillsOff,
    build_parts,
    build_studio_parts,
    composed_renames,
    load_project_for_studio,
    prepare_skills,
    renames_skills,
    skills_off,
)
from backend.state import EventRecord, LiveFrame
from studio.application import Application
from studio.project.build import expanded_tasks
from studio.project.files import atomic_write_text
from studio.project.io import PROJECT_FILE, ProjectError
from studio.project.live import Expanded, plan_edit
from studio.project.renames import RenameFinder, Renames, detect_renames
from studio.project.schema import ProjectSpec
from studio.skills.project import ProjectSkills, skill_files_fingerprint, skills_dir
from studio.skills.references import renamed_texts

__all__ = ["COMMAND_TIMEOUT_S", "Session", "SkillsOff", "apply_renames", "build_parts",
           "build_studio_parts", "confined_path", "save_spec", "updated_document"]

T = TypeVar("T")

#: How long a request waits for the runner to take its command [s].
COMMAND_TIMEOUT_S = 15.0


def _expanded(spec: ProjectSpec, project_dir: Path) -> Expanded | None:
    """``spec``'s expanded VKCs and CCs (None: a package cannot be read now)."""
    try:
        return expanded_tasks(spec, project_dir)
    except ProjectError:
        return None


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
        skills_off: SkillsOff | None = None,
        realtime: bool = False,
    ) -> None:
        self.project_dir = project_dir.resolve()
        #: the skill files' problems while they keep the skills off (None: skills fine)
        self.skills_off = skills_off
        #: CC/VKC renames (name in the skill files → name now) that the running skills use
        #: and the files do not yet: written into them when the project is saved
        self.skill_renames: dict[str, str] = {}
        #: the folder whose project folders the session may switch to (fixed at start)
        self.projects_root = self.project_dir.parent
        self.realtime = realtime
        self.runner = Runner(app, spec, realtime=realtime, skills=skills)
        self._structure_lock = asyncio.Lock()
        #: the running spec's VKCs and CCs with its task packages expanded (the packages on
        #: disk may change before the next edit: an update)
        self._expanded: Expanded | None = _expanded(spec, self.project_dir)

    @classmethod
    def open(
        cls, project_dir: Path, *, realtime: bool = False, rate_hz: float | None = None
    ) -> Session:
        """Load and build the project in ``project_dir`` (raises ``ProjectError``).

        Skill files that fail the engine's checks do not refuse the project: it opens with
        its skills off (:attr:`skills_off` lists the problems) so that the studio's skill
        editor can fix them. ``realtime`` asks the OS for real-time scheduling of the
        runner thread; ``rate_hz`` runs it at that control rate [Hz] instead of the
        project's (the session's project then says so: a save writes it).
        """
        spec, problems = load_project_for_studio(project_dir)
        if rate_hz is not None:
            spec = spec.model_copy(update={"rate_hz": rate_hz})
        app, skills, off = build_studio_parts(spec, project_dir)
        if problems and off is None:  # the checks and the build disagree: keep them off
            off, skills = skills_off(project_dir, spec, problems), None
        return cls(project_dir, spec, app, skills=skills, skills_off=off, realtime=realtime)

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
        """Rebuild the application from the current project: time 0, initial ``q``, no error.

        The skill files are read again; FSMs start from their initial states (skill files
        with problems leave the skills off, as when opening the project)."""
        async with self._structure_lock:
            spec = self.spec
            try:
                app, skills, off = await run_in_threadpool(
                    build_studio_parts, spec, self.project_dir, self.skill_renames)
            except Exception as error:
                raise self._invalid(error) from error

            def reset(runner: Runner) -> None:
                runner.reset_run(app, spec, skills)
                self.skills_off = off

            await self.call("reset", reset)

    # ------------------------------------------------------------------ project edits
    def _invalid(self, error: Exception) -> CommandError:
        """A build or plan failure as a request error (paths relative to the project)."""
        if isinstance(error, CommandError):
            return error
        message = str(error) if isinstance(error, ProjectError) else (
            f"{type(error).__name__}: {error}")
        return CommandError(message.replace(f"{self.project_dir}/", ""),
                            code="invalid_project")

    async def apply_edit(
        self, transform: SpecTransform, *, renames: RenameFinder | None = None
    ) -> ProjectSpec:
        """Apply a structural edit to the running application, between two ticks.

        ``transform`` makes the edited project from the current one; the difference
        becomes edits of the application (:func:`studio.project.live.plan_edit`: models
        of new bodies are loaded before, outside the control thread) that the runner
        applies between two ticks, in one command. The robots do not stop: what the edit
        does not touch keeps its state (joint positions, time, χf, trajectory clocks,
        activations, tuned gains, the skills' states, monitors, ramps, queued events).

        Skills: while they are on, their names are checked against the edited
        application; an edit that breaks them is undone and refused. A rename of a CC,
        VKC or robot that the skills name renames it in the running skills too (they are
        loaded from the renamed texts and continue the old ones' run; the files follow
        when the project is saved, :attr:`skill_renames`). While the skills are off
        (:attr:`skills_off`) they are tried again after the edit.

        ``renames`` tells, from the old and the new project, which elements were only
        renamed (old name → new name): those are renamed in place.

        Raises:
            CommandError: the transformation or the edited project is invalid (nothing
                changes then).
        """
        async with self._structure_lock:
            spec = self.spec
            new_spec = transform(spec)
            renamed = renames(spec, new_spec) if renames is not None else Renames()
            pending = composed_renames(self.skill_renames, renamed)
            skills = self.runner.skills
            try:
                plan = await run_in_threadpool(functools.partial(
                    plan_edit, spec, new_spec, self.project_dir, renamed,
                    old_expanded=self._expanded,
                    keep_trajectories=isinstance(skills, ProjectSkills)))
            except Exception as error:
                raise self._invalid(error) from error
            fresh: ProjectSkills | SkillsOff | None = None
            if isinstance(skills, ProjectSkills) and renames_skills(renamed):
                fresh = await run_in_threadpool(prepare_skills, self.project_dir, new_spec,
                                                self.runner.app, pending)

            def edit(runner: Runner) -> None:
                app = runner.app
                try:
                    plan.apply(app)
                except ProjectError as error:
                    raise self._invalid(error) from error
                running = fresh if isinstance(fresh, ProjectSkills) else runner.skills
                if isinstance(running, ProjectSkills) and self.skills_off is None:
                    issues = running.name_issues(app)
                    if issues or isinstance(fresh, SkillsOff):
                        plan.undo(app)
                        messages = [str(i) for i in issues] or (
                            fresh.messages if isinstance(fresh, SkillsOff) else [])
                        raise self._invalid(ProjectError(
                            "the edit breaks the skills: " + "; ".join(messages)))
                if isinstance(fresh, ProjectSkills) and isinstance(skills, ProjectSkills):
                    fresh.carry_from(skills, {**renamed.vkcs, **renamed.tasks})
                    runner.replace_skills(fresh)
                runner.structure_changed(new_spec)
                self.skill_renames = pending
                self._expanded = plan.expanded

            await self.call("edit", edit)
            if self.skills_off is not None:
                await self._retry_skills(new_spec)
            return new_spec

    #: the name the package routes use
    restructure = apply_edit

    async def _retry_skills(self, spec: ProjectSpec) -> None:
        """Skills that are off: load them again (after an edit or a save of their files);
        when they pass now they turn on (from their initial states), else their problems
        are updated."""
        loaded = await run_in_threadpool(prepare_skills, self.project_dir, spec,
                                         self.runner.app, self.skill_renames)

        def install(runner: Runner) -> None:
            if isinstance(loaded, ProjectSkills):
                issues = loaded.name_issues(runner.app)
                if issues:
                    self.skills_off = skills_off(self.project_dir, spec, issues)
                    return
            self.skills_off = loaded if isinstance(loaded, SkillsOff) else None
            runner.replace_skills(loaded if isinstance(loaded, ProjectSkills) else None)

        await self.call("skills", install)

    async def replace_project(self, spec: ProjectSpec) -> ProjectSpec:
        """Replace the whole project (a structural edit). Elements that were only renamed
        (:func:`studio.project.renames.detect_renames`) are renamed in place."""
        return await self.apply_edit(lambda _old: spec, renames=detect_renames)

    async def rename(self, resource: str, old_name: str, new_name: str) -> ProjectSpec:
        """Rename a robot, object, object frame, VKC or CC of the running project
        (references follow). A rename changes no behaviour: the run keeps its state, time
        and joint positions; only names and the labels of the live stream change."""
        return await self.apply_edit(
            rename_element(resource, old_name, new_name),
            renames=lambda _old, _new: Renames.of(resource, old_name, new_name),
        )

    async def reload_skills(self) -> None:
        """Load the skill files again (after the skill editor saved them).

        The application is not touched. Changed files start the new FSMs from their
        initial states (a running session goes on running with them, an idle one starts
        them with its next start); unchanged ones continue the run. Skills that were off
        (:attr:`skills_off`) turn on when the files are valid now (else the problems are
        updated).

        Raises:
            CommandError: the skill files are invalid (the old skills keep running).
        """
        async with self._structure_lock:
            spec = self.spec
            if self.skills_off is not None or not isinstance(self.runner.skills,
                                                              ProjectSkills):
                await self._retry_skills(spec)
                return
            loaded = await run_in_threadpool(prepare_skills, self.project_dir, spec,
                                             self.runner.app, self.skill_renames)
            if isinstance(loaded, SkillsOff):
                raise CommandError("; ".join(loaded.messages), code="invalid_project")

            def install(runner: Runner) -> None:
                if isinstance(loaded, ProjectSkills):
                    issues = loaded.name_issues(runner.app)
                    if issues:
                        raise CommandError("; ".join(str(i) for i in issues),
                                           code="invalid_project")
                    old = runner.skills
                    if isinstance(old, ProjectSkills):
                        loaded.carry_from(old)
                runner.replace_skills(loaded)

            await self.call("skills", install)

    # ---------------------------------------------------------------- other projects
    async def switch_to(self, project_dir: Path) -> ProjectSpec:
        """Make the project in ``project_dir`` the session's project.

        Skill files with problems open the project with its skills off, as
        :meth:`open` does. The new application is built first (while the old one keeps
        running); then the old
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
                spec, problems = await run_in_threadpool(load_project_for_studio, project_dir)
                app, skills, off = await run_in_threadpool(build_studio_parts, spec, project_dir)
                if problems and off is None:
                    off, skills = skills_off(project_dir, spec, problems), None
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
            self._expanded = _expanded(spec, project_dir)
            self.project_dir = project_dir
            self.skills_off = off
            self.skill_renames = {}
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
        spec = self.spec
        written = save_spec(self.project_dir, spec, path)
        if path == self.project_dir / PROJECT_FILE:
            self.write_skill_renames(spec)
        return written

    # ------------------------------------------------------ skill references on save
    def skill_texts_on_save(self, spec: ProjectSpec) -> dict[str, str]:
        """The skill files a save of ``spec`` as the project file rewrites, with their new
        texts (paths relative to the project folder): the references to CCs and VKCs that
        were renamed in the session (:attr:`skill_renames`) and are renamed in ``spec``."""
        folder = skills_dir(self.project_dir, getattr(spec, "skills", None))
        texts = renamed_texts(folder, saved_renames(self.skill_renames, spec))
        prefix = folder.relative_to(self.project_dir) if folder.is_relative_to(
            self.project_dir) else folder
        return {f"{prefix.as_posix()}/{file}": text for file, text in texts.items()}

    def write_skill_renames(self, spec: ProjectSpec) -> list[str]:
        """Make the skill files follow the renames a save of ``spec`` made true
        (:meth:`skill_texts_on_save`; atomic writes, previous versions as ``<file>.bak``,
        everything else of the files byte for byte). The running skills go on: they
        already used these names. Returns the files written, relative to the project."""
        texts = self.skill_texts_on_save(spec)
        for file, text in texts.items():
            target = confined_path(self.project_dir, file)
            atomic_write_text(target, text, backup=True)
        applied = saved_renames(self.skill_renames, spec)
        if applied:
            self.skill_renames = {
                old: new for old, new in self.skill_renames.items() if old not in applied
            }
            skills = self.runner.skills
            if isinstance(skills, ProjectSkills):  # the files now say what runs
                folder = skills_dir(self.project_dir, getattr(spec, "skills", None))
                skills.fingerprint = skill_files_fingerprint(folder)
        return sorted(texts)
