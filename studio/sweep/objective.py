"""The objective of a sweep: one number per run, smaller is better.

The default (:func:`default_objective`) is the worst ``rms_error`` of the top-priority CCs
(the smallest ``priority`` among the CCs that were active), each unit kind apart (a CC on
metres and radians gives one figure per unit, ``by_unit``; they are never summed), plus
:data:`SATURATION_PENALTY` per joint-limit saturation and :data:`NON_FINITE_PENALTY` for a
run whose joint velocities stopped being finite.

``--objective EXPR`` replaces it by an expression over the run's report (the JSON of
``itasc-studio run``), parsed by this module into closures; nothing reaches ``eval``::

    expr    := sum [ ("<" | "<=" | ">" | ">=") sum ]      # a comparison is 1 or 0
    sum     := product { ("+" | "-") product }
    product := power { ("*" | "/") power }
    power   := unary [ "^" unary ]
    unary   := "-" unary | primary
    primary := NUMBER | FUNC "(" expr { "," expr } ")" | field | "(" expr ")"
    field   := NAME { "." (NAME | INTEGER | "*") | "[" STRING "]" }
    FUNC    := abs | sqrt | min | max | sum | mean

A field is a path into the report: ``tasks.CC_TraceLine.by_unit.m.rms_error``
(``tasks.CC.rms_error`` where all of the CC's outputs share one unit),
``limit_saturations.total``, ``finite`` (1 or 0), ``estimation["Barrel.x"].final_error``
(keys with dots in brackets). ``*`` takes every entry of a mapping
(``max(tasks.*.by_unit.m.max_error)``); such a field gives several values, which only ``min``,
``max``, ``sum`` and ``mean`` take.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = [
    "DEFAULT_OBJECTIVE",
    "NON_FINITE_PENALTY",
    "SATURATION_PENALTY",
    "Objective",
    "ObjectiveError",
    "default_objective",
    "parse_objective",
]

#: Added to the default objective per joint-limit saturation (one joint, one tick) [m].
SATURATION_PENALTY = 1e-3
#: Added to the default objective when a run's joint velocities were not finite.
NON_FINITE_PENALTY = 1e6
DEFAULT_OBJECTIVE = (
    f"worst rms_error of the top-priority CCs + {SATURATION_PENALTY:g} per limit saturation "
    f"+ {NON_FINITE_PENALTY:g} if not finite"
)


class ObjectiveError(ValueError):
    """A malformed objective, or a field the report does not have."""


def default_objective(report: dict[str, Any]) -> float:
    """The default objective of a run report (see the module docstring)."""
    tasks = [t for t in report["tasks"].values() if t["active_s"] > 0] or list(
        report["tasks"].values()
    )
    worst = 0.0
    if tasks:
        top = min(t["priority"] for t in tasks)
        # each unit's norm apart (a CC on metres and radians counts both, never their sum)
        worst = max((float(errors["rms_error"]) for t in tasks if t["priority"] == top
                     for errors in t["by_unit"].values()), default=0.0)
    value = worst + SATURATION_PENALTY * float(report["limit_saturations"]["total"])
    if not report["finite"] or not math.isfinite(value):
        value = (worst if math.isfinite(worst) else 0.0) + NON_FINITE_PENALTY
    return value


_TOKEN = re.compile(
    r"\s*(?:(?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)|(?P<name>[A-Za-z_][A-Za-z0-9_]*)"
    r"|(?P<string>\"[^\"]*\"|'[^']*')|(?P<op><=|>=|[-+*/^().,\[\]<>]))"
)
_FUNCTIONS: dict[str, Callable[[list[float]], float]] = {
    "abs": lambda v: abs(v[0]),
    "sqrt": lambda v: math.sqrt(v[0]),
    "min": min,
    "max": max,
    "sum": lambda v: float(sum(v)),
    "mean": lambda v: float(sum(v)) / len(v),
}
_AGGREGATES = {"min", "max", "sum", "mean"}
_OPERATORS: dict[str, Callable[[float, float], float]] = {
    "+": lambda a, b: a + b,
    "-": lambda a, b: a - b,
    "*": lambda a, b: a * b,
    "/": lambda a, b: _divide(a, b),
}

# A compiled node: report -> list of values (one, or several for a field with "*")
Node = Callable[[dict[str, Any]], list[float]]


def _as_number(value: Any, where: str) -> float:
    if isinstance(value, bool):
        return 1.0 if value else 0.0
    if isinstance(value, int | float):
        return float(value)
    raise ObjectiveError(f"{where} is not a number (it is {type(value).__name__})")


def _has(node: Any, key: str | int) -> bool:
    if isinstance(node, dict):
        return key in node
    return isinstance(node, list) and isinstance(key, int) and key < len(node)


def _field(keys: Sequence[str | int]) -> Node:
    where = ".".join(str(k) for k in keys)

    def read(report: dict[str, Any]) -> list[float]:
        nodes: list[Any] = [report]
        for key in keys:
            following: list[Any] = []
            for node in nodes:
                if key == "*" and isinstance(node, dict):
                    following.extend(node.values())
                elif _has(node, key):
                    following.append(node[key])
                else:
                    known = ", ".join(map(str, node)) if isinstance(node, dict) else "none"
                    raise ObjectiveError(f"the report has no {where} (at {key!r}: {known})")
            nodes = following
        return [_as_number(node, where) for node in nodes]

    return read


@dataclass
class _Parser:
    text: str
    tokens: list[tuple[str, str, int]]
    at: int = 0
    fields: list[tuple[str | int, ...]] | None = None

    def peek(self) -> str:
        return self.tokens[self.at][1] if self.at < len(self.tokens) else ""

    def take(self, expected: str | None = None) -> tuple[str, str, int]:
        if self.at >= len(self.tokens):
            raise ObjectiveError(f"the objective {self.text!r} ends too early")
        token = self.tokens[self.at]
        if expected is not None and token[1] != expected:
            raise ObjectiveError(
                f"expected {expected!r} at character {token[2]} of {self.text!r}, got {token[1]!r}"
            )
        self.at += 1
        return token

    def expr(self) -> Node:
        left = self.sum()
        if self.peek() in ("<", "<=", ">", ">="):
            op = self.take()[1]
            right = self.sum()
            compare: dict[str, Callable[[float, float], bool]] = {
                "<": lambda a, b: a < b, "<=": lambda a, b: a <= b,
                ">": lambda a, b: a > b, ">=": lambda a, b: a >= b,
            }
            test = compare[op]
            return lambda r: [1.0 if test(_one(left(r)), _one(right(r))) else 0.0]
        return left

    def sum(self) -> Node:
        node = self.product()
        while self.peek() in ("+", "-"):
            op = self.take()[1]
            node = _binary(_OPERATORS[op], node, self.product())
        return node

    def product(self) -> Node:
        node = self.power()
        while self.peek() in ("*", "/"):
            op = self.take()[1]
            node = _binary(_OPERATORS[op], node, self.power())
        return node

    def power(self) -> Node:
        base = self.unary()
        if self.peek() == "^":
            self.take()
            exponent = self.unary()
            return lambda r: [_one(base(r)) ** _one(exponent(r))]
        return base

    def unary(self) -> Node:
        if self.peek() == "-":
            self.take()
            operand = self.unary()
            return lambda r: [-_one(operand(r))]
        return self.primary()

    def primary(self) -> Node:
        kind, text, offset = self.take()
        if kind == "number":
            value = float(text)
            return lambda _r: [value]
        if text == "(":
            node = self.expr()
            self.take(")")
            return node
        if kind == "name" and self.peek() == "(":
            return self.call(text, offset)
        if kind == "name":
            return self.field(text)
        raise ObjectiveError(f"unexpected {text!r} at character {offset} of {self.text!r}")

    def call(self, name: str, offset: int) -> Node:
        if name not in _FUNCTIONS:
            raise ObjectiveError(
                f"unknown function {name!r} at character {offset} "
                f"(functions: {', '.join(_FUNCTIONS)})"
            )
        self.take("(")
        arguments = [self.expr()]
        while self.peek() == ",":
            self.take()
            arguments.append(self.expr())
        self.take(")")
        function = _FUNCTIONS[name]
        aggregate = name in _AGGREGATES

        def apply(report: dict[str, Any]) -> list[float]:
            values = [v for argument in arguments for v in argument(report)]
            if not aggregate and len(values) != 1:
                raise ObjectiveError(f"{name}() takes one value, got {len(values)}")
            if not values:
                raise ObjectiveError(f"{name}() of no values")
            return [function(values)]

        return apply

    def field(self, first: str) -> Node:
        keys: list[str | int] = [first]
        while self.peek() in (".", "["):
            if self.take()[1] == ".":
                kind, text, offset = self.take()
                if kind == "name" or text == "*":
                    keys.append(text)
                elif kind == "number" and text.isdigit():
                    keys.append(int(text))
                else:
                    raise ObjectiveError(f"expected a field name at character {offset}")
            else:
                kind, text, offset = self.take()
                if kind != "string":
                    raise ObjectiveError(f"expected a quoted key at character {offset}")
                keys.append(text[1:-1])
                self.take("]")
        if self.fields is not None:
            self.fields.append(tuple(keys))
        return _field(keys)


def _binary(op: Callable[[float, float], float], left: Node, right: Node) -> Node:
    return lambda report: [op(_one(left(report)), _one(right(report)))]


def _one(values: list[float]) -> float:
    if len(values) != 1:
        raise ObjectiveError(
            f"a field with '*' gives {len(values)} values: use min, max, sum or mean"
        )
    return values[0]


def _divide(a: float, b: float) -> float:
    return a / b if b != 0 else (math.copysign(math.inf, a) if a else math.nan)


@dataclass(frozen=True)
class Objective:
    """A parsed objective: ``objective(report)`` is the number of a run."""

    text: str
    fields: tuple[tuple[str | int, ...], ...]
    _node: Node

    def __call__(self, report: dict[str, Any]) -> float:
        return _one(self._node(report))


def parse_objective(text: str) -> Objective:
    """Parse an ``--objective`` expression (grammar in the module docstring).

    Raises:
        ObjectiveError: a syntax error, with where it is.
    """
    tokens: list[tuple[str, str, int]] = []
    position = 0
    stripped = text.rstrip()
    while position < len(stripped):
        match = _TOKEN.match(stripped, position)
        if match is None or match.end() == position:
            raise ObjectiveError(
                f"unexpected {stripped[position:].strip()[:10]!r} at character {position} "
                f"of {text!r}"
            )
        kind = match.lastgroup or ""
        tokens.append((kind, match.group(kind), match.start(kind)))
        position = match.end()
    if not tokens:
        raise ObjectiveError("the objective is empty")
    parser = _Parser(text, tokens, fields=[])
    node = parser.expr()
    if parser.at != len(tokens):
        _, rest, offset = tokens[parser.at]
        raise ObjectiveError(f"unexpected {rest!r} at character {offset} of {text!r}")
    return Objective(text, tuple(parser.fields or ()), node)
