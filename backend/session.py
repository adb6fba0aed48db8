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
from collections.abc import Callable, Mapping
from dataclasses import dataclass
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
from studio.project.errors import ProjectValidationError
from studio.project.files import atomic_write_text
from studio.project.io import PROJECT_FILE, ProjectError, build_application, load_project
from studio.project.paths import PathOutsideProjectError, inside_project
from studio.project.schema import ProjectSpec
from studio.project.sync import apply_spec
from studio.project.validation import spec_of_document
from studio.project.yaml_io import ProjectDocument, dump_yaml
from studio.skills.errors import Issue, SkillFileError, SourcePos
from studio.skills.project import (
    ProjectSkills,
    load_project_skills,
    skill_files_fingerprint,
    skills_dir,
)
from studio.skills.references import renamed_texts
from studio.tasks.constraint import ConstraintController

T = TypeVar("T")

#: How long a request waits for the runner to take its command [s].
COMMAND_TIMEOUT_S = 15.0


def confined_path(root: Path, relative: str) -> Path:
    """``root / relative``, refusing anything that leaves ``root`` (``..``, absolute, links).

    Raises:
        CommandError: the path is absolute or resolves outside ``root``.
    """
    try:  # the one rule for paths clients name: studio.project.paths
        resolved = inside_project(root, relative)
    except PathOutsideProjectError as error:
        raise CommandError(str(error), code="forbidden", path="path") from None
    if resolved == root.resolve():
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


def build_parts(
    spec: ProjectSpec, project_dir: Path, renames: Mapping[str, str] | None = None
) -> tuple[Application, ProjectSkills | None]:
    """The application a project describes and its skills (None when it has none).

    ``renames`` (old → new CC/VKC names) renames the skills' references on the way in
    (:func:`studio.skills.references.renamed_texts`; the files are not written).

    Raises:
        ProjectError: the project or its skill files are invalid.
    """
    app = build_application(spec, project_dir)
    folder = getattr(spec, "skills", None)
    texts = renamed_texts(skills_dir(project_dir, folder), renames or {})
    try:
        supervisor = load_project_skills(project_dir, app, folder=folder, texts=texts)
    except ValueError as error:  # SkillFileError lists every problem
        raise ProjectError(str(error)) from error
    if supervisor is None:
        return app, None
    fingerprint = skill_files_fingerprint(skills_dir(project_dir, folder))
    return app, ProjectSkills(app, supervisor, fingerprint=fingerprint)


@dataclass(frozen=True)
class SkillsOff:
    """The project's skill files fail the engine's checks: the session runs its tasks
    without a supervisor (as a project without skills) until they are fixed.

    ``issues`` are the problems with files relative to the project folder (``str(issue)``
    is ``skills/composite_task.yaml:12:5: message``); ``folder`` is the skills folder
    relative to the project folder.
    """

    folder: str
    issues: tuple[Issue, ...]

    @property
    def messages(self) -> list[str]:
        """Every problem as ``file:line:column: message``."""
        return [str(issue) for issue in self.issues]

    def summary(self) -> str:
        """``skills off: N problems in skills/…`` (the studio's banner)."""
        count = len(self.issues)
        files = sorted({i.pos.file for i in self.issues if i.pos is not None})
        where = ", ".join(files) if files else f"{self.folder}/"
        return f"skills off: {count} problem{'s' if count != 1 else ''} in {where}"


def _relative_issue(issue: Issue, project_dir: Path) -> Issue:
    """``issue`` with its file named relative to ``project_dir`` (when inside it)."""
    prefix = f"{project_dir}/"
    message = issue.message.replace(prefix, "")
    pos = issue.pos
    if pos is not None:
        pos = SourcePos(pos.file.removeprefix(prefix), pos.line, pos.column)
    return Issue(message, pos)


def skills_off(project_dir: Path, spec: ProjectSpec, issues: list[Issue]) -> SkillsOff:
    """A :class:`SkillsOff` of ``issues`` (files made relative to ``project_dir``)."""
    project_dir = project_dir.resolve()
    folder = skills_dir(project_dir, getattr(spec, "skills", None)).resolve()
    name = str(folder.relative_to(project_dir)) if folder.is_relative_to(project_dir) else str(
        folder)
    return SkillsOff(name, tuple(_relative_issue(i, project_dir) for i in issues))


