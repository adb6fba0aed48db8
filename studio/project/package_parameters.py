"""The parameters and the README an exported task package offers (``params/``, README.md).

An export exposes a CC's priority, gains, weights, error clipping and activation, and the
numeric settings of its trajectory, each with its unit, lower bound and description; the
JSON Schema of ``params/schema.json`` says where each goes (``x-target``, a ``/`` pointer
into the manifest) so that an import can set it (docs/packages.md).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

from studio.project.packages import ROBOT_ROLE, TASK
from studio.project.schema import CCSpec

#: Units and bounds of the parameters an export exposes: (unit, minimum, description).
CC_PARAMETERS: dict[str, tuple[str, float | None, str]] = {
    "priority": ("", 1, "priority level (1 = highest)"),
    "kp": ("1/s", 0.0, "feedback gain Kp, one value or one per output"),
    "weights": ("", 0.0, "output weights Wy_local, one value or one per output"),
    "max_error": ("output unit", 0.0, "clipping of yd - y, one value or one per output"),
    "active": ("", None, "switched on from the start (Wy_global = 1)"),
}
TRAJECTORY_PARAMETERS: dict[str, tuple[str, float | None, str]] = {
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
#: Parameters that take one value or one per output.
PER_OUTPUT = ("kp", "weights", "max_error")

_Entry = tuple[str, str, Any, tuple[str, float | None, str]]


def _entries(cc: CCSpec, index: int) -> list[_Entry]:
    """(key, x-target, default, (unit, minimum, description)) of one CC's parameters."""
    data = cc.model_dump(exclude_none=True)
    entries = [(key, f"constraint_controllers/{index}/{key}", data[key], meta)
               for key, meta in CC_PARAMETERS.items() if key in data]
    for key, value in (cc.trajectory or {}).items():
        if key in TRAJECTORY_PARAMETERS and isinstance(value, int | float):
            entries.append((f"trajectory.{key}",
                            f"constraint_controllers/{index}/trajectory/{key}", value,
                            TRAJECTORY_PARAMETERS[key]))
    return entries


def _schema_entry(key: str, target: str, value: Any,
                  meta: tuple[str, float | None, str]) -> dict[str, Any]:
    unit, minimum, description = meta
    entry: dict[str, Any] = {"description": description, "default": value, "x-target": target}
    if isinstance(value, bool):
        entry["type"] = "boolean"
    elif key == "priority":
        entry["type"] = "integer"
    elif isinstance(value, list):
        entry["type"] = ["number", "array"]
        entry["items"] = {"type": "number"}
    else:
        entry["type"] = ["number", "array"] if key in PER_OUTPUT else "number"
    if minimum is not None:
        entry["minimum"] = minimum
    if unit:
        entry["x-unit"] = unit
    return entry


def parameters(ccs: Sequence[CCSpec]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Defaults and JSON Schema of the exported parameters (named ``CC.key`` when the
    task has several CCs, ``key`` when it has one)."""
    defaults: dict[str, Any] = {}
    properties: dict[str, Any] = {}
    for index, cc in enumerate(ccs):
        prefix = "" if len(ccs) == 1 else f"{cc.name}."
        for key, target, value, meta in _entries(cc, index):
            properties[prefix + key] = _schema_entry(key, target, value, meta)
            defaults[prefix + key] = value
    schema = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "task parameters",
        "type": "object",
        "additionalProperties": False,
        "properties": properties,
    }
    return defaults, schema


def _what(manifest: Mapping[str, Any]) -> str:
    """One sentence: what the package's task consists of."""
    ccs = ", ".join(f"`{c['name']}`" for c in manifest["constraint_controllers"])
    vkc = manifest.get("vkc")
    text = f"The constraint-controllers {ccs}"
    if vkc is not None:
        text = (f"A virtual kinematic chain `{vkc['name']}` ({vkc.get('chain', 'cartesian')}) "
                f"from role `o1` to role `o2` and the constraint-controllers {ccs}")
    if ROBOT_ROLE in manifest["roles"]:
        text += (f", on joints of the role `{ROBOT_ROLE}` (written `{ROBOT_ROLE}.JOINT`: "
                 "the robot the importing project binds)")
    return text + f"; `{TASK}` stands for the name the task gets in the importing project."


def readme(manifest: Mapping[str, Any], defaults: Mapping[str, Any],
           schema: Mapping[str, Any]) -> str:
    """The package's README.md: what it holds, its parameters, how to import it."""
    fsm = manifest.get("fsm")
    lines = [f"# Task package `{manifest['name']}` {manifest['version']}", "",
             manifest.get("description") or "(no description)", "", _what(manifest), "",
             "## Parameters", "",
             "| parameter | default | unit | description |", "|---|---|---|---|"]
    for key, entry in schema.get("properties", {}).items():
        lines.append(f"| `{key}` | `{json.dumps(defaults.get(key))}` | "
                     f"{entry.get('x-unit', '')} | {entry.get('description', '')} |")
    binds = " ".join(f"--bind {role}={'ROBOT' if role == ROBOT_ROLE else 'FRAME'}"
                     for role in manifest["roles"])
    lines += ["",
              (f"Task FSM: `{fsm}`; importing installs it as `skills/tasks/NAME.yaml`."
               if fsm else "No task FSM."),
              "", "## Import", "",
              f"    itasc-studio import-task PROJECT_DIR task.zip --as NAME {binds} [--set kp=5]",
              ""]
    return "\n".join(lines)
