"""Task packages over the API: export a task as a zip download, import one by upload.

* ``GET /api/tasks/{name}/package``: the running project's task (a VKC and every CC on it,
  addressed by the VKC's name or one of its CCs) as a package zip, written by the same code
  as ``itasc-studio export-task`` (:func:`studio.project.task_io.export_task`).
* ``POST /api/packages/import`` (``multipart/form-data``: the zip as ``file``, the fields
  ``as_name``, ``bind`` ``o1=FRAME`` and ``o2=FRAME``, optional ``set`` ``param=value``
  and ``update``): checked and written into the session's project folder by the same code
  as ``itasc-studio import-task`` (:func:`studio.project.task_io.import_task`: every
  safety rule before anything is written, ``packages/NAME/`` and a ``tasks:`` entry in
  ``project.yaml``), then added to the running session as a structural edit (the robots
  hold still while the application is rebuilt). If the session refuses the new task, the
  project folder is restored.

File I/O and validation run in the thread pool, never on the event loop or the control
thread. docs/backend.md and docs/packages.md describe both.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import threading
import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from fastapi import APIRouter, File, Form, Query, UploadFile
from fastapi import Path as PathParam
from fastapi.responses import Response
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool

from backend.commands import CommandError
from backend.errors import ERROR_RESPONSES
from backend.models import NAME_PATTERN, ImportedTask, TaskLive, TaskView
from backend.routes import SessionDep
from backend.session import Session
from studio.project.errors import ProjectError, ProjectValidationError
from studio.project.io import PROJECT_FILE
from studio.project.packages import (
    MAX_UNPACKED_BYTES,
    PACKAGES_FOLDER,
    ROLES,
    Package,
    PackageError,
    check_parameter,
    expand_package,
    expand_task,
    package_folder,
    read_package_dir,
    read_package_zip,
    valid_task_name,
    write_zip,
)
from studio.project.schema import CCSpec, PackageTaskSpec, ProjectSpec, VKCSpec
from studio.project.sync import apply_spec
from studio.project.task_io import export_task, import_task, plan_fsm
from studio.project.yaml_io import ProjectDocument, dump_yaml

router = APIRouter(prefix="/api", responses=ERROR_RESPONSES)

#: Largest package upload accepted by the route [bytes] (the server's request body limit,
#: 1 MiB by default, applies first; a package is a few kB).
MAX_UPLOAD_BYTES = MAX_UNPACKED_BYTES
TASK_NAME_PATTERN = r"^[A-Za-z_][A-Za-z0-9_]*$"
VERSION_PATTERN = r"^\d{1,9}(\.\d{1,9}){0,2}$"
#: Longest ``set`` value accepted (a YAML scalar or a short list).
MAX_VALUE_CHARS = 1000

_ZIP_RESPONSE: dict[int | str, dict[str, Any]] = {
    200: {
        "description": "the package zip (`Content-Disposition: attachment; "
        'filename="NAME-VERSION.zip"`)',
        "content": {"application/zip": {"schema": {"type": "string", "format": "binary"}}},
    }
}

_import_locks: weakref.WeakKeyDictionary[Session, threading.Lock] = weakref.WeakKeyDictionary()
_import_locks_guard = threading.Lock()


def _import_lock(session: Session) -> threading.Lock:
    with _import_locks_guard:
        lock = _import_locks.get(session)
        if lock is None:
            lock = _import_locks[session] = threading.Lock()
        return lock


def _relative(message: str, project_dir: Path, *also: tuple[str, str]) -> str:
    """``message`` naming files relative to the project folder (clients need not see
    server paths)."""
    message = message.replace(f"{project_dir}/", "").replace(str(project_dir), ".")
    for old, new in also:
        message = message.replace(old, new)
    return message


# ================================================================================ export
def _running_project_text(spec: ProjectSpec, project_dir: Path) -> str:
    """The running project as the text of its project file (the file's own formatting kept,
    as ``POST /api/project/save`` would write it)."""
    if (project_dir / PROJECT_FILE).is_file():
        try:
            document = ProjectDocument.load(project_dir)
            apply_spec(document, spec)
            return document.dumps()
        except ProjectError:
            pass  # a broken file on disk: write the running project afresh
    return dump_yaml(spec.model_dump(mode="json", exclude_none=True))


def _export(
    spec: ProjectSpec,
    project_dir: Path,
    address: str,
    version: str,
    description: str | None,
    package_name: str | None,
) -> tuple[str, bytes]:
    """Export task ``address`` of the running project ``spec``: (file name, zip bytes).

    ``export_task`` reads a project file; when the running project differs from the saved
    one (live edits, unsaved changes), it reads a hidden temporary copy of the running one
    placed in the project folder (so that models, skills and packages resolve as usual),
    removed right after.
    """
    text = _running_project_text(spec, project_dir)
    saved = project_dir / PROJECT_FILE
    temporary: Path | None = None
    with tempfile.TemporaryDirectory(prefix="itasc-export-") as folder:
        out = Path(folder) / "package.zip"
        try:
            same = saved.is_file() and saved.read_text(encoding="utf-8") == text
            source = project_dir
            if not same:
                handle, name = tempfile.mkstemp(
                    prefix=".itasc-export-", suffix=".yaml", dir=project_dir
                )
                temporary = Path(name)
                with os.fdopen(handle, "w", encoding="utf-8") as stream:
                    stream.write(text)
                source = temporary
            result = export_task(
                source, address, out, version=version, description=description,
                name=package_name,
            )
        except (OSError, UnicodeDecodeError) as error:
            raise CommandError(f"cannot export the task: {error}", code="conflict") from None
        except ProjectValidationError as error:
            also = ((temporary.name, PROJECT_FILE),) if temporary is not None else ()
            raise CommandError(
                "the running project is invalid: " + _relative(str(error), project_dir, *also),
                code="invalid_project",
            ) from None
        except PackageError as error:
            raise CommandError(_relative(str(error), project_dir), code="invalid",
                               path="path.name") from None
        finally:
            if temporary is not None:
                temporary.unlink(missing_ok=True)
        return f"{result.name}-{result.version}.zip", out.read_bytes()


def _known_address(spec: ProjectSpec, session: Session, name: str) -> None:
    """404 for a name that is no VKC or CC of the running project (422 for an imported one)."""
    own = {v.name for v in spec.virtual_kinematic_chains} | {
        c.name for c in spec.constraint_controllers
    }
    if name in own:
        return
    snapshot = session.frame.snapshot
    live = {t.name for t in snapshot.tasks} | set(snapshot.features)
    if name in live or any(t.name == name for t in spec.tasks):
        raise CommandError(
            f"{name!r} comes from an imported task package (under {PACKAGES_FOLDER}/ in the "
            "project folder): share that package instead",
            path="path.name",
        )
    raise CommandError(
        f"no task {name!r}: name a VKC "
        f"({', '.join(v.name for v in spec.virtual_kinematic_chains) or 'none'}) or one of "
        "its CCs",
        code="not_found",
        path="path.name",
    )


@router.get(
    "/tasks/{name}/package",
    tags=["packages"],
    summary="Export a task as a package (zip download)",
    response_class=Response,
    responses=_ZIP_RESPONSE,
)
async def export_package(
    session: SessionDep,
    name: Annotated[
        str,
        PathParam(pattern=NAME_PATTERN, examples=["CC_TraceLine"],
                  description="the task's VKC or one of its CCs"),
    ],
    version: Annotated[
        str, Query(pattern=VERSION_PATTERN, examples=["1.0.0"],
                   description="package version, MAJOR[.MINOR[.PATCH]]"),
    ] = "1.0.0",
    description: Annotated[
        str | None,
        Query(max_length=2000, examples=["A tool traces a line above a surface."],
              description="the package's description (default: the project's)"),
    ] = None,
    package_name: Annotated[
        str | None,
        Query(pattern=TASK_NAME_PATTERN, max_length=100, examples=["TraceLine"],
              description="the package's name (default: the VKC's name without VKC_)"),
    ] = None,
) -> Response:
    """The task ``name`` of the running project (live edits included) as a task package:
    ``task.yaml``, ``params/``, ``README.md`` and its task FSM if any (docs/packages.md).

    The task may refer to nothing of the scene but its two object frames, which become the
    roles ``o1`` and ``o2``: a CC on robot joints, or a task FSM naming other elements, is
    refused (422). The same task gives the same bytes.
    """
    spec = session.spec
    _known_address(spec, session, name)
    filename, data = await run_in_threadpool(
        _export, spec, session.project_dir, name, version, description, package_name
    )
    return Response(
        content=data,
        media_type="application/zip",
        headers={"Content-Disposition": f'attachment; filename="{filename}"'},
    )


# ================================================================================ import
def _parse_bind(items: Sequence[str]) -> dict[str, str]:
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


def _parse_set(items: Sequence[str]) -> dict[str, Any]:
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


def _api_path(error: PackageError) -> str:
    """Where in the request a package problem is (``body.bind``, ``body.set``, ``body.file``)."""
    head = error.path[0] if error.path else "package"
    return {"bind": "body.bind", "set": "body.set"}.get(str(head), "body.file")


@dataclass
class _DiskState:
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
    def capture(cls, project_dir: Path, name: str, skills_folder: str) -> _DiskState:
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
class _Imported:
    entry: PackageTaskSpec
    updated_from: str | None
    vkc: VKCSpec
    ccs: list[CCSpec]
    fsm: str | None
    state: _DiskState


def _check_against_session(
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
                                  [f.name for f in spec.object_frames])
    except PackageError as error:
        raise CommandError(str(error), path=_api_path(error)) from None
    taken = (
        {r.name for r in spec.robots}
        | {o.name for o in spec.objects}
        | {v.name for v in spec.virtual_kinematic_chains}
        | {c.name for c in spec.constraint_controllers}
    )
    for other in spec.tasks:
        if other.name != name:
            try:
                other_vkc, other_ccs = expand_task(other, project_dir)
            except PackageError:
                continue  # the session could not build it either; its own problem
            taken |= {other_vkc.name, *(c.name for c in other_ccs)}
    clashes = sorted({vkc.name, *(c.name for c in ccs)} & taken)
    if clashes:
        raise CommandError(
            f"importing as {name!r} would create {', '.join(clashes)}, which the running "
            "project has already: choose another as_name",
            code="conflict", path="body.as_name",
        )


def _import(
    spec: ProjectSpec,
    project_dir: Path,
    data: bytes,
    upload_name: str,
    name: str,
    bind: dict[str, str],
    values: dict[str, Any],
    update: bool,
) -> _Imported:
    """Check the upload, write it into the project folder (``import_task``), and return the
    new ``tasks:`` entry with what it expands into and how to undo it."""
    with tempfile.TemporaryDirectory(prefix="itasc-upload-") as folder:
        upload = Path(folder) / "package.zip"
        upload.write_bytes(data)
        shown = ((str(upload), upload_name),)
        try:
            package = read_package_zip(upload)  # every safety rule; nothing written yet
        except PackageError as error:
            raise CommandError(_relative(str(error), project_dir, *shown),
                               path="body.file") from None
        _check_against_session(spec, project_dir, package, name, bind, values, update)
        state = _DiskState.capture(project_dir, name, spec.skills)
        try:
            result = import_task(project_dir, upload, name, bind, values, update=update)
        except PackageError as error:
            state.discard()
            message = _relative(str(error), project_dir, *shown).replace("--update", "update")
            message = message.replace("--as", "as_name")
            conflict = "already imported" in message or "would create" in message
            raise CommandError(
                message,
                code="conflict" if conflict else "invalid",
                path="body.as_name" if conflict else _api_path(error),
            ) from None
        except ProjectError as error:  # ProjectValidationError: the project would not build
            state.discard()
            raise CommandError(
                "the project would not validate with the task: "
                + _relative(str(error), project_dir, *shown),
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
    return _Imported(entry, result.updated_from, vkc, ccs, fsm, state)


def _with_task(entry: PackageTaskSpec) -> Any:
    """The structural edit adding (or replacing) the ``tasks:`` entry ``entry``."""

    def transform(spec: ProjectSpec) -> ProjectSpec:
        tasks = [t for t in spec.tasks if t.name != entry.name]
        index = next((i for i, t in enumerate(spec.tasks) if t.name == entry.name), len(tasks))
        tasks.insert(index, entry)
        return spec.model_copy(update={"tasks": tasks})

    return transform


def _task_views(session: Session, ccs: Sequence[CCSpec]) -> list[TaskView]:
    live = {t.name: t for t in session.frame.snapshot.tasks}
    views = []
    for cc in ccs:
        task = live.get(cc.name)
        views.append(TaskView(
            spec=cc,
            live=None if task is None else TaskLive(
                y=task.y.tolist(), yd=task.yd.tolist(), error=task.error.tolist(),
                weight=task.weight.tolist(), kp=task.kp.tolist(), active=task.active,
            ),
        ))
    return views


@router.post(
    "/packages/import",
    tags=["packages"],
    status_code=201,
    summary="Import a task package (zip upload) into the running project",
)
async def import_package(
    session: SessionDep,
    file: Annotated[UploadFile, File(description="the task package zip")],
    as_name: Annotated[
        str,
        Form(pattern=TASK_NAME_PATTERN, max_length=100, examples=["Line"],
             description="the task's name in this project: its VKC becomes VKC_NAME, its "
             "CC CC_NAME (the package's {task})"),
    ],
    bind: Annotated[
        list[str] | None,
        Form(examples=[["o1=endEffector_robot", "o2=top_table"]],
             description="the roles' object frames: o1=FRAME and o2=FRAME (repeat the "
             "field, or separate with commas); required but for an update, which keeps "
             "the previous ones"),
    ] = None,
    set_values: Annotated[
        list[str] | None,
        Form(alias="set", examples=[["trajectory.speed=0.05", "kp=8"]],
             description="parameter=value instead of the package's default (repeatable; "
             "values are YAML scalars or lists)"),
    ] = None,
    update: Annotated[
        bool,
        Form(description="replace a task imported under this name before (its bind and "
             "set are kept unless given again)"),
    ] = False,
) -> ImportedTask:
    """Check the package completely before anything is written (not a zip, more than 1000
    entries or 10 MB unpacked, absolute paths, ``..``, links, duplicate entries, files
    outside the layout, unsafe YAML: 422 and the project folder unchanged), bind its roles
    to object frames of the running project, unpack it to ``packages/NAME/`` and add a
    ``tasks:`` entry to ``project.yaml`` (the CLI's ``import-task``), then rebuild the
    running session with the new task while the robots hold still.

    409: the name is taken (without ``update``), or another import is in progress.
    A run that was running goes on, now with the new task.
    """
    data = await file.read(MAX_UPLOAD_BYTES + 1)
    if len(data) > MAX_UPLOAD_BYTES:
        raise CommandError(f"a package upload is limited to {MAX_UPLOAD_BYTES} bytes",
                           code="too_large", path="body.file")
    bindings = _parse_bind(bind or [])
    values = _parse_set(set_values or [])
    lock = _import_lock(session)
    if not lock.acquire(blocking=False):
        raise CommandError("another package import is in progress", code="conflict")
    try:
        project_dir = session.project_dir
        imported = await run_in_threadpool(
            _import, session.spec, project_dir, data, file.filename or "the upload",
            as_name, bindings, values, update,
        )
        try:
            await session.restructure(_with_task(imported.entry))
        except BaseException:
            await run_in_threadpool(imported.state.restore)
            raise
        imported.state.discard()
    finally:
        lock.release()
    return ImportedTask(
        entry=imported.entry,
        updated_from=imported.updated_from,
        vkc=imported.vkc,
        tasks=_task_views(session, imported.ccs),
        fsm=imported.fsm,
    )


# =============================================================================== library
# What the studio's library panel needs besides export and import: the packages on disk
# (read, never imported), the details of an uploaded package, and a dry run of an import
# that reports every problem at its field without writing anything.

#: A package on disk, named by its folder or zip file inside the project's ``packages/``.
PACKAGE_FILE_PATTERN = r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*$"


class RoleInfo(BaseModel):
    """A role of a package: the object frame of the importing project it binds to."""

    description: str = Field(examples=["object frame where the VKC starts"])
    kind: Literal["object_frame"] = Field(
        default="object_frame", description="what the role is bound to: an object frame"
    )
    end: str = Field(examples=["o1 of VKC_{task} (cartesian)"],
                     description="where the role sits in the package's VKC")


class PackageInfo(BaseModel):
    """A task package as the library shows it: read and checked, not imported."""

    id: str = Field(examples=["packages/Line"],
                    description="where it is: a folder or zip under the project's packages/, "
                    "or 'upload'")
    source: Literal["project", "upload"] = Field(
        description="project: on disk in the project folder; upload: sent by the client"
    )
    name: str = Field(examples=["TraceLine"])
    version: str = Field(examples=["1.0.0"])
    description: str = ""
    roles: dict[str, RoleInfo]
    parameters: dict[str, Any] = Field(
        description="params/schema.json: the JSON Schema of the parameters (type, default, "
        "minimum, maximum, description, x-unit, x-target)"
    )
    defaults: dict[str, Any] = Field(description="params/defaults.yaml")
    vkc: dict[str, Any] = Field(description="the VKC, names as templates ({task})")
    constraint_controllers: list[dict[str, Any]] = Field(
        description="the CCs, names as templates ({task})"
    )
    fsm: str | None = Field(default=None, examples=["fsm/trace.yaml"],
                            description="the task FSM template, if any")
    readme: str = ""
    imported_as: list[str] = Field(
        default_factory=list, description="tasks of the running project that use this folder"
    )


class PackageProblem(BaseModel):
    """A package on disk that cannot be read (shown, not hidden)."""

    id: str
    message: str


class PackageList(BaseModel):
    """The packages of the project folder."""

    packages: list[PackageInfo]
    problems: list[PackageProblem] = Field(default_factory=list)


class FieldProblem(BaseModel):
    """One problem of an import, at its field."""

    path: str = Field(examples=["body.bind.o2", "body.set.kp", "body.as_name"])
    message: str


class ImportPreview(BaseModel):
    """What an import would add to the project."""

    entry: PackageTaskSpec
    updated_from: str | None = None
    vkc: VKCSpec
    constraint_controllers: list[CCSpec]
    fsm: str | None = Field(default=None, examples=["skills/tasks/Line.yaml"],
                            description="where the task FSM would be installed")
    files: list[str] = Field(description="files written or changed in the project folder")


class ImportCheck(BaseModel):
    """The dry run of an import: every problem at its field, or what would be added."""

    valid: bool
    errors: list[FieldProblem] = Field(default_factory=list)
    preview: ImportPreview | None = None


def _package_info(package: Package, id_: str, source: Literal["project", "upload"],
                  imported_as: Sequence[str] = ()) -> PackageInfo:
    manifest = package.manifest
    chain = str(manifest.vkc.get("chain", "cartesian"))
    vkc_name = str(manifest.vkc.get("name", "VKC_{task}"))
    roles = {
        role: RoleInfo(
            description=spec.description,
            end=f"{'start' if manifest.vkc.get('o1', 'o1') == role else 'end'} of "
            f"{vkc_name} ({chain})",
        )
        for role, spec in manifest.roles.items()
    }
    readme = package.files.get("README.md", b"").decode("utf-8", errors="replace")
    return PackageInfo(
        id=id_, source=source, name=manifest.name, version=manifest.version,
        description=manifest.description, roles=roles, parameters=package.schema,
        defaults=package.defaults, vkc=manifest.vkc,
        constraint_controllers=manifest.constraint_controllers, fsm=manifest.fsm,
        readme=readme, imported_as=list(imported_as),
    )


def _disk_packages(project_dir: Path) -> list[tuple[str, Path]]:
    """``(id, path)`` of the package folders and zips under ``packages/`` (hidden ones and
    links skipped)."""
    folder = project_dir / PACKAGES_FOLDER
    if not folder.is_dir() or folder.is_symlink():
        return []
    found = []
    for path in sorted(folder.iterdir()):
        if path.name.startswith(".") or path.is_symlink():
            continue
        if path.is_dir() or (path.is_file() and path.suffix.lower() == ".zip"):
            found.append((f"{PACKAGES_FOLDER}/{path.name}", path))
    return found


def _read_disk_package(path: Path, project_dir: Path) -> Package:
    try:
        return read_package_zip(path) if path.is_file() else read_package_dir(path)
    except PackageError as error:
        raise CommandError(_relative(str(error), project_dir), path="path.name") from None


def _imported_as(spec: ProjectSpec, project_dir: Path, path: Path) -> list[str]:
    names = []
    for task in spec.tasks:
        try:
            if package_folder(task, project_dir) == path.resolve():
                names.append(task.name)
        except PackageError:
            continue
    return names


def _list_packages(spec: ProjectSpec, project_dir: Path) -> PackageList:
    result = PackageList(packages=[])
    for id_, path in _disk_packages(project_dir):
        try:
            package = _read_disk_package(path, project_dir)
        except CommandError as error:
            result.problems.append(PackageProblem(id=id_, message=str(error)))
            continue
        result.packages.append(
            _package_info(package, id_, "project", _imported_as(spec, project_dir, path))
        )
    return result


def _find_disk_package(project_dir: Path, name: str) -> Path:
    for _id, path in _disk_packages(project_dir):
        if path.name == name:
            return path
    known = ", ".join(p.name for _, p in _disk_packages(project_dir)) or "none"
    raise CommandError(f"no package {name!r} in {PACKAGES_FOLDER}/ (packages: {known})",
                       code="not_found", path="path.name")


@router.get("/packages", tags=["packages"],
            summary="List the task packages in the project folder (not importing them)")
async def list_packages(session: SessionDep) -> PackageList:
    """Every package folder (an imported task's, ``packages/NAME/``) and package zip
    (``packages/*.zip``) of the project folder, read and checked with the safety rules of
    an import, with its roles, parameters (JSON Schema and defaults), VKC and CCs (names
    as templates) and README. Nothing is imported or executed; a package that cannot be
    read is listed under ``problems`` with the reason."""
    return await run_in_threadpool(_list_packages, session.spec, session.project_dir)


@router.get("/packages/{name}", tags=["packages"],
            summary="A task package of the project folder, in detail")
async def package_details(
    session: SessionDep,
    name: Annotated[str, PathParam(pattern=PACKAGE_FILE_PATTERN, max_length=200,
                                   examples=["Line"],
                                   description="its folder or zip file under packages/")],
) -> PackageInfo:
    """The package ``packages/NAME`` (404 when there is none; 422 when it cannot be read)."""
    spec, project_dir = session.spec, session.project_dir

    def read() -> PackageInfo:
        path = _find_disk_package(project_dir, name)
        package = _read_disk_package(path, project_dir)
        return _package_info(package, f"{PACKAGES_FOLDER}/{path.name}", "project",
                             _imported_as(spec, project_dir, path))

    return await run_in_threadpool(read)


@router.get("/packages/{name}/download", tags=["packages"], response_class=Response,
            responses=_ZIP_RESPONSE, summary="A task package of the project folder as a zip")
async def download_package(
    session: SessionDep,
    name: Annotated[str, PathParam(pattern=PACKAGE_FILE_PATTERN, max_length=200,
                                   examples=["Line"],
                                   description="its folder or zip file under packages/")],
) -> Response:
    """The package as a zip (a folder is zipped as ``export-task`` would: sorted entries,
    fixed timestamps), to share it or to import it again under another name."""
    project_dir = session.project_dir

    def read() -> tuple[str, bytes]:
        path = _find_disk_package(project_dir, name)
        package = _read_disk_package(path, project_dir)
        filename = f"{package.manifest.name}-{package.manifest.version}.zip"
        if path.is_file():
            return filename, path.read_bytes()
        with tempfile.TemporaryDirectory(prefix="itasc-package-") as folder:
            out = Path(folder) / "package.zip"
            write_zip(out, package.files)
            return filename, out.read_bytes()

    filename, data = await run_in_threadpool(read)
    return Response(content=data, media_type="application/zip",
                    headers={"Content-Disposition": f'attachment; filename="{filename}"'})


async def _read_upload(file: UploadFile) -> bytes:
    data = await file.read(MAX_UPLOAD_BYTES + 1)
    if len(data) > MAX_UPLOAD_BYTES:
        raise CommandError(f"a package upload is limited to {MAX_UPLOAD_BYTES} bytes",
                           code="too_large", path="body.file")
    return data


def _parse_upload(data: bytes, upload_name: str, project_dir: Path) -> Package:
    """The uploaded package, after every safety rule (nothing is written but a temporary
    file outside the project)."""
    with tempfile.TemporaryDirectory(prefix="itasc-upload-") as folder:
        upload = Path(folder) / "package.zip"
        upload.write_bytes(data)
        try:
            return read_package_zip(upload)
        except PackageError as error:
            raise CommandError(_relative(str(error), project_dir, (str(upload), upload_name)),
                               path="body.file") from None


@router.post("/packages/inspect", tags=["packages"],
             summary="Read an uploaded task package without importing it")
async def inspect_package(
    session: SessionDep,
    file: Annotated[UploadFile, File(description="the task package zip")],
) -> PackageInfo:
    """The uploaded package's roles, parameters, VKC and CCs, after every safety rule of an
    import (422 at ``body.file`` when it is refused). Nothing is written."""
    data = await _read_upload(file)
    package = await run_in_threadpool(
        _parse_upload, data, file.filename or "the upload", session.project_dir
    )
    return _package_info(package, "upload", "upload")


def _bind_problems(items: Sequence[str]) -> tuple[dict[str, str], list[FieldProblem]]:
    """Role → frame from ``bind`` fields, and the problems of the fields themselves."""
    try:
        return _parse_bind(items), []
    except CommandError as error:
        return {}, [FieldProblem(path="body.bind", message=str(error))]


def _check_import(
    spec: ProjectSpec,
    project_dir: Path,
    package: Package,
    name: str,
    bind_items: Sequence[str],
    set_items: Sequence[str],
    update: bool,
) -> ImportCheck:
    """Every problem an import of ``package`` as ``name`` would meet, at its field: the
    name (pattern, taken, clashing components, a task FSM file of another task), each role
    (unbound, unknown frame), each parameter (unknown, wrong type, out of bounds); or, when
    there is none, what the import would add. Nothing is written."""
    errors: list[FieldProblem] = []
    if not valid_task_name(name):
        errors.append(FieldProblem(
            path="body.as_name",
            message="the task's name must be an identifier: letters, digits and _, not "
            "starting with a digit",
        ))
    old = next((t for t in spec.tasks if t.name == name), None)
    if old is not None and not update:
        errors.append(FieldProblem(
            path="body.as_name",
            message=f"a task {name!r} is already imported (version {old.version}; this "
            f"package is {package.manifest.version}): choose another name, or replace it",
        ))
    bind, problems = _bind_problems(bind_items)
    errors += problems
    values: dict[str, Any] = {}
    for item in set_items:
        try:
            values.update(_parse_set([item]))
        except CommandError as error:
            key = item.partition("=")[0].strip()
            errors.append(FieldProblem(path=f"body.set.{key}" if key else "body.set",
                                       message=str(error)))
    if old is not None and update:
        bind = {**old.bind, **bind}
        values = {**old.set, **values}
    frames = [f.name for f in spec.object_frames]
    for role in ROLES:
        described = package.manifest.roles[role].description
        if role not in bind:
            errors.append(FieldProblem(
                path=f"body.bind.{role}",
                message=f"choose the object frame for role {role} ({described})",
            ))
        elif bind[role] not in frames:
            errors.append(FieldProblem(
                path=f"body.bind.{role}",
                message=f"{bind[role]!r} is no object frame of this project "
                f"(object frames: {', '.join(frames) or 'none'})",
            ))
    for extra in sorted(set(bind) - set(ROLES)):
        errors.append(FieldProblem(path="body.bind",
                                   message=f"the package has no role {extra!r} (roles: o1, o2)"))
    for key, value in values.items():
        schema = package.parameters.get(key)
        if schema is None:
            errors.append(FieldProblem(
                path=f"body.set.{key}",
                message=f"the package has no parameter {key!r} "
                f"(parameters: {', '.join(package.parameters) or 'none'})",
            ))
            continue
        problem = check_parameter(key, value, schema)
        if problem is not None:
            errors.append(FieldProblem(path=f"body.set.{key}", message=problem))
    if errors:
        return ImportCheck(valid=False, errors=errors)
    try:
        vkc, ccs = expand_package(package, name, bind, values, frames)
    except PackageError as error:
        head = [str(p) for p in error.path]
        where = ("body." + ".".join(head)) if head and head[0] in ("bind", "set") else "body.file"
        return ImportCheck(valid=False, errors=[FieldProblem(path=where, message=str(error))])
    try:
        _check_against_session(spec, project_dir, package, name, bind, values, update)
        previous = old if update else None
        fsm = plan_fsm(ProjectDocument.load(project_dir), spec, package, name, previous,
                        {c.name for c in ccs})
    except CommandError as error:
        return ImportCheck(valid=False, errors=[FieldProblem(
            path=error.path or "body.as_name", message=str(error))])
    except PackageError as error:
        message = _relative(str(error), project_dir).replace("with --as", "")
        return ImportCheck(valid=False, errors=[FieldProblem(path="body.as_name",
                                                             message=message)])
    except ProjectError as error:
        return ImportCheck(valid=False, errors=[FieldProblem(
            path="", message="the project file cannot be read: "
            + _relative(str(error), project_dir))])
    entry = PackageTaskSpec(
        name=name, package=f"{PACKAGES_FOLDER}/{name}", version=package.manifest.version,
        bind={role: bind[role] for role in ROLES}, set=values,
    )
    fsm_path = None
    if fsm is not None and fsm.data is not None:
        fsm_path = fsm.path.relative_to(project_dir).as_posix()
    files = [f"{PACKAGES_FOLDER}/{name}/{f}" for f in sorted(package.files)]
    files.append(f"{PROJECT_FILE} (tasks: entry {name})")
    if fsm is not None:
        files.append(fsm.path.relative_to(project_dir).as_posix()
                     + (" (removed)" if fsm.data is None else ""))
    return ImportCheck(valid=True, preview=ImportPreview(
        entry=entry, updated_from=old.version if old is not None and update else None,
        vkc=vkc, constraint_controllers=ccs, fsm=fsm_path, files=files,
    ))


@router.post("/packages/check", tags=["packages"],
             summary="Dry run of an import: problems at their fields, or what it would add")
async def check_import(
    session: SessionDep,
    file: Annotated[UploadFile, File(description="the task package zip")],
    as_name: Annotated[str, Form(max_length=100, examples=["Line"],
                                 description="the task's name in this project")],
    bind: Annotated[list[str] | None, Form(examples=[["o1=endEffector_robot", "o2=top_table"]],
                                           description="o1=FRAME and o2=FRAME")] = None,
    set_values: Annotated[list[str] | None, Form(alias="set", examples=[["kp=8"]],
                                                 description="parameter=value")] = None,
    update: Annotated[bool, Form(description="replace a task imported under this name")] = False,
) -> ImportCheck:
    """The same fields as ``POST /api/packages/import``; nothing is written and the session
    is unchanged. 200 with ``valid: false`` and every problem at its field
    (``body.as_name``, ``body.bind.o1``, ``body.set.kp``), or ``valid: true`` and the
    preview: the tasks: entry, the VKC and CCs it expands into, the task FSM's place and
    the files written. An unsafe or unreadable zip is refused as by the import (422 at
    ``body.file``). The import itself also validates and builds the whole project, which
    the dry run does not."""
    data = await _read_upload(file)
    project_dir = session.project_dir
    package = await run_in_threadpool(_parse_upload, data, file.filename or "the upload",
                                      project_dir)
    return await run_in_threadpool(
        _check_import, session.spec, project_dir, package, as_name, bind or [],
        set_values or [], update,
    )
