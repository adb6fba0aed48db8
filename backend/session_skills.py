"""The skills of a session: building them with the project, keeping them off while their
files have problems, and following the renames of CCs and VKCs."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from studio.application import Application
from studio.project.errors import ProjectValidationError
from studio.project.io import ProjectError, build_application, load_project
from studio.project.renames import Renames
from studio.project.schema import ProjectSpec
from studio.project.validation import spec_of_document
from studio.project.yaml_io import ProjectDocument
from studio.skills.errors import Issue, SkillFileError, SourcePos
from studio.skills.project import (
    ProjectSkills,
    load_project_skills,
    skill_files_fingerprint,
    skills_dir,
)
from studio.skills.references import renamed_texts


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


def composed_renames(pending: Mapping[str, str], renamed: Renames) -> dict[str, str]:
    """``pending`` (names in the skill files → names now) followed by the CC, VKC and
    robot renames of ``renamed``; names renamed back to what the files say drop out."""
    step = {**renamed.robots, **renamed.vkcs, **renamed.tasks}
    result = {old: step.get(now, now) for old, now in pending.items()}
    for old, new in step.items():
        if old not in pending.values():
            result.setdefault(old, new)
    return {old: new for old, new in result.items() if old != new}


def prepare_skills(
    project_dir: Path, spec: ProjectSpec, app: Application, renames: Mapping[str, str]
) -> ProjectSkills | SkillsOff | None:
    """The project's skills loaded afresh (their references renamed by ``renames``, not
    yet checked against the names of ``app``: :meth:`ProjectSkills.name_issues` does that
    once the edit is applied); a :class:`SkillsOff` when the files have problems; None
    when the project has none."""
    folder = getattr(spec, "skills", None)
    texts = renamed_texts(skills_dir(project_dir, folder), renames)
    try:
        supervisor = load_project_skills(project_dir, app, folder=folder, texts=texts,
                                         check_names=False)
    except SkillFileError as error:
        return skills_off(project_dir, spec, error.issues)
    except ValueError as error:
        return skills_off(project_dir, spec, [Issue(str(error))])
    if supervisor is None:
        return None
    fingerprint = skill_files_fingerprint(skills_dir(project_dir, folder))
    return ProjectSkills(app, supervisor, fingerprint=fingerprint)


def renames_skills(renamed: Renames) -> bool:
    """Whether ``renamed`` renames names the skills may use (CCs, VKCs, robots' joints)."""
    return bool(renamed.tasks or renamed.vkcs or renamed.robots)
