"""Installing an imported task package on disk: the package folder, its task FSM in the
project's skills and the ``tasks:`` entry, written together and rolled back together.

:func:`plan_fsm` decides, before anything is written, where the package's task FSM goes
(``<skills>/tasks/NAME.yaml``) and refuses to replace a file of another task;
:func:`apply_import` writes everything, validates and builds the project (its skills
included), and restores every file when that fails.
"""

from __future__ import annotations

import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from studio.project.errors import ProjectIssue, ProjectValidationError
from studio.project.files import atomic_write_bytes
from studio.project.limits import DataLimitError, load_yaml_data
from studio.project.packages import (
    Package,
    PackageError,
    package_folder,
    read_package_dir,
    task_fsm_text,
    unpack,
)
from studio.project.schema import PackageTaskSpec, ProjectSpec
from studio.project.validation import validate_document
from studio.project.yaml_io import ProjectDocument

#: The folder of the task FSMs inside a project's skills folder (docs/skills.md).
TASK_FSM_FOLDER = "tasks"
#: The composite-task FSM of a project's skills folder (docs/skills.md).
COMPOSITE_FSM_FILE = "composite_task.yaml"


@dataclass
class FsmInstall:
    """The task FSM file an import writes (``data``) or removes (``data`` None)."""

    path: Path
    data: bytes | None
    before: bool  # the file exists (installed by the previous import of this task)


def _installed_fsm_before(previous: PackageTaskSpec | None, project_dir: Path) -> bool:
    """Whether the previous import of the task installed a task FSM (its package had one)."""
    if previous is None:
        return False
    try:
        return read_package_dir(package_folder(previous, project_dir)).manifest.fsm is not None
    except PackageError:
        return False


def plan_fsm(
    doc: ProjectDocument,
    spec: ProjectSpec,
    package: Package,
    name: str,
    previous: PackageTaskSpec | None,
    ccs: set[str],
) -> FsmInstall | None:
    """Where the package's task FSM goes (``<skills>/tasks/NAME.yaml``), checked before
    anything is written: it never replaces a file of another task."""
    text = task_fsm_text(package, name)
    folder = doc.project_dir / spec.skills / TASK_FSM_FOLDER
    target = folder / f"{name}.yaml"
    present = target.is_symlink() or target.exists()
    ours = present and _installed_fsm_before(previous, doc.project_dir)
    if text is None:
        # the new version has no task FSM: remove the one the previous version installed
        return FsmInstall(target, None, True) if ours and target.is_file() else None
    for parent in (folder.parent, folder):
        if parent.exists() and not parent.is_dir():
            raise PackageError(
                f"{parent} is not a folder: the package's task FSM cannot be installed in it"
            )
    if target.is_symlink() or (present and not target.is_file()):
        raise PackageError(f"{target} is a link or a folder: the task FSM is not installed there")
    if present and not ours:
        raise PackageError(
            f"{target} exists and was not installed by task {name!r}: importing would replace "
            "it with the package's task FSM; move that file, or choose another name with --as"
        )
    if folder.is_dir():
        for other in sorted(folder.glob("*.yaml")):
            if other == target:
                continue
            try:
                data = load_yaml_data(other.read_bytes(), str(other))
            except (OSError, DataLimitError):
                continue
            driven = data.get("task") if isinstance(data, dict) else None
            if isinstance(driven, str) and driven in ccs:
                raise PackageError(
                    f"{other} already drives {driven}: the package's task FSM would be a second "
                    f"one ({target}); remove that file, or choose another name with --as"
                )
    return FsmInstall(target, text.encode("utf-8"), present)


def _make_folders(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; the created ones, outermost first."""
    missing = []
    while not folder.exists():
        missing.append(folder)
        folder = folder.parent
    for path in reversed(missing):
        path.mkdir()
    return list(reversed(missing))


def apply_import(
    doc: ProjectDocument,
    package: Package,
    folder: Path,
    entry: dict[str, Any],
    existing: int | None,
    fsm: FsmInstall | None = None,
) -> None:
    """Write the package, the task FSM and the project entry; roll all back if the project
    (its skills included) is invalid."""
    project_bytes = doc.path.read_bytes()
    backup = doc.path.with_name(doc.path.name + ".bak")
    backup_bytes = backup.read_bytes() if backup.exists() else None
    saved_old = folder.with_name(f".{folder.name}.previous")
    had_folder = folder.exists()
    if had_folder:
        if saved_old.exists():
            shutil.rmtree(saved_old)
        shutil.copytree(folder, saved_old, symlinks=True)
    fsm_before = fsm.path.read_bytes() if fsm is not None and fsm.before else None
    created: list[Path] = []
    try:
        unpack(package.files, folder)
        if fsm is not None and fsm.data is None:
            fsm.path.unlink()
        elif fsm is not None and fsm.data is not None:
            created = _make_folders(fsm.path.parent)
            atomic_write_bytes(fsm.path, fsm.data, backup=False)
        if existing is None:
            doc.append(("tasks",), entry, after="constraint_controllers")
        else:
            for key, value in entry.items():
                doc.set(("tasks", existing, key), value)
        doc.save()
        # the skill files (the installed task FSM with them) are checked against the
        # application: check_project_skills, through validate_document
        issues = validate_document(ProjectDocument.load(doc.project_dir), build=True)
        if issues:
            if fsm is not None and fsm.data is not None and _names_file(issues, fsm.path):
                issues.append(
                    ProjectIssue(
                        str(fsm.path),
                        "the package's task FSM does not fit this project; nothing was "
                        "imported (the file was removed again)",
                    )
                )
            raise ProjectValidationError(issues)
    except BaseException:
        doc.path.write_bytes(project_bytes)
        if backup_bytes is None:
            backup.unlink(missing_ok=True)
        else:
            backup.write_bytes(backup_bytes)
        if folder.exists():
            shutil.rmtree(folder)
        if had_folder:
            saved_old.rename(folder)
        packages = folder.parent
        if packages.is_dir() and not any(packages.iterdir()):
            packages.rmdir()
        if fsm is not None:
            if fsm_before is not None:
                atomic_write_bytes(fsm.path, fsm_before, backup=False)
            else:
                fsm.path.unlink(missing_ok=True)
            for path in reversed(created):
                if path.is_dir() and not any(path.iterdir()):
                    path.rmdir()
        raise
    if saved_old.exists():
        shutil.rmtree(saved_old)


def _names_file(issues: Sequence[ProjectIssue], path: Path) -> bool:
    """Whether one of the issues is in the file ``path``."""
    target = path.resolve()
    return any(Path(issue.file).resolve() == target for issue in issues)
