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

import tempfile
import threading
import weakref
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, File, Form, Query, UploadFile
from fastapi import Path as PathParam
from fastapi.responses import Response
from starlette.concurrency import run_in_threadpool

from backend.commands import CommandError
from backend.errors import ERROR_RESPONSES
from backend.models import NAME_PATTERN, ImportedTask, TaskLive, TaskView
from backend.package_check import dry_run_import
from backend.package_import import (
    import_upload,
    parse_bind,
    parse_set,
)
from backend.package_library import (
    export_task_zip,
    find_disk_package,
    imported_as,
    known_address,
    list_disk_packages,
    package_info,
    parse_upload,
    read_disk_package,
)
from backend.package_models import PACKAGE_FILE_PATTERN, ImportCheck, PackageInfo, PackageList
from backend.routes import SessionDep
from backend.session import Session
from studio.project.packages import (
    MAX_UNPACKED_BYTES,
    PACKAGES_FOLDER,
    write_zip,
)
from studio.project.schema import CCSpec, PackageTaskSpec, ProjectSpec

router = APIRouter(prefix="/api", responses=ERROR_RESPONSES)

#: Largest package upload accepted by the route [bytes] (the server's request body limit,
#: 1 MiB by default, applies first; a package is a few kB).
MAX_UPLOAD_BYTES = MAX_UNPACKED_BYTES
TASK_NAME_PATTERN = r"^[A-Za-z_][A-Za-z0-9_]*$"
VERSION_PATTERN = r"^\d{1,9}(\.\d{1,9}){0,2}$"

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



def with_task(entry: PackageTaskSpec) -> Any:
    """The structural edit adding (or replacing) the ``tasks:`` entry ``entry``."""

    def transform(spec: ProjectSpec) -> ProjectSpec:
        tasks = [t for t in spec.tasks if t.name != entry.name]
        index = next((i for i, t in enumerate(spec.tasks) if t.name == entry.name), len(tasks))
        tasks.insert(index, entry)
        return spec.model_copy(update={"tasks": tasks})

    return transform


def task_views(session: Session, ccs: Sequence[CCSpec]) -> list[TaskView]:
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
    known_address(spec, session, name)
    filename, data = await run_in_threadpool(
        export_task_zip, spec, session.project_dir, name, version, description, package_name
    )
    return Response(
        content=data,
        media_type="application/zip",
        headers={"Content-Disposition": f'attachment; filename="{filename}"'},
    )


# ================================================================================ import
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
    bindings = parse_bind(bind or [])
    values = parse_set(set_values or [])
    lock = _import_lock(session)
    if not lock.acquire(blocking=False):
        raise CommandError("another package import is in progress", code="conflict")
    try:
        project_dir = session.project_dir
        imported = await run_in_threadpool(
            import_upload, session.spec, project_dir, data, file.filename or "the upload",
            as_name, bindings, values, update,
        )
        try:
            await session.restructure(with_task(imported.entry))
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
        tasks=task_views(session, imported.ccs),
        fsm=imported.fsm,
    )


# =============================================================================== library
# What the studio's library panel needs besides export and import: the packages on disk
# (read, never imported), the details of an uploaded package, and a dry run of an import
# that reports every problem at its field without writing anything.

#: A package on disk, named by its folder or zip file inside the project's ``packages/``.
@router.get("/packages", tags=["packages"],
            summary="List the task packages in the project folder (not importing them)")
async def list_packages(session: SessionDep) -> PackageList:
    """Every package folder (an imported task's, ``packages/NAME/``) and package zip
    (``packages/*.zip``) of the project folder, read and checked with the safety rules of
    an import, with its roles, parameters (JSON Schema and defaults), VKC and CCs (names
    as templates) and README. Nothing is imported or executed; a package that cannot be
    read is listed under ``problems`` with the reason."""
    return await run_in_threadpool(list_disk_packages, session.spec, session.project_dir)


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
        path = find_disk_package(project_dir, name)
        package = read_disk_package(path, project_dir)
        return package_info(package, f"{PACKAGES_FOLDER}/{path.name}", "project",
                             imported_as(spec, project_dir, path))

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
        path = find_disk_package(project_dir, name)
        package = read_disk_package(path, project_dir)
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
        parse_upload, data, file.filename or "the upload", session.project_dir
    )
    return package_info(package, "upload", "upload")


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
    package = await run_in_threadpool(parse_upload, data, file.filename or "the upload",
                                      project_dir)
    return await run_in_threadpool(
        dry_run_import, session.spec, project_dir, package, as_name, bind or [],
        set_values or [], update,
    )
