"""A tiny, safe expression language for guards and monitor conditions.

Skill files are shared as task packages, so their conditions are parsed by this hand-written
recursive-descent parser into closures; nothing is ever passed to ``eval`` or ``exec``.

Grammar (``docs/skills.md``)::

    condition  := expr [ "for" NUMBER [ "s" | "ms" ] ]      # "for" only in monitors
    expr       := and_expr { "or" and_expr }
    and_expr   := not_expr { "and" not_expr }
    not_expr   := "not" not_expr | comparison
    comparison := sum [ ("<" | "<=" | ">" | ">=" | "==" | "!=") sum ]
    sum        := product { ("+" | "-") product }
    product    := unary { ("*" | "/") unary }
    unary      := "-" unary | primary
    primary    := NUMBER | "true" | "false" | "time" | "time_in_state"
                | SIGNAL "(" REF ")" | "abs" "(" sum ")" | "(" expr ")"
    SIGNAL     := "error" | "y" | "feature" | "joint"
    REF        := IDENT { "." IDENT }

Signals: ``error(CC)`` is the Euclidean norm of a constraint-controller's error ``yd − y``,
``error(CC.out)`` one output's error, ``y(CC.out)`` one output's value,
``feature(VKC.name)`` a feature coordinate, ``joint(Robot.joint)`` a joint position.
``time`` is the supervisor's time [s], ``time_in_state`` the time since the state (of the
transition, or of the monitor's scope) was entered. The condition must be boolean
(comparisons, ``and``/``or``/``not``, ``true``/``false``); arithmetic is on numbers only.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

__all__ = [
    "SIGNALS",
    "Condition",
    "Env",
    "ExpressionError",
    "SignalRef",
    "parse_condition",
]

#: Signal functions and what their argument names.
SIGNALS: dict[str, str] = {
    "error": "a constraint-controller (CC or CC.output)",
    "y": "a constraint-controller output (CC.output)",
    "feature": "a feature coordinate (VKC.name)",
    "joint": "a robot joint (Robot.joint)",
}

_KEYWORDS = {"and", "or", "not", "true", "false", "for", "abs", "time", "time_in_state"}
_COMPARISONS: dict[str, Callable[[float, float], bool]] = {
    "<": operator.lt,
    "<=": operator.le,
    ">": operator.gt,
    ">=": operator.ge,
    "==": operator.eq,
    "!=": operator.ne,
}


class ExpressionError(ValueError):
    """A syntax or type error at character ``offset`` (0-based) of the expression text."""

    def __init__(self, message: str, offset: int) -> None:
        super().__init__(message)
        self.message = message
        self.offset = offset


class Env(Protocol):
    """What an expression reads when it is evaluated."""

    def signal(self, kind: str, name: str) -> float: ...

    @property
    def time(self) -> float: ...

    @property
    def time_in_state(self) -> float: ...


@dataclass(frozen=True, slots=True)
class SignalRef:
    """A signal an expression reads, e.g. ``("error", "CC_x")``, at ``offset`` in the text."""

    kind: str
    name: str
    offset: int


Evaluator = Callable[[Env], float]


@dataclass(frozen=True)
class Condition:
    """A parsed condition: call :meth:`evaluate`; ``duration`` is the ``for`` part [s]."""

    text: str
    evaluator: Callable[[Env], bool]
    duration: float = 0.0
    refs: tuple[SignalRef, ...] = field(default=())

    def evaluate(self, env: Env) -> bool:
        return self.evaluator(env)

    def __str__(self) -> str:
        return self.text


@dataclass(frozen=True, slots=True)
class _Token:
    kind: str  # "num", "name", "op", "end"
    text: str
    offset: int
    value: float = 0.0


def _tokenize(text: str) -> list[_Token]:
    tokens: list[_Token] = []
    i = 0
    n = len(text)
    while i < n:
        c = text[i]
        if c.isspace():
            i += 1
            continue
        if c.isdigit() or (c == "." and i + 1 < n and text[i + 1].isdigit()):
            j = i
            while j < n and (text[j].isdigit() or text[j] == "."):
                j += 1
            if j < n and text[j] in "eE":
                k = j + 1
                if k < n and text[k] in "+-":
                    k += 1
                if k < n and text[k].isdigit():
                    j = k
                    while j < n and text[j].isdigit():
                        j += 1
            literal = text[i:j]
            try:
                value = float(literal)
            except ValueError:
                raise ExpressionError(f"bad number {literal!r}", i) from None
            tokens.append(_Token("num", literal, i, value))
            i = j
            continue
        if c.isalpha() or c == "_":
            j = i
            while j < n and (text[j].isalnum() or text[j] == "_"):
                j += 1
            tokens.append(_Token("name", text[i:j], i))
            i = j
            continue
        two = text[i : i + 2]
        if two in ("<=", ">=", "==", "!="):
            tokens.append(_Token("op", two, i))
            i += 2
            continue
        if c in "<>+-*/().":
            tokens.append(_Token("op", c, i))
            i += 1
            continue
        raise ExpressionError(f"unexpected character {c!r}", i)
    tokens.append(_Token("end", "", n))
    return tokens


@dataclass(slots=True)
class _Node:
    """A typed sub-expression: ``kind`` is "num" or "bool"."""

    kind: str
    fn: Evaluator
    offset: int


class _Parser:
    def __init__(self, text: str) -> None:
        self.text = text
        self.tokens = _tokenize(text)
        self.i = 0
        self.refs: list[SignalRef] = []

    @property
    def tok(self) -> _Token:
        return self.tokens[self.i]

    def take(self) -> _Token:
        token = self.tokens[self.i]
        self.i += 1
        return token

    def at(self, text: str) -> bool:
        token = self.tok
        return token.kind in ("op", "name") and token.text == text

    def expect(self, text: str) -> _Token:
        if not self.at(text):
            raise ExpressionError(
                f"expected {text!r}, got {self.describe(self.tok)}", self.tok.offset
            )
        return self.take()

    @staticmethod
    def describe(token: _Token) -> str:
        return "the end of the expression" if token.kind == "end" else repr(token.text)

    def need(self, node: _Node, kind: str, what: str) -> _Node:
        if node.kind != kind:
            word = "a number" if kind == "num" else "a condition (true/false)"
            raise ExpressionError(f"{what} needs {word}", node.offset)
        return node

    # grammar -----------------------------------------------------------------------------
    def expr(self) -> _Node:
        left = self.and_expr()
        while self.at("or"):
            op = self.take()
            a = self.need(left, "bool", "'or'").fn
            b = self.need(self.and_expr(), "bool", "'or'").fn
            left = _Node("bool", _or(a, b), op.offset)
        return left

    def and_expr(self) -> _Node:
        left = self.not_expr()
        while self.at("and"):
            op = self.take()
            a = self.need(left, "bool", "'and'").fn
            b = self.need(self.not_expr(), "bool", "'and'").fn
            left = _Node("bool", _and(a, b), op.offset)
        return left

    def not_expr(self) -> _Node:
        if self.at("not"):
            op = self.take()
            inner = self.need(self.not_expr(), "bool", "'not'").fn
            return _Node("bool", lambda env: float(not inner(env)), op.offset)
        return self.comparison()

    def comparison(self) -> _Node:
        left = self.sum()
        token = self.tok
        if token.kind == "op" and token.text in _COMPARISONS:
            self.take()
            compare = _COMPARISONS[token.text]
            a = self.need(left, "num", f"{token.text!r}").fn
            b = self.need(self.sum(), "num", f"{token.text!r}").fn
            if self.tok.kind == "op" and self.tok.text in _COMPARISONS:
                raise ExpressionError(
                    "chained comparisons are not allowed; use 'and'", self.tok.offset
                )
            return _Node("bool", lambda env: float(compare(a(env), b(env))), left.offset)
        return left

    def sum(self) -> _Node:
        left = self.product()
        while self.tok.kind == "op" and self.tok.text in "+-":
            op = self.take()
            a = self.need(left, "num", f"{op.text!r}").fn
            b = self.need(self.product(), "num", f"{op.text!r}").fn
            fn: Evaluator = _add(a, b) if op.text == "+" else _sub(a, b)
            left = _Node("num", fn, left.offset)
        return left

    def product(self) -> _Node:
        left = self.unary()
        while self.tok.kind == "op" and self.tok.text in "*/":
            op = self.take()
            a = self.need(left, "num", f"{op.text!r}").fn
            b = self.need(self.unary(), "num", f"{op.text!r}").fn
            fn: Evaluator = _mul(a, b) if op.text == "*" else _div(a, b)
            left = _Node("num", fn, left.offset)
        return left

    def unary(self) -> _Node:
        if self.at("-"):
            op = self.take()
            inner = self.need(self.unary(), "num", "'-'").fn
            return _Node("num", lambda env: -inner(env), op.offset)
        return self.primary()

    def primary(self) -> _Node:
        token = self.tok
        if token.kind == "num":
            self.take()
            value = token.value
            return _Node("num", lambda env: value, token.offset)
        if token.kind == "op" and token.text == "(":
            self.take()
            inner = self.expr()
            self.expect(")")
            return _Node(inner.kind, inner.fn, token.offset)
        if token.kind != "name":
            raise ExpressionError(
                f"expected a number, a signal or '(', got {self.describe(token)}", token.offset
            )
        self.take()
        word = token.text
        if word == "true":
            return _Node("bool", lambda env: 1.0, token.offset)
        if word == "false":
            return _Node("bool", lambda env: 0.0, token.offset)
        if word == "time":
            return _Node("num", lambda env: env.time, token.offset)
        if word == "time_in_state":
            return _Node("num", lambda env: env.time_in_state, token.offset)
        if word == "abs":
            self.expect("(")
            argument = self.need(self.sum(), "num", "abs()").fn
            self.expect(")")
            return _Node("num", lambda env: abs(argument(env)), token.offset)
        if word in SIGNALS:
            self.expect("(")
            ref_offset = self.tok.offset
            name = self.ref()
            self.expect(")")
            self.refs.append(SignalRef(word, name, ref_offset))
            kind = word
            return _Node("num", lambda env: env.signal(kind, name), token.offset)
        known = ", ".join([*SIGNALS, "abs", "time", "time_in_state", "true", "false"])
        raise ExpressionError(f"unknown name {word!r} (known: {known})", token.offset)

    def ref(self) -> str:
        parts: list[str] = []
        while True:
            token = self.tok
            if token.kind != "name" or token.text in _KEYWORDS:
                raise ExpressionError(
                    f"expected a name such as CC_x or VKC_a.d, got {self.describe(token)}",
                    token.offset,
                )
            self.take()
            parts.append(token.text)
            if not self.at("."):
                return ".".join(parts)
            self.take()


def _or(a: Evaluator, b: Evaluator) -> Evaluator:
    return lambda env: float(bool(a(env)) or bool(b(env)))


def _and(a: Evaluator, b: Evaluator) -> Evaluator:
    return lambda env: float(bool(a(env)) and bool(b(env)))


def _add(a: Evaluator, b: Evaluator) -> Evaluator:
    return lambda env: a(env) + b(env)


def _sub(a: Evaluator, b: Evaluator) -> Evaluator:
    return lambda env: a(env) - b(env)


def _mul(a: Evaluator, b: Evaluator) -> Evaluator:
    return lambda env: a(env) * b(env)


def _div(a: Evaluator, b: Evaluator) -> Evaluator:
    def divide(env: Env) -> float:
        denominator = b(env)
        return a(env) / denominator if denominator != 0.0 else math.copysign(math.inf, a(env))

    return divide


def parse_condition(text: str, *, allow_for: bool = False) -> Condition:
    """Parse a boolean condition (``allow_for``: accept a trailing ``for 0.5 s``).

    Raises:
        ExpressionError: with the 0-based ``offset`` of the problem in ``text``.
    """
    if not isinstance(text, str):
        raise ExpressionError(f"a condition must be a string, got {text!r}", 0)
    if not text.strip():
        raise ExpressionError("empty condition", 0)
    parser = _Parser(text)
    node = parser.expr()
    duration = 0.0
    if parser.at("for"):
        for_token = parser.take()
        if not allow_for:
            raise ExpressionError("'for <duration>' is only allowed in monitors", for_token.offset)
        number = parser.tok
        if number.kind != "num":
            raise ExpressionError(
                f"expected a duration after 'for', got {parser.describe(number)}", number.offset
            )
        parser.take()
        duration = number.value
        if parser.at("s"):
            parser.take()
        elif parser.at("ms"):
            parser.take()
            duration /= 1000.0
    if parser.tok.kind != "end":
        raise ExpressionError(
            f"unexpected {parser.describe(parser.tok)} after the condition", parser.tok.offset
        )
    if node.kind != "bool":
        raise ExpressionError(
            "the expression is a number, not a condition (compare it: error(CC) < 0.001)", 0
        )
    fn = node.fn

    def evaluate(env: Env) -> bool:
        return bool(fn(env))

    return Condition(text, evaluate, duration, tuple(parser.refs))
