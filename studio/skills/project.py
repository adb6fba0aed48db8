"""A project's skills: find ``PROJECT_DIR/skills/``, load them, and run them with the tick.

This is the integration hook of ``docs/skills.md`` ("Integration into the application"),
shared by the headless run (:func:`studio.run.run_application`) and a live session::

    supervisor = load_project_skills(project_dir, app)      # None: the project has none
    if supervisor is not None:
        session = ProjectSkills(app, supervisor)
        session.start()                  # configure + start through the FSM lifecycle
        while ...:
            session.post_event("e_next")     # whenever the user sends one
            qdot = session.tick()            # app.tick() while iTaSC is Running, then step
        session.stop()

Invalid skill files raise :class:`SkillFileError` (a ``ValueError``) whose message lists
every problem as ``file:line:column: message``; :func:`check_project_skills` returns the
same problems as a list, for ``itasc-studio validate``.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from studio.skills.context import ApplicationContext
from studio.skills.errors import Issue, SkillError, SkillFileError
from studio.skills.files import COMPOSITE_FILE, TASKS_DIR, load_skills
from studio.skills.fsm import DONE, EMERGENCY
from studio.skills.levels import SkillNames, Supervisor

if TYPE_CHECKING:
    from studio.application import Application
    from studio.spatial import FloatArray

__all__ = [
    "DEFAULT_SKILLS_FOLDER",
    "ProjectSkills",
    "SkillFileError",
    "check_project_skills",
    "has_skills",
    "load_project_skills",
    "skill_files_fingerprint",
    "skills_dir",
    "stand_still",
]

#: The skills folder of a project when its ``project.yaml`` names none (``skills:``).
DEFAULT_SKILLS_FOLDER = "skills"


def skills_dir(project_dir: str | Path, folder: str | Path | None = None) -> Path:
    """The skills folder of a project: ``PROJECT_DIR/<folder>`` (default ``skills``).

    ``project_dir`` may also be the path of the ``project.yaml`` itself; an absolute
    ``folder`` is used as it is.
    """
    base = Path(project_dir)
    if base.is_file():
        base = base.parent
    return base / (folder if folder is not None else DEFAULT_SKILLS_FOLDER)


def has_skills(directory: str | Path) -> bool:
    """Whether ``directory`` holds skill files (``composite_task.yaml`` or ``tasks/*.yaml``)."""
    folder = Path(directory)
    if (folder / COMPOSITE_FILE).is_file():
        return True
    tasks = folder / TASKS_DIR
    return tasks.is_dir() and any(tasks.glob("*.yaml"))


def load_project_skills(
    project_dir: str | Path,
    app: Application,
    *,
    folder: str | Path | None = None,
    texts: Mapping[str, str] | None = None,
    check_names: bool = True,
) -> Supervisor | None:
    """Load and check the project's skills against ``app``; None when it has none.

    Args:
        project_dir: the project folder (or its ``project.yaml``).
        app: the application built from the project (its CCs, features and joints are the
            names the skills may use).
        folder: the skills folder relative to the project (the project file's ``skills:``;
            default ``skills``).
        texts: contents to use instead of some files' (path relative to the skills folder
            → text), e.g. with renamed references not yet saved.
        check_names: check the tasks, signals and payloads against ``app``'s names (off:
            the caller checks them later, :meth:`ProjectSkills.name_issues`).

    Returns:
        A :class:`Supervisor` on ``ApplicationContext(app)``, not yet configured, or None
        when the folder does not exist or holds no skill files.

    Raises:
        SkillFileError: the skill files are invalid; ``error.issues`` lists every problem
            (``str(issue)`` is ``file:line:column: message``).
    """
    directory = skills_dir(project_dir, folder)
    if not directory.is_dir():
        if directory.exists():
            raise SkillFileError([Issue(f"{directory}: the skills folder is not a folder")])
        return None
    if not has_skills(directory):
        return None
    names = SkillNames.from_application(app) if check_names else SkillNames()
    skills = load_skills(directory, names=names, texts=texts)
    return skills.supervisor(ApplicationContext(app), names)


def check_project_skills(
    project_dir: str | Path,
    app: Application,
    *,
    folder: str | Path | None = None,
    texts: Mapping[str, str] | None = None,
) -> list[Issue]:
    """Every problem of the project's skills (empty: valid, or no skills at all);
    ``texts`` as in :func:`load_project_skills` (files read in place of the disk's)."""
    try:
        load_project_skills(project_dir, app, folder=folder, texts=texts)
    except SkillFileError as error:
        return list(error.issues)
    return []


def skill_files_fingerprint(directory: str | Path) -> str:
    """A digest of every ``*.yaml`` file under the skills folder ``directory`` (relative
    paths and contents): equal digests mean the same skills ("" when there is none)."""
    folder = Path(directory)
    if not folder.is_dir():
        return ""
    digest = hashlib.sha256()
    for path in sorted(folder.rglob("*.yaml")):
        digest.update(str(path.relative_to(folder)).encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()


def stand_still(app: Application) -> FloatArray:
    """Advance ``app`` by one tick without control: the robots stand still.

    Used while the iTaSC FSM is not Running (before start, after stop, in Emergency): time
    goes on, nothing is solved, the drivers are commanded zero joint velocities (a
    simulated robot moves on by one tick, holding), each VKC's feature velocity for the next
    prediction is zero. Returns the joint velocities read (zero for the kinematic driver).
    """
    robots = app.robots
    if robots is None:
        raise SkillError("configure the application before running it")
    qdot: FloatArray = robots.step(np.zeros(robots.q.shape), app.dt)
    app.qdot_desired = np.zeros(robots.q.shape)
    for vkc in app.vkcs.values():
        vkc.feature_velocities[:] = 0.0
    app.steps += 1
    app.time = app.steps * app.dt
    return qdot


class ProjectSkills:
    """A project's supervisor driven together with its application, tick by tick.

    It implements what a live session needs (``post_event``, ``active_states``: the back
    end's ``SkillsHook``) and the tick order of the manual's iTaSC Running state: the
    algorithm coordination (``app.tick()``, only while the iTaSC FSM is Running) followed by
    the sub-FSMs (``supervisor.step(app.time)``).
    """

    def __init__(self, app: Application, supervisor: Supervisor, *, fingerprint: str = "") -> None:
        self.app = app
        self.supervisor = supervisor
        self.known_events = _used_events(supervisor)
        #: :func:`skill_files_fingerprint` of the files the supervisor was loaded from
        self.fingerprint = fingerprint
        #: the FSMs continue a carried-over run (:meth:`carry_from`): no lifecycle restart
        self.carried = False
        self._faults_seen = len(app.driver_faults)

    def start(self) -> None:
        """Configure and start every level through the lifecycle FSMs (nothing to do when
        the FSMs continue a run carried over from a previous application)."""
        if self.carried:
            return
        self.supervisor.configure()
        self.supervisor.start()

    def carry_from(
        self, previous: ProjectSkills, renames: Mapping[str, str] | None = None
    ) -> bool:
        """Continue ``previous``'s run (:meth:`Supervisor.snapshot`,
        :meth:`Supervisor.restore`) when both were loaded from the same skill files and
        ``previous`` has started; returns whether it did.

        ``renames`` (old → new CC names) are the only difference between the two: the
        skills' references were renamed with the CCs, so running ramps follow the names."""
        if not self.fingerprint or self.fingerprint != previous.fingerprint:
            return False
        saved = previous.supervisor.snapshot(renames)
        if not saved.started:
            return False
        try:
            self.supervisor.restore(saved)
        except SkillError:
            return False
        self.carried = True
        return True

    def name_issues(self, app: Application) -> list[Issue]:
        """The skills' references (tasks, signals, payloads) that ``app`` does not have."""
        return self.supervisor.name_issues(SkillNames.from_application(app))

    def post_event(self, name: str, source: str = "user") -> None:
        """Queue an event for the FSMs; it is handled at the next :meth:`tick`."""
        if name == DONE:
            raise SkillError("e_done is local to an FSM and cannot be sent from outside")
        self.supervisor.send(name, source)

    def tick(self) -> FloatArray:
        """One control tick: ``app.tick()`` while iTaSC is Running (else the robots stand
        still), then ``supervisor.step(app.time)``; returns the applied joint velocities."""
        qdot = self.app.tick() if self.supervisor.running else stand_still(self.app)
        self.forward_driver_faults()
        self.supervisor.step(self.app.time)
        return qdot

    def forward_driver_faults(self) -> None:
        """Send ``e_emergency`` (source ``driver:ROBOT``) for each driver fault since the
        last call: the next supervisor step takes every level to Emergency."""
        faults = self.app.driver_faults
        while self._faults_seen < len(faults):
            self.supervisor.send(EMERGENCY, faults[self._faults_seen].source)
            self._faults_seen += 1

    def stop(self) -> None:
        """Stop every level (nothing to do when the FSMs are in Emergency or stopped)."""
        supervisor = self.supervisor
        if supervisor.in_emergency:
            return
        if supervisor.active_states().get("application") == ["Stopped"]:
            return
        supervisor.stop()

    def active_states(self) -> tuple[str, ...]:
        """The active states as ``machine:state`` (outermost first per machine)."""
        return tuple(
            f"{machine}:{state}"
            for machine, states in self.supervisor.active_states().items()
            for state in states
        )

    def skill_ends(self) -> dict[str, dict[str, Any]]:
        """Where each machine's skill states rest now and whether that is done
        (:meth:`Supervisor.skill_ends`; take it before :meth:`stop`)."""
        return self.supervisor.skill_ends()

    def report(self) -> dict[str, list[dict[str, Any]]]:
        """``fsm_trace`` and ``events`` for a run report."""
        return self.supervisor.report()


def _used_events(supervisor: Supervisor) -> set[str]:
    """Events that some transition of the supervisor's machines waits for."""
    events: set[str] = set()
    for machine in supervisor.machines.values():
        for event, _, _ in machine.used_events():
            events.add(event)
    return events
