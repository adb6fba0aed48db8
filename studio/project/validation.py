"""Validation of a project: every problem at once, each at its ``file:line:column``.

:func:`validate_document` is the one validation of a project (the command line, loading,
the back end's routes and the package import call it). Two passes before anything is
built, then (once, when the skills need it or asked) the build:

1. **schema** — :mod:`studio.project.schema_check`: pydantic's errors, each at the YAML
   position of the value (or of the key, for unknown keys), a union's alternatives merged;
2. **cross-references** — :mod:`studio.project.cross_checks` on the parts that passed the
   schema: duplicate names, unknown bodies, segments that the URDF or object does not
   have, unknown object frames, chains and VKCs, CC outputs that the VKC (or the robots)
   do not have, vector lengths, trajectories, joint-limit overrides, missing URDF files,
   package tasks.

Items that failed the schema are left out of the second pass, but their names still count
as defined, so one typo gives one error and not a cascade.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from studio.application import Application
from studio.project.build import build_application
from studio.project.cross_checks import (
    BodyInfo,
    Parts,
    Report,
    check_parts,
    check_spec,
    raise_for_spec,
    robot_info,
)
from studio.project.errors import DataPath, ProjectError, ProjectIssue, ProjectValidationError
from studio.project.paths import PROJECT_FILE
from studio.project.schema import ProjectSpec
from studio.project.schema_check import schema_issues, spec_of_document
from studio.project.yaml_io import ProjectDocument

__all__ = ["BodyInfo", "Report", "check_spec", "format_issues", "issue_messages",
           "load_document", "raise_for_spec", "robot_info", "spec_of_document",
           "validate_data", "validate_document"]


# ============================================================================ the whole
def validate_document(
    doc: ProjectDocument,
    *,
    build: bool = False,
    renames: Mapping[str, str] | None = None,
    skills: bool = True,
) -> list[ProjectIssue]:
    """Every problem of a project document: schema, cross-references, skill files and,
    with ``build=True`` and no problem so far, building (and configuring) the application.

    This is the one validation of a project: ``itasc-studio validate``, loading a project,
    the studio's ``POST /api/project/validate`` (:meth:`ProjectDocument.of_data`), the
    package import's check and the task import all call it. ``renames`` (old → new CC/VKC
    names of a session not yet saved) renames the skill files' references as they are
    read (:func:`studio.skills.references.renamed_texts`; nothing is written).
    ``skills=False`` leaves the skill files out (the package import's dry run: the task's
    FSM file is not in place yet; the import checks them with it).
    """
    issues: list[ProjectIssue] = []
    data = doc.plain()
    spec: ProjectSpec | None = None
    try:
        spec = ProjectSpec.model_validate(data)
        parts = Parts.of_spec(spec)
    except ValidationError as error:
        issues.extend(schema_issues(error, doc))
        parts = Parts.of_data(data)

    def report(path: DataPath, message: str, key: bool = False) -> None:
        issues.append(doc.issue(path, message, key=key))

    check_parts(parts, doc.project_dir, report)
    if spec is not None and not issues:
        issues.extend(_built_issues(spec, doc, build=build, renames=renames, skills=skills))
    return sorted(issues, key=lambda i: (i.file, i.line, i.column, i.message))


def validate_data(data: Mapping[str, Any], project_dir: Path, *,
                  renames: Mapping[str, str] | None = None,
                  skills: bool = True) -> list[ProjectIssue]:
    """Every problem of the project ``data`` (plain, e.g. sent as JSON) as if it were the
    project file of ``project_dir``: :func:`validate_document` with ``build=True``.

    Raises:
        ProjectValidationError: ``data`` is no mapping, or of a format that cannot be
            upgraded.
    """
    document = ProjectDocument.of_data(project_dir / PROJECT_FILE, data)
    return validate_document(document, build=True, renames=renames, skills=skills)


def issue_messages(issues: Sequence[ProjectIssue], project_dir: Path) -> list[str]:
    """The issues of :func:`validate_data` as an API says them: ``path: message`` for the
    project itself (its lines are those of the data sent, of no use to the sender), and
    ``file:line:column: message`` for other files (relative to the project folder)."""
    project_file = str(project_dir / PROJECT_FILE)
    messages = []
    for issue in issues:
        if issue.file == project_file:
            dotted = ".".join(str(part) for part in issue.path)
            messages.append(f"{dotted}: {issue.message}" if dotted else issue.message)
        else:
            messages.append(str(issue).replace(f"{project_dir}/", ""))
    return messages


def _built_issues(spec: ProjectSpec, doc: ProjectDocument, *, build: bool,
                  renames: Mapping[str, str] | None = None,
                  skills: bool = True) -> list[ProjectIssue]:
    """Build the application once (when the skills need it or ``build``): the skill files'
    problems, then (with ``build``) the build's own failure, placed at the component its
    message names."""
    has_skills = skills and (doc.project_dir / spec.skills).exists()
    if not has_skills and not build:
        return []
    try:
        app = build_application(spec, doc.project_dir, check=False)
    except ProjectValidationError as error:
        return list(error.issues) if build else []
    except ProjectError as error:
        if not build:
            return []
        message = str(error).removeprefix(f"{doc.file}: ")
        return [doc.issue(_named_path(doc, message), message)]
    return skill_issues(spec, doc, app, renames=renames) if has_skills else []


def skill_issues(spec: ProjectSpec, doc: ProjectDocument, app: Application, *,
                 renames: Mapping[str, str] | None = None) -> list[ProjectIssue]:
    """Problems of the project's skill files (``skills:`` folder) against the application
    ``app`` built from ``spec``, at their positions (references renamed by ``renames``)."""
    from studio.skills.project import check_project_skills
    from studio.skills.references import renamed_texts

    folder = doc.project_dir / spec.skills
    texts = renamed_texts(folder, renames) if renames else None
    issues = []
    for issue in check_project_skills(doc.project_dir, app, folder=spec.skills, texts=texts):
        pos = issue.pos
        if pos is not None:
            issues.append(ProjectIssue(pos.file, issue.message, (), pos.line, pos.column))
        else:
            issues.append(ProjectIssue(str(folder), issue.message))
    return issues


def _named_path(doc: ProjectDocument, message: str) -> DataPath:
    """The path of the first component whose name is quoted in ``message``."""
    data = doc.plain()
    for section in (
        "constraint_controllers",
        "virtual_kinematic_chains",
        "object_frames",
        "objects",
        "robots",
    ):
        items = data.get(section)
        if not isinstance(items, list):
            continue
        for index, item in enumerate(items):
            if isinstance(item, dict) and f"'{item.get('name')}'" in message:
                return (section, index, "name")
    return ("solver",) if "solver" in message else ()


def load_document(project_dir: Path) -> tuple[ProjectDocument, ProjectSpec]:
    """Load a project document and validate it (schema and cross-references).

    Raises:
        ProjectError: no project file.
        ProjectValidationError: every problem found.
    """
    doc = ProjectDocument.load(project_dir)
    issues = validate_document(doc)
    if issues:
        raise ProjectValidationError(issues)
    return doc, spec_of_document(doc)


def format_issues(issues: Sequence[ProjectIssue]) -> str:
    """The issues, one ``file:line:column: message`` per line."""
    return "\n".join(str(issue) for issue in issues)
