"""Edits of YAML *text* that change nothing but the edited value.

ruamel.yaml keeps comments and most formatting, but re-wraps some constructs (a flow list
spread over several lines, for instance). A value that is a scalar or a flow collection is
therefore replaced in the text itself, at the span PyYAML's composer gives for its node,
and a new top-level list is appended as text; only other edits go through a ruamel dump.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from typing import Any

import yaml

_PLAIN = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-/]*$")
_KEYWORDS = {"true", "false", "yes", "no", "on", "off", "null", "y", "n", "~"}


def scalar_text(value: Any) -> str | None:
    """YAML text of a scalar that reads back as the same value in any context."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(int(value))
    if isinstance(value, float):
        value = float(value)
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        text = repr(value)
        return text if any(c in text for c in ".en") else text + ".0"
    if isinstance(value, str):
        if "\n" in value:
            return None
        if _PLAIN.match(value) and value.lower() not in _KEYWORDS:
            return value
        return json.dumps(value, ensure_ascii=False)
    return None


def flow_text(value: Any) -> str | None:
    """Flow-style YAML of a scalar, list or mapping of such (None: not representable)."""
    if isinstance(value, list | tuple):
        items = [flow_text(v) for v in value]
        if any(item is None for item in items):
            return None
        return "[" + ", ".join(item for item in items if item is not None) + "]"
    if isinstance(value, dict):
        parts = []
        for key, item in value.items():
            key_text = scalar_text(str(key))
            item_text = flow_text(item)
            if key_text is None or item_text is None:
                return None
            parts.append(f"{key_text}: {item_text}")
        return "{" + ", ".join(parts) + "}"
    return scalar_text(value)


def node_at(text: str, path: Sequence[str | int]) -> yaml.Node | None:
    """The PyYAML node at ``path`` (keys and indices) of ``text``, or None."""
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return None
    for part in path:
        if isinstance(node, yaml.MappingNode) and isinstance(part, str):
            found = None
            for key, value in node.value:
                if isinstance(key, yaml.ScalarNode) and key.value == part:
                    found = value
            if found is None:
                return None
            node = found
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int):
            if not 0 <= part < len(node.value):
                return None
            node = node.value[part]
        else:
            return None
    return node


def splice_value(text: str, path: Sequence[str | int], value: Any) -> str | None:
    """``text`` with the value at ``path`` replaced by ``value``, or None when that cannot be
    done in place (block scalars and block collections, values with line breaks)."""
    node = node_at(text, path)
    if node is None:
        return None
    if isinstance(node, yaml.ScalarNode):
        if node.style in ("|", ">"):
            return None
    elif not getattr(node, "flow_style", False):
        return None
    new = flow_text(value)
    if new is None or node.start_mark is None or node.end_mark is None:
        return None
    start, end = node.start_mark.index, node.end_mark.index
    old = text[start:end]
    if "\n" in old and isinstance(node, yaml.ScalarNode):
        return None
    result = text[:start] + new + text[end:]
    # keep a trailing comment where it was when the value's length changed
    line_end = result.find("\n", start)
    line_end = len(result) if line_end < 0 else line_end
    tail = result[start + len(new) : line_end]
    delta = len(new) - len(old)
    match = re.match(r"^( +)#", tail)
    if match and "\n" not in old and delta != 0:
        spaces = len(match.group(1))
        wanted = max(1, spaces - delta) if delta > 0 else spaces - delta
        result = result[: start + len(new)] + " " * wanted + result[start + len(new) + spaces :]
    return result


def append_block(text: str, key: str, items: Sequence[dict[str, Any]]) -> str | None:
    """``text`` with a new top-level ``key:`` holding ``items`` (flat mappings) appended."""
    lines = [f"{key}:"]
    for item in items:
        first = True
        for field, value in item.items():
            rendered = flow_text(value)
            if rendered is None:
                return None
            lines.append(("  - " if first else "    ") + f"{field}: {rendered}")
            first = False
    separator = "" if text.endswith("\n") or not text else "\n"
    return text + separator + "\n" + "\n".join(lines) + "\n"


def append_item(text: str, key: str, item: dict[str, Any]) -> str | None:
    """``text`` with ``item`` (a flat mapping) appended to the top-level block list ``key``,
    right after its last item and in the same indentation (None: not a block list)."""
    node = node_at(text, (key,))
    if not isinstance(node, yaml.SequenceNode) or node.flow_style or not node.value:
        return None
    last = node.value[-1]
    if not isinstance(last, yaml.MappingNode) or last.flow_style:
        return None
    column = last.start_mark.column
    if column < 2 or text[last.start_mark.index - 2 : last.start_mark.index] != "- ":
        return None
    while isinstance(last, yaml.MappingNode | yaml.SequenceNode) and not last.flow_style:
        if not last.value:
            return None
        last = last.value[-1][1] if isinstance(last, yaml.MappingNode) else last.value[-1]
    if isinstance(last, yaml.ScalarNode) and last.style in ("|", ">"):
        return None  # a block scalar ends on the next line: leave it to the dump
    end = text.find("\n", last.end_mark.index)
    end = len(text) if end < 0 else end
    lines = []
    for index, (field, value) in enumerate(item.items()):
        prefix = " " * (column - 2) + "- " if index == 0 else " " * column
        if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            # a list of mappings (a custom chain's joints): one flow mapping per line
            rows = [flow_text(v) for v in value]
            if any(row is None for row in rows):
                return None
            lines.append(f"{prefix}{field}:")
            lines.extend(f"{' ' * (column + 2)}- {row}" for row in rows)
            continue
        rendered = flow_text(value)
        if rendered is None:
            return None
        lines.append(f"{prefix}{field}: {rendered}")
    return text[:end] + "\n" + "\n".join(lines) + text[end:]
