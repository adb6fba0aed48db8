"""Validation of a project: every problem at once, each at its ``file:line:column``.

Two passes, both before anything is built:

1. **schema** — pydantic (:class:`~studio.project.schema.ProjectSpec`); each error's
   location is mapped back to the YAML position of the value (or of the key, for unknown
   keys); the alternatives of a union are merged into one message;
2. **cross-references** — :func:`check_spec` on the parts that passed the schema: duplicate
   names, unknown bodies, segments that the URDF or object does not have, unknown object
   frames, chains and VKCs, CC outputs that the VKC (or the robots) do not have, vector
   lengths, trajectories, joint-limit overrides, missing URDF files, package tasks.

Items that failed the schema are left out of the second pass, but their names still count
as defined, so one typo gives one error and not a cascade.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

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
from studio.project.schema import ProjectSpec
from studio.project.schema_check import schema_issues, spec_of_document
from studio.project.yaml_io import ProjectDocument

__all__ = ["BodyInfo", "Report", "check_spec", "format_issues", "load_document",
           "raise_for_spec", "robot_info", "spec_of_document", "validate_document"]


# ============================================================================ the whole
def validate_document(doc: ProjectDocument, *, build: bool = False) -> list[ProjectIssue]:
    """Every problem of a project document: schema, cross-references, skill files and,
    with ``build=True`` and no problem so far, building (and configuring) the application.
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
        issues.extend(_built_issues(spec, doc, build=build))
    return sorted(issues, key=lambda i: (i.file, i.line, i.column, i.message))


def _built_issues(spec: ProjectSpec, doc: ProjectDocument, *, build: bool) -> list[ProjectIssue]:
    """Build the application once (when the skills need it or ``build``): the skill files'
    problems, then (with ``build``) the build's own failure, placed at the component its
    message names."""
    has_skills = (doc.project_dir / spec.skills).exists()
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
    return skill_issues(spec, doc, app) if has_skills else []


def skill_issues(spec: ProjectSpec, doc: ProjectDocument, app: Application) -> list[ProjectIssue]:
    """Problems of the project's skill files (``skills:`` folder) against the application
    ``app`` built from ``spec``, at their positions."""
    from studio.skills.project import check_project_skills

    folder = doc.project_dir / spec.skills
    issues = []
    for issue in check_project_skills(doc.project_dir, app, folder=spec.skills):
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
