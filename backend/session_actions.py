"""The runner's part of the session's structural commands: plain functions of the runner
and their data (no session inside), so that they run alike in the web process's runner
thread and, pickled, in the control loop process (:mod:`backend.loop_process`).

The session's own bookkeeping (skills off, pending skill renames, the expanded tasks)
happens in the web process after the command's result; ``prepare_*`` functions run in the
process that owns the engine but outside its control thread (``Runner.submit(prepare=)``).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from backend.commands import CommandError
from backend.runner import Runner
from backend.session_skills import SkillsOff, build_studio_parts, prepare_skills, skills_off
from studio.project.io import ProjectError
from studio.project.live import SpecEdit
from studio.project.schema import ProjectSpec
from studio.skills.project import ProjectSkills

Parts = tuple[Any, ProjectSkills | None, SkillsOff | None]


def invalid(error: Exception, project_dir: Path) -> CommandError:
    """A build or plan failure as a request error (paths relative to the project)."""
    if isinstance(error, CommandError):
        return error
    message = str(error) if isinstance(error, ProjectError) else (
        f"{type(error).__name__}: {error}")
    return CommandError(message.replace(f"{project_dir}/", ""), code="invalid_project")


# ------------------------------------------------------------------------------- reset
def build_for_reset(
    runner: Runner, spec: ProjectSpec, project_dir: Path, renames: Mapping[str, str]
) -> Parts:
    """Prepare: the application and skills of ``spec`` built afresh (raises a
    :class:`CommandError` when the project is invalid)."""
    try:
        return build_studio_parts(spec, project_dir, renames)
    except Exception as error:
        raise invalid(error, project_dir) from error


def reset_to(runner: Runner, parts: Parts, spec: ProjectSpec) -> None:
    """Run the freshly built ``parts`` from time 0 (idle, no error)."""
    app, skills, _off = parts
    runner.reset_run(app, spec, skills)


# ------------------------------------------------------------------------------- edits
def apply_edit(
    runner: Runner, fresh: ProjectSkills | SkillsOff | None = None, *, plan: SpecEdit,
    new_spec: ProjectSpec, renamed: Mapping[str, str], check_skills: bool,
    project_dir: Path,
) -> None:
    """Apply ``plan`` between two ticks; the running skills (or ``fresh`` ones loaded with
    the renames) must still find their names (``check_skills``), else the edit is undone
    and refused. ``renamed``: the VKC and CC renames the fresh skills carry over."""
    app = runner.app
    try:
        plan.apply(app)
    except ProjectError as error:
        raise invalid(error, project_dir) from error
    skills = runner.skills
    running = fresh if isinstance(fresh, ProjectSkills) else skills
    if isinstance(running, ProjectSkills) and check_skills:
        issues = running.name_issues(app)
        if issues or isinstance(fresh, SkillsOff):
            plan.undo(app)
            messages = [str(i) for i in issues] or (
                fresh.messages if isinstance(fresh, SkillsOff) else [])
            raise invalid(ProjectError("the edit breaks the skills: " + "; ".join(messages)),
                          project_dir)
    if isinstance(fresh, ProjectSkills) and isinstance(skills, ProjectSkills):
        fresh.carry_from(skills, dict(renamed))
        runner.replace_skills(fresh)
    runner.structure_changed(new_spec)


# ------------------------------------------------------------------------------ skills
def install_retried_skills(
    runner: Runner, loaded: ProjectSkills | SkillsOff | None, *, project_dir: Path,
    spec: ProjectSpec,
) -> SkillsOff | None:
    """Skills that were off, loaded again: on when they pass now (from their initial
    states); returns the problems that keep them off (None: on, or no skills)."""
    if isinstance(loaded, ProjectSkills):
        issues = loaded.name_issues(runner.app)
        if issues:
            return skills_off(project_dir, spec, issues)
    runner.replace_skills(loaded if isinstance(loaded, ProjectSkills) else None)
    return loaded if isinstance(loaded, SkillsOff) else None


def install_reloaded_skills(runner: Runner, loaded: ProjectSkills | SkillsOff | None) -> None:
    """The skill files' new skills take over (unchanged machines continue their run);
    refused when they name what the application lacks or the files have problems."""
    if isinstance(loaded, SkillsOff):
        raise CommandError("; ".join(loaded.messages), code="invalid_project")
    if isinstance(loaded, ProjectSkills):
        issues = loaded.name_issues(runner.app)
        if issues:
            raise CommandError("; ".join(str(i) for i in issues), code="invalid_project")
        old = runner.skills
        if isinstance(old, ProjectSkills):
            loaded.carry_from(old)
    runner.replace_skills(loaded)


def prepare_skills_of(
    runner: Runner, project_dir: Path, spec: ProjectSpec, renames: Mapping[str, str]
) -> ProjectSkills | SkillsOff | None:
    """Prepare: the project's skills loaded afresh against the runner's application."""
    return prepare_skills(project_dir, spec, runner.app, renames)


def set_skills_fingerprint(runner: Runner, fingerprint: str) -> None:
    """The running skills' files were rewritten to say what runs (a save)."""
    if isinstance(runner.skills, ProjectSkills):
        runner.skills.fingerprint = fingerprint
