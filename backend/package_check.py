"""The dry run of a package import (``POST /api/packages/check``): every problem an import
would meet, each at its request field, or what it would add; nothing is written.

The fields are checked here (name, roles, parameters); then the running session's own
refusals (:func:`backend.package_import.check_against_session`) and the task FSM plan; last
the project with the task's VKC and CCs added goes through the one validation of a project
(:func:`studio.project.validation.validate_data`, the same as ``itasc-studio validate``;
the skill files are left to the import, which checks them with the task FSM in place).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

from backend.commands import CommandError
from backend.package_import import check_against_session, parse_bind, parse_set
from backend.package_library import relative_message
from backend.package_models import FieldProblem, ImportCheck, ImportPreview
from studio.project.errors import ProjectError
from studio.project.packages import (
    PACKAGES_FOLDER,
    ROBOT_ROLE,
    Package,
    PackageError,
    check_parameter,
    expand_package,
    valid_task_name,
)
from studio.project.paths import PROJECT_FILE
from studio.project.schema import CCSpec, PackageTaskSpec, ProjectSpec, VKCSpec
from studio.project.task_io import plan_fsm
from studio.project.validation import issue_messages, validate_data
from studio.project.yaml_io import ProjectDocument

__all__ = ["PlannedFsm", "dry_run_import"]


class PlannedFsm(Protocol):
    """The task FSM file an import writes (``data``) or removes (``data`` None), as
    :func:`~studio.project.task_io.plan_fsm` plans it."""

    @property
    def path(self) -> Path: ...

    @property
    def data(self) -> bytes | None: ...



def bind_problems(items: Sequence[str]) -> tuple[dict[str, str], list[FieldProblem]]:
    """Role → frame from ``bind`` fields, and the problems of the fields themselves."""
    try:
        return parse_bind(items), []
    except CommandError as error:
        return {}, [FieldProblem(path="body.bind", message=str(error))]


def dry_run_import(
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
    (unbound, unknown frame), each parameter (unknown, wrong type, out of bounds), then the
    project with the task's VKC and CCs added, through the one validation of a project
    (:func:`~studio.project.validation.validate_data`, as ``itasc-studio validate``); or,
    when there is none, what the import would add. Nothing is written."""
    old = next((t for t in spec.tasks if t.name == name), None)
    previous = old if update else None
    bind, problems = bind_problems(bind_items)
    values, value_problems = set_problems(set_items)
    if previous is not None:
        bind = {**previous.bind, **bind}
        values = {**previous.set, **values}
    errors = [*name_problems(name, old, package, update), *problems, *value_problems,
              *role_problems(package, bind, [f.name for f in spec.object_frames],
                             [r.name for r in spec.robots]),
              *parameter_problems(package, values)]
    if errors:
        return ImportCheck(valid=False, errors=errors)
    try:
        vkc, ccs = expand_package(package, name, bind, values,
                                  [f.name for f in spec.object_frames],
                                  [r.name for r in spec.robots])
    except PackageError as error:
        head = [str(p) for p in error.path]
        where = ("body." + ".".join(head)) if head and head[0] in ("bind", "set") else "body.file"
        return ImportCheck(valid=False, errors=[FieldProblem(path=where, message=str(error))])
    try:
        check_against_session(spec, project_dir, package, name, bind, values, update)
        fsm = plan_fsm(ProjectDocument.load(project_dir), spec, package, name, previous,
                       {c.name for c in ccs})
    except (CommandError, PackageError, ProjectError) as error:
        return ImportCheck(valid=False, errors=[session_problem(error, project_dir)])
    errors = project_problems(spec, project_dir, name, vkc, ccs)
    if errors:
        return ImportCheck(valid=False, errors=errors)
    entry = PackageTaskSpec(
        name=name, package=f"{PACKAGES_FOLDER}/{name}", version=package.manifest.version,
        bind={role: bind[role] for role in package.roles}, set=values,
    )
    return ImportCheck(valid=True, preview=ImportPreview(
        entry=entry, updated_from=previous.version if previous is not None else None,
        vkc=vkc, constraint_controllers=ccs, fsm=fsm_file(fsm, project_dir),
        files=preview_files(package, name, fsm, project_dir),
    ))


def name_problems(name: str, old: PackageTaskSpec | None, package: Package,
                  update: bool) -> list[FieldProblem]:
    """The task name: an identifier, not taken by another import (unless replacing it)."""
    errors = []
    if not valid_task_name(name):
        errors.append(FieldProblem(
            path="body.as_name",
            message="the task's name must be an identifier: letters, digits and _, not "
            "starting with a digit",
        ))
    if old is not None and not update:
        errors.append(FieldProblem(
            path="body.as_name",
            message=f"a task {name!r} is already imported (version {old.version}; this "
            f"package is {package.manifest.version}): choose another name, or replace it",
        ))
    return errors


