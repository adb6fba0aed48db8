"""The package-import service: checking an uploaded task package against the running
project, and importing it into the project folder as one disk transaction.

:class:`DiskState` records what an import may change (``project.yaml``, its backup,
``packages/NAME``, the task FSM file) before anything is written and restores it when the
import or the session's rebuild fails; :func:`import_upload` is the transaction,
:mod:`backend.package_check` the dry run of ``POST /api/packages/check`` (nothing
written). The routes (``backend/routes/packages.py``) only parse the request and call these.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from backend.commands import CommandError
from backend.package_library import relative_message
from studio.project.errors import ProjectError
from studio.project.io import PROJECT_FILE
from studio.project.packages import (
    PACKAGES_FOLDER,
    Package,
    PackageError,
    component_names,
    expand_package,
    expand_task,
    read_package_isolated,
)
from studio.project.schema import CCSpec, PackageTaskSpec, ProjectSpec, VKCSpec
from studio.project.task_import import taken_names
from studio.project.task_io import import_task
from studio.project.yaml_io import ProjectDocument

#: Longest ``set`` value accepted (a YAML scalar or a short list).
MAX_VALUE_CHARS = 1000

def parse_bind(items: Sequence[str]) -> dict[str, str]:
    """``["o1=tool", "o2=desk_top"]`` (or ``["o1=tool,o2=desk_top"]``) → role → frame."""
    result: dict[str, str] = {}
    for item in items:
        for part in item.split(","):
            if not part.strip():
                continue
            role, sep, frame = part.partition("=")
            role, frame = role.strip(), frame.strip()
            if not sep or not role or not frame:
                raise CommandError(f"bind {part!r}: expected ROLE=FRAME (o1=FRAME, o2=FRAME)",
                                   path="body.bind")
            if result.get(role, frame) != frame:
                raise CommandError(f"bind: role {role} is bound twice", path="body.bind")
            result[role] = frame
    return result


def parse_set(items: Sequence[str]) -> dict[str, Any]:
    """``["kp=8", "trajectory.speed=0.05"]`` → parameter → value (YAML scalars or lists)."""
    result: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise CommandError(f"set {item!r}: expected PARAMETER=VALUE", path="body.set")
        if len(text) > MAX_VALUE_CHARS:
            raise CommandError(f"set {key!r}: the value is longer than {MAX_VALUE_CHARS} "
                               "characters", path="body.set")
        try:
            result[key] = yaml.safe_load(text)
        except Exception:  # YAMLError, or a parser's recursion limit on odd input
            raise CommandError(f"set {item!r}: the value is not a number, list or word",
                               path="body.set") from None
    return result


def api_path(error: PackageError) -> str:
    """Where in the request a package problem is (``body.bind``, ``body.set``, ``body.file``)."""
    head = error.path[0] if error.path else "package"
    return {"bind": "body.bind", "set": "body.set"}.get(str(head), "body.file")


@dataclass
class DiskState:
    """The project file, its backup, the package folder and the task FSM file before an
    import (to undo it)."""

    project_file: Path
    project_bytes: bytes | None
    backup: Path
    backup_bytes: bytes | None
    folder: Path
    packages_existed: bool
    saved_folder: Path | None
    fsm_file: Path
    fsm_bytes: bytes | None

    @classmethod
    def capture(cls, project_dir: Path, name: str, skills_folder: str) -> DiskState:
        project_file = project_dir / PROJECT_FILE
        fsm_file = project_dir / skills_folder / "tasks" / f"{name}.yaml"
        backup = project_file.with_name(project_file.name + ".bak")
        folder = project_dir / PACKAGES_FOLDER / name
        saved: Path | None = None
        if folder.is_dir():
            saved = Path(tempfile.mkdtemp(prefix="itasc-import-")) / name
            shutil.copytree(folder, saved, symlinks=True)
        return cls(
            project_file,
            project_file.read_bytes() if project_file.is_file() else None,
            backup,
            backup.read_bytes() if backup.is_file() else None,
            folder,
            folder.parent.is_dir(),
            saved,
            fsm_file,
            fsm_file.read_bytes() if fsm_file.is_file() else None,
        )

    def restore(self) -> None:
        """Put the project file, its backup and the package folder back as they were."""
        if self.project_bytes is not None:
            self.project_file.write_bytes(self.project_bytes)
        if self.backup_bytes is None:
            self.backup.unlink(missing_ok=True)
        else:
            self.backup.write_bytes(self.backup_bytes)
        if self.folder.exists():
            shutil.rmtree(self.folder)
        if self.saved_folder is not None:
            shutil.copytree(self.saved_folder, self.folder, symlinks=True)
        packages = self.folder.parent
        if not self.packages_existed and packages.is_dir() and not any(packages.iterdir()):
            packages.rmdir()
        # the task FSM the import installed (or replaced) under skills/tasks/
        if self.fsm_bytes is None:
            self.fsm_file.unlink(missing_ok=True)
        else:
            self.fsm_file.write_bytes(self.fsm_bytes)
        self.discard()

    def discard(self) -> None:
        """Forget the saved copy (the import stays)."""
        if self.saved_folder is not None:
            shutil.rmtree(self.saved_folder.parent, ignore_errors=True)
            self.saved_folder = None


@dataclass
class Imported:
    entry: PackageTaskSpec
    updated_from: str | None
    vkc: VKCSpec | None
    ccs: list[CCSpec]
    fsm: str | None
    state: DiskState


def check_against_session(
    spec: ProjectSpec,
    project_dir: Path,
    package: Package,
    name: str,
    bind: Mapping[str, str],
    values: Mapping[str, Any],
    update: bool,
) -> None:
    """Refuse, before anything is written, what the running session would refuse."""
    old = next((t for t in spec.tasks if t.name == name), None)
    if old is not None and not update:
        raise CommandError(
            f"task {name!r} is already imported (version {old.version}; this package is "
            f"{package.manifest.version}): send update=true to replace it",
            code="conflict", path="body.as_name",
        )
    if old is not None:
        bind = {**old.bind, **bind}
        values = {**old.set, **values}
    try:
        vkc, ccs = expand_package(package, name, bind, values,
                                  [f.name for f in spec.object_frames],
                                  [r.name for r in spec.robots])
    except PackageError as error:
        raise CommandError(str(error), path=api_path(error)) from None
    taken = taken_names(spec, project_dir, name, skip_unreadable=True)
    clashes = sorted(set(component_names(vkc, ccs)) & taken)
    if clashes:
        raise CommandError(
            f"importing as {name!r} would create {', '.join(clashes)}, which the running "
            "project has already: choose another as_name",
            code="conflict", path="body.as_name",
        )


def import_upload(
    spec: ProjectSpec,
    project_dir: Path,
    data: bytes,
    upload_name: str,
    name: str,
    bind: dict[str, str],
    values: dict[str, Any],
    update: bool,
) -> Imported:
    """Check the upload, write it into the project folder (``import_task``), and return the
    new ``tasks:`` entry with what it expands into and how to undo it."""
    with tempfile.TemporaryDirectory(prefix="itasc-upload-") as folder:
        upload = Path(folder) / "package.zip"
        upload.write_bytes(data)
        shown = ((str(upload), upload_name),)
        try:  # every safety rule, in a worker process; nothing written yet
            package = read_package_isolated(data, upload_name)
        except PackageError as error:
            raise CommandError(relative_message(str(error), project_dir, *shown),
                               path="body.file") from None
        check_against_session(spec, project_dir, package, name, bind, values, update)
        state = DiskState.capture(project_dir, name, spec.skills)
        try:
            result = import_task(project_dir, upload, name, bind, values, update=update)
        except PackageError as error:
            state.discard()
            message = relative_message(str(error), project_dir, *shown)
            message = message.replace("--update", "update")
            message = message.replace("--as", "as_name")
            conflict = "already imported" in message or "would create" in message
            raise CommandError(
                message,
                code="conflict" if conflict else "invalid",
                path="body.as_name" if conflict else api_path(error),
            ) from None
        except ProjectError as error:  # ProjectValidationError: the project would not build
            state.discard()
            raise CommandError(
                "the project would not validate with the task: "
                + relative_message(str(error), project_dir, *shown),
                code="invalid_project",
            ) from None
    try:
        document = ProjectDocument.load(project_dir)
        entry = next(t for t in document.spec.tasks if t.name == name)
        vkc, ccs = expand_task(entry, project_dir)
    except Exception:
        state.restore()
        raise
    fsm = result.fsm.relative_to(project_dir).as_posix() if result.fsm is not None else None
    return Imported(entry, result.updated_from, vkc, ccs, fsm, state)
