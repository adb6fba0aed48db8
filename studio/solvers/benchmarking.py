"""Timing of the QP priority solvers on a Panda frame-tracking problem (and of pink).

The problem: the Panda's ``panda_hand`` frame tracks a target pose that moves smoothly
(a Lissajous figure of ±8 cm around the start position and a slow wobble of ±0.3 rad in
orientation), at 500 Hz, with the joint position and velocity limits of the URDF as
velocity bounds (:class:`~studio.solvers.limits.JointLimits`, margin 0.02 rad, gain 10/s)
and a joint posture task toward the start configuration at the lowest priority. Every tick
the hand's Jacobian (pinocchio ``LOCAL_WORLD_ALIGNED``: linear velocity of the hand's
origin and angular velocity, both in world axes) and the error (position difference and
``log3(R_d Rᵀ)``, gain 10/s) give the task rows, and the solver's q̇ is integrated.

Cases:

* ``panda_frame/weighted_qp``: :class:`WeightedQPSolver`, level 1 = the 6-D frame task
  (hard), level 2 = posture (7 rows, ``wy = 1e-2``, soft).
* ``panda_frame/cascade_qp_3``: :class:`CascadeQPSolver`, levels position (3 rows),
  orientation (3 rows), posture (7 rows).
* ``panda_frame/wdls``: the WDLS solver on the weighted QP's levels (no bounds), for scale.
* ``panda_frame/pink``: ``pink.solve_ik`` with a ``FrameTask`` (position and orientation
  cost 1) and a ``PostureTask`` (cost 1e-2), its default configuration and velocity
  limits, and the fastest QP backend that qpsolvers has (first of daqp, proxqp,
  quadprog, osqp), only if ``pink`` can be imported. Given another tick to compare with
  (``against``, as ``itasc-studio bench`` gives the whole trace_line/wdls tick), pink is
  measured in alternating rounds of 50 steps with it and its entry gets the ratio of the
  two medians over all rounds.

Every case times one *step*: kinematics (one pinocchio pass), the task rows and the solve
for our solvers; ``Configuration.update`` and ``solve_ik`` for pink. The target pose of the
tick is computed before the step in both (pink's ``set_target``). ``solve_us_median`` is
the solve alone (for pink: ``solve_ik`` alone, which still builds its task Jacobians).
"""

from __future__ import annotations

import importlib
import math
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from studio.scene.robot import Robot
from studio.solvers.base import PrioritySolver
from studio.solvers.cascade_qp import CascadeQPSolver
from studio.solvers.levels import FloatArray, PriorityLevel
from studio.solvers.limits import JointLimits
from studio.solvers.wdls import WDLSPrioritySolver
from studio.solvers.weighted_qp import WeightedQPSolver

__all__ = [
    "Against",
    "PandaFrameProblem",
    "PinkStepper",
    "qp_benchmark_cases",
    "time_pink",
    "time_solver",
]

RATE_HZ = 500.0
GAIN = 10.0
FRAME = "panda_hand"
#: Preferred pink/qpsolvers backends, fastest first.
PINK_BACKENDS = ("daqp", "proxqp", "quadprog", "osqp")
#: ticks of one round when pink is measured in turns with another tick
ROUND_TICKS = 50


