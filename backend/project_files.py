"""Writing a session's project back into its folder: paths kept inside the folder, the
user's file edited in place (comments and layout kept), renames applied in place."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from backend.commands import CommandError
from studio.project.files import atomic_write_text
from studio.project.io import PROJECT_FILE
from studio.project.paths import PathOutsideProjectError, inside_project
from studio.project.renames import detect_renames
from studio.project.schema import ProjectSpec
from studio.project.sync import apply_spec
from studio.project.yaml_io import ProjectDocument, dump_yaml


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
_RENAMED_LISTS = {"robots": "robots", "objects": "objects", "object_frames": "object_frames",
                  "vkcs": "virtual_kinematic_chains", "tasks": "constraint_controllers"}


def apply_renames(document: ProjectDocument, spec: ProjectSpec) -> None:
    """Rename, in place, the elements of ``document`` that ``spec`` only renamed
    (:func:`studio.project.renames.detect_renames`), so that :func:`apply_spec` then edits their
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



def saved_renames(pending: Mapping[str, str], spec: ProjectSpec) -> dict[str, str]:
    """The renames of ``pending`` that a save of ``spec`` makes true on disk: the new name
    is a CC or VKC of ``spec`` and the old one is not."""
    names = {cc.name for cc in spec.constraint_controllers}
    names |= {vkc.name for vkc in spec.virtual_kinematic_chains}
    names |= {robot.name for robot in spec.robots}
    return {old: new for old, new in pending.items() if new in names and old not in names}
