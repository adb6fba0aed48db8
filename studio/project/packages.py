"""Task packages: a task (a VKC and its constraint-controllers) that travels between projects.

Layout of a package (a zip file; docs/packages.md)::

    task.yaml            manifest: format, kind, name, version, description, roles (o1, o2
                         and/or robot), the VKC (if any), the constraint-controllers (with
                         their trajectories), fsm
    params/defaults.yaml default values of the parameters
    params/schema.json   JSON Schema of the parameters (bounds, units, descriptions)
    fsm/<task>.yaml      the task FSM (optional; a skill file of docs/skills.md)
    README.md            what it does and how to import it

Names of the package are templates: ``{task}`` stands for the name the task gets in the
importing project (``--as NAME``). The roles are what the importing project binds: ``o1``
and ``o2``, the object frames where the VKC starts and ends, and ``robot``, the robot whose
joints the CCs constrain (their outputs and ranges are written ``robot.JOINT``; a package of
a joint-only CC, such as a posture task, has no VKC and only this role). A package is
data only: it is read with safe YAML and JSON parsers, nothing in it is executed, and
every zip is checked before anything is written (no absolute paths, no ``..``, no links,
no duplicate entries, at most :data:`MAX_ENTRIES` entries and :data:`MAX_UNPACKED_BYTES`
unpacked).

This module reads packages (a zip, bytes in a worker process, an unpacked folder) and
expands a project's ``tasks:`` entry; it is the one import of the package API. The format
itself is :mod:`studio.project.package_format`, the safe zip reader and writer
:mod:`studio.project.package_zip`, the binding of roles and parameters
:mod:`studio.project.package_expand`.
"""

from __future__ import annotations

import io
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from studio.project.limits import DataLimitError, load_json_data, load_yaml_data
from studio.project.package_expand import (
    check_binding,
    check_parameter,
    expand_package,
    task_fsm_text,
)
from studio.project.package_format import (
    DEFAULTS,
    MANIFEST,
    MAX_ENTRIES,
    MAX_UNPACKED_BYTES,
    PACKAGES_FOLDER,
    PARAMS_SCHEMA,
    README,
    ROBOT_ROLE,
    ROLES,
    TASK,
    Package,
    PackageError,
    PackageManifest,
    RoleSpec,
    component_names,
    dump_yaml_text,
    package_roles,
    robot_joint,
    valid_task_name,
    valid_version,
    version_tuple,
)
from studio.project.package_zip import ZIP_ERRORS, read_zip, unpack, write_zip
from studio.project.paths import PathOutsideProjectError, inside_project
from studio.project.sandbox import SandboxError, WorkerError, run_limited
from studio.project.schema import CCSpec, PackageTaskSpec, VKCSpec


def parse_package(files: Mapping[str, bytes], where: str) -> Package:
    """Parse and check the manifest and parameters of a package's files.

    Raises:
        PackageError: a file is missing or invalid.
    """
    if MANIFEST not in files:
        raise PackageError(f"{where}: no {MANIFEST} (the manifest)")

    def load_yaml(name: str) -> Any:
        try:
            return load_yaml_data(files[name], f"{where}/{name}")
        except DataLimitError as error:
            raise PackageError(str(error)) from None

    raw = load_yaml(MANIFEST)
    try:
        manifest = PackageManifest.model_validate(raw)
    except ValidationError as error:
        lines = [f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in error.errors()]
        raise PackageError(f"{where}/{MANIFEST}: " + "; ".join(lines)) from None
    needed = package_roles(manifest)
    if not needed:
        raise PackageError(
            f"{where}/{MANIFEST}: no vkc and no CC on joints of the role {ROBOT_ROLE} "
            "(robot.JOINT outputs): the task constrains nothing"
        )
    if set(manifest.roles) != set(needed):
        raise PackageError(
            f"{where}/{MANIFEST}: roles must be {' and '.join(needed)}, got "
            f"{sorted(manifest.roles)}"
        )
    defaults: dict[str, Any] = {}
    if DEFAULTS in files:
        loaded = load_yaml(DEFAULTS)
        if loaded is not None and not isinstance(loaded, dict):
            raise PackageError(f"{where}/{DEFAULTS}: must be a mapping")
        defaults = loaded or {}
    schema: dict[str, Any] = {"type": "object", "properties": {}}
    if PARAMS_SCHEMA in files:
        try:
            schema = load_json_data(files[PARAMS_SCHEMA], f"{where}/{PARAMS_SCHEMA}")
        except DataLimitError as error:
            raise PackageError(str(error)) from None
        if not isinstance(schema, dict) or not isinstance(schema.get("properties", {}), dict):
            raise PackageError(f"{where}/{PARAMS_SCHEMA}: must be an object schema")
    package = Package(manifest, defaults, schema, dict(files))
    for name in defaults:
        if name not in package.parameters:
            raise PackageError(f"{where}/{DEFAULTS}: {name!r} is not in {PARAMS_SCHEMA}")
    if manifest.fsm is not None and manifest.fsm not in files:
        raise PackageError(f"{where}/{MANIFEST}: fsm {manifest.fsm!r} is not in the package")
    return package