class PandaFrameProblem:
    """The Panda hand tracking a moving target, as priority levels for our solvers.

    Args:
        split: Three levels (position, orientation, posture) instead of two (pose, posture).
    """

    def __init__(self, *, split: bool = False) -> None:
        self.robot = Robot.from_model_name("Robot", "panda")
        model = self.robot.model
        self.model = model
        self.data = model.createData()
        self.frame_id = int(model.getFrameId(FRAME))
        self.n = int(model.nv)
        self.q0 = self.robot.home.copy()
        self.q = self.q0.copy()
        self.dt = 1.0 / RATE_HZ
        self.limits = JointLimits(self.robot.lower, self.robot.upper, self.robot.velocity_limit)
        pin.framesForwardKinematics(model, self.data, self.q0)
        start = self.data.oMf[self.frame_id]
        self.p0 = start.translation.copy()
        self.R0 = start.rotation.copy()
        self.J = np.zeros((6, self.n))
        self.split = split
        posture = PriorityLevel(np.eye(self.n), np.zeros(self.n), np.full(self.n, 1e-2))
        if split:
            self.levels = [
                PriorityLevel(np.zeros((3, self.n)), np.zeros(3), np.ones(3)),
                PriorityLevel(np.zeros((3, self.n)), np.zeros(3), np.ones(3)),
                posture,
            ]
        else:
            self.levels = [PriorityLevel(np.zeros((6, self.n)), np.zeros(6), np.ones(6)), posture]
        self.time = 0.0

    def target(self, t: float) -> pin.SE3:
        """Target pose of the hand at time ``t`` [s]."""
        offset = np.array(
            [0.08 * math.sin(1.3 * t), 0.08 * math.sin(0.9 * t + 0.5), 0.05 * math.sin(0.7 * t)]
        )
        wobble = np.array([0.3 * math.sin(0.5 * t), 0.2 * math.sin(0.4 * t + 1.0), 0.0])
        return pin.SE3(self.R0 @ pin.exp3(wobble), self.p0 + offset)

    def update_levels(self, goal: pin.SE3 | None = None) -> None:
        """Kinematics at ``q`` and the task rows of the target ``goal`` (into the levels).

        ``goal`` defaults to :meth:`target` at the current time; the benchmark computes it
        before the timed step, as it does for pink (whose target is set before its step).
        """
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, self.q)
        pin.updateFramePlacements(model, data)
        self.J = pin.getFrameJacobian(model, data, self.frame_id, pin.LOCAL_WORLD_ALIGNED)
        pose = data.oMf[self.frame_id]
        if goal is None:
            goal = self.target(self.time)
        e_pos = GAIN * (goal.translation - pose.translation)
        e_rot = GAIN * pin.log3(goal.rotation @ pose.rotation.T)
        if self.split:
            position, orientation, posture = self.levels
            position.A[:] = self.J[:3]
            position.ydot[:] = e_pos
            orientation.A[:] = self.J[3:]
            orientation.ydot[:] = e_rot
        else:
            pose_level, posture = self.levels
            pose_level.A[:] = self.J
            pose_level.ydot[:3] = e_pos
            pose_level.ydot[3:] = e_rot
        posture.ydot[:] = GAIN * (self.q0 - self.q)

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """Joint-velocity bounds of the current ``q``."""
        return self.limits.velocity_bounds(self.q)

    def advance(self, qdot: FloatArray) -> None:
        """Integrate ``q̇`` for one tick."""
        self.q += self.dt * qdot
        self.time += self.dt


def _summary(step_s: list[float], solve_s: list[float]) -> dict[str, float]:
    ordered = sorted(step_s)
    p99 = ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))]
    return {
        "tick_us_median": 1e6 * statistics.median(step_s),
        "tick_us_p99": 1e6 * p99,
        "solve_us_median": 1e6 * statistics.median(solve_s),
        "samples": float(len(step_s)),
    }


def time_solver(
    solver: PrioritySolver, *, split: bool, ticks: int, warmup: int, bounds: bool = True
) -> dict[str, float]:
    """Time ``solver`` on the problem (three levels with ``split``; joint limits as bounds
    with ``bounds``): the figures of one case of :func:`qp_benchmark_cases`."""
    problem = PandaFrameProblem(split=split)
    clock = time.perf_counter
    step_s: list[float] = []
    solve_s: list[float] = []
    certified = 0
    for i in range(warmup + ticks):
        goal = problem.target(problem.time)  # outside the step, as for pink
        t0 = clock()
        problem.update_levels(goal)
        if bounds:
            lo, hi = problem.bounds()
            t1 = clock()
            qdot = solver.solve(problem.levels, lower=lo, upper=hi)
        else:
            t1 = clock()
            qdot = solver.solve(problem.levels)
        t2 = clock()
        problem.advance(qdot)
        if i >= warmup:
            step_s.append(t2 - t0)
            solve_s.append(t2 - t1)
            report = getattr(solver, "last_report", None)
            flags: list[bool] = list(getattr(report, "certified", None) or [])
            certified += bool(flags) and all(flags)
    summary = _summary(step_s, solve_s)
    if isinstance(solver, WeightedQPSolver | CascadeQPSolver):
        summary["certified_share"] = certified / ticks
    return summary


def pink_backend() -> str | None:
    """The fastest qpsolvers backend pink can use here, or None without pink."""
    try:
        importlib.import_module("pink")
        qpsolvers = importlib.import_module("qpsolvers")
    except ImportError:
        return None
    available = set(qpsolvers.available_solvers)
    for name in PINK_BACKENDS:
        if name in available:
            return name
    return None


class PinkStepper:
    """pink on the problem, stepped in runs of ticks (its state goes on between runs).

    A step is ``Configuration.update`` and ``solve_ik`` (timed); the target is set before
    it and the velocity integrated after it (not timed), as in :func:`time_solver`.

    Args:
        backend: the qpsolvers backend (:func:`pink_backend`).
    """

    def __init__(self, backend: str) -> None:
        pink: Any = importlib.import_module("pink")  # optional (the bench extra), untyped
        self.problem = PandaFrameProblem()
        model = self.problem.model
        self.configuration = pink.Configuration(model, model.createData(), self.problem.q0)
        self.frame_task = pink.tasks.FrameTask(
            FRAME, position_cost=1.0, orientation_cost=1.0, gain=1.0
        )
        posture_task = pink.tasks.PostureTask(cost=1e-2)
        posture_task.set_target(self.problem.q0)
        self.tasks = [self.frame_task, posture_task]
        self.solve_ik: Callable[..., Any] = pink.solve_ik
        self.backend = backend
        self.q = self.problem.q0.copy()
        #: the solve alone of every step of :meth:`run` so far [s]
        self.solve_s: list[float] = []

    def run(self, ticks: int) -> np.ndarray:
        """``ticks`` steps; their times [µs] (the solves also go to :attr:`solve_s`)."""
        problem, configuration, tasks = self.problem, self.configuration, self.tasks
        clock = time.perf_counter
        samples = np.empty(ticks)
        dt = problem.dt
        for i in range(ticks):
            self.frame_task.set_target(problem.target(problem.time))
            t0 = clock()
            configuration.update(self.q)
            t1 = clock()
            velocity = self.solve_ik(
                configuration, tasks, dt, solver=self.backend, safety_break=False
            )
            t2 = clock()
            self.q = configuration.integrate(velocity, dt)
            problem.time += dt
            samples[i] = 1e6 * (t2 - t0)
            self.solve_s.append(t2 - t1)
        return samples


