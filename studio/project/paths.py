"""Paths a project or a client names stay inside the project folder: the one place that
says so.

Every path that comes from a project file or an API call — the skills folder (``skills:``),
a task's package folder (``tasks[].package``), a robot's URDF (``robots[].model`` when it is
a path), an object's mesh or URDF (``objects[].model``), a save target — is checked here, twice:

* :func:`path_problem` / :data:`ProjectPath` (the schema): the text itself must be a relative
  path without ``..``, backslashes, NUL bytes or a drive letter;
* :func:`inside_project` (when the path is used): resolved (links followed), it must lie
  inside the resolved project folder.
"""

from __future__ import annotations

import re
from pathlib import Path, PurePosixPath
from typing import Annotated

from pydantic import AfterValidator

from studio.project.errors import ProjectError

#: The project file's name inside a project folder.
PROJECT_FILE = "project.yaml"


class PathOutsideProjectError(ProjectError):
    """A path that leaves the project folder (or is not a relative path at all)."""


def path_problem(text: str) -> str | None:
    """Why ``text`` is not a relative path inside a folder (None: it is one)."""
    if not text:
        return "the path is empty"
    if "\x00" in text or "\\" in text:
        return "backslashes and NUL bytes are not allowed in paths"
    if text.startswith(("/", "~")) or re.match(r"^[A-Za-z]:", text):
        return f"{text!r} is absolute: give a path relative to the project folder"
    if ".." in PurePosixPath(text).parts:
        return f"{text!r} leaves the project folder ('..' is not allowed)"
    return None


def _relative_path(text: str) -> str:
    problem = path_problem(text)
    if problem is not None:
        raise ValueError(problem)
    return text


#: A path relative to the project folder that cannot leave it (checked as text).
ProjectPath = Annotated[str, AfterValidator(_relative_path)]


def inside_project(project_dir: Path, relative: str, what: str = "path") -> Path:
    """``project_dir / relative`` resolved, refusing anything that leaves the folder.

    Raises:
        PathOutsideProjectError: absolute, ``..``, or resolving (through links) outside.
    """
    problem = path_problem(relative)
    if problem is not None:
        raise PathOutsideProjectError(f"{what}: {problem}")
    root = project_dir.resolve()
    resolved = (root / relative).resolve()
    if not resolved.is_relative_to(root):
        raise PathOutsideProjectError(
            f"{what}: {relative!r} leaves the project folder (through a link)"
        )
    return resolved


def is_path_like(model: str) -> bool:
    """Whether a robot's or object's ``model`` is a file path (a URDF or a mesh), not a short
    name such as ``panda`` or ``table``."""
    return "/" in model or "\\" in model or model.lower().endswith(_FILE_SUFFIXES)


_FILE_SUFFIXES = (".urdf", ".stl", ".obj", ".ply", ".dae", ".glb", ".gltf", ".off")


__all__ = [
    "PathOutsideProjectError",
    "ProjectPath",
    "inside_project",
    "is_path_like",
    "path_problem",
]
