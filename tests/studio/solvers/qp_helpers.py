"""Shared helpers of the QP solver tests: random levels and a Panda tracking random targets.

(A plain module, not a conftest: the test directories are not packages, and other
conftest modules of the suite would shadow ``import conftest``.)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from studio.scene.robot import Robot
from studio.solvers.base import PrioritySolver
from studio.solvers.levels import PriorityLevel
from studio.solvers.limits import JointLimits

FloatArray = NDArray[np.float64]


def random_level(
    rng: np.random.Generator, m: int, n: int, *, weights: bool = True
) -> PriorityLevel:
    """A well-conditioned random equality level (m × n) with weights in [0.2, 5]."""
    wy = rng.uniform(0.2, 5.0, m) if weights else np.ones(m)
    return PriorityLevel(A=rng.standard_normal((m, n)), ydot=rng.standard_normal(m), wy=wy)


@dataclass
class PandaRunStats:
    """What a run of :func:`run_panda` saw."""

    ticks: int = 0
    max_position_violation: float = 0.0  # [rad] beyond the URDF position limits
    max_velocity_violation: float = 0.0  # [rad/s] beyond the URDF velocity limits
    max_bound_violation: float = 0.0  # [rad/s] beyond the JointLimits velocity bounds
    ticks_at_velocity_limit: int = 0
    ticks_in_margin: int = 0  # some joint within 0.03 rad of a position limit
    non_finite: int = 0
    slack_ticks: int = 0
    statuses: set[str] = field(default_factory=set)


class PandaTracker:
    """The Panda's hand tracking random (often unreachable) targets at 500 Hz."""

    def __init__(self, split: bool) -> None:
        self.robot = Robot.from_model_name("Robot", "panda")
        model = self.robot.model
        self.model = model
        self.data = model.createData()
        self.frame = int(model.getFrameId("panda_hand"))
        self.n = int(model.nv)
        self.limits = JointLimits(self.robot.lower, self.robot.upper, self.robot.velocity_limit)
        self.split = split
        n = self.n
        if split:
            self.levels = [
                PriorityLevel(np.zeros((3, n)), np.zeros(3), np.ones(3)),
                PriorityLevel(np.zeros((3, n)), np.zeros(3), np.ones(3)),
            ]
        else:
            self.levels = [
                PriorityLevel(np.zeros((6, n)), np.zeros(6), np.ones(6)),
                PriorityLevel(np.eye(n), np.zeros(n), np.full(n, 1e-3)),
            ]

    def run(self, solver: PrioritySolver, ticks: int, seed: int) -> PandaRunStats:
        rng = np.random.default_rng(seed)
        robot = self.robot
        q = robot.home.copy()
        dt = 1.0 / 500.0
        stats = PandaRunStats()
        goal = pin.SE3.Identity()
        for tick in range(ticks):
            if tick % 200 == 0:  # a new random target, up to 1.2 m from the base
                goal = pin.SE3(pin.exp3(rng.uniform(-np.pi, np.pi, 3)), rng.uniform(-1.2, 1.2, 3))
            pin.computeJointJacobians(self.model, self.data, q)
            pin.updateFramePlacements(self.model, self.data)
            J = pin.getFrameJacobian(self.model, self.data, self.frame, pin.LOCAL_WORLD_ALIGNED)
            pose = self.data.oMf[self.frame]
            e_pos = 10.0 * (goal.translation - pose.translation)
            e_rot = 10.0 * pin.log3(goal.rotation @ pose.rotation.T)
            if self.split:
                self.levels[0].A[:] = J[:3]
                self.levels[0].ydot[:] = e_pos
                self.levels[1].A[:] = J[3:]
                self.levels[1].ydot[:] = e_rot
            else:
                self.levels[0].A[:] = J
                self.levels[0].ydot[:3] = e_pos
                self.levels[0].ydot[3:] = e_rot
                self.levels[1].ydot[:] = 10.0 * (robot.home - q)
            lower, upper = self.limits.velocity_bounds(q)
            lower = lower.copy()
            upper = upper.copy()
            qdot = solver.solve(self.levels, lower=lower, upper=upper)
            if not np.isfinite(qdot).all():
                stats.non_finite += 1
                qdot = np.zeros(self.n)
            report = getattr(solver, "last_report", None)
            if report is not None:
                stats.statuses.update(report.statuses)
                stats.slack_ticks += bool(report.slacks)
            stats.max_bound_violation = max(
                stats.max_bound_violation,
                float(np.max(lower - qdot)),
                float(np.max(qdot - upper)),
            )
            excess = np.abs(qdot) - robot.velocity_limit
            stats.max_velocity_violation = max(stats.max_velocity_violation, float(excess.max()))
            stats.ticks_at_velocity_limit += bool((excess > -1e-9).any())
            q = q + dt * qdot
            stats.max_position_violation = max(
                stats.max_position_violation,
                float(np.max(robot.lower - q)),
                float(np.max(q - robot.upper)),
            )
            near = np.minimum(q - robot.lower, robot.upper - q)
            stats.ticks_in_margin += bool((near < 0.03).any())
            stats.ticks += 1
        return stats


def drifting_levels(
    rng: np.random.Generator, rows: list[int], n: int, *, target_scale: float = 1.0,
    zero_rows: int = 0,
) -> Callable[[int], list[PriorityLevel]]:
    """Levels of ``rows`` rows over ``n`` joints whose values drift slowly tick by tick (the
    active set mostly persists): ``at(tick)`` writes and returns them. ``target_scale``
    scales the desired velocities; the first ``zero_rows`` rows of the first level get
    weight 0."""
    base = [rng.standard_normal((m, n)) for m in rows]
    drift = [rng.standard_normal((m, n)) for m in rows]
    targets = [target_scale * rng.standard_normal(m) for m in rows]
    weights = [rng.uniform(0.2, 5.0, m) for m in rows]
    if zero_rows:
        weights[0][:zero_rows] = 0.0
    levels = [PriorityLevel(np.zeros((m, n)), np.zeros(m), w.copy()) for m, w in
              zip(rows, weights, strict=True)]

    def at(tick: int) -> list[PriorityLevel]:
        phase = 0.01 * tick
        for level, A0, A1, y in zip(levels, base, drift, targets, strict=True):
            level.A[...] = A0 + 0.05 * np.sin(phase) * A1
            level.ydot[...] = y * (1.0 + 0.3 * np.cos(phase))
        return levels

    return at
