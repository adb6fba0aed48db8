"""A session: one open project, its application and the control loop that ticks it.

The loop is a :class:`~backend.runner.Runner` thread in this process (``loop="thread"``:
unit tests, notebooks) or a :class:`~backend.loop_client.LoopProcess`, the same runner in
a process of its own (``loop="process"``: ``serve``, the live benchmark, the browser
tests), with the same interface. Request handlers (asyncio) and the 3D view (viser's
thread pool) talk to the engine only through :meth:`Session.call` / :meth:`Session.submit`,
i.e. the loop's commands; the session's structural commands are plain functions of the
runner and their data (:mod:`backend.session_actions`), its own bookkeeping happens here
after their results. A structural edit is planned outside the control loop (the
difference of two project specs as edits of the application, new models loaded here) and
applied by the runner between two ticks; a reset builds a new application outside the
control thread and hands it over in one command. In process mode the session keeps a
*twin* application built from the same spec (``runner.app``, never ticked) for the
structure the web side reads; every structural edit is applied to it after the loop took
it, and a reset rebuilds it.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import functools
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from starlette.concurrency import run_in_threadpool

from backend.commands import CommandError, Prepare
from backend.edits import SpecTransform, rename_element
from backend.loop_client import LoopMode, LoopProcess, make_loop
from backend.project_files import (
    apply_renames,
    confined_path,
    save_spec,
    saved_renames,
    updated_document,
)
from backend.runner import Runner
from backend.session_actions import (
    Parts,
    apply_edit,
    build_for_reset,
    install_reloaded_skills,
    install_retried_skills,
    invalid,
    prepare_skills_of,
    reset_to,
    set_skills_fingerprint,
)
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

__all__ = ["COMMAND_TIMEOUT_S", "LoopMode", "Session", "SkillsOff", "apply_renames",
           "build_parts", "build_studio_parts", "confined_path", "save_spec",
           "updated_document"]

logger = logging.getLogger(__name__)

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
    """One open project with its control loop.

    Args:
        project_dir: the project folder (every file path a client gives stays inside it).
        spec: the project as loaded.
        app: the application built from ``spec`` (in process mode: the twin).
        loop: ``thread`` (a runner thread here) or ``process`` (a loop process).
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
        loop: LoopMode = "thread",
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
        self.loop_mode: LoopMode = loop
        self.runner: Runner | LoopProcess = make_loop(
            loop, self.project_dir, spec, app, skills, realtime)
        self._structure_lock = asyncio.Lock()
        #: the running spec's VKCs and CCs with its task packages expanded (the packages on
        #: disk may change before the next edit: an update)
        self._expanded: Expanded | None = _expanded(spec, self.project_dir)

    @classmethod
    def open(
        cls, project_dir: Path, *, realtime: bool = False, rate_hz: float | None = None,
        loop: LoopMode = "thread",
    ) -> Session:
        """Load and build the project in ``project_dir`` (raises ``ProjectError``).

        Skill files that fail the engine's checks do not refuse the project: it opens with
        its skills off (:attr:`skills_off` lists the problems) so that the studio's skill
        editor can fix them. ``realtime`` asks the OS for real-time scheduling of the
        control thread; ``rate_hz`` runs it at that control rate [Hz] instead of the
        project's (the session's project then says so: a save writes it). ``loop``: see
        :class:`Session`.
        """
        spec, problems = load_project_for_studio(project_dir)
        if rate_hz is not None:
            spec = spec.model_copy(update={"rate_hz": rate_hz})
        app, skills, off = build_studio_parts(spec, project_dir)
        if problems and off is None:  # the checks and the build disagree: keep them off
            off, skills = skills_off(project_dir, spec, problems), None
        return cls(project_dir, spec, app, skills=skills, skills_off=off, realtime=realtime,
                   loop=loop)

    # ------------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        """Start the control loop (a thread, or the loop process)."""
        self.runner.start_thread()

    def close(self) -> None:
        """Stop the control loop."""
        self.runner.shutdown()

    # ---------------------------------------------------------------------- the queue
    def submit(
        self, name: str, action: Callable[..., T], prepare: Prepare | None = None
    ) -> concurrent.futures.Future[T]:
        """Queue ``action`` for the runner from any thread; returns its future (with
        ``prepare``: see :meth:`backend.runner.Runner.submit`). In process mode the
        action and ``prepare`` are pickled: they must not hold the session."""
        return self.runner.submit(name, action, prepare)

    async def call(
        self, name: str, action: Callable[..., T], prepare: Prepare | None = None
    ) -> T:
        """Queue ``action`` and wait (asynchronously) for its result."""
        if not self.runner.alive:
            raise CommandError("the session's runner is not running", code="unavailable")
        future = self.submit(name, action, prepare)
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

    @property
    def skills(self) -> Any:
        """The running skills (in process mode: their twin, which describes them)."""
        return self.runner.skills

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
        await self.call("step", functools.partial(Runner.step, count=count))

    async def post_event(self, name: str, source: str = "api") -> EventRecord:
        """Send an event (logged, streamed, and delivered to the skills when they exist)."""
        record: EventRecord = await self.call(
            "event", functools.partial(Runner.post_event, name=name, source=source))
        return record

    async def reset(self) -> None:
        """Rebuild the application from the current project: time 0, initial ``q``, no error.

        The skill files are read again; FSMs start from their initial states (skill files
        with problems leave the skills off, as when opening the project)."""
        async with self._structure_lock:
            spec = self.spec
            renames = dict(self.skill_renames)
            try:  # here: the runner's application (thread) or the twin (process)
                parts: Parts = await run_in_threadpool(
                    build_studio_parts, spec, self.project_dir, renames)
            except Exception as error:
                raise self._invalid(error) from error
            if isinstance(self.runner, LoopProcess) and self.runner.ended:
                await self._restart_loop(spec, parts, renames)
            elif self.runner.has_twin:  # the loop process builds its own
                await self.call("reset", functools.partial(reset_to, spec=spec),
                                functools.partial(build_for_reset, spec=spec,
                                                  project_dir=self.project_dir,
                                                  renames=renames))
                self.runner.app, self.runner.skills = parts[0], parts[1]
            else:
                await self.call("reset", functools.partial(reset_to, parts=parts, spec=spec))
            self.skills_off = parts[2]

    async def _restart_loop(self, spec: ProjectSpec, parts: Parts,
                            renames: dict[str, str]) -> None:
        """The loop process died: a new one runs the project from time 0 (what listened
        to the old one's frames, e.g. the recorder, listens to the new one's)."""
        old = self.runner
        loop = LoopProcess(self.project_dir, spec, parts[0], skills=parts[1],
                           realtime=self.realtime, skill_renames=renames,
                           scene_version=old.scene_version + 1)
        loop.publish_listeners.extend(old.publish_listeners)
        await run_in_threadpool(loop.start_thread)
        await run_in_threadpool(old.shutdown)
        self.runner = loop

    # ------------------------------------------------------------------ project edits
    def _invalid(self, error: Exception) -> CommandError:
        """A build or plan failure as a request error (paths relative to the project)."""
        return invalid(error, self.project_dir)

    async def apply_edit(
        self, transform: SpecTransform, *, renames: RenameFinder | None = None
    ) -> ProjectSpec:
        """Apply a structural edit to the running application, between two ticks.

        ``transform`` makes the edited project from the current one; the difference
        becomes edits of the application (:func:`studio.project.live.plan_edit`: models
        of new bodies are loaded before, outside the control thread) that the runner
        applies between two ticks, in one command (in process mode the plan is pickled to
        the loop process, and applied to the twin once the loop took it). The robots do
        not stop: what the edit does not touch keeps its state (joint positions, time, χf,
        trajectory clocks, activations, tuned gains, the skills' states, monitors, ramps,
        queued events).

        Skills: while they are on, their names are checked against the edited
        application; an edit that breaks them is undone and refused. A rename of a CC,
        VKC or robot that the skills name renames it in the running skills too (they are
        loaded from the renamed texts, in the loop's process, and continue the old ones'
        run; the files follow when the project is saved, :attr:`skill_renames`). While
        the skills are off (:attr:`skills_off`) they are tried again after the edit.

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
            skills_on = isinstance(self.skills, ProjectSkills)
            try:
                plan = await run_in_threadpool(functools.partial(
                    plan_edit, spec, new_spec, self.project_dir, renamed,
                    old_expanded=self._expanded, keep_trajectories=skills_on))
            except Exception as error:
                raise self._invalid(error) from error
            prepare = None
            if skills_on and renames_skills(renamed):
                prepare = functools.partial(prepare_skills_of, project_dir=self.project_dir,
                                            spec=new_spec, renames=pending)
            await self.call("edit", functools.partial(
                apply_edit, plan=plan, new_spec=new_spec,
                renamed={**renamed.vkcs, **renamed.tasks},
                check_skills=self.skills_off is None, project_dir=self.project_dir),
                prepare)
            self.skill_renames = pending
            self._expanded = plan.expanded
            if self.runner.has_twin:
                self._edit_twin(plan)
            if self.skills_off is not None:
                await self._retry_skills(new_spec)
            return new_spec

    def _edit_twin(self, plan: Any) -> None:
        """The loop took ``plan``: the twin follows (same plan, same outcome)."""
        try:
            plan.apply(self.runner.app)
        except ProjectError:  # cannot differ from the loop's; if it did, say so
            logger.exception("the twin application did not take an edit the loop took")

    #: the name the package routes use
    restructure = apply_edit

    async def _retry_skills(self, spec: ProjectSpec) -> None:
        """Skills that are off: load them again (after an edit or a save of their files);
        when they pass now they turn on (from their initial states), else their problems
        are updated."""
        renames = dict(self.skill_renames)
        self.skills_off = await self.call(
            "skills",
            functools.partial(install_retried_skills, project_dir=self.project_dir,
                              spec=spec),
            functools.partial(prepare_skills_of, project_dir=self.project_dir, spec=spec,
                              renames=renames))
        if self.runner.has_twin:
            await self._describe_skills(spec, renames, on=self.skills_off is None)

    async def _describe_skills(self, spec: ProjectSpec, renames: dict[str, str],
                               *, on: bool) -> None:
        """Process mode: the twin's skills follow the loop's (loaded here, never run)."""
        loaded = await run_in_threadpool(prepare_skills, self.project_dir, spec,
                                         self.runner.app, renames) if on else None
        self.runner.skills = loaded if isinstance(loaded, ProjectSkills) else None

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
            if self.skills_off is not None or not isinstance(self.skills, ProjectSkills):
                await self._retry_skills(spec)
                return
            renames = dict(self.skill_renames)
            await self.call("skills", install_reloaded_skills, functools.partial(
                prepare_skills_of, project_dir=self.project_dir, spec=spec,
                renames=renames))
            if self.runner.has_twin:
                await self._describe_skills(spec, renames, on=True)

    # ---------------------------------------------------------------- other projects
    async def switch_to(self, project_dir: Path) -> ProjectSpec:
        """Make the project in ``project_dir`` the session's project.

        Skill files with problems open the project with its skills off, as
        :meth:`open` does. The new application is built first (in process mode: a new
        loop process is started) while the old one keeps running; then the old loop is
        stopped cleanly (its robots hold still, pending commands are refused) and the new
        one takes over, idle at time 0. Everything that reads the session's ``runner``,
        ``spec`` or ``frame`` (REST routes, the live stream, the 3D view) follows: the
        live stream's next message is a ``hello`` of the new project.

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
            # live clients compare scene versions: make the new one differ from the old one's
            runner = make_loop(self.loop_mode, project_dir, spec, app, skills, self.realtime,
                                old.scene_version + 1)
            was_alive = old.alive
            if was_alive:
                await run_in_threadpool(runner.start_thread)
            await run_in_threadpool(old.shutdown)
            self.runner = runner
            self._expanded = _expanded(spec, project_dir)
            self.project_dir = project_dir
            self.skills_off = off
            self.skill_renames = {}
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
            if isinstance(self.skills, ProjectSkills):  # the files now say what runs
                folder = skills_dir(self.project_dir, getattr(spec, "skills", None))
                fingerprint = skill_files_fingerprint(folder)
                self.submit("skills fingerprint", functools.partial(
                    set_skills_fingerprint, fingerprint=fingerprint))
                if self.runner.has_twin:
                    self.skills.fingerprint = fingerprint
        return sorted(texts)