def load_project_for_studio(project_dir: Path) -> tuple[ProjectSpec, list[Issue]]:
    """Load ``project.yaml`` like :func:`load_project`, except that problems that are all in
    the skill files do not refuse it: they are returned (the studio opens the project with
    its skills off, so that the skill editor can fix them).

    Raises:
        ProjectError: the project file itself is missing or invalid.
    """
    try:
        return load_project(project_dir), []
    except ProjectValidationError as error:
        try:
            spec = spec_of_document(ProjectDocument.load(project_dir))
        except Exception:
            raise error from None
        folder = skills_dir(project_dir, getattr(spec, "skills", None)).resolve()
        if not error.issues or not all(
            Path(i.file).resolve().is_relative_to(folder) for i in error.issues
        ):
            raise
        issues = [
            Issue(i.message, SourcePos(i.file, i.line, i.column) if i.line > 0 else None)
            if Path(i.file).resolve() != folder else Issue(f"{i.file}: {i.message}")
            for i in error.issues
        ]
        return spec, issues


def build_studio_parts(
    spec: ProjectSpec, project_dir: Path, renames: Mapping[str, str] | None = None
) -> tuple[Application, ProjectSkills | None, SkillsOff | None]:
    """Like :func:`build_parts`, but skill files that fail the engine's checks leave the
    skills off (third item: the problems) instead of refusing the project.

    Raises:
        ProjectError: the project itself is invalid.
    """
    app = build_application(spec, project_dir)
    folder = getattr(spec, "skills", None)
    texts = renamed_texts(skills_dir(project_dir, folder), renames or {})
    try:
        supervisor = load_project_skills(project_dir, app, folder=folder, texts=texts)
    except SkillFileError as error:
        return app, None, skills_off(project_dir, spec, error.issues)
    except ValueError as error:
        return app, None, skills_off(project_dir, spec, [Issue(str(error))])
    if supervisor is None:
        return app, None, None
    fingerprint = skill_files_fingerprint(skills_dir(project_dir, folder))
    return app, ProjectSkills(app, supervisor, fingerprint=fingerprint), None


def carry_cc_run(previous: ConstraintController, cc: ConstraintController, *,
                 generator: bool, tuning: bool) -> None:
    """Give the rebuilt ``cc`` the run state of ``previous`` (the same CC before a rebuild).

    Always ``Wy_global`` (the skills or the user switched it on or off); with ``generator``
    the trajectory generator as it runs (the generator object a skill may have started, its
    clock ``t0`` [s] so that ``yd(t − t0)`` goes on, whether it runs, and the held ``yd``
    of a stopped one); with ``tuning`` also ``Kp`` [1/s] and the local weights ``Wy``
    (a skill's ``set_gain``/``set_weights``). Only when the dimensions agree.
    """
    cc.wy_global = previous.wy_global
    if previous.dimension != cc.dimension:
        return
    if generator:
        cc.trajectory = previous.trajectory
        cc.trajectory_start_time = previous.trajectory_start_time
        cc.trajectory_running = previous.trajectory_running
        cc._held = previous._held
        cc.yd = previous.yd.copy()
        cc.yd_dot = previous.yd_dot.copy()
    if tuning:
        cc.kp = previous.kp.copy()
        cc.wy_local = previous.wy_local.copy()


def composed_renames(pending: Mapping[str, str], renamed: Renames) -> dict[str, str]:
    """``pending`` (names in the skill files → names now) followed by the CC and VKC
    renames of ``renamed``; names renamed back to what the files say drop out."""
    step = {**renamed.vkcs, **renamed.tasks}
    result = {old: step.get(now, now) for old, now in pending.items()}
    for old, new in step.items():
        if old not in pending.values():
            result.setdefault(old, new)
    return {old: new for old, new in result.items() if old != new}


