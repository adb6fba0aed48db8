"""Exporting a project's task as a task package (``itasc-studio export-task``).

A *task* is one virtual kinematic chain together with every constraint-controller on it, or
one constraint-controller without a VKC (on a robot's joints, such as a posture task), and
the task FSM ``skills/tasks/*.yaml`` whose ``task:`` is one of those CCs. It is addressed by
the VKC's name or by the name of one of its CCs. The package refers to nothing of the
scene: the VKC's ends become the roles ``o1`` and ``o2``, the robot whose joints the CCs
constrain the role ``robot`` (outputs ``LeftArm.panda_joint1`` → ``robot.panda_joint1``),
and every component name a template of ``{task}`` (docs/packages.md).
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from studio.project.errors import ProjectValidationError
from studio.project.limits import DataLimitError, load_yaml_data
from studio.project.package_parameters import parameters, readme
from studio.project.packages import (
    DEFAULTS,
    MANIFEST,
    PARAMS_SCHEMA,
    README,
    ROBOT_ROLE,
    TASK,
    PackageError,
    dump_yaml_text,
    valid_task_name,
    valid_version,
    write_zip,
)
from studio.project.schema import CCSpec, ProjectSpec, VKCSpec
from studio.project.validation import validate_document
from studio.project.yaml_io import ProjectDocument


@dataclass
class ExportResult:
    """What :func:`export_task` wrote."""

    path: Path
    name: str
    version: str
    ccs: list[str]
    fsm: str | None


@dataclass
class SceneJoints:
    """The robots' joints of a project, to tell a CC's joint outputs from its feature
    coordinates."""

    #: robot → its joint names, in the order of its model
    robots: dict[str, list[str]]
    #: robot → its model's name
    models: dict[str, str] = field(default_factory=dict)

    def qualified(self) -> list[str]:
        """Every ``Robot.joint``."""
        return [f"{robot}.{joint}" for robot, joints in self.robots.items() for joint in joints]

    def joint_of(self, output: str, bare: bool) -> tuple[str, str] | None:
        """(robot, joint) of an output naming a joint: ``Robot.joint``, or (``bare``) a joint
        name that only one robot has; None for anything else."""
        robot, dot, joint = output.partition(".")
        if dot:
            return (robot, joint) if joint in self.robots.get(robot, []) else None
        if not bare:
            return None
        owners = [r for r, joints in self.robots.items() if output in joints]
        return (owners[0], output) if len(owners) == 1 else None


def scene_joints(spec: ProjectSpec, project_dir: Path) -> SceneJoints:
    """The joints of the project's robots (from their models)."""
    from studio.project.validation import robot_info

    return SceneJoints({r.name: list(robot_info(r.model, project_dir).joints) for r in spec.robots},
                       {r.name: r.model for r in spec.robots})


def template(name: str, task: str) -> str:
    """A component name as a template: ``task`` → ``{task}``, else the prefix ``{task}_``."""
    return name.replace(task, TASK) if task in name else f"{TASK}_{name}"


_FSM_NAME = re.compile(r"""(?m)^name:([ \t]*)(["']?)([A-Za-z_][A-Za-z0-9_]*)\2(?=[ \t]*(#|$))""")


def template_fsm_name(text: str, task: str) -> str:
    """The task FSM's own ``name:`` as a template, so that each import gets its own FSM."""

    def replace(match: re.Match[str]) -> str:
        space, quote, value = match.group(1), match.group(2), match.group(3)
        new = template(value, task)
        if not quote and new.startswith("{"):
            quote = "'"
        return f"name:{space}{quote}{new}{quote}"

    return _FSM_NAME.sub(replace, text, count=1)


def find_task(spec: ProjectSpec, address: str) -> tuple[VKCSpec | None, list[CCSpec]]:
    """The VKC (None: a CC without one) and the CCs of the task ``address`` names."""
    vkcs = {v.name: v for v in spec.virtual_kinematic_chains}
    ccs = {c.name: c for c in spec.constraint_controllers}
    if address in vkcs:
        vkc = vkcs[address]
    elif address in ccs:
        cc = ccs[address]
        if cc.vkc is None:
            return None, [cc]
        vkc = vkcs[cc.vkc]
    elif any(t.name == address for t in spec.tasks):
        raise PackageError(f"{address!r} was imported from a package; export that package instead")
    else:
        raise PackageError(
            f"no task {address!r}: name a VKC ({', '.join(vkcs) or 'none'}) or one of its "
            f"CCs, or a CC without a VKC"
        )
    own = [c for c in spec.constraint_controllers if c.vkc == vkc.name]
    if not own:
        raise PackageError(f"VKC {vkc.name!r} has no constraint-controller: nothing to export")
    return vkc, own


def role_robot(ccs: Sequence[CCSpec], joints: SceneJoints) -> str | None:
    """The one robot whose joints the CCs constrain (None: they constrain no joint).

    Raises:
        PackageError: an output names an unknown joint, or joints of two robots.
    """
    robots: dict[str, str] = {}
    for cc in ccs:
        for output in [*(cc.outputs or []), *(cc.ranges or {})]:
            found = joints.joint_of(output, bare=cc.vkc is None)
            if found is not None:
                robots.setdefault(found[0], cc.name)
            elif "." in output:
                raise PackageError(f"CC {cc.name!r}: output {output!r} is no joint of a robot "
                                   f"of the scene (robots: {', '.join(joints.robots) or 'none'})")
    if len(robots) > 1:
        raise PackageError(
            f"the task constrains joints of {' and '.join(sorted(robots))}; a task package "
            f"binds one robot (its role {ROBOT_ROLE}): export their CCs one by one"
        )
    return next(iter(robots), None)


