"""Bounds of the project format's values: names, numbers and sizes a project may hold.

The schema (:mod:`studio.project.schema`) builds its fields from these types, so a project
file, a JSON body of the API and a Lua import are refused alike (a one-line message at the
field) when a value is beyond what the engine can run:

* names (robots, objects, frames, VKCs, CCs, tasks, outputs): 1 to :data:`MAX_NAME_CHARS`
  printable characters (no NUL, no control characters, no line breaks);
* other text (descriptions, paths): at most :data:`MAX_TEXT_CHARS` characters;
* numbers: finite; gains and weights ``0 ≤ v ≤`` :data:`MAX_GAIN`; the rate
  ``0 < rate_hz ≤`` :data:`MAX_RATE_HZ`; other reals ``|v| ≤`` :data:`MAX_MAGNITUDE`;
* lists of elements at most :data:`MAX_ITEMS` long, lists of numbers :data:`MAX_VALUES`:
  :class:`AtMost`, the one rule for the length of a list or mapping a file or a request
  sends, refuses a longer one *before* its entries are validated (pydantic's own
  ``max_length`` validates every entry first: a second for a million numbers), with a
  short message (``at most 1000 values, got 1000000``);
* free-form mappings (trajectories, chain parameters, solver options): every number
  inside finite and within :data:`MAX_MAGNITUDE`, every text within :data:`MAX_TEXT_CHARS`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, Any

from pydantic import (
    AfterValidator,
    Field,
    GetCoreSchemaHandler,
    GetJsonSchemaHandler,
    StringConstraints,
)
from pydantic.json_schema import JsonSchemaValue
from pydantic_core import core_schema

#: Characters of a name.
MAX_NAME_CHARS = 128
#: Characters of any other text value.
MAX_TEXT_CHARS = 10_000
#: Largest gain or weight (kp [1/s], Wy).
MAX_GAIN = 1e6
#: Largest control rate [Hz].
MAX_RATE_HZ = 100_000.0
#: Largest magnitude of any other number (metres, radians, seconds, parameters).
MAX_MAGNITUDE = 1e9
#: Elements of one list (robots, CCs, outputs, ...).
MAX_ITEMS = 1000
#: Numbers of one list (joint positions, waypoints).
MAX_VALUES = 10_000


@dataclass(frozen=True)
class AtMost:
    """``Annotated`` marker: a list or mapping of at most ``limit`` entries.

    The length is checked on the raw input, before pydantic validates a single entry, so a
    list of a million numbers costs a ``len``; the JSON Schema shows the limit
    (``maxItems``, ``maxProperties``). On a union (``Gain | list[Gain]``) it applies to
    whichever member is a list or mapping.
    """

    limit: int

    def check(self, value: Any) -> Any:
        """``value`` if it is no list or mapping, or one within the limit."""
        if isinstance(value, list | tuple | Mapping) and len(value) > self.limit:
            kind = "entries" if isinstance(value, Mapping) else "values"
            raise ValueError(f"at most {self.limit} {kind}, got {len(value)}")
        return value

    def __get_pydantic_core_schema__(
        self, source: Any, handler: GetCoreSchemaHandler
    ) -> core_schema.CoreSchema:
        return core_schema.no_info_before_validator_function(self.check, handler(source))

    def __get_pydantic_json_schema__(
        self, schema: core_schema.CoreSchema, handler: GetJsonSchemaHandler
    ) -> JsonSchemaValue:
        json_schema = handler(schema)
        for part in (json_schema, *json_schema.get("anyOf", ())):
            if part.get("type") == "array":
                part.setdefault("maxItems", self.limit)
            elif part.get("type") == "object":
                part.setdefault("maxProperties", self.limit)
        return json_schema


def printable_name(value: str) -> str:
    """``value`` if it is printable (no NUL, control character or line break)."""
    if not value.isprintable():
        bad = next(c for c in value if not c.isprintable())
        raise ValueError(f"names must be printable (found {bad!r})")
    return value


def bounded_data(value: Any) -> Any:
    """``value`` if every number inside is finite and within :data:`MAX_MAGNITUDE` and every
    text within :data:`MAX_TEXT_CHARS` (for free-form mappings such as a trajectory)."""
    stack = [value]
    while stack:
        item = stack.pop()
        if isinstance(item, bool) or item is None:
            continue
        if isinstance(item, int | float):
            # an int is compared exactly: math.isfinite(10**400) would overflow
            if isinstance(item, int) and abs(item) > MAX_MAGNITUDE:
                digits = int(item.bit_length() * math.log10(2)) + 1  # str() may refuse
                raise ValueError(f"numbers must be within ±{MAX_MAGNITUDE:g}, got an integer "
                                 f"of about {digits} digits")
            if not math.isfinite(item) or abs(item) > MAX_MAGNITUDE:
                raise ValueError(f"numbers must be finite and within ±{MAX_MAGNITUDE:g}, "
                                 f"got {item!r:.40}")
        elif isinstance(item, str):
            if len(item) > MAX_TEXT_CHARS:
                raise ValueError(f"text longer than {MAX_TEXT_CHARS} characters")
        elif isinstance(item, Mapping):
            if len(item) > MAX_VALUES:
                raise ValueError(f"more than {MAX_VALUES} entries")
            stack.extend(item.keys())
            stack.extend(item.values())
        elif isinstance(item, list | tuple):
            if len(item) > MAX_VALUES:
                raise ValueError(f"more than {MAX_VALUES} values")
            stack.extend(item)
    return value


def check_gain(value: float) -> None:
    """Raise ``ValueError`` unless ``0 ≤ value ≤ MAX_GAIN`` (finite)."""
    if math.isnan(value):
        raise ValueError("must be a number, not NaN")
    if math.isinf(value):
        raise ValueError("must be finite, not infinite")
    if value < 0:
        raise ValueError(f"must not be negative, got {value}")
    if value > MAX_GAIN:
        raise ValueError(f"must be at most {MAX_GAIN:g}, got {value:g}")


#: A name: 1..MAX_NAME_CHARS printable characters.
Name = Annotated[
    str, StringConstraints(min_length=1, max_length=MAX_NAME_CHARS), AfterValidator(printable_name)
]
#: A finite real of at most MAX_MAGNITUDE.
Real = Annotated[float, Field(allow_inf_nan=False, ge=-MAX_MAGNITUDE, le=MAX_MAGNITUDE)]
#: A gain or weight.
Gain = Annotated[float, Field(allow_inf_nan=False, ge=0, le=MAX_GAIN)]
#: Free-form data (a trajectory spec, chain parameters, solver options).
Data = Annotated[dict[str, Any], AtMost(MAX_ITEMS), AfterValidator(bounded_data)]
#: At most MAX_ITEMS entries (elements, outputs, joints), checked before any is validated.
FEW = AtMost(MAX_ITEMS)
#: At most MAX_VALUES entries (numbers of one list), checked before any is validated.
MANY = AtMost(MAX_VALUES)
#: One gain for every output, or one per output.
Gains = Annotated[Gain | list[Gain], FEW]

__all__ = [
    "FEW",
    "MANY",
    "MAX_GAIN",
    "MAX_ITEMS",
    "MAX_MAGNITUDE",
    "MAX_NAME_CHARS",
    "MAX_RATE_HZ",
    "MAX_TEXT_CHARS",
    "MAX_VALUES",
    "AtMost",
    "Data",
    "Gain",
    "Gains",
    "Name",
    "Real",
    "bounded_data",
    "check_gain",
    "printable_name",
]