def read_package_zip(path: Path) -> Package:
    """Read, check and parse a package zip (nothing is written)."""
    return parse_package(read_zip(path), str(path))


def read_package_bytes(data: bytes, where: str) -> Package:
    """Read, check and parse a package zip held in memory (nothing is written)."""
    return parse_package(read_zip(io.BytesIO(data), where), where)


#: Limits of reading one package in a worker process (:func:`read_package_isolated`).
READ_TIMEOUT_S = 10.0
READ_MEMORY_BYTES = 256 << 20


def read_package_isolated(data: bytes, where: str) -> Package:
    """:func:`read_package_bytes` in a worker process with a time and memory limit
    (:mod:`studio.project.sandbox`): for packages from outside, read by a server.

    Raises:
        PackageError: every refusal, one line ("not a readable task package: …" when the
            worker ran out of time or memory).
    """
    try:
        return run_limited(read_package_bytes, data, where, timeout_s=READ_TIMEOUT_S,
                           memory_bytes=READ_MEMORY_BYTES)
    except WorkerError as error:
        raise PackageError(str(error)) from None
    except SandboxError as error:
        raise PackageError(f"{where}: not a readable task package: reading it {error}") from None


def read_package_dir(folder: Path) -> Package:
    """Read an unpacked package (as ``import-task`` stores it in a project)."""
    if not (folder / MANIFEST).is_file():
        raise PackageError(f"{folder}: no {MANIFEST} (not an imported task package)")
    files: dict[str, bytes] = {}
    total = 0
    for path in sorted(folder.rglob("*")):
        if path.is_symlink():
            raise PackageError(f"{path}: links are not allowed in a package")
        if path.is_file():
            name = path.relative_to(folder).as_posix()
            data = path.read_bytes()
            total += len(data)
            if total > MAX_UNPACKED_BYTES:
                raise PackageError(f"{folder}: more than 10 MB")
            files[name] = data
    return parse_package(files, str(folder))


def package_folder(task: PackageTaskSpec, project_dir: Path | None) -> Path:
    """The folder of a task's package, which must lie inside the project."""
    try:
        return inside_project(project_dir or Path.cwd(), task.package, "package")
    except PathOutsideProjectError as error:
        raise PackageError(str(error), ("package",)) from None


def expand_task(
    task: PackageTaskSpec, project_dir: Path | None, frames: Iterable[str] | None = None,
    robots: Iterable[str] | None = None,
) -> tuple[VKCSpec | None, list[CCSpec]]:
    """The VKC (None: a joint-only task) and CCs of a project's ``tasks:`` entry, from its
    package folder."""
    folder = package_folder(task, project_dir)
    try:
        found = folder.is_dir()
    except OSError as error:  # e.g. a name longer than the file system allows
        raise PackageError(f"package folder {task.package!r}: {error.strerror}",
                           ("package",)) from None
    if not found:
        raise PackageError(f"package folder not found: {folder}", ("package",))
    try:
        package = read_package_dir(folder)
    except PackageError as error:
        raise PackageError(str(error), ("package",)) from None
    if package.manifest.version != task.version:
        raise PackageError(
            f"the package in {task.package} is version {package.manifest.version}, the project "
            f"records {task.version}",
            ("version",),
        )
    return expand_package(package, task.name, task.bind, task.set, frames, robots)


__all__: Sequence[str] = (
    "DEFAULTS", "MANIFEST", "MAX_ENTRIES", "MAX_UNPACKED_BYTES", "PACKAGES_FOLDER",
    "PARAMS_SCHEMA", "README", "READ_MEMORY_BYTES", "READ_TIMEOUT_S", "ROBOT_ROLE", "ROLES",
    "TASK", "ZIP_ERRORS", "Package", "PackageError", "PackageManifest", "RoleSpec",
    "check_binding", "check_parameter", "component_names", "dump_yaml_text",
    "expand_package", "expand_task", "package_folder", "package_roles", "parse_package",
    "read_package_bytes", "read_package_dir", "read_package_isolated", "read_package_zip",
    "read_zip", "robot_joint", "task_fsm_text", "unpack", "valid_task_name",
    "valid_version", "version_tuple", "write_zip",
)
