"""Importing a task package into a project (``itasc-studio import-task``).

The zip is checked completely before anything is written; its roles are bound to the
project's object frames (``o1``, ``o2``) and robot (``robot``), its parameters set, and its
components named after the task (``--as NAME``). Then :func:`~studio.project.task_install.
apply_import` unpacks it to ``packages/NAME/``, installs its task FSM as
``<skills>/tasks/NAME.yaml`` and adds the ``tasks:`` entry, all rolled back if the project
does not validate afterwards.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from studio.project.errors import ProjectValidationError
from studio.project.limits import DataLimitError, load_yaml_data
from studio.project.packages import (
    PACKAGES_FOLDER,
    PackageError,
    component_names,
    expand_package,
    expand_task,
    read_package_zip,
    valid_task_name,
)
from studio.project.schema import PackageTaskSpec, ProjectSpec
from studio.project.task_install import COMPOSITE_FSM_FILE, apply_import, plan_fsm
from studio.project.validation import validate_document
from studio.project.yaml_io import ProjectDocument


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


def taken_names(
    spec: ProjectSpec, project_dir: Path, name: str, *, skip_unreadable: bool = False
) -> set[str]:
    """The names a task ``name`` may not give its components: the project's robots,
    objects, VKCs and CCs, and those of its other imported tasks.

    An other task whose package cannot be read raises its :class:`PackageError`, or with
    ``skip_unreadable`` is passed over (a running session could not build it either).
    """
    taken = (
        {r.name for r in spec.robots}
        | {o.name for o in spec.objects}
        | {v.name for v in spec.virtual_kinematic_chains}
        | {c.name for c in spec.constraint_controllers}
    )
    for other in spec.tasks:
        if other.name == name:
            continue
        try:
            taken |= set(component_names(*expand_task(other, project_dir)))
        except PackageError:
            if not skip_unreadable:
                raise
    return taken


def _load_valid(project_dir: Path) -> ProjectDocument:
    doc = ProjectDocument.load(project_dir)
    issues = validate_document(doc)
    if issues:
        raise ProjectValidationError(issues)
    return doc


def _previous(spec: ProjectSpec, name: str, version: str,
              update: bool) -> tuple[int | None, PackageTaskSpec | None]:
    """The index and entry of the task ``name`` imported before (None: it is new).

    Raises:
        PackageError: it is imported already and ``update`` is not given.
    """
    existing = next((i for i, t in enumerate(spec.tasks) if t.name == name), None)
    if existing is None:
        return None, None
    old = spec.tasks[existing]
    if not update:
        raise PackageError(
            f"task {name!r} is already imported (version {old.version}; this package is "
            f"{version}): pass --update to replace it"
        )
    return existing, old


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

    ``bind`` gives each role of the package (``o1``, ``o2``: object frames; ``robot``: a
    robot) its name in the project. The zip is checked completely before anything is
    written; then the package is unpacked to ``packages/NAME/`` and a ``tasks:`` entry is
    added (or, with ``update``, replaced). If the project does not validate afterwards,
    both are rolled back.

    Raises:
        PackageError: the package is unsafe or invalid, or does not fit the project.
        ProjectValidationError: the project would not validate with the task.
    """
    package = read_package_zip(Path(package_zip))  # every safety rule, nothing written yet
    if not valid_task_name(name):
        raise PackageError(f"--as {name!r}: a task name must be an identifier (letters, digits, _)")
    doc = _load_valid(project_dir)
    spec = doc.spec
    existing, previous = _previous(spec, name, package.manifest.version, update)
    binding = {**(previous.bind if previous else {}), **bind}
    settings = {**(previous.set if previous else {}), **(values or {})}
    vkc, ccs = expand_package(package, name, binding, settings,
                              [f.name for f in spec.object_frames], [r.name for r in spec.robots])
    components = component_names(vkc, ccs)
    clashes = sorted(set(components) & taken_names(spec, doc.project_dir, name))
    if clashes:
        raise PackageError(
            f"importing as {name!r} would create {', '.join(clashes)}, which the project has "
            "already: choose another name with --as"
        )
    entry: dict[str, Any] = {
        "name": name,
        "package": f"{PACKAGES_FOLDER}/{name}",
        "version": package.manifest.version,
        "bind": {role: binding[role] for role in package.roles},
    }
    if settings:
        entry["set"] = settings
    fsm = plan_fsm(doc, spec, package, name, previous, {c.name for c in ccs})
    folder = doc.project_dir / PACKAGES_FOLDER / name
    apply_import(doc, package, folder, entry, existing, fsm)
    status = None
    if fsm is not None:
        status = "removed" if fsm.data is None else "replaced" if fsm.before else "installed"
    return ImportResult(
        name, package.manifest.version, folder, previous.version if previous else None,
        components, fsm.path if fsm is not None else None, status,
        (doc.project_dir / spec.skills / COMPOSITE_FSM_FILE).is_file(),
    )