def set_problems(items: Sequence[str]) -> tuple[dict[str, Any], list[FieldProblem]]:
    """Parameter → value from ``set`` fields, and the problems of the fields themselves."""
    values: dict[str, Any] = {}
    errors = []
    for item in items:
        try:
            values.update(parse_set([item]))
        except CommandError as error:
            key = item.partition("=")[0].strip()
            errors.append(FieldProblem(path=f"body.set.{key}" if key else "body.set",
                                       message=str(error)))
    return values, errors


def role_problems(package: Package, bind: Mapping[str, str], frames: Sequence[str],
                  robots: Sequence[str] = ()) -> list[FieldProblem]:
    """Each role bound to an object frame (``o1``, ``o2``) or robot (``robot``) of the
    project; no role the package lacks."""
    errors = []
    for role in package.roles:
        described = package.manifest.roles[role].description
        kind, known = ("robot", robots) if role == ROBOT_ROLE else ("object frame", frames)
        if role not in bind:
            errors.append(FieldProblem(
                path=f"body.bind.{role}",
                message=f"choose the {kind} for role {role} ({described})",
            ))
        elif bind[role] not in known:
            errors.append(FieldProblem(
                path=f"body.bind.{role}",
                message=f"{bind[role]!r} is no {kind} of this project "
                f"({kind}s: {', '.join(known) or 'none'})",
            ))
    for extra in sorted(set(bind) - set(package.roles)):
        errors.append(FieldProblem(
            path="body.bind",
            message=f"the package has no role {extra!r} (roles: {', '.join(package.roles)})"))
    return errors


def parameter_problems(package: Package, values: Mapping[str, Any]) -> list[FieldProblem]:
    """Each value set: a parameter of the package, of its type and within its bounds."""
    errors = []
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
    return errors


def session_problem(error: CommandError | PackageError | ProjectError,
                    project_dir: Path) -> FieldProblem:
    """What the running session (or the task FSM plan) refuses, at its field."""
    if isinstance(error, CommandError):
        return FieldProblem(path=error.path or "body.as_name", message=str(error))
    if isinstance(error, PackageError):
        message = relative_message(str(error), project_dir).replace("with --as", "")
        return FieldProblem(path="body.as_name", message=message)
    return FieldProblem(path="", message="the project file cannot be read: "
                        + relative_message(str(error), project_dir))


def project_problems(spec: ProjectSpec, project_dir: Path, name: str, vkc: VKCSpec | None,
                     ccs: Sequence[CCSpec]) -> list[FieldProblem]:
    """The problems of the project ``spec`` with the task ``name``'s VKC and CCs added (in
    place of the task's earlier import, if any), found by the one validation of a project
    (the same messages as ``itasc-studio validate``). The skill files are left to the
    import, which checks them with the task's FSM file in place."""
    data = spec.model_dump(mode="json", exclude_defaults=True)
    data["tasks"] = [task for task in data.get("tasks", []) if task["name"] != name]
    if vkc is not None:
        data.setdefault("virtual_kinematic_chains", []).append(
            vkc.model_dump(mode="json", exclude_defaults=True))
    data.setdefault("constraint_controllers", []).extend(
        cc.model_dump(mode="json", exclude_defaults=True) for cc in ccs)
    try:
        issues = validate_data(data, project_dir, skills=False)  # the import checks them
    except ProjectError as error:
        return [FieldProblem(path="", message=relative_message(str(error), project_dir))]
    return [FieldProblem(path="", message="the project would not validate with the task: "
                         + message) for message in issue_messages(issues, project_dir)]


def fsm_file(fsm: PlannedFsm | None, project_dir: Path) -> str | None:
    """The task FSM file the import installs (relative; None: none)."""
    if fsm is None or fsm.data is None:
        return None
    return fsm.path.relative_to(project_dir).as_posix()


def preview_files(package: Package, name: str, fsm: PlannedFsm | None,
                  project_dir: Path) -> list[str]:
    """The files the import writes (or removes), relative to the project folder."""
    files = [f"{PACKAGES_FOLDER}/{name}/{f}" for f in sorted(package.files)]
    files.append(f"{PROJECT_FILE} (tasks: entry {name})")
    if fsm is not None:
        files.append(fsm.path.relative_to(project_dir).as_posix()
                     + (" (removed)" if fsm.data is None else ""))
    return files
