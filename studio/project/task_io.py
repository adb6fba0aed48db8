# Long module: export and import of a task are each other's inverse, kept side by side.
"""Exporting a project's task as a package, and importing a package into a project.

A *task* is one virtual kinematic chain together with every constraint-controller on it
(and the task FSM ``skills/tasks/*.yaml`` whose ``task:`` is one of those CCs). It is
addressed by the VKC's name or by the name of one of its CCs. Importing a package installs
its task FSM as ``<skills folder>/tasks/NAME.yaml`` of the importing project.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from studio.project.errors import ProjectIssue, ProjectValidationError
from studio.project.files import atomic_write_bytes
from studio.project.limits import DataLimitError, load_yaml_data
from studio.project.packages import (
    DEFAULTS,
    MANIFEST,
    PACKAGES_FOLDER,
    PARAMS_SCHEMA,
    README,
    ROLES,
    TASK,
    Package,
    PackageError,
    dump_yaml_text,
    expand_package,
    package_folder,
    read_package_dir,
    read_package_zip,
    task_fsm_text,
    unpack,
    valid_task_name,
    valid_version,
    write_zip,
)
from studio.project.schema import CCSpec, PackageTaskSpec, ProjectSpec, VKCSpec
from studio.project.validation import validate_document
from studio.project.yaml_io import ProjectDocument

#: The folder of the task FSMs inside a project's skills folder (docs/skills.md).
TASK_FSM_FOLDER = "tasks"
#: The composite-task FSM of a project's skills folder (docs/skills.md).
COMPOSITE_FSM_FILE = "composite_task.yaml"

#: Units and bounds of the parameters an export exposes: (unit, minimum, description).
_CC_PARAMETERS: dict[str, tuple[str, float | None, str]] = {
    "priority": ("", 1, "priority level (1 = highest)"),
    "kp": ("1/s", 0.0, "feedback gain Kp, one value or one per output"),
    "weights": ("", 0.0, "output weights Wy_local, one value or one per output"),
    "max_error": ("output unit", 0.0, "clipping of yd - y, one value or one per output"),
    "active": ("", None, "switched on from the start (Wy_global = 1)"),
}
_TRAJECTORY_UNITS: dict[str, tuple[str, float | None, str]] = {
    "speed": ("m/s (or rad/s)", 0.0, "speed along the path"),
    "acceleration": ("m/s^2", 0.0, "acceleration at the ends"),
    "radius": ("m", 0.0, "radius of the circle"),
    "side": ("m", 0.0, "side of the square"),
    "ramp_time": ("s", 0.0, "time to reach the speed"),
    "frequency": ("Hz", 0.0, "frequency"),
    "max_velocity": ("output unit/s", 0.0, "velocity limit"),
    "max_acceleration": ("output unit/s^2", 0.0, "acceleration limit"),
    "phase": ("rad", None, "phase"),
}


@dataclass
class ExportResult:
    """What :func:`export_task` wrote."""

    path: Path
    name: str
    version: str
    ccs: list[str]
    fsm: str | None


def _template(name: str, task: str) -> str:
    return name.replace(task, TASK) if task in name else f"{TASK}_{name}"


_FSM_NAME = re.compile(r"""(?m)^name:([ \t]*)(["']?)([A-Za-z_][A-Za-z0-9_]*)\2(?=[ \t]*(#|$))""")


def _template_fsm_name(text: str, task: str) -> str:
    """The task FSM's own ``name:`` as a template, so that each import gets its own FSM."""

    def replace(match: re.Match[str]) -> str:
        space, quote, value = match.group(1), match.group(2), match.group(3)
        new = _template(value, task)
        if not quote and new.startswith("{"):
            quote = "'"
        return f"name:{space}{quote}{new}{quote}"

    return _FSM_NAME.sub(replace, text, count=1)


def _find_task(spec: ProjectSpec, address: str) -> tuple[VKCSpec, list[CCSpec]]:
    vkcs = {v.name: v for v in spec.virtual_kinematic_chains}
    ccs = {c.name: c for c in spec.constraint_controllers}
    if address in vkcs:
        vkc = vkcs[address]
    elif address in ccs:
        cc = ccs[address]
        if cc.vkc is None:
            raise PackageError(
                f"CC {address!r} has no VKC: it constrains robot joints, which belong to the "
                "scene; a task package needs a VKC between its roles o1 and o2"
            )
        vkc = vkcs[cc.vkc]
    elif any(t.name == address for t in spec.tasks):
        raise PackageError(f"{address!r} was imported from a package; export that package instead")
    else:
        raise PackageError(
            f"no task {address!r}: name a VKC ({', '.join(vkcs) or 'none'}) or one of its CCs"
        )
    own = [c for c in spec.constraint_controllers if c.vkc == vkc.name]
    if not own:
        raise PackageError(f"VKC {vkc.name!r} has no constraint-controller: nothing to export")
    return vkc, own


def _check_scene_free(vkc: VKCSpec, ccs: Sequence[CCSpec], joints: Sequence[str]) -> None:
    """A package may refer to nothing of the scene but its roles."""
    for cc in ccs:
        for output in cc.outputs or []:
            if output in joints or "." in output:
                raise PackageError(
                    f"CC {cc.name!r} refers to joint {output!r} of the scene; a task package may "
                    f"refer only to its roles o1 ({vkc.o1}) and o2 ({vkc.o2}) and to the "
                    "VKC's feature coordinates"
                )
        if cc.ranges:
            for output in cc.ranges:
                if output in joints or "." in output:
                    raise PackageError(f"CC {cc.name!r}: range on joint {output!r} of the scene")


def _parameters(ccs: Sequence[CCSpec]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Defaults and JSON Schema of the exported parameters."""
    defaults: dict[str, Any] = {}
    properties: dict[str, Any] = {}
    single = len(ccs) == 1
    for index, cc in enumerate(ccs):
        prefix = "" if single else f"{cc.name}."
        data = cc.model_dump(exclude_none=True)
        entries: list[tuple[str, str, Any, tuple[str, float | None, str]]] = []
        for key, meta in _CC_PARAMETERS.items():
            if key in data:
                entries.append((key, f"constraint_controllers/{index}/{key}", data[key], meta))
        for key, value in (cc.trajectory or {}).items():
            if key in _TRAJECTORY_UNITS and isinstance(value, int | float):
                entries.append(
                    (
                        f"trajectory.{key}",
                        f"constraint_controllers/{index}/trajectory/{key}",
                        value,
                        _TRAJECTORY_UNITS[key],
                    )
                )
        for key, target, value, (unit, minimum, description) in entries:
            name = prefix + key
            entry: dict[str, Any] = {
                "description": description,
                "default": value,
                "x-target": target,
            }
            if isinstance(value, bool):
                entry["type"] = "boolean"
            elif key == "priority":
                entry["type"] = "integer"
            elif isinstance(value, list):
                entry["type"] = ["number", "array"]
                entry["items"] = {"type": "number"}
            else:
                entry["type"] = (
                    ["number", "array"] if key in ("kp", "weights", "max_error") else "number"
                )
            if minimum is not None:
                entry["minimum"] = minimum
            if unit:
                entry["x-unit"] = unit
            properties[name] = entry
            defaults[name] = value
    schema = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "task parameters",
        "type": "object",
        "additionalProperties": False,
        "properties": properties,
    }
    return defaults, schema


def _task_fsm(
    doc: ProjectDocument, spec: ProjectSpec, ccs: Sequence[CCSpec], others: set[str]
) -> tuple[str, str] | None:
    """The task FSM file of these CCs (name, text), checked to refer to nothing else."""
    folder = doc.project_dir / spec.skills / "tasks"
    if not folder.is_dir():
        return None
    names = {cc.name for cc in ccs}
    for path in sorted(folder.glob("*.y*ml")):
        try:
            data = load_yaml_data(path.read_bytes(), str(path))
        except (OSError, DataLimitError):
            continue
        if isinstance(data, dict) and data.get("task") in names:
            text = path.read_text(encoding="utf-8")
            code = re.sub(r"(?m)(^|\s)#.*$", "", text)  # comments may mention anything
            words = set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", code))
            foreign = sorted(words & others)
            if foreign:
                raise PackageError(
                    f"{path}: the task FSM refers to {', '.join(foreign)} of the scene; a task "
                    "package may refer only to its own constraint-controllers"
                )
            return path.name, text
    return None


def _readme(
    name: str,
    version: str,
    description: str,
    defaults: Mapping[str, Any],
    schema: Mapping[str, Any],
    vkc: Mapping[str, Any],
    ccs: Sequence[str],
    fsm: str | None,
) -> str:
    lines = [
        f"# Task package `{name}` {version}",
        "",
        description or "(no description)",
        "",
        f"A virtual kinematic chain `{vkc['name']}` ({vkc.get('chain', 'cartesian')}) from role "
        f"`o1` to role `o2` and the constraint-controllers {', '.join(f'`{c}`' for c in ccs)}; "
        f"`{TASK}` stands for the name the task gets in the importing project.",
        "",
        "## Parameters",
        "",
        "| parameter | default | unit | description |",
        "|---|---|---|---|",
    ]
    for key, entry in schema.get("properties", {}).items():
        lines.append(
            f"| `{key}` | `{json.dumps(defaults.get(key))}` | {entry.get('x-unit', '')} | "
            f"{entry.get('description', '')} |"
        )
    lines += [
        "",
        (
            f"Task FSM: `fsm/{fsm}`; importing installs it as `skills/tasks/NAME.yaml`."
            if fsm
            else "No task FSM."
        ),
        "",
        "## Import",
        "",
        "    itasc-studio import-task PROJECT_DIR task.zip --as NAME --bind o1=FRAME "
        "--bind o2=FRAME [--set kp=5]",
        "",
    ]
    return "\n".join(lines)


def export_task(
    project_dir: Path,
    address: str,
    out: Path,
    *,
    version: str = "1.0.0",
    description: str | None = None,
    name: str | None = None,
) -> ExportResult:
    """Write the task ``address`` (a VKC or one of its CCs) of a project as a package zip.

    Raises:
        ProjectValidationError: the project is invalid.
        PackageError: no such task, or it refers to the scene beyond its roles.
    """
    doc = ProjectDocument.load(project_dir)
    issues = validate_document(doc)
    if issues:
        raise ProjectValidationError(issues)
    spec = doc.spec
    if not valid_version(version):
        raise PackageError(f"version {version!r} must be MAJOR[.MINOR[.PATCH]], e.g. 1.0.0")
    vkc, ccs = _find_task(spec, address)
    task_name = name or (
        vkc.name[4:] if vkc.name.startswith("VKC_") and len(vkc.name) > 4 else vkc.name
    )
    if not valid_task_name(task_name):
        raise PackageError(f"task name {task_name!r} must be an identifier (letters, digits, _)")
    from studio.project.validation import robot_info

    joints = [
        f"{robot.name}.{joint}"
        for robot in spec.robots
        for joint in robot_info(robot.model, doc.project_dir).joints
    ]
    _check_scene_free(vkc, ccs, joints)
    own = {vkc.name, *(cc.name for cc in ccs)}
    others = (
        {r.name for r in spec.robots}
        | {o.name for o in spec.objects}
        | {f.name for f in spec.object_frames}
        | {v.name for v in spec.virtual_kinematic_chains}
        | {c.name for c in spec.constraint_controllers}
        | {j.split(".", 1)[1] for j in joints}
    ) - own
    fsm = _task_fsm(doc, spec, ccs, others)
    renames = {n: _template(n, task_name) for n in own}

    def rename(value: str) -> str:
        return renames.get(value, value)

    vkc_data = vkc.model_dump(exclude_none=True)
    vkc_data.update(name=rename(vkc.name), o1="o1", o2="o2")
    cc_data = []
    for cc in ccs:
        data = cc.model_dump(exclude_none=True)
        data.update(name=rename(cc.name), vkc=rename(vkc.name))
        data.pop("o1", None)
        data.pop("o2", None)
        cc_data.append(data)
    defaults, schema = _parameters(ccs)
    text = description if description is not None else spec.description
    manifest: dict[str, Any] = {
        "format": 1,
        "kind": "task_package",
        "name": task_name,
        "version": version,
        "description": text,
        "roles": {
            "o1": {"description": "object frame where the VKC starts"},
            "o2": {"description": "object frame where the VKC ends"},
        },
        "vkc": vkc_data,
        "constraint_controllers": cc_data,
        "fsm": f"fsm/{fsm[0]}" if fsm else None,
    }
    files = {
        MANIFEST: dump_yaml_text(manifest).encode("utf-8"),
        DEFAULTS: dump_yaml_text(defaults).encode("utf-8"),
        PARAMS_SCHEMA: (json.dumps(schema, indent=2) + "\n").encode("utf-8"),
        README: _readme(
            task_name,
            version,
            text,
            defaults,
            schema,
            vkc_data,
            [c["name"] for c in cc_data],
            fsm[0] if fsm else None,
        ).encode("utf-8"),
    }
    if fsm:
        fsm_text = _template_fsm_name(fsm[1], task_name)
        for old, new in renames.items():
            fsm_text = re.sub(rf"\b{re.escape(old)}\b", new, fsm_text)
        files[f"fsm/{fsm[0]}"] = fsm_text.encode("utf-8")
    write_zip(out, files)
    return ExportResult(
        out, task_name, version, [c["name"] for c in cc_data], fsm[0] if fsm else None
    )


@dataclass
class ImportResult:
    """What :func:`import_task` did."""

    name: str
    version: str
    folder: Path
    updated_from: str | None
    components: list[str]
    #: the task FSM installed into the project's skills (or removed, see ``fsm_status``)
    fsm: Path | None = None
    #: ``installed``, ``replaced`` (an update), ``removed`` (the new version has none) or None
    fsm_status: str | None = None
    #: whether the project has a composite-task FSM (``composite_task.yaml``)
    composite: bool = False


def parse_assignments(items: Sequence[str], what: str) -> dict[str, Any]:
    """``["o1=frame", ...]`` → ``{"o1": "frame"}``; values after ``--set`` are YAML scalars."""
    result: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise PackageError(f"--{what} {item!r}: expected NAME=VALUE")
        if what == "set":
            try:
                result[key.strip()] = load_yaml_data(value, "--set")
            except DataLimitError:
                raise PackageError(
                    f"--set {item!r}: the value is not a number, list or word"
                ) from None
        else:
            result[key.strip()] = value.strip()
    return result


def import_task(
    project_dir: Path,
    package_zip: Path,
    name: str,
    bind: Mapping[str, str],
    values: Mapping[str, Any] | None = None,
    *,
    update: bool = False,
) -> ImportResult:
    """Import a task package into a project as task ``name``.

    The zip is checked completely before anything is written; then the package is unpacked
    to ``packages/NAME/`` and a ``tasks:`` entry is added (or, with ``update``, replaced).
    If the project does not validate afterwards, both are rolled back.

    Raises:
        PackageError: the package is unsafe or invalid, or does not fit the project.
        ProjectValidationError: the project would not validate with the task.
    """
    package = read_package_zip(Path(package_zip))  # every safety rule, nothing written yet
    if not valid_task_name(name):
        raise PackageError(f"--as {name!r}: a task name must be an identifier (letters, digits, _)")
    doc = ProjectDocument.load(project_dir)
    issues = validate_document(doc)
    if issues:
        raise ProjectValidationError(issues)
    spec = doc.spec
    existing = next((i for i, t in enumerate(spec.tasks) if t.name == name), None)
    updated_from: str | None = None
    settings = dict(values or {})
    binding = dict(bind)
    if existing is not None:
        old = spec.tasks[existing]
        if not update:
            raise PackageError(
                f"task {name!r} is already imported (version {old.version}; this package is "
                f"{package.manifest.version}): pass --update to replace it"
            )
        updated_from = old.version
        binding = {**old.bind, **binding}
        settings = {**old.set, **settings}
    frames = [f.name for f in spec.object_frames]
    vkc, ccs = expand_package(package, name, binding, settings, frames)
    taken = (
        {r.name for r in spec.robots}
        | {o.name for o in spec.objects}
        | {v.name for v in spec.virtual_kinematic_chains}
        | {c.name for c in spec.constraint_controllers}
    )
    for other in spec.tasks:
        if other.name != name:
            from studio.project.packages import expand_task

            other_vkc, other_ccs = expand_task(other, doc.project_dir)
            taken |= {other_vkc.name, *(c.name for c in other_ccs)}
    clashes = sorted({vkc.name, *(c.name for c in ccs)} & taken)
    if clashes:
        raise PackageError(
            f"importing as {name!r} would create {', '.join(clashes)}, which the project has "
            "already: choose another name with --as"
        )
    folder = doc.project_dir / PACKAGES_FOLDER / name
    entry: dict[str, Any] = {
        "name": name,
        "package": f"{PACKAGES_FOLDER}/{name}",
        "version": package.manifest.version,
        "bind": {role: binding[role] for role in ROLES},
    }
    if settings:
        entry["set"] = settings
    previous = spec.tasks[existing] if existing is not None else None
    fsm = plan_fsm(doc, spec, package, name, previous, {c.name for c in ccs})
    _apply(doc, package, folder, entry, existing, fsm)
    skills = doc.project_dir / spec.skills
    status = None
    if fsm is not None:
        status = "removed" if fsm.data is None else "replaced" if fsm.before else "installed"
    return ImportResult(
        name,
        package.manifest.version,
        folder,
        updated_from,
        [vkc.name, *(c.name for c in ccs)],
        fsm.path if fsm is not None else None,
        status,
        (skills / COMPOSITE_FSM_FILE).is_file(),
    )


@dataclass
class _FsmInstall:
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
) -> _FsmInstall | None:
    """Where the package's task FSM goes (``<skills>/tasks/NAME.yaml``), checked before
    anything is written: it never replaces a file of another task."""
    text = task_fsm_text(package, name)
    folder = doc.project_dir / spec.skills / TASK_FSM_FOLDER
    target = folder / f"{name}.yaml"
    present = target.is_symlink() or target.exists()
    ours = present and _installed_fsm_before(previous, doc.project_dir)
    if text is None:
        # the new version has no task FSM: remove the one the previous version installed
        return _FsmInstall(target, None, True) if ours and target.is_file() else None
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
    return _FsmInstall(target, text.encode("utf-8"), present)


def _make_folders(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; the created ones, outermost first."""
    missing = []
    while not folder.exists():
        missing.append(folder)
        folder = folder.parent
    for path in reversed(missing):
        path.mkdir()
    return list(reversed(missing))


def _apply(
    doc: ProjectDocument,
    package: Package,
    folder: Path,
    entry: dict[str, Any],
    existing: int | None,
    fsm: _FsmInstall | None = None,
) -> None:
    """Write the package, the task FSM and the project entry; roll all back if the project
    (its skills included) is invalid."""
    import shutil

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
