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
  quadprog, osqp), only if ``pink`` can be imported. pink is measured in round-robin
  rounds of 50 steps with a weighted QP of its own on the same problem and with the ticks
  of ``against`` (``itasc-studio bench`` gives the whole trace_line/wdls tick): its entry
  gets the ratios of the medians over all those interleaved rounds
  (``ratio_pink_over_weighted_qp``, ``ratio_pink_over_<label>``). The three entries above
  are measured one after the other, each in one run.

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
from collections.abc import Callable, Sequence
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
    "SolverStepper",
    "in_turns",
    "qp_benchmark_cases",
    "time_pink",
    "time_solver",
]

RATE_HZ = 500.0
GAIN = 10.0
FRAME = "panda_hand"
#: Preferred pink/qpsolvers backends, fastest first.
PINK_BACKENDS = ("daqp", "proxqp", "quadprog", "osqp")
#: ticks of one round when pink is measured in turns with other ticks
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


class SolverStepper:
    """One of our solvers on the problem, stepped in runs of ticks.

    Everything goes on between two runs: the problem's ``q`` and time, and the solver's own
    state (warm starts, caches), so ``run(a)`` then ``run(b)`` is the same trajectory as
    ``run(a + b)``; only the sample lists are cleared by :meth:`clear`. A step is
    :meth:`PandaFrameProblem.update_levels` (kinematics and task rows), the bounds with
    ``bounds`` and ``solver.solve`` (timed); the target is computed before it and ``q̇``
    integrated after it (not timed), as for pink (:class:`PinkStepper`).

    Args:
        solver: the solver to step.
        split: Three levels (position, orientation, posture) instead of two.
        bounds: Pass the joint limits as velocity bounds (the QP solvers).
    """

    def __init__(self, solver: PrioritySolver, *, split: bool = False, bounds: bool = True) -> None:
        self.solver = solver
        self.problem = PandaFrameProblem(split=split)
        self.bounds = bounds
        #: the solve alone of every step since the last :meth:`clear` [s]
        self.solve_s: list[float] = []
        #: steps since the last :meth:`clear` that the certified shortcut solved at every
        #: level (the QP solvers' ``last_report.certified``)
        self.certified = 0

    def clear(self) -> None:
        """Forget the samples so far (the trajectory and the solver's state go on)."""
        self.solve_s.clear()
        self.certified = 0

    def run(self, ticks: int) -> np.ndarray:
        """``ticks`` steps; their times [µs] (the solves also go to :attr:`solve_s`)."""
        problem, solver, bounds = self.problem, self.solver, self.bounds
        clock = time.perf_counter
        samples = np.empty(ticks)
        for i in range(ticks):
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
            samples[i] = 1e6 * (t2 - t0)
            self.solve_s.append(t2 - t1)
            report = getattr(solver, "last_report", None)
            flags: list[bool] = list(getattr(report, "certified", None) or [])
            self.certified += bool(flags) and all(flags)
        return samples


def time_solver(
    solver: PrioritySolver, *, split: bool, ticks: int, warmup: int, bounds: bool = True
) -> dict[str, float]:
    """Time ``solver`` on the problem (three levels with ``split``; joint limits as bounds
    with ``bounds``): the figures of one case of :func:`qp_benchmark_cases`, ``ticks``
    steps of a :class:`SolverStepper` in one run after ``warmup`` steps."""
    stepper = SolverStepper(solver, split=split, bounds=bounds)
    stepper.run(warmup)
    stepper.clear()
    step_us = stepper.run(ticks)
    summary = _summary(list(1e-6 * step_us), stepper.solve_s)
    if isinstance(solver, WeightedQPSolver | CascadeQPSolver):
        summary["certified_share"] = stepper.certified / ticks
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


#: a named tick measured in turns with pink (``(label, run)``, ``run(ticks)`` -> times [µs])
Against = tuple[str, Callable[[int], np.ndarray]]


