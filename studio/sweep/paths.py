"""Parameter paths: the project values a sweep varies, addressed by a dotted name.

A project's spec (``ProjectSpec.model_dump(mode="json")``) is a tree of mappings and
lists. A *leaf* is a number, a boolean, a string or null, or one entry of a list of
numbers. Its canonical name walks the tree with mapping keys, the ``name`` of an element of
a list of named elements, and the index of a list of numbers:
``constraint_controllers.CC_TraceLine.kp``, ``objects.Barrel.uncertainty.truth.x``,
``robots.Robot.q.3``, ``solver.type``, ``rate_hz``.

Short forms leave out the key of a list of named elements (``CC_TraceLine.kp``,
``Barrel.uncertainty.truth.x``); an uncertainty coordinate's simulated truth is also
``Barrel.uncertainty.x.truth`` (the coordinate, then ``truth``). ``[3]`` may stand for
``.3``. A name that addresses nothing raises :class:`ParameterError` naming the closest
valid names; one that addresses two leaves (an element name shared by two lists) names both.
"""

from __future__ import annotations

import difflib
import itertools
import re
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

__all__ = ["Leaf", "ParameterError", "ParameterIndex", "get_value", "set_value"]

Key = str | int


class ParameterError(ValueError):
    """A parameter name, value or range that is not usable (said before any run starts)."""


@dataclass(frozen=True)
class Leaf:
    """One value of the spec a sweep can set.

    Attributes:
        name: the canonical dotted name (``constraint_controllers.CC_TraceLine.kp``).
        path: the keys and indices from the spec's root to the value.
        value: its value in the spec (None: not set, e.g. a truth that defaults).
    """

    name: str
    path: tuple[Key, ...]
    value: Any


def _named(items: list[Any]) -> bool:
    return bool(items) and all(isinstance(i, dict) and isinstance(i.get("name"), str)
                               for i in items)


def _numbers(items: list[Any]) -> bool:
    return bool(items) and all(
        isinstance(i, int | float) and not isinstance(i, bool) for i in items
    )


# A step of a name: (text, optional) — optional steps (the key of a named list) may be left
# out of a short form.
_Steps = tuple[tuple[str, bool], ...]


def _walk(node: Any, path: tuple[Key, ...], steps: _Steps) -> Iterator[tuple[Leaf, _Steps]]:
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _walk(value, (*path, key), (*steps, (str(key), False)))
        return
    if isinstance(node, list):
        if _named(node):
            key_step = steps[-1]
            for index, item in enumerate(node):
                item_steps = (*steps[:-1], (key_step[0], True), (item["name"], False))
                for field, value in item.items():
                    if field == "name":
                        continue
                    yield from _walk(value, (*path, index, field),
                                     (*item_steps, (str(field), False)))
        elif _numbers(node):
            for index, value in enumerate(node):
                yield _leaf((*path, index), (*steps, (str(index), False)), value)
        return
    yield _leaf(path, steps, node)


def _leaf(path: tuple[Key, ...], steps: _Steps, value: Any) -> tuple[Leaf, _Steps]:
    return Leaf(".".join(text for text, _ in steps), path, value), steps


def _uncertainty_truths(spec: dict[str, Any]) -> Iterator[tuple[Leaf, _Steps]]:
    """Every uncertainty coordinate's ``truth`` (set or not), in both spellings."""
    for list_key in ("objects", "robots"):
        for index, body in enumerate(spec.get(list_key) or []):
            uncertainty = body.get("uncertainty")
            if not isinstance(uncertainty, dict):
                continue
            truth = uncertainty.get("truth") or {}
            for coordinate in uncertainty.get("coordinates") or []:
                name = coordinate["name"]
                path: tuple[Key, ...] = (list_key, index, "uncertainty", "truth", name)
                base: _Steps = ((list_key, True), (body["name"], False), ("uncertainty", False))
                canonical = ".".join(s for s, _ in base) + f".truth.{name}"
                leaf = Leaf(canonical, path, truth.get(name))
                yield leaf, (*base, ("truth", False), (name, False))
                yield leaf, (*base, ("coordinates", True), (name, False), ("truth", False))


def _spellings(steps: _Steps) -> Iterator[str]:
    optional = [i for i, (_, opt) in enumerate(steps) if opt]
    for dropped in itertools.product((False, True), repeat=len(optional)):
        skip = {i for i, d in zip(optional, dropped, strict=True) if d}
        yield ".".join(text for i, (text, _) in enumerate(steps) if i not in skip)


_INDEX = re.compile(r"\[(\d+)\]")


class ParameterIndex:
    """Every leaf of a spec under every spelling of its name."""

    def __init__(self, spec: dict[str, Any]) -> None:
        self._by_spelling: dict[str, list[Leaf]] = {}
        self.leaves: dict[str, Leaf] = {}
        found = itertools.chain(_walk(spec, (), ()), _uncertainty_truths(spec))
        for leaf, steps in found:
            if leaf.name.endswith(".name") or leaf.name == "format":
                continue
            self.leaves.setdefault(leaf.name, leaf)
            for spelling in _spellings(steps):
                entries = self._by_spelling.setdefault(spelling, [])
                if all(e.path != leaf.path for e in entries):
                    entries.append(leaf)

    def shortest_name(self, leaf: Leaf) -> str:
        """The shortest spelling that addresses ``leaf`` alone."""
        names = [s for s, found in self._by_spelling.items()
                 if len(found) == 1 and found[0].path == leaf.path]
        return min(names, key=lambda s: (len(s), s)) if names else leaf.name

    def resolve(self, name: str) -> Leaf:
        """The leaf ``name`` addresses (canonical or short form).

        Raises:
            ParameterError: no leaf (the closest names are given) or two leaves.
        """
        text = _INDEX.sub(r".\1", name.strip())
        found = self._by_spelling.get(text, [])
        if len(found) == 1:
            return found[0]
        if len(found) > 1:
            names = ", ".join(leaf.name for leaf in found)
            raise ParameterError(f"{name!r} is ambiguous: it names {names}; give the full name")
        close = difflib.get_close_matches(text, list(self._by_spelling), n=4, cutoff=0.6)
        if not close:
            tail = text.rsplit(".", 1)[-1]
            close = sorted(s for s in self._by_spelling if s.endswith("." + tail))[:4]
        hint = f"; the closest are {', '.join(close)}" if close else ""
        raise ParameterError(f"{name!r} addresses no value of the project{hint}")


def get_value(spec: dict[str, Any], path: tuple[Key, ...]) -> Any:
    """The value at ``path`` (None where a mapping lacks the key)."""
    node: Any = spec
    for key in path:
        node = node.get(key) if isinstance(node, dict) else node[key]
        if node is None:
            return None
    return node


def set_value(spec: dict[str, Any], path: tuple[Key, ...], value: Any) -> None:
    """Set the value at ``path`` in place (a missing mapping on the way is created)."""
    node: Any = spec
    for key in path[:-1]:
        if isinstance(node, dict) and node.get(key) is None:
            node[key] = {}
        node = node[key]
    node[path[-1]] = value
