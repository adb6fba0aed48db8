# Long module: the package format, its checks and reader are one contract, kept together.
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
"""

from __future__ import annotations

import copy
import io
import lzma
import re
import shutil
import stat
import struct
import zipfile
import zlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from studio.project.errors import DataPath, ProjectError
from studio.project.files import atomic_write_bytes
from studio.project.limits import DataLimitError, load_json_data, load_yaml_data
from studio.project.paths import PathOutsideProjectError, inside_project
from studio.project.sandbox import SandboxError, WorkerError, run_limited
from studio.project.schema import CCSpec, PackageTaskSpec, VKCSpec

MANIFEST = "task.yaml"
DEFAULTS = "params/defaults.yaml"
PARAMS_SCHEMA = "params/schema.json"
README = "README.md"
PACKAGES_FOLDER = "packages"
#: The roles of a VKC's ends: object frames of the importing project.
ROLES = ("o1", "o2")
#: The role of the robot whose joints the CCs constrain: a robot of the importing project.
ROBOT_ROLE = "robot"
TASK = "{task}"
MAX_ENTRIES = 1000
MAX_UNPACKED_BYTES = 10 * 1024 * 1024
_ALLOWED_SUFFIXES = {".yaml", ".yml", ".json", ".md", ".txt"}
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_VERSION = re.compile(r"^\d+(\.\d+){0,2}$")


class PackageError(ProjectError):
    """A task package is invalid, unsafe, or does not fit the project.

    ``path`` is where in the project's ``tasks:`` entry the problem is (for validation).
    """

    def __init__(self, message: str, path: DataPath = ()) -> None:
        super().__init__(message)
        self.path = path


# ================================================================================ manifest
class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class RoleSpec(_Strict):
    """A role of the package: an object frame the importing project binds."""

    description: str = ""


class PackageManifest(_Strict):
    """``task.yaml`` of a task package."""

    format: int = 1
    kind: str = Field(default="task_package", pattern="^task_package$")
    name: str = Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")
    version: str = Field(pattern=r"^\d+(\.\d+){0,2}$")
    description: str = ""
    roles: dict[str, RoleSpec]
    #: None: the CCs constrain the joints of the role ``robot`` only (no VKC)
    vkc: dict[str, Any] | None = None
    constraint_controllers: list[dict[str, Any]] = Field(min_length=1)
    fsm: str | None = None


@dataclass
class Package:
    """A package's files, read and checked (``files``: path → bytes)."""

    manifest: PackageManifest
    defaults: dict[str, Any]
    schema: dict[str, Any]
    files: dict[str, bytes] = field(default_factory=dict)

    @property
    def roles(self) -> tuple[str, ...]:
        """The package's roles in their order (``o1``, ``o2`` and/or ``robot``)."""
        return package_roles(self.manifest)

    @property
    def parameters(self) -> dict[str, dict[str, Any]]:
        """The parameters' JSON Schema entries, by name."""
        properties: dict[str, dict[str, Any]] = self.schema.get("properties", {})
        return properties


def robot_joint(output: str) -> str | None:
    """The joint of a package's ``robot.JOINT`` output (None: not a joint of the role)."""
    head, dot, joint = output.partition(".")
    return joint if dot and head == ROBOT_ROLE and joint else None


def package_roles(manifest: PackageManifest) -> tuple[str, ...]:
    """The roles a manifest's content needs: ``o1``, ``o2`` for a VKC, ``robot`` when a CC
    constrains ``robot.JOINT`` outputs or ranges."""
    joints = any(
        robot_joint(output) is not None
        for cc in manifest.constraint_controllers
        for output in [*(cc.get("outputs") or []), *(cc.get("ranges") or {})]
        if isinstance(output, str)
    )
    return (ROLES if manifest.vkc is not None else ()) + ((ROBOT_ROLE,) if joints else ())


def component_names(vkc: VKCSpec | None, ccs: Sequence[CCSpec]) -> list[str]:
    """The names a task adds to a project: its VKC (if any) and its CCs."""
    return ([vkc.name] if vkc is not None else []) + [cc.name for cc in ccs]


def version_tuple(version: str) -> tuple[int, ...]:
    """``"1.2"`` → ``(1, 2, 0)`` (for comparing package versions)."""
    parts = [int(p) for p in version.split(".")]
    return tuple(parts + [0] * (3 - len(parts)))


