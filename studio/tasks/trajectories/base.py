"""The trajectory generator contract and the checks every generator's constructor uses.

A generator is a pure function of the time ``t`` [s] since it was started; the
constraint-controller owns the clock (start, stop, hold). Outputs are in the SI units of the
constraint-controller's outputs (m for distances and positions, rad for angles).

All generators validate their inputs in the constructor (raising :class:`ValueError` with a
message naming the offending argument) and precompute everything :meth:`sample` needs, because
:meth:`sample` runs in the 500 Hz control tick. Every array :meth:`sample` returns is a new
float64 array the caller may keep or modify. :meth:`sample` raises :class:`ValueError` for a
negative or non-finite ``t``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

__all__ = ["FloatArray", "TrajectoryGenerator", "as_positive", "as_scalar", "as_vector",
           "check_time"]


class TrajectoryGenerator(ABC):
    """Produces ``(yd, ẏd)`` of a fixed dimension as a function of time."""

    #: Name used in project files (``setpoint``, ``line``, ...).
    kind: str = ""

    @property
    @abstractmethod
    def dimension(self) -> int:
        """Number of outputs m the generator produces."""

    @abstractmethod
    def sample(self, t: float) -> tuple[FloatArray, FloatArray]:
        """Return ``(yd, ẏd)``, each of shape (m,), at time ``t`` [s] since start (t ≥ 0)."""


# --------------------------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------------------------


def check_time(t: float) -> None:
    """Raise unless ``0 ≤ t < ∞`` (also rejects NaN)."""
    if not 0.0 <= t < math.inf:
        raise ValueError(f"sample time t must be finite and >= 0 s, got {t!r}")


def as_vector(name: str, value: ArrayLike, dimension: int | None = None) -> FloatArray:
    """Return ``value`` as a new, finite, non-empty 1-D float64 array."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a vector of numbers, got {value!r}") from exc
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D vector, got shape {arr.shape}")
    if dimension is not None and arr.size != dimension:
        raise ValueError(f"{name} must have {dimension} entries, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must contain only finite numbers, got {arr.tolist()}")
    return arr


def as_scalar(name: str, value: float) -> float:
    """Return ``value`` as a finite float."""
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(x):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return x


def as_positive(name: str, value: float) -> float:
    """Return ``value`` as a finite float > 0."""
    x = as_scalar(name, value)
    if x <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return x
