"""The trajectory part of the project file format: :func:`trajectory_from_spec` builds a
generator from a plain mapping as read from a project file; :data:`TRAJECTORY_KINDS` lists
the ``type`` names it accepts."""

from __future__ import annotations

import numbers
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from studio.tasks.trajectories.base import FloatArray, TrajectoryGenerator
from studio.tasks.trajectories.generators import Line, Setpoint, TrapezoidalPointToPoint
from studio.tasks.trajectories.paths import Circle, Polygon, Sine, square
from studio.tasks.trajectories.splines import CubicSpline, MinimumJerk

__all__ = ["TRAJECTORY_KINDS", "trajectory_from_spec", "trajectory_keys"]


class _SpecError(ValueError):
    """A spec error whose message already names the trajectory type."""


class _SpecReader:
    """Reads and checks the values of one trajectory spec."""

    def __init__(self, kind: str, spec: Mapping[str, object], dimension: int) -> None:
        self.kind = kind
        self.spec = spec
        self.dimension = dimension

    def error(self, message: str) -> _SpecError:
        return _SpecError(f"trajectory {self.kind!r}: {message}")

    def _array(self, key: str) -> FloatArray:
        value = self.spec[key]
        if isinstance(value, str | bytes) or value is None:
            raise self.error(f"{key!r} must be a list of numbers, got {value!r}")
        try:
            return np.array(value, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise self.error(f"{key!r} must be a list of numbers, got {value!r}") from exc

    def vector(self, key: str) -> FloatArray:
        arr = self._array(key)
        if arr.ndim != 1 or arr.size != self.dimension:
            raise self.error(
                f"{key!r} must be a list of {self.dimension} numbers (one per output of the "
                f"constraint-controller), got shape {arr.shape}"
            )
        return arr

    def vector_or_scalar(self, key: str, default: float) -> FloatArray | float:
        if key not in self.spec or self.spec[key] is None:
            return default
        if isinstance(self.spec[key], numbers.Real):
            return self.scalar(key)
        return self.vector(key)

    def points(self, key: str) -> FloatArray:
        arr = self._array(key)
        if arr.ndim != 2 or arr.shape[1] != self.dimension:
            raise self.error(
                f"{key!r} must be a list of points with {self.dimension} numbers each (one per "
                f"output of the constraint-controller), got shape {arr.shape}"
            )
        return arr

    def scalar(self, key: str) -> float:
        value = self.spec[key]
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise self.error(f"{key!r} must be a number, got {value!r}")
        return float(value)

    def optional_scalar(self, key: str, default: float) -> float:
        if key not in self.spec or self.spec[key] is None:
            return default
        return self.scalar(key)

    def nullable_scalar(self, key: str) -> float | None:
        if key not in self.spec or self.spec[key] is None:
            return None
        return self.scalar(key)

    def string(self, key: str, default: str) -> str:
        if key not in self.spec:
            return default
        value = self.spec[key]
        if not isinstance(value, str):
            raise self.error(f"{key!r} must be a string, got {value!r}")
        return value


@dataclass(frozen=True)
class _SpecFormat:
    required: tuple[str, ...]
    optional: tuple[str, ...]
    build: Callable[[_SpecReader], TrajectoryGenerator]


def _build_circle(r: _SpecReader) -> TrajectoryGenerator:
    return Circle(
        r.vector("center"),
        r.vector("u"),
        r.vector("v"),
        r.scalar("radius"),
        r.scalar("speed"),
        phase=r.optional_scalar("phase", 0.0),
        ramp_time=r.optional_scalar("ramp_time", 0.0),
    )


_SPEC_FORMATS: dict[str, _SpecFormat] = {
    "setpoint": _SpecFormat(("value",), (), lambda r: Setpoint(r.vector("value"))),
    "trapezoidal": _SpecFormat(
        ("start", "goal", "max_velocity", "max_acceleration"),
        (),
        lambda r: TrapezoidalPointToPoint(
            r.vector("start"),
            r.vector("goal"),
            r.scalar("max_velocity"),
            r.scalar("max_acceleration"),
        ),
    ),
    "line": _SpecFormat(
        ("start", "end", "speed"),
        ("acceleration", "repeat"),
        lambda r: Line(
            r.vector("start"),
            r.vector("end"),
            r.scalar("speed"),
            acceleration=r.nullable_scalar("acceleration"),
            repeat=r.string("repeat", "once"),
        ),
    ),
    "circle": _SpecFormat(
        ("center", "u", "v", "radius", "speed"), ("phase", "ramp_time"), _build_circle
    ),
    "square": _SpecFormat(
        ("center", "side", "u", "v", "speed"),
        (),
        lambda r: square(
            r.vector("center"), r.scalar("side"), r.vector("u"), r.vector("v"), r.scalar("speed")
        ),
    ),
    "polygon": _SpecFormat(
        ("vertices", "speed"),
        (),
        lambda r: Polygon(r.points("vertices"), r.scalar("speed")),
    ),
    "sine": _SpecFormat(
        ("offset", "amplitude", "frequency"),
        ("phase",),
        lambda r: Sine(
            r.vector("offset"),
            r.vector("amplitude"),
            r.scalar("frequency"),
            phase=r.vector_or_scalar("phase", 0.0),
        ),
    ),
    "spline": _SpecFormat(
        ("waypoints", "speed"),
        (),
        lambda r: CubicSpline(r.points("waypoints"), r.scalar("speed")),
    ),
    "minimum_jerk": _SpecFormat(
        ("start", "goal"),
        ("duration", "max_velocity"),
        lambda r: MinimumJerk(
            r.vector("start"),
            r.vector("goal"),
            r.nullable_scalar("duration"),
            max_velocity=r.nullable_scalar("max_velocity"),
        ),
    ),
}

#: The ``type`` names accepted by :func:`trajectory_from_spec`.
TRAJECTORY_KINDS: tuple[str, ...] = tuple(_SPEC_FORMATS)


def trajectory_keys() -> dict[str, dict[str, list[str]]]:
    """Per trajectory ``type`` its ``required`` and ``optional`` keys."""
    return {
        kind: {"required": list(spec.required), "optional": list(spec.optional)}
        for kind, spec in _SPEC_FORMATS.items()
    }


def trajectory_from_spec(spec: Mapping[str, object], dimension: int) -> TrajectoryGenerator:
    """Build a trajectory generator from a project-file mapping.

    ``spec["type"]`` is one of :data:`TRAJECTORY_KINDS`; the other keys are the constructor
    arguments of that generator, spelt exactly as in Python (``max_velocity``, ``ramp_time``,
    ...). Vectors are lists of numbers, polygon ``vertices`` a list of such lists. Example::

        {"type": "line", "start": [0, 0, 0], "end": [0.1, 0, 0], "speed": 0.05,
         "repeat": "back_and_forth"}

    Args:
        spec: The mapping, e.g. as loaded from YAML.
        dimension: Number of outputs m of the constraint-controller the trajectory feeds;
            every vector must have m entries.

    Returns:
        The generator, whose ``dimension`` equals ``dimension``.

    Raises:
        ValueError: For a non-mapping spec, a missing or unknown ``type``, missing or unknown
            keys, wrongly sized or typed values, or values the constructor rejects; the
            message names the type and the offending key.
    """
    if isinstance(dimension, bool) or not isinstance(dimension, int) or dimension < 1:
        raise ValueError(f"dimension must be a positive integer, got {dimension!r}")
    if not isinstance(spec, Mapping):
        raise ValueError(f"trajectory spec must be a mapping, got {type(spec).__name__}")
    if "type" not in spec:
        raise ValueError(f"trajectory spec is missing the key 'type' (one of {TRAJECTORY_KINDS})")
    kind = spec["type"]
    if not isinstance(kind, str) or kind not in _SPEC_FORMATS:
        raise ValueError(f"unknown trajectory type {kind!r}; expected one of {TRAJECTORY_KINDS}")
    fmt = _SPEC_FORMATS[kind]
    missing = [key for key in fmt.required if key not in spec]
    if missing:
        names = ", ".join(repr(key) for key in missing)
        raise ValueError(f"trajectory {kind!r}: missing key(s) {names}")
    allowed = {"type", *fmt.required, *fmt.optional}
    unknown = sorted(str(key) for key in spec if key not in allowed)
    if unknown:
        names = ", ".join(repr(key) for key in unknown)
        raise ValueError(
            f"trajectory {kind!r}: unknown key(s) {names}; allowed keys are "
            f"{', '.join(repr(key) for key in (*fmt.required, *fmt.optional))}"
        )
    reader = _SpecReader(kind, spec, dimension)
    try:
        generator = fmt.build(reader)
    except _SpecError:
        raise
    except ValueError as exc:
        raise ValueError(f"trajectory {kind!r}: {exc}") from exc
    if generator.dimension != dimension:
        raise ValueError(
            f"trajectory {kind!r}: produces {generator.dimension} outputs, expected {dimension}"
        )
    return generator