# ========================================================================== safe reading
def _check_entry_name(name: str) -> str:
    """The normalised name of a zip entry, or a PackageError saying why it is refused."""
    if "\\" in name or "\x00" in name:
        raise PackageError(f"entry {name!r}: backslashes and NUL bytes are not allowed in names")
    if name.startswith("/") or re.match(r"^[A-Za-z]:", name):
        raise PackageError(f"entry {name!r}: absolute paths are not allowed")
    parts = PurePosixPath(name).parts
    if ".." in parts:
        raise PackageError(f"entry {name!r}: path traversal ('..') is not allowed")
    return "/".join(p for p in parts if p not in ("", "."))


def _is_link(info: zipfile.ZipInfo) -> bool:
    mode = info.external_attr >> 16
    return stat.S_ISLNK(mode)


#: Everything the zip reader raises on a damaged or hostile archive (bad CRC, corrupt
#: deflate data, an unknown compression method, an encrypted entry, a lying size, a bad
#: local header, an undecodable name): all become "not a readable task package".
ZIP_ERRORS: tuple[type[BaseException], ...] = (
    zipfile.BadZipFile, zlib.error, lzma.LZMAError, EOFError, OSError, RuntimeError,
    NotImplementedError, ValueError, struct.error, UnicodeDecodeError, OverflowError,
)
_CHUNK = 64 * 1024


def _unreadable(where: object, error: BaseException) -> PackageError:
    reason = " ".join(str(error).split())[:200] or type(error).__name__
    return PackageError(f"{where}: not a readable task package: {reason}")


def _read_member(archive: zipfile.ZipFile, info: zipfile.ZipInfo, budget: int) -> bytes:
    """One member's bytes, read in chunks and stopped once more than ``budget`` bytes came
    out (the declared size may lie; this counts what the decompressor really produces)."""
    chunks: list[bytes] = []
    produced = 0
    with archive.open(info) as stream:
        while True:
            chunk = stream.read(_CHUNK)
            if not chunk:
                break
            produced += len(chunk)
            if produced > budget:
                raise PackageError(f"more than {MAX_UNPACKED_BYTES // (1024 * 1024)} MB unpacked")
            chunks.append(chunk)
    return b"".join(chunks)


def read_zip(path: Path | io.BytesIO, where: str | None = None) -> dict[str, bytes]:
    """The files of a package zip, after every safety check (nothing is written).

    Members are read one by one, in chunks, counting the bytes actually unpacked against
    :data:`MAX_UNPACKED_BYTES` (the sizes a zip declares are checked first, but may lie).

    Raises:
        PackageError: not a zip, a damaged one ("not a readable task package: …"), or a
            rule is broken (the message says which and where).
    """
    shown = where or str(path)
    try:
        archive = zipfile.ZipFile(path)
    except ZIP_ERRORS as error:
        raise PackageError(f"{shown}: not a readable zip file: {error}") from None
    try:
        with archive:
            return _read_checked(archive, shown)
    except PackageError as error:
        message = str(error)
        shown_message = message if message.startswith(shown) else f"{shown}: {message}"
        raise PackageError(shown_message) from None
    except ZIP_ERRORS as error:
        raise _unreadable(shown, error) from None


def _read_checked(archive: zipfile.ZipFile, where: str) -> dict[str, bytes]:
    infos = archive.infolist()
    if len(infos) > MAX_ENTRIES:
        raise PackageError(f"{len(infos)} entries; a package may hold at most {MAX_ENTRIES}")
    seen: set[str] = set()
    declared = 0
    for info in infos:
        name = _check_entry_name(info.filename)
        if _is_link(info):
            raise PackageError(f"entry {info.filename!r}: links are not allowed")
        if name in seen or (name + "/") in seen:
            raise PackageError(f"entry {info.filename!r}: duplicate entry")
        seen.add(name + "/" if info.is_dir() else name)
        declared += info.file_size
        if declared > MAX_UNPACKED_BYTES:
            raise PackageError(f"more than {MAX_UNPACKED_BYTES // (1024 * 1024)} MB unpacked")
        if info.flag_bits & 0x1:
            raise PackageError(f"entry {info.filename!r}: encrypted entries are not allowed")
    files: dict[str, bytes] = {}
    total = 0
    for info in infos:
        if info.is_dir():
            continue
        name = _check_entry_name(info.filename)
        _check_layout(name)
        data = _read_member(archive, info, MAX_UNPACKED_BYTES - total)
        total += len(data)
        files[name] = data
    return files


def _check_layout(name: str) -> None:
    """Only the files of the layout: task.yaml, README.md, params/*, fsm/* (data files)."""
    if name in (MANIFEST, README):
        return
    parts = name.split("/")
    if (
        len(parts) == 2
        and parts[0] in ("params", "fsm")
        and PurePosixPath(name).suffix.lower() in _ALLOWED_SUFFIXES
    ):
        return
    raise PackageError(
        f"entry {name!r}: not part of a task package (task.yaml, README.md, params/*, fsm/*"
        f" with {', '.join(sorted(_ALLOWED_SUFFIXES))} files)"
    )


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


