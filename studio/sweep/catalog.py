"""What a sweep can vary in a project, with the schema's units and bounds (for the studio).

:func:`sweep_parameters` lists every leaf of a spec (:mod:`studio.sweep.paths`) that holds
a number, a boolean or a string of a fixed set (``solver.type``), with its shortest name,
its path, its value, and from the project's JSON Schema its type, bounds and the allowed
strings. Units come from the field's description (``[m]``) or, for fields whose schema
says none, from :data:`UNITS`. The schema stays the judge: every value of a sweep is
validated against it before any run (:func:`studio.sweep.plan.make_plan`).
"""

from __future__ import annotations

import re
from typing import Any

from studio.project.schema import ProjectSpec
from studio.sweep.paths import ParameterIndex

__all__ = ["UNITS", "sweep_parameters"]

#: Units of fields whose schema description gives none (SI; by field name).
UNITS: dict[str, str] = {
    "kp": "1/s", "rate_hz": "Hz", "xyz": "m", "rpy": "rad", "q": "rad or m", "truth": "m",
    "speed": "m/s or rad/s", "radius": "m", "height": "m", "side": "m", "frequency": "Hz",
    "margin": "rad or m", "gain": "1/s", "initial": "m or rad", "sigma": "m or rad",
}
#: Bounds the project's validators check beyond the JSON Schema (CCSpec: not negative).
VALIDATED_MINIMUM: dict[str, float] = {"kp": 0.0, "weights": 0.0, "max_error": 0.0}
_UNIT = re.compile(r"\[([^\]]+)\]")


def _resolve(schema: dict[str, Any], node: dict[str, Any]) -> dict[str, Any]:
    ref = node.get("$ref")
    if isinstance(ref, str):
        node = schema["$defs"][ref.rsplit("/", 1)[-1]]
    return node


def _variants(schema: dict[str, Any], node: dict[str, Any]) -> list[dict[str, Any]]:
    node = _resolve(schema, node)
    options = node.get("anyOf")
    if isinstance(options, list):
        return [_resolve(schema, n) for n in options if n.get("type") != "null"]
    return [node]


def _schema_node(schema: dict[str, Any], path: tuple[str | int, ...]) -> dict[str, Any]:
    """The JSON Schema of the value at ``path`` (scalars preferred over lists)."""
    node: dict[str, Any] = schema
    described: dict[str, Any] = {}
    for key in path:
        following: dict[str, Any] | None = None
        for variant in _variants(schema, node):
            if isinstance(key, int) and variant.get("type") == "array":
                following = variant.get("items", {})
            elif isinstance(key, str) and "properties" in variant and key in variant["properties"]:
                following = variant["properties"][key]
            elif isinstance(key, str) and isinstance(variant.get("additionalProperties"), dict):
                following = variant["additionalProperties"]
                described = variant
            if following is not None:
                break
        if following is None:
            return {}
        if "description" in following:
            described = following
        node = following
    scalars = [v for v in _variants(schema, node) if v.get("type") != "array"] or [{}]
    return {**scalars[0], "description": described.get("description", "")}


def _kind(value: Any, node: dict[str, Any]) -> str | None:
    if isinstance(value, bool) or node.get("type") == "boolean":
        return "boolean"
    if "enum" in node:
        return "choice"
    if node.get("type") == "integer":
        return "integer"
    if isinstance(value, int | float) or node.get("type") == "number":
        return "number"
    return None


def sweep_parameters(spec: dict[str, Any]) -> list[dict[str, Any]]:
    """Every value of ``spec`` (a spec as a dict) a sweep can vary, described for a form:
    ``name`` (the shortest spelling), ``full`` (canonical), ``path``, ``value``, ``kind``
    (number, integer, boolean, choice), ``unit``, ``minimum``, ``exclusiveMinimum``,
    ``maximum``, ``options``."""
    schema = ProjectSpec.model_json_schema()
    index = ParameterIndex(spec)
    described: list[dict[str, Any]] = []
    for leaf in index.leaves.values():
        node = _schema_node(schema, tuple(leaf.path))
        kind = _kind(leaf.value, node)
        if kind is None:
            continue
        field = next((k for k in reversed(leaf.path) if isinstance(k, str)), "")
        unit_match = _UNIT.search(str(node.get("description", "")))
        item: dict[str, Any] = {
            "name": index.shortest_name(leaf),
            "full": leaf.name,
            "path": list(leaf.path),
            "value": leaf.value,
            "kind": kind,
            "unit": unit_match.group(1) if unit_match else UNITS.get(field, ""),
        }
        minimum = node.get("minimum", VALIDATED_MINIMUM.get(field))
        for key, bound in (("minimum", minimum), ("exclusiveMinimum", node.get("exclusiveMinimum")),
                           ("maximum", node.get("maximum")),
                           ("exclusiveMaximum", node.get("exclusiveMaximum"))):
            if bound is not None:
                item[key] = bound
        if "enum" in node:
            item["options"] = list(node["enum"])
        described.append(item)
    return described
