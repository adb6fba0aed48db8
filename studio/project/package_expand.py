"""Expanding a task package into the VKC and CCs of an importing project: its roles bound
(``o1``, ``o2`` to object frames, ``robot`` to a robot: ``robot.JOINT`` → ``ROBOT.JOINT``),
its parameters set where their ``x-target`` points, ``{task}`` replaced by the task's name.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from pydantic import ValidationError

from studio.project.package_format import (
    ROBOT_ROLE,
    ROLES,
    TASK,
    Package,
    PackageError,
    robot_joint,
)
from studio.project.schema import CCSpec, VKCSpec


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