#: a named tick pink is measured against (``(label, run)``, ``run(ticks)`` -> times [µs])
Against = tuple[str, Callable[[int], np.ndarray]]


def time_pink(
    backend: str, *, ticks: int, warmup: int, against: Against | None = None
) -> dict[str, float]:
    """pink's figures; with ``against``, in alternating rounds of 50 steps of pink and
    50 ticks of the other (see :func:`qp_benchmark_cases`)."""
    stepper = PinkStepper(backend)
    stepper.run(warmup)
    stepper.solve_s.clear()
    if against is None:
        step_us = stepper.run(ticks)
        return _summary(list(1e-6 * step_us), stepper.solve_s)
    label, other = against
    other(warmup)
    pink_rounds: list[np.ndarray] = []
    other_rounds: list[np.ndarray] = []
    for _ in range(max(1, ticks // ROUND_TICKS)):
        pink_rounds.append(stepper.run(ROUND_TICKS))
        other_rounds.append(other(ROUND_TICKS))
    entry = _summary(list(1e-6 * np.concatenate(pink_rounds)), stepper.solve_s)
    other_median = float(np.median(np.concatenate(other_rounds)))
    entry[f"{label}_us_median"] = other_median
    entry[f"ratio_pink_over_{label}"] = entry["tick_us_median"] / other_median
    return entry


def qp_benchmark_cases(
    *, quick: bool = False, against: Against | None = None
) -> dict[str, dict[str, float]]:
    """Time the QP solvers (and pink, if installed) on the Panda frame-tracking problem.

    Args:
        quick: Fewer ticks (300 instead of 3000), for smoke tests.
        against: ``(label, run)``: measure pink in turns with ``run`` (``run(ticks)``
            times that many ticks of another application and returns them [µs]): after
            both warmed up, rounds of 50 steps of pink then 50 ticks of ``run``, so that a
            burst of load on the machine falls on both alike; pink's figures are those of
            all its rounds, and its entry also gets ``"<label>_us_median"`` (the median of
            all of ``run``'s rounds) and ``"ratio_pink_over_<label>"`` (pink's median over
            it).

    Returns:
        ``{case: {"tick_us_median", "tick_us_p99", "solve_us_median", "samples"}}`` with the
        cases of the module docstring (``panda_frame/pink`` only where pink is importable,
        then also ``"pink_backend_is_" + name: 1.0`` in its entry, and the ratios
        ``"ratio_pink_over_weighted_qp"`` and ``"ratio_cascade_over_weighted_qp"`` of the
        median ticks in the entries of pink and of the cascade); the entries of our QP
        solvers also give ``"certified_share"``, the share of ticks solved by the certified
        shortcut (no ADMM run, see :mod:`studio.solvers.osqp_problem`).
    """
    ticks = 300 if quick else 3000
    warmup = 50 if quick else 200
    cases: dict[str, dict[str, float]] = {
        "panda_frame/weighted_qp": time_solver(
            WeightedQPSolver(), split=False, ticks=ticks, warmup=warmup
        ),
        "panda_frame/cascade_qp_3": time_solver(
            CascadeQPSolver(), split=True, ticks=ticks, warmup=warmup
        ),
        "panda_frame/wdls": time_solver(
            WDLSPrioritySolver(), split=False, ticks=ticks, warmup=warmup, bounds=False
        ),
    }
    weighted = cases["panda_frame/weighted_qp"]["tick_us_median"]
    cascade = cases["panda_frame/cascade_qp_3"]
    cascade["ratio_cascade_over_weighted_qp"] = cascade["tick_us_median"] / weighted
    backend = pink_backend()
    if backend is not None:
        entry = time_pink(backend, ticks=ticks, warmup=warmup, against=against)
        entry[f"pink_backend_is_{backend}"] = 1.0
        entry["ratio_pink_over_weighted_qp"] = entry["tick_us_median"] / weighted
        cases["panda_frame/pink"] = entry
    return cases