def saved_renames(pending: Mapping[str, str], spec: ProjectSpec) -> dict[str, str]:
    """The renames of ``pending`` that a save of ``spec`` makes true on disk: the new name
    is a CC or VKC of ``spec`` and the old one is not."""
    names = {cc.name for cc in spec.constraint_controllers}
    names |= {vkc.name for vkc in spec.virtual_kinematic_chains}
    return {old: new for old, new in pending.items() if new in names and old not in names}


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

    @classmethod
    def open(cls, project_dir: Path, *, realtime: bool = False) -> Session:
        """Load and build the project in ``project_dir`` (raises ``ProjectError``).

        Skill files that fail the engine's checks do not refuse the project: it opens with
        its skills off (:attr:`skills_off` lists the problems) so that the studio's skill
        editor can fix them. ``realtime`` asks the OS for real-time scheduling of the
        runner thread.
        """
        spec, problems = load_project_for_studio(project_dir)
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
            app, skills, off = await self._build(spec, lenient=True)

            def reset(runner: Runner) -> None:
                runner.reset_run(app, spec, skills)
                self.skills_off = off

            await self.call("reset", reset)

    # ------------------------------------------------------------------ project edits
    async def _build(
        self, spec: ProjectSpec, *, lenient: bool, renames: Mapping[str, str] | None = None
    ) -> tuple[Application, ProjectSkills | None, SkillsOff | None]:
        """Build ``spec`` in a worker thread with the skills' references renamed by
        ``renames`` (default: :attr:`skill_renames`); ``lenient``: skill problems leave
        the skills off (third item) instead of refusing the project."""
        renames = self.skill_renames if renames is None else renames
        try:
            if lenient:
                return await run_in_threadpool(build_studio_parts, spec, self.project_dir,
                                               renames)
            app, skills = await run_in_threadpool(build_parts, spec, self.project_dir, renames)
            return app, skills, None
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
        did not change keep their trajectory clock; the run state is restored.

        Skills: when the skill files are unchanged, the rebuilt supervisor continues the
        old one's run (:mod:`studio.skills.carry`: active states, entry times, event
        memory, monitors, ramps), and every CC that exists before and after keeps its
        ``Wy_global`` and (when its trajectory spec is unchanged) its running generator, so
        a rename or a gain edit never restarts a skill. A renamed CC or VKC that the skills
        name is renamed in the running skills too (:attr:`skill_renames`; the files follow
        when the project is saved). Changed skill files (the skill editor saved them) start
        the new FSMs from their initial states. While the skills are off
        (:attr:`skills_off`) the edit is built leniently and the problems updated; while
        they are on, an edit that breaks them is refused.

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
                renamed = renames(spec, new_spec) if renames is not None else Renames()
                pending = composed_renames(self.skill_renames, renamed)
                app, skills, off = await self._build(
                    with_joint_positions(new_spec, q_now), lenient=self.skills_off is not None,
                    renames=pending,
                )
            except Exception:
                await self.call("resume", resume)
                raise

            was_named = {new: old for old, new in renamed.tasks.items()}

            def swap(runner: Runner) -> None:
                old = runner.app
                old_skills = runner.skills
                carried = (
                    skills is not None
                    and isinstance(old_skills, ProjectSkills)
                    and skills.carry_from(old_skills, renamed.tasks)
                )
                old_specs = {cc.name: cc for cc in spec.constraint_controllers}
                for cc_spec in new_spec.constraint_controllers:
                    cc = app.ccs[cc_spec.name]
                    old_name = was_named.get(cc_spec.name, cc_spec.name)
                    previous_spec = old_specs.get(old_name)
                    previous_cc = old.ccs.get(old_name)
                    if previous_spec is None or previous_cc is None:
                        cc.trajectory_start_time = old.time
                        continue
                    same = renamed.cc_renamed(previous_spec) == cc_spec
                    if carried:
                        carry_cc_run(previous_cc, cc,
                                     generator=previous_spec.trajectory == cc_spec.trajectory,
                                     tuning=same)
                    elif same:
                        cc.trajectory_start_time = previous_cc.trajectory_start_time
                        cc.wy_global = previous_cc.wy_global
                    else:
                        cc.trajectory_start_time = old.time
                runner.install(app, new_spec, keep_time=True, skills=skills)
                self.skills_off = off
                self.skill_renames = pending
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
        its next start. Skills that were off (:attr:`skills_off`) turn on when the files
        are valid now (else the problems are updated).

        Raises:
            CommandError: the skill files are invalid (the old skills keep running).
        """
        await self.restructure(lambda spec: spec)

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
