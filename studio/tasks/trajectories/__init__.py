"""Trajectory generators: desired outputs ``yd(t)`` and their velocities ``ẏd(t)``.

The contract and its input checks are in :mod:`.base`; the classic generators (setpoint,
trapezoidal, line, circle, polygon/square, sine) in :mod:`.generators`; the cubic spline
through waypoints and the minimum-jerk motion in :mod:`.splines`; the project-file reader
(:func:`trajectory_from_spec`, :data:`TRAJECTORY_KINDS`) in :mod:`.spec`. Everything is
importable from here.
"""

from studio.tasks.trajectories.base import FloatArray, TrajectoryGenerator
from studio.tasks.trajectories.generators import (
    Circle,
    Line,
    Polygon,
    Setpoint,
    Sine,
    TrapezoidalPointToPoint,
    square,
)
from studio.tasks.trajectories.spec import TRAJECTORY_KINDS, trajectory_from_spec
from studio.tasks.trajectories.splines import CubicSpline, MinimumJerk

__all__ = [
    "TRAJECTORY_KINDS",
    "Circle",
    "CubicSpline",
    "FloatArray",
    "Line",
    "MinimumJerk",
    "Polygon",
    "Setpoint",
    "Sine",
    "TrajectoryGenerator",
    "TrapezoidalPointToPoint",
    "square",
    "trajectory_from_spec",
]
