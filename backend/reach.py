"""The start pose's reachability check: does every active CC reach its target from the
robots' start pose ``q`` of a draft?

The draft is built as a separate application (the session is not touched) and run
off-line, without skills, for a short simulated time ``T`` (default 2 s). For each active
constraint-controller the check reports the error ``e = yd − y`` after the first tick and
at ``T``, per unit: the largest ``|e_i|`` over the outputs in metres and over those in
radians. A CC *reaches* its target when at ``T`` both are within the tolerances (5 mm,
0.05 rad); with a moving trajectory this means it tracks it. The control law drives the
error down as ``exp(−Kp t)`` while the robot can follow, so a CC that is still off after
``T`` is out of reach, fighting a higher priority or held at a joint limit (or has a very
small Kp). The start pose asked for is also checked against the joint position limits
(the simulation would clip it).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from studio.project.io import build_application
from studio.project.schema import ProjectSpec

#: Errors [m] and [rad] within which a CC counts as on target.
TOLERANCE = {"m": 0.005, "rad": 0.05}
#: Simulated time [s] the check runs for.
DEFAULT_SECONDS = 2.0
MAX_SECONDS = 10.0


@dataclass
class TaskReach:
    """One CC's errors at the start and at the end of the check (largest |e_i| per unit)."""

    name: str
    active: bool
    start: dict[str, float] = field(default_factory=dict)
    end: dict[str, float] = field(default_factory=dict)
    reached: bool = True


@dataclass
class ReachReport:
    """The check's result: per CC, and the joints outside their limits at the start."""

    seconds: float
    tasks: list[TaskReach]
    outside_limits: list[str]

    @property
    def reachable(self) -> bool:
        """Every active CC reached its target and the start pose is within the limits."""
        return not self.outside_limits and all(t.reached for t in self.tasks if t.active)


def _largest(error: np.ndarray, units: list[str]) -> dict[str, float]:
    out: dict[str, float] = {}
    for value, unit in zip(np.abs(error), units, strict=True):
        out[unit] = max(out.get(unit, 0.0), float(value))
    return out


def check_reach(
    spec: ProjectSpec, project_dir: Path, seconds: float = DEFAULT_SECONDS
) -> ReachReport:
    """Run ``spec`` off-line for ``seconds`` from its start pose (see the module docstring).

    Raises:
        ProjectError: the draft does not build.
    """
    app = build_application(spec, project_dir)
    outside: list[str] = []
    for robot_spec in spec.robots:  # the requested start pose (the simulation clips it)
        robot = app.scene.robots.get(robot_spec.name)
        if robot is None or robot_spec.q is None:
            continue
        for i, (joint, value) in enumerate(zip(robot.joint_names, robot_spec.q, strict=False)):
            if value < robot.lower[i] - 1e-9 or value > robot.upper[i] + 1e-9:
                outside.append(f"{robot.name}.{joint}")
    ccs = list(app.ccs.values())
    units = {cc.name: cc.output_units for cc in ccs}
    ticks = max(1, round(seconds / app.dt))
    first: dict[str, dict[str, float]] = {}
    for tick in range(ticks):
        app.tick()
        if tick == 0:
            first = {cc.name: _largest(cc.error, units[cc.name]) for cc in ccs}
    tasks: list[TaskReach] = []
    for cc in ccs:
        end = _largest(cc.error, units[cc.name])
        reached = all(value <= TOLERANCE[unit] for unit, value in end.items())
        tasks.append(TaskReach(cc.name, bool(cc.active), first.get(cc.name, {}), end, reached))
    return ReachReport(seconds=ticks * app.dt, tasks=tasks, outside_limits=outside)
