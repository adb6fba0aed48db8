"""Trajectory generators: desired outputs ``yd(t)`` and their velocities ``ẏd(t)``.

The contract and its input checks are in :mod:`.base`; the classic generators in
:mod:`.generators` (setpoint, trapezoidal, line) and :mod:`.paths` (circle, polygon/square,
sine); the cubic spline
through waypoints and the minimum-jerk motion in :mod:`.splines`; the project-file reader
(:func:`trajectory_from_spec`, :data:`TRAJECTORY_KINDS`) in :mod:`.spec`. Everything is
importable from here.
"""

from studio.tasks.trajectories.base import FloatArray, TrajectoryGenerator
from studio.tasks.trajectories.generators import Line, Setpoint, TrapezoidalPointToPoint
from studio.tasks.trajectories.paths import Circle, Polygon, Sine, square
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
