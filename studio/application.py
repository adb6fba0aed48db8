"""The iTaSC application: scene + tasks + solver, and the iTaSC 2.0 control tick.

Build it with the calls of the iTaSC 2.0 configuration file, in the manual's order::

    app = Application(rate_hz=500)
    app.add_robot("Robot", "panda")                       # robots (and objects) first
    app.add_robot("Table", "table", T_world_base=...)     # an object is a robot without joints
    app.add_object_frame("endEffector_robot", "panda_hand_tcp", "Robot")
    app.add_object_frame("top_table", "top", "Table")
    app.add_virtual_kinematic_chain("VKC_TraceLine", "endEffector_robot", "top_table")
    app.add_constraint_controller("CC_TraceLine", "endEffector_robot", "top_table",
                                  "VKC_TraceLine", 1, kp=10, active=True, trajectory=...)
    app.add_solver("Solver")
    app.configure()
    for _ in range(5000):
        app.tick()

After ``configure()`` the same calls, and the edits of :class:`~studio.engine.edits.LiveEdits`
(replace, remove, rename, ``set_body_pose``, ``set_frame_offset``, ``replace_solver``,
``hold``), change the running application between two ticks; what they do not touch keeps
its state.

One tick runs these steps, in this order (each a method below):

1. **read state**: ``q`` as the robots' drivers read it (docs/drivers.md); objects with a
   known motion move (the frames on them follow);
2. **kinematics** (``Scene.update``): forward kinematics, object-frame poses and Jacobians;
3. **estimation** (with uncertainty coordinates, docs/estimation.md): readings of the
   simulated sensors at this ``q``, EKF prediction and correction of ``χ̂u``; the frames on
   uncertain bodies follow the estimate;
4. **loop closure**: every VKC predicts ``χf`` and closes its loop (``Jf``, ``J_rel``, ``H``);
5. **controllers**: every CC's outputs, trajectory sample and ``ẏ°d``;
6. **assemble levels**: per priority level ``A = Cq + Cf H``, ``ẏ°d`` and ``Wy`` written
   into the buffers laid out once (with estimation, ``A q̇ = ẏ°d − Cf Hu χ̂̇u``);
7. **solve**: the solver's ``q̇d`` (the QP solvers also get the joint limits as velocity
   bounds);
8. **actuate**: the drivers take ``q̇d`` (a simulated robot moves on by one tick and
   is read again); the VKCs keep ``χ̇f = H q̇`` (plus
   ``Hu χ̂̇u``) for the next prediction.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from studio.collision.constraints import DistanceConstraints
from studio.engine.config import (
    ConfigurationError,
    JointLimitOverride,
    JointLimitSettings,
    Stage,
)
from studio.engine.configuration import ConfigurationCalls
from studio.engine.edits import body_pose_setter
from studio.engine.estimation import EstimationSetup
from studio.engine.levels import LevelLayout
from studio.scene.scene import Scene
from studio.solvers import SOLVERS
from studio.solvers.blas_threads import limit_blas_threads
from studio.solvers.joint_weights import JointWeights
from studio.spatial import FloatArray

__all__ = [
    "SOLVERS",
    "Application",
    "ConfigurationError",
    "JointLimitOverride",
    "JointLimitSettings",
    "Stage",
    "body_pose_setter",
]


class Application(ConfigurationCalls):
    """An iTaSC application: the scene, its tasks and a solver, ticked at ``rate_hz``.

    Attributes:
        scene: robots, objects and object frames.
        vkcs: virtual kinematic chains by name.
        ccs: constraint-controllers by name, in the order they were added.
        solver: the priority solver (after :meth:`add_solver`).
        robots: the robots' drivers, stacked (after :meth:`configure`; docs/drivers.md).
        driver_faults: every driver fault so far (a driver stopped its robot).
        time: simulated time [s] of the next tick.
        joint_weights: diagonal of ``Wq`` as the solver gets it (cost weights; larger =
            joint used less; see :meth:`set_joint_weights` and :attr:`joint_weight_settings`).
    """

    def __init__(self, rate_hz: float = 500.0, project_dir: Path | None = None) -> None:
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise ConfigurationError(f"rate_hz must be a positive number, got {rate_hz}")
        self.rate_hz = float(rate_hz)
        self.dt = 1.0 / self.rate_hz
        self.project_dir = project_dir
        self.scene = Scene()
        self.vkcs = {}
        self.ccs = {}
        self.solver = None
        self.solver_name = ""
        self.robots = None
        self.time = 0.0
        self.steps = 0
        #: ``Wq`` per joint and the locked joints (:mod:`studio.solvers.joint_weights`)
        self.joint_weight_settings = JointWeights({})
        self._pending_joint_weights = []
        self.levels = []
        self.level_priorities = []
        self.row_labels = []
        self.qdot_desired = np.zeros(0)
        self.moving_objects = []
        self.joint_limit_settings = JointLimitSettings()
        self.joint_limits = None
        self.estimator = None
        #: feed forward ``−B χ̂̇u`` into the CCs' right-hand sides (tests switch it off)
        self.feed_forward = True
        #: the solver's constructor options (to build a twin for inspection)
        self.solver_options = {}
        #: read-only record of the last control tick, for :mod:`studio.introspection`:
        #: its step number (None: no tick solved yet), the joint positions ``q`` it used,
        #: the solver's ``q̇d`` and the joint-velocity bounds it was given (None: none)
        self.last_tick_step: int | None = None
        self.last_tick_q: FloatArray = np.zeros(0)
        self.last_tick_qdot: FloatArray = np.zeros(0)
        self.last_tick_bounds: tuple[FloatArray, FloatArray] | None = None
        #: collision pairs as distance constraints (docs/collisions.md)
        self.collisions = DistanceConstraints()
        self._stage = Stage.ROBOTS
        self._layout = LevelLayout()
        self._initial_q = {}
        self._drivers = {}
        self.driver_faults = []
        #: called with each new :class:`~studio.drivers.DriverFault` (after the driver
        #: stopped its robot), e.g. by the skills to raise ``e_emergency``
        self.fault_listeners = []
        self._motions = {}
        self._uncertainty = {}
        self._sensor_options = []
        self._estimation = EstimationSetup()
        self._vkc_calls = {}
        self._cc_calls = {}

    # ======================================================================== configure
    def configure(self) -> None:
        """Size the priority levels, start the simulated robots and close every loop."""
        if self._stage == Stage.CONFIGURED:
            return
        if self.solver is None:
            raise ConfigurationError("add a solver before configure() (add_solver('Solver'))")
        if not self.scene.robots:
            raise ConfigurationError("the scene has no robot: add one with add_robot()")
        collisions = self.collisions
        if collisions.pairs and not self.solver.supports_distance_constraints:
            raise ConfigurationError(
                f"solver {type(self.solver).name!r} cannot keep collision pairs (it has no "
                "inequality constraints): use weighted_qp or cascade_qp"
            )
        try:
            collisions.configure(self.scene, self.project_dir)
        except ValueError as error:
            raise ConfigurationError(str(error)) from error
        limit_blas_threads()  # small matrices: BLAS threads only cost (blas_threads.py)
        self._start_robots({})
        self._relayout()
        self._remake_joint_limits()
        self._remake_moving_objects()
        self.remake_estimation()
        assert self.robots is not None
        self.scene.update(self.robots.q)
        collisions.update()
        for vkc in self.vkcs.values():
            vkc.initialize()  # may raise LoopClosureError: then nothing counts as configured
        for cc in self.ccs.values():
            cc.trajectory_start_time = self.time
        self._stage = Stage.CONFIGURED

    def slack_label(self, level: int, row: int, kind: str = "") -> str:
        """Name the constraint behind a solver's slack entry (``CC.output`` or a joint)."""
        if kind == "bound" or level < 0:
            names = self.scene.joint_names()
            return f"joint {names[row]}" if 0 <= row < len(names) else f"joint {row}"
        if 0 <= level < len(self.row_labels) and 0 <= row < len(self.row_labels[level]):
            return self.row_labels[level][row]
        return f"level {level} row {row}"

    def set_joint_weights(
        self,
        robot: str,
        weights: float | Sequence[float] | Mapping[str, float] | None = None,
        locked: Sequence[str] | None = None,
    ) -> None:
        """Set a robot's joint weights ``Wq`` and locked joints, before or after configure
        (live: the next tick uses them); see :meth:`JointWeights.set_robot`.

        Raises:
            ConfigurationError: unknown robot or joint, or a weight not finite and > 0.
        """
        try:
            if self.configured:
                self.joint_weight_settings.set_robot(robot, weights, locked)
                return
            body = self.scene.robots.get(robot)
            if body is None:
                raise ValueError(
                    f"unknown robot {robot!r} (robots: {', '.join(self.scene.robots) or 'none'})"
                )
            JointWeights({robot: body.joint_names}).set_robot(robot, weights, locked)
        except ValueError as error:
            raise ConfigurationError(f"joint weights: {error}") from error
        self._pending_joint_weights.append((robot, weights, locked))

    @property
    def joint_weights(self) -> FloatArray:
        """The diagonal of ``Wq`` the solver gets: the weights, with ``inf`` at locked
        joints for a solver without bounds (for one with bounds the lock is a bound)."""
        solver = self.solver
        return self.joint_weight_settings.for_solver(
            solver is not None and solver.supports_bounds
        )

    def _free_bounds(self) -> tuple[FloatArray, FloatArray]:
        """Unbounded joint velocities (±inf), to carry only the locks of locked joints."""
        n = self.scene.n_joints
        return np.full(n, -np.inf), np.full(n, np.inf)

    # ====================================================================== control tick
    def tick(self) -> FloatArray:
        """One control tick (the steps of the module docstring); returns the applied ``q̇``."""
        if self.robots is None or self.solver is None:
            raise ConfigurationError("call configure() before tick()")
        dt = self.dt
        t = self.time
        q = self._read_state(t)
        self.scene.update(q)  # kinematics
        feed_forward = self._estimate(t, dt)
        self.collisions.update()  # distance constraints: rows of the pairs inside their d_i
        self._close_loops(dt)
        self._run_controllers(t, q)
        self._assemble_levels(feed_forward)
        qdot_desired = self._solve(q)
        return self._actuate(qdot_desired, dt)

    def _read_state(self, t: float) -> FloatArray:
        """The robots' joint positions ``q``; objects with a known motion move to ``t``."""
        for moving in self.moving_objects:
            moving.move_to(t)
        assert self.robots is not None
        q: FloatArray = self.robots.q
        return q

    def _estimate(self, t: float, dt: float) -> bool:
        """Sensor readings at this ``q``, EKF prediction and correction of ``χ̂u`` (the
        frames on uncertain bodies follow); whether ``χ̂̇u`` is fed forward this tick."""
        estimator = self.estimator
        if estimator is None:
            return False
        estimator.step(t, dt)
        return estimator.has_rates and self.feed_forward

    def _close_loops(self, dt: float) -> None:
        """Every VKC: prediction of ``χf`` and Newton correction onto ``T_o1_o2``."""
        for vkc in self.vkcs.values():
            vkc.update(dt)

    def _run_controllers(self, t: float, q: FloatArray) -> None:
        """Every CC: outputs ``y``, the trajectory's ``yd``, ``ẏd`` and the law ``ẏ°d``."""
        for cc in self.ccs.values():
            cc.update(t, q)

    def _assemble_levels(self, feed_forward: bool) -> None:
        """Write each CC's ``A``, ``ẏ°d``, ``Wy`` (and range bounds) into its level's rows;
        with ``feed_forward``, ``ẏ°d − Cf Hu χ̂̇u`` for CCs on uncertain loops."""
        estimator = self.estimator
        for slot in self._layout.slots:
            cc = slot.cc
            cc.write_level_rows(slot.A, slot.ydot, slot.wy)
            if slot.ydot_min is not None and slot.ydot_max is not None:
                slot.ydot_min[...] = cc.ydot_min
                slot.ydot_max[...] = cc.ydot_max
            if feed_forward and slot.uncertain:
                # ẏ = A q̇ + B χ̇u with B = Cf Hu: ask A q̇ = ẏ°d − B χ̂̇u (and shift the
                # range bounds alike)
                assert estimator is not None and cc.vkc is not None and cc.vkc.Hu is not None
                shift = cc.Cf @ (cc.vkc.Hu @ estimator.rates)
                slot.ydot -= shift
                if slot.ydot_min is not None and slot.ydot_max is not None:
                    slot.ydot_min -= shift
                    slot.ydot_max -= shift

    def _solve(self, q: FloatArray) -> FloatArray:
        """``q̇d`` of the solver, with the joint limits as velocity bounds if it takes them."""
        solver = self.solver
        assert solver is not None
        limits = self.joint_limits
        weights = self.joint_weight_settings
        bounded = solver.supports_bounds
        wq = weights.for_solver(bounded)  # = self.joint_weights
        if limits is not None or (weights.any_locked and bounded):
            lower, upper = (
                limits.velocity_bounds(q) if limits is not None else self._free_bounds()
            )
            weights.lock_bounds(lower, upper)
            qdot_desired = solver.solve(self.levels, wq=wq, lower=lower, upper=upper)
            self.last_tick_bounds = (lower, upper)
        else:
            qdot_desired = solver.solve(self.levels, wq=wq)
            self.last_tick_bounds = None
        self.qdot_desired = qdot_desired
        self.last_tick_step = self.steps
        self.last_tick_q = q
        self.last_tick_qdot = qdot_desired
        return qdot_desired

    def _actuate(self, qdot_desired: FloatArray, dt: float) -> FloatArray:
        """The drivers take ``q̇d`` (simulated robots move on and are read: saturated by the
        kinematic one); each VKC keeps its ``χ̇f`` for the next prediction; time advances.
        Returns the joint velocities read."""
        assert self.robots is not None
        qdot = self.robots.step(qdot_desired, dt)
        for vkc in self.vkcs.values():
            vkc.set_joint_velocities(qdot)
        estimator = self.estimator
        if estimator is not None and estimator.has_rates:
            rates = estimator.rates
            for vkc in self._estimation.uncertain_vkcs:
                assert vkc.Hu is not None
                vkc.feature_velocities += vkc.Hu @ rates
        self.steps += 1
        self.time = self.steps * dt
        return qdot