# =============================================================================== expanding
def _set_at(target: dict[str, Any], pointer: str, value: Any) -> None:
    """Set ``value`` at a ``/``-separated pointer (``constraint_controllers/0/kp``)."""
    node: Any = target
    parts = pointer.split("/")
    for part in parts[:-1]:
        node = node[int(part)] if isinstance(node, list) else node.setdefault(part, {})
    last = parts[-1]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value


def check_parameter(name: str, value: Any, entry: Mapping[str, Any]) -> str | None:
    """Why ``value`` does not fit the parameter's schema ``entry`` (None: it fits)."""
    kinds = entry.get("type", [])
    kinds = [kinds] if isinstance(kinds, str) else list(kinds)
    values = value if isinstance(value, list) else [value]
    if isinstance(value, list) and "array" not in kinds:
        return f"parameter {name!r} takes one value, not a list"
    if isinstance(value, bool):
        ok = "boolean" in kinds
    elif isinstance(value, int | float | list):
        ok = ("number" in kinds or "array" in kinds or "integer" in kinds) and all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in values
        )
        if ok and "integer" in kinds and "number" not in kinds:
            ok = all(float(v).is_integer() for v in values)
    else:
        ok = "string" in kinds and isinstance(value, str)
    if not ok:
        return f"parameter {name!r} must be {' or '.join(kinds)}, got {value!r}"
    for v in values:
        if isinstance(v, bool) or not isinstance(v, int | float):
            continue
        if v != v:
            return f"parameter {name!r} must be a number, not NaN"
        if "minimum" in entry and v < entry["minimum"]:
            return f"parameter {name!r} must be >= {entry['minimum']}, got {v}"
        if "maximum" in entry and v > entry["maximum"]:
            return f"parameter {name!r} must be <= {entry['maximum']}, got {v}"
    return None


def _substitute(value: Any, task: str) -> Any:
    if isinstance(value, str):
        return value.replace(TASK, task)
    if isinstance(value, list):
        return [_substitute(v, task) for v in value]
    if isinstance(value, dict):
        return {k: _substitute(v, task) for k, v in value.items()}
    return value


def check_binding(
    roles: Sequence[str],
    bind: Mapping[str, str],
    frames: Iterable[str] | None = None,
    robots: Iterable[str] | None = None,
) -> None:
    """That ``bind`` gives every role, each to an object frame (``o1``, ``o2``) or robot
    (``robot``) of the project (``frames``/``robots`` None: not checked).

    Raises:
        PackageError: a role is unbound, unknown, or bound to an unknown frame or robot.
    """
    if set(bind) != set(roles):
        missing = [r for r in roles if r not in bind]
        extra = [r for r in bind if r not in roles]
        detail = f"missing {', '.join(missing)}" if missing else f"unknown {', '.join(extra)}"
        raise PackageError(f"bind must give the roles {' and '.join(roles)} ({detail})",
                           ("bind",))
    for role in roles:
        kind, known = ("robot", robots) if role == ROBOT_ROLE else ("object frame", frames)
        names = set(known) if known is not None else None
        if names is not None and bind[role] not in names:
            raise PackageError(
                f"role {role} is bound to unknown {kind} {bind[role]!r} "
                f"({kind}s: {', '.join(sorted(names)) or 'none'})",
                ("bind", role),
            )


def _bind_joints(raw: dict[str, Any], robot: str) -> None:
    """``robot.JOINT`` outputs and ranges of a CC entry → ``ROBOT.JOINT`` of the project."""

    def bound(output: Any) -> Any:
        joint = robot_joint(output) if isinstance(output, str) else None
        return output if joint is None else f"{robot}.{joint}"

    if isinstance(raw.get("outputs"), list):
        raw["outputs"] = [bound(o) for o in raw["outputs"]]
    if isinstance(raw.get("ranges"), dict):
        raw["ranges"] = {bound(o): r for o, r in raw["ranges"].items()}


