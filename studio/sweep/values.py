"""The values of a swept parameter: ``NAME=VALUES`` of ``itasc-studio sweep --param``.

``VALUES`` is one of

* a list ``2,5,10`` (numbers, ``true``/``false`` or words such as ``wdls``);
* a linear range ``lo:hi:n`` (``n`` values from ``lo`` to ``hi``, both included) or a
  logarithmic one ``lo:hi:n:log`` (``lo``, ``hi`` > 0, equal ratios);
* a distribution ``normal(mu,sigma)`` or ``uniform(lo,hi)``, drawn ``--samples`` times.

Lists and ranges form a grid; the distributions are drawn jointly per sample (one numpy
generator seeded with ``--seed``, the parameters in the order given), and every grid point
is run with every sample.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from studio.project.bounds import MAX_VALUES
from studio.sweep.paths import ParameterError

__all__ = ["Distribution", "ParameterValues", "parse_assignment", "parse_values"]

Scalar = float | int | bool | str


@dataclass(frozen=True)
class Distribution:
    """A random draw: ``normal(mu, sigma)`` (σ ≥ 0) or ``uniform(lo, hi)`` (lo < hi)."""

    kind: Literal["normal", "uniform"]
    a: float
    b: float

    def draw(self, rng: np.random.Generator, n: int) -> list[float]:
        """``n`` draws."""
        if self.kind == "normal":
            return [float(v) for v in rng.normal(self.a, self.b, n)]
        return [float(v) for v in rng.uniform(self.a, self.b, n)]

    def __str__(self) -> str:
        return f"{self.kind}({self.a:g},{self.b:g})"


@dataclass(frozen=True)
class ParameterValues:
    """What ``--param NAME=VALUES`` asks for: fixed values (a grid axis) or a distribution."""

    name: str
    text: str
    values: tuple[Scalar, ...] = ()
    distribution: Distribution | None = None


_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_DISTRIBUTION = re.compile(rf"(normal|uniform)\(\s*({_NUMBER})\s*,\s*({_NUMBER})\s*\)")


def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ParameterError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ParameterError(f"{what}: {text!r} is not a finite number")
    return value


def _scalar(text: str, like: Any, what: str) -> Scalar:
    """A list entry, typed after the value it replaces (a bool, a number or a word)."""
    word = text.strip()
    if not word:
        raise ParameterError(f"{what}: an empty value in the list")
    if isinstance(like, bool):
        if word.lower() not in ("true", "false"):
            raise ParameterError(f"{what}: {word!r} is not true or false")
        return word.lower() == "true"
    if isinstance(like, str):
        return word
    value = _number(word, what)
    if isinstance(like, int) and value.is_integer():
        return int(value)
    return value


def _range(text: str, what: str) -> tuple[float, ...]:
    parts = text.split(":")
    log = len(parts) == 4 and parts[3].strip() == "log"
    if len(parts) not in (3, 4) or (len(parts) == 4 and not log):
        raise ParameterError(f"{what}: a range is lo:hi:n or lo:hi:n:log, got {text!r}")
    low, high = (_number(p, what) for p in parts[:2])
    try:
        count = int(parts[2])
    except ValueError:
        raise ParameterError(f"{what}: the n of {text!r} is not a whole number") from None
    if count < 1:
        raise ParameterError(f"{what}: the range {text!r} is empty (n = {count})")
    if count > MAX_VALUES:
        raise ParameterError(f"{what}: a range of at most {MAX_VALUES} values, got n = {count}")
    if count == 1 and low != high:
        raise ParameterError(f"{what}: one value cannot span {low:g}..{high:g} (n = 1)")
    if log:
        if low <= 0 or high <= 0:
            raise ParameterError(f"{what}: a log range needs lo, hi > 0, got {text!r}")
        return tuple(float(v) for v in np.geomspace(low, high, count))
    return tuple(float(v) for v in np.linspace(low, high, count))


def parse_values(name: str, text: str, like: Any) -> ParameterValues:
    """Parse ``VALUES`` for the parameter ``name`` whose current value is ``like``.

    Raises:
        ParameterError: malformed, empty, or a range/distribution of a non-numeric value.
    """
    what = f"--param {name}={text}"
    body = text.strip()
    numeric = like is None or (isinstance(like, int | float) and not isinstance(like, bool))
    if body.startswith(("normal", "uniform")):
        match = _DISTRIBUTION.fullmatch(body.replace(" ", ""))
        if match is None:
            raise ParameterError(
                f"{what}: a distribution is normal(mu,sigma) or uniform(lo,hi) with numbers"
            )
        if not numeric:
            raise ParameterError(f"{what}: {name} is not a number ({like!r}): list its values")
        kind = match.group(1)
        a, b = float(match.group(2)), float(match.group(3))
        if kind == "normal" and b < 0:
            raise ParameterError(f"{what}: sigma must be ≥ 0, got {b:g}")
        if kind == "uniform" and not a < b:
            raise ParameterError(f"{what}: uniform(lo,hi) needs lo < hi, got {a:g}, {b:g}")
        return ParameterValues(name, text, distribution=Distribution(kind, a, b))  # type: ignore[arg-type]
    if ":" in body:
        if not numeric:
            raise ParameterError(f"{what}: {name} is not a number ({like!r}): list its values")
        values: tuple[Scalar, ...] = _range(body, what)
        if isinstance(like, int):
            values = tuple(int(v) if float(v).is_integer() else v for v in values)
        return ParameterValues(name, text, values=values)
    if not body:
        raise ParameterError(f"{what}: no values")
    entries = tuple(_scalar(entry, like, what) for entry in body.split(","))
    return ParameterValues(name, text, values=entries)


def parse_assignment(text: str) -> tuple[str, str]:
    """Split ``NAME=VALUES``."""
    name, equals, values = text.partition("=")
    if not equals or not name.strip():
        raise ParameterError(f"--param {text!r}: expected NAME=VALUES, e.g. CC_TraceLine.kp=1,3,10")
    return name.strip(), values