def in_turns(
    runs: Sequence[Against], *, rounds: int, round_ticks: int = ROUND_TICKS
) -> dict[str, np.ndarray]:
    """Round-robin timing: ``rounds`` rounds, each ``round_ticks`` ticks of every run in
    the order given, so that a burst of load on the machine falls on all of them alike.

    Returns:
        ``{label: the times [µs] of all its rounds, in order}``.

    Raises:
        ValueError: If two runs have the same label.
    """
    labels = [label for label, _ in runs]
    if len(set(labels)) != len(labels):
        raise ValueError(f"in_turns: the labels must differ, got {labels}")
    collected: dict[str, list[np.ndarray]] = {label: [] for label in labels}
    for _ in range(rounds):
        for label, run in runs:
            collected[label].append(run(round_ticks))
    return {label: np.concatenate(parts) for label, parts in collected.items()}


def time_pink(
    backend: str, *, ticks: int, warmup: int, against: Sequence[Against] = ()
) -> dict[str, float]:
    """pink's figures; with ``against``, in round-robin rounds of 50 steps of pink and 50
    ticks of each other run (:func:`in_turns`, after every run warmed up; see
    :func:`qp_benchmark_cases`)."""
    stepper = PinkStepper(backend)
    stepper.run(warmup)
    stepper.solve_s.clear()
    if not against:
        step_us = stepper.run(ticks)
        return _summary(list(1e-6 * step_us), stepper.solve_s)
    for _, other in against:
        other(warmup)
    rounds = max(1, ticks // ROUND_TICKS)
    samples = in_turns([("pink", stepper.run), *against], rounds=rounds)
    entry = _summary(list(1e-6 * samples["pink"]), stepper.solve_s)
    entry["interleaved_rounds"] = float(rounds)
    for label, _ in against:
        other_median = float(np.median(samples[label]))
        entry[f"{label}_us_median"] = other_median
        entry[f"ratio_pink_over_{label}"] = entry["tick_us_median"] / other_median
    return entry


def qp_benchmark_cases(
    *, quick: bool = False, against: Sequence[Against] = ()
) -> dict[str, dict[str, float]]:
    """Time the QP solvers (and pink, if installed) on the Panda frame-tracking problem.

    The entries of our solvers are measured one after the other, each in one run
    (:func:`time_solver`). pink is measured in turns (:func:`in_turns`): after every run
    warmed up, rounds of 50 steps of pink, then 50 steps of a weighted QP of its own on the
    same problem (a :class:`SolverStepper`, label ``weighted_qp``), then 50 ticks of each
    run of ``against``, so that a burst of load on the shared machine falls on all of them
    alike. pink's figures are those of all its rounds, and its entry also gets, per label,
    ``"<label>_us_median"`` (the median of all that run's rounds), ``"ratio_pink_over_<label>"``
    (pink's median over it) and ``"interleaved_rounds"`` (how many rounds).

    Args:
        quick: Fewer ticks (300 instead of 3000), for smoke tests.
        against: ``(label, run)`` pairs of other ticks to measure in the same rounds
            (``run(ticks)`` times that many ticks of another application and returns them
            [µs]; ``itasc-studio bench`` gives the whole trace_line/wdls tick).

    Returns:
        ``{case: {"tick_us_median", "tick_us_p99", "solve_us_median", "samples"}}`` with the
        cases of the module docstring (``panda_frame/pink`` only where pink is importable,
        then also ``"pink_backend_is_" + name: 1.0`` in its entry and the interleaved
        figures above, among them ``"ratio_pink_over_weighted_qp"``); the cascade's entry
        gives ``"ratio_cascade_over_weighted_qp"`` of the separate medians; the entries of
        our QP solvers also give ``"certified_share"``, the share of ticks solved by the
        certified shortcut (no ADMM run, see :mod:`studio.solvers.osqp_problem`).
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
        weighted_qp = SolverStepper(WeightedQPSolver())
        turns: list[Against] = [("weighted_qp", weighted_qp.run), *against]
        entry = time_pink(backend, ticks=ticks, warmup=warmup, against=turns)
        entry[f"pink_backend_is_{backend}"] = 1.0
        cases["panda_frame/pink"] = entry
    return cases
