"""Trajectory generators: desired outputs ``yd(t)`` and their velocities ``ẏd(t)``.

A generator is a pure function of the time ``t`` [s] since it was started; the
constraint-controller owns the clock (start, stop, hold). Outputs are in the SI units of the
constraint-controller's outputs (m for distances and positions, rad for angles).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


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