def _portable_cc(cc: CCSpec, rename: Mapping[str, str], robot: str | None,
                 joints: SceneJoints) -> dict[str, Any]:
    """A CC's manifest entry: names as templates, its robot's joints as ``robot.JOINT``."""

    def portable(output: str) -> str:
        found = joints.joint_of(output, bare=cc.vkc is None)
        return f"{ROBOT_ROLE}.{found[1]}" if found is not None and found[0] == robot else output

    data = cc.model_dump(exclude_none=True)
    data["name"] = rename[cc.name]
    if cc.vkc is not None:
        data["vkc"] = rename[cc.vkc]
    data.pop("o1", None)
    data.pop("o2", None)
    if cc.outputs is not None:
        data["outputs"] = [portable(o) for o in cc.outputs]
    if cc.ranges is not None:
        data["ranges"] = {portable(o): r for o, r in cc.ranges.items()}
    return data


def task_fsm(doc: ProjectDocument, spec: ProjectSpec, ccs: Sequence[CCSpec],
             others: set[str]) -> tuple[str, str] | None:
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


def _foreign_names(spec: ProjectSpec, joints: SceneJoints, own: set[str],
                   robot: str | None) -> set[str]:
    """The names of the scene a task FSM must not mention (its robot's joints are the
    role's)."""
    role_joints = set(joints.robots.get(robot, [])) if robot is not None else set()
    scene = ({r.name for r in spec.robots} | {o.name for o in spec.objects}
             | {f.name for f in spec.object_frames}
             | {v.name for v in spec.virtual_kinematic_chains}
             | {c.name for c in spec.constraint_controllers}
             | {j for joint_names in joints.robots.values() for j in joint_names})
    return scene - own - role_joints


def _roles(vkc: VKCSpec | None, robot: str | None, joints: SceneJoints) -> dict[str, Any]:
    roles: dict[str, Any] = {}
    if vkc is not None:
        roles["o1"] = {"description": "object frame where the VKC starts"}
        roles["o2"] = {"description": "object frame where the VKC ends"}
    if robot is not None:
        model = joints.models.get(robot, "?")
        roles[ROBOT_ROLE] = {"description": (
            f"robot whose joints the task constrains (exported from a {model}: joints "
            f"{', '.join(joints.robots[robot])})")}
    return roles


def _task_name(vkc: VKCSpec | None, ccs: Sequence[CCSpec], name: str | None) -> str:
    """``--name``, else the VKC's name without ``VKC_`` (the CC's without ``CC_``)."""
    if name is not None:
        return name
    own, prefix = (vkc.name, "VKC_") if vkc is not None else (ccs[0].name, "CC_")
    return own[len(prefix):] if own.startswith(prefix) and len(own) > len(prefix) else own


def _files(manifest: dict[str, Any], ccs: Sequence[CCSpec],
           fsm: tuple[str, str] | None, rename: Mapping[str, str]) -> dict[str, bytes]:
    """The package's files (path → bytes)."""
    defaults, schema = parameters(ccs)
    files = {
        MANIFEST: dump_yaml_text(manifest).encode("utf-8"),
        DEFAULTS: dump_yaml_text(defaults).encode("utf-8"),
        PARAMS_SCHEMA: (json.dumps(schema, indent=2) + "\n").encode("utf-8"),
        README: readme(manifest, defaults, schema).encode("utf-8"),
    }
    if fsm:
        fsm_text = template_fsm_name(fsm[1], manifest["name"])
        for old, new in rename.items():
            fsm_text = re.sub(rf"\b{re.escape(old)}\b", new, fsm_text)
        files[f"fsm/{fsm[0]}"] = fsm_text.encode("utf-8")
    return files


def export_task(
    project_dir: Path,
    address: str,
    out: Path,
    *,
    version: str = "1.0.0",
    description: str | None = None,
    name: str | None = None,
) -> ExportResult:
    """Write the task ``address`` (a VKC, one of its CCs, or a CC without a VKC) of a
    project as a package zip.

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
    vkc, ccs = find_task(spec, address)
    task_name = _task_name(vkc, ccs, name)
    if not valid_task_name(task_name):
        raise PackageError(f"task name {task_name!r} must be an identifier (letters, digits, _)")
    joints = scene_joints(spec, doc.project_dir)
    robot = role_robot(ccs, joints)
    own = {cc.name for cc in ccs} | ({vkc.name} if vkc is not None else set())
    fsm = task_fsm(doc, spec, ccs, _foreign_names(spec, joints, own, robot))
    rename = {n: template(n, task_name) for n in own}
    vkc_data = None
    if vkc is not None:
        vkc_data = {**vkc.model_dump(exclude_none=True), "name": rename[vkc.name],
                    "o1": "o1", "o2": "o2"}
    cc_data = [_portable_cc(cc, rename, robot, joints) for cc in ccs]
    manifest: dict[str, Any] = {
        "format": 1, "kind": "task_package", "name": task_name, "version": version,
        "description": description if description is not None else spec.description,
        "roles": _roles(vkc, robot, joints),
        **({"vkc": vkc_data} if vkc_data is not None else {}),
        "constraint_controllers": cc_data,
        "fsm": f"fsm/{fsm[0]}" if fsm else None,
    }
    write_zip(out, _files(manifest, ccs, fsm, rename))
    return ExportResult(out, task_name, version, [c["name"] for c in cc_data],
                        fsm[0] if fsm else None)