def expand_package(
    package: Package,
    name: str,
    bind: Mapping[str, str],
    values: Mapping[str, Any],
    frames: Iterable[str] | None = None,
    robots: Iterable[str] | None = None,
) -> tuple[VKCSpec | None, list[CCSpec]]:
    """The VKC (None: a joint-only task) and CCs of ``package`` imported as task ``name``
    (roles bound, values set).

    Raises:
        PackageError: a role is unbound or bound to an unknown frame or robot, a parameter
            is unknown or out of its bounds, or the result is not a valid VKC/CC.
    """
    check_binding(package.roles, bind, frames, robots)
    content: dict[str, Any] = {
        "vkc": copy.deepcopy(package.manifest.vkc),
        "constraint_controllers": copy.deepcopy(package.manifest.constraint_controllers),
    }
    merged = {**package.defaults, **values}
    for key, value in merged.items():
        entry = package.parameters.get(key)
        if entry is None:
            raise PackageError(
                f"unknown parameter {key!r} "
                f"(parameters: {', '.join(package.parameters) or 'none'})",
                ("set", key),
            )
        problem = check_parameter(key, value, entry)
        if problem is not None:
            raise PackageError(problem, ("set", key))
        target = entry.get("x-target")
        if not isinstance(target, str):
            raise PackageError(f"package parameter {key!r} has no x-target", ("package",))
        try:
            _set_at(content, target, value)
        except (KeyError, IndexError, ValueError, TypeError):
            raise PackageError(
                f"package parameter {key!r}: bad x-target {target!r}", ("package",)
            ) from None
    content = _substitute(content, name)
    vkc_raw = content["vkc"]
    try:
        vkc = None
        if vkc_raw is not None:
            vkc_raw["o1"] = bind[vkc_raw.get("o1", "o1")]
            vkc_raw["o2"] = bind[vkc_raw.get("o2", "o2")]
            vkc = VKCSpec.model_validate(vkc_raw)
        ccs = []
        for raw in content["constraint_controllers"]:
            for role in ROLES:
                if raw.get(role) in ROLES:
                    raw[role] = bind[raw[role]]
            if ROBOT_ROLE in bind:
                _bind_joints(raw, bind[ROBOT_ROLE])
            ccs.append(CCSpec.model_validate(raw))
    except (ValidationError, KeyError) as error:
        raise PackageError(f"the package's task is invalid: {error}", ("package",)) from None
    return vkc, ccs


def task_fsm_text(package: Package, name: str) -> str | None:
    """The package's task FSM as it is installed for task ``name`` (None: it has none).

    ``{task}`` is replaced by ``name`` in the whole text, as in the VKC and CC names, so the
    FSM's ``task:`` and the CC names it mentions are the imported task's.

    Raises:
        PackageError: the file is not UTF-8 text.
    """
    if package.manifest.fsm is None:
        return None
    try:
        text = package.files[package.manifest.fsm].decode("utf-8")
    except UnicodeDecodeError as error:
        raise PackageError(f"{package.manifest.fsm}: not UTF-8 text: {error}") from None
    return text.replace(TASK, name)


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
    if not folder.is_dir():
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


# ================================================================================ writing
def write_zip(path: Path, files: Mapping[str, bytes]) -> None:
    """Write a package zip (fixed timestamps, sorted: the same task gives the same bytes)."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name in sorted(files):
            info = zipfile.ZipInfo(name, date_time=(2020, 1, 1, 0, 0, 0))
            info.external_attr = 0o644 << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            archive.writestr(info, files[name])
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, buffer.getvalue(), backup=False)


def unpack(files: Mapping[str, bytes], folder: Path) -> None:
    """Write checked package files into a new ``folder`` (replacing an old one)."""
    temporary = folder.with_name(f".{folder.name}.importing")
    if temporary.exists():
        shutil.rmtree(temporary)
    for name, data in files.items():
        target = temporary / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
    if folder.exists():
        old = folder.with_name(f".{folder.name}.old")
        if old.exists():
            shutil.rmtree(old)
        folder.rename(old)
        temporary.rename(folder)
        shutil.rmtree(old)
    else:
        folder.parent.mkdir(parents=True, exist_ok=True)
        temporary.rename(folder)


def valid_task_name(name: str) -> bool:
    """Whether ``name`` can name an imported task (an identifier)."""
    return bool(_NAME.match(name))


def valid_version(version: str) -> bool:
    """Whether ``version`` is ``MAJOR[.MINOR[.PATCH]]``."""
    return bool(_VERSION.match(version))


def dump_yaml_text(data: Any) -> str:
    """Plain YAML of generated files (block style, key order kept)."""
    text: str = yaml.safe_dump(
        data, sort_keys=False, allow_unicode=True, width=100, default_flow_style=None
    )
    return text


__all__: Sequence[str] = (
    "MAX_ENTRIES",
    "MAX_UNPACKED_BYTES",
    "ROBOT_ROLE",
    "ROLES",
    "Package",
    "PackageError",
    "PackageManifest",
    "expand_package",
    "expand_task",
    "read_package_zip",
    "read_zip",
    "task_fsm_text",
)
