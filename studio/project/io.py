"""Reading a project folder and building its :class:`~studio.application.Application`
(the build itself: :mod:`studio.project.build`)."""

from __future__ import annotations

import logging
from pathlib import Path

from studio.application import Application
from studio.project.build import build_application, joint_limit_settings
from studio.project.errors import ProjectError, ProjectIssue, ProjectValidationError
from studio.project.schema import ProjectSpec
from studio.project.validation import load_document
from studio.project.yaml_io import PROJECT_FILE, ProjectDocument, project_file

__all__ = [
    "PROJECT_FILE",
    "ProjectDocument",
    "ProjectError",
    "ProjectIssue",
    "ProjectValidationError",
    "build_application",
    "joint_limit_settings",
    "load_project",
    "open_project",
    "project_file",
]

logger = logging.getLogger("studio.project")


def load_project(project_dir: Path) -> ProjectSpec:
    """Read and validate ``project.yaml`` (schema and cross-references, all at once).

    A project of an older ``format`` is upgraded in memory (logged as a warning).

    Raises:
        ProjectError: the file is missing or unreadable.
        ProjectValidationError: every problem of the project, at ``file:line:column``.
    """
    doc, spec = load_document(Path(project_dir))
    for message in doc.migrations:
        logger.warning("%s: %s (saved on the next save)", doc.path, message)
    return spec


def open_project(
    project_dir: Path, *, rate_hz: float | None = None, solver: str | None = None
) -> Application:
    """Load, validate and build the project in ``project_dir`` (optionally another solver)."""
    return build_application(
        load_project(project_dir), project_dir, rate_hz=rate_hz, solver=solver
    )
