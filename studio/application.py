"""The iTaSC application: scene + tasks + solver, and the control tick.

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

1. **read state**: ``q`` of the simulated robots; objects with a known motion move (the
   frames on them follow);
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
8. **actuate**: the simulated robots apply ``q̇d``; the VKCs keep ``χ̇f = H q̇`` (plus
   ``Hu χ̂̇u``) for the next prediction.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from studio.engine.config import (
    STAGE_WORDS,
    CCCall,
    ConfigurationError,
    JointLimitOverride,
    JointLimitSettings,
    Stage,
    VKCCall,
)
from studio.engine.edits import LiveEdits, body_pose_setter
from studio.engine.estimation import EstimationSetup
from studio.engine.levels import LevelLayout
from studio.estimation.uncertainty import UncertaintyCoordinate
from studio.scene.objects import READY_OBJECTS, SceneObject, make_ready_object
from studio.scene.robot import Robot
from studio.scene.scene import Scene
from studio.solvers import SOLVERS, make_solver
from studio.spatial import FloatArray
from studio.tasks.constraint import ConstraintController
from studio.tasks.trajectories import TrajectoryGenerator
from studio.tasks.vkc import ChainDefinition, VirtualKinematicChain

__all__ = [
    "SOLVERS",
    "Application",
    "ConfigurationError",
    "JointLimitOverride",
    "JointLimitSettings",
    "Stage",
    "body_pose_setter",
]


class Application(LiveEdits):
    """An iTaSC application: the scene, its tasks and a solver, ticked at ``rate_hz``.

    Attributes:
        scene: robots, objects and object frames.
        vkcs: virtual kinematic chains by name.
        ccs: constraint-controllers by name, in the order they were added.
        solver: the priority solver (after :meth:`add_solver`).
        robots: the simulated robots (after :meth:`configure`).
        time: simulated time [s] of the next tick.
        joint_weights: diagonal of ``Wq`` (cost weights; larger = joint used less).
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
        self.joint_weights = np.zeros(0)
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
        self._stage = Stage.ROBOTS
        self._layout = LevelLayout()
        self._initial_q = {}
        self._motions = {}
        self._uncertainty = {}
        self._sensor_options = []
        self._estimation = EstimationSetup()
        self._vkc_calls = {}
        self._cc_calls = {}

    # ================================================================= configuration calls
    def _check_stage(self, stage: Stage, what: str) -> None:
        """Raise unless a call of ``stage`` may come now (configured: any call may)."""
        if self._stage != Stage.CONFIGURED and stage < self._stage:
            raise ConfigurationError(
                f"cannot {what} after {STAGE_WORDS[self._stage]} were added: the order is "
                "robots → object frames → VKCs → constraint-controllers → solver"
            )

    def _advance(self, stage: Stage) -> None:
        if self._stage != Stage.CONFIGURED:
            self._stage = max(self._stage, stage)

    def add_robot(
        self,
        name: str,
        model: str | Robot | SceneObject = "panda",
        *,
        T_world_base: pin.SE3 | None = None,
        q: Sequence[float] | None = None,
        parameters: dict[str, Any] | None = None,
        motion: TrajectoryGenerator | None = None,
    ) -> Robot | SceneObject:
        """Add a robot (``panda``, ``ur5``, a URDF path) or an object (``table``, ``barrel``).

        As in iTaSC 2.0 an object is a robot without joints: a ready object's name as
        ``model`` adds an object. ``q`` sets the initial joint positions [rad, m]. An object
        may have a known ``motion`` of its base position (see :mod:`studio.scene.motion`).
        On a configured application the new robot's joints are appended to the stacked
        joint vector (every VKC and CC is resized, their state kept).
        """
        self._check_stage(Stage.ROBOTS, f"add robot {name!r}")
        self._check_unused(name)
        body = self._load_body(name, model, T_world_base, parameters)
        if motion is not None:
            self._check_motion(body, motion)
            self._motions[name] = motion
        if isinstance(body, Robot):
            if q is not None:
                self._initial_q[name] = self._checked_q(body, q)
            state = self._joint_state()
            self.scene.add_robot(body)
            if self.configured:
                try:
                    self._restack(state)
                except ConfigurationError:  # e.g. a bare joint name is no longer unique
                    self.scene.remove_body(name)
                    self._initial_q.pop(name, None)
                    self._restack(state)
                    raise
        else:
            self.scene.add_object(body)
            if self.configured:
                self._after_scene_change()
        self._advance(Stage.ROBOTS)
        return body

    def _load_body(
        self,
        name: str,
        model: str | Robot | SceneObject,
        T_world_base: pin.SE3 | None,
        parameters: dict[str, Any] | None,
    ) -> Robot | SceneObject:
        """A robot or object named ``name`` from a model name, a URDF path or an instance."""
        if isinstance(model, Robot | SceneObject) and model.name != name:
            raise ConfigurationError(
                f"add_robot({name!r}, ...): the given model is named {model.name!r}; "
                "use the same name"
            )
        try:
            if isinstance(model, Robot | SceneObject):
                if T_world_base is not None:
                    body_pose_setter(model, T_world_base)
                return model
            if model in READY_OBJECTS:
                return make_ready_object(
                    model, name, T_world_base=T_world_base, parameters=parameters
                )
            return Robot.from_model_name(
                name, model, T_world_base=T_world_base, project_dir=self.project_dir
            )
        except ValueError as error:
            raise ConfigurationError(str(error)) from error

    @staticmethod
    def _checked_q(robot: Robot, q: Sequence[float]) -> FloatArray:
        q_array = np.asarray(q, dtype=float)
        if q_array.shape != (robot.n_joints,) or not np.all(np.isfinite(q_array)):
            raise ConfigurationError(
                f"robot {robot.name!r}: q needs {robot.n_joints} finite values "
                f"({', '.join(robot.joint_names)})"
            )
        return q_array

    def add_object(
        self,
        name: str,
        model: str | SceneObject = "table",
        *,
        T_world_base: pin.SE3 | None = None,
        parameters: dict[str, Any] | None = None,
        motion: TrajectoryGenerator | None = None,
    ) -> SceneObject:
        """Add an object (a ready one by name, or a :class:`SceneObject`), maybe moving."""
        if isinstance(model, str) and model not in READY_OBJECTS:
            raise ConfigurationError(f"{model!r} is a robot model, not an object")
        body = self.add_robot(
            name, model, T_world_base=T_world_base, parameters=parameters, motion=motion
        )
        if not isinstance(body, SceneObject):
            raise ConfigurationError(f"{model!r} is a robot model, not an object")
        return body

    def add_uncertainty(
        self, name: str, coordinates: Sequence[UncertaintyCoordinate]
    ) -> None:
        """Give object or robot ``name`` uncertainty coordinates ``χu`` (translations of its
        base along world axes and its yaw, with an initial estimate, σ, a process model and,
        in simulation, the truth). Its nominal pose stays; the frames on it follow the
        estimate (a robot's sensors see its true base: docs/estimation.md). On a configured
        application the estimation starts again from the initial estimates."""
        if name not in self.scene.objects and name not in self.scene.robots:
            raise ConfigurationError(
                f"uncertainty: unknown robot or object {name!r} (robots and objects: "
                f"{', '.join([*self.scene.robots, *self.scene.objects]) or 'none'})"
            )
        if name in self._motions:
            raise ConfigurationError(
                f"object {name!r}: a known motion and uncertainty coordinates together are not "
                "supported (use a constant_velocity process model instead)"
            )
        if name in self._uncertainty:
            raise ConfigurationError(f"object {name!r} has uncertainty coordinates already")
        if not coordinates:
            raise ConfigurationError(f"{name!r}: uncertainty needs coordinates")
        names = [c.name for c in coordinates]
        if len(set(names)) != len(names):
            raise ConfigurationError(f"{name!r}: duplicate uncertainty coordinates")
        if sum(c.is_rotation for c in coordinates) > 1:
            raise ConfigurationError(f"{name!r}: at most one yaw uncertainty coordinate")
        self._uncertainty[name] = list(coordinates)
        if self.configured:
            self.remake_estimation()

    def add_laser_sensor(self, name: str, frame: str, **options: Any) -> None:
        """A simulated laser distance sensor on object frame ``frame`` (beam along +z):
        options ``sigma``, ``rate_hz``, ``dropout``, ``max_range``, ``seed``
        (:class:`~studio.sim.sensors.LaserDistanceSensor`)."""
        if any(existing == name for existing, _, _ in self._sensor_options):
            raise ConfigurationError(f"duplicate sensor {name!r}")
        self._sensor_options.append((name, frame, dict(options)))
        if self.configured:
            self.remake_estimation()

    def add_object_frame(
        self, name: str, segment: str, body: str, T_segment_frame: pin.SE3 | None = None
    ) -> None:
        """Attach object frame ``name`` to ``segment`` of ``body`` (a robot or object)."""
        self._check_stage(Stage.OBJECT_FRAMES, f"add object frame {name!r}")
        try:
            self.scene.add_object_frame(name, segment, body, T_segment_frame)
        except ValueError as error:
            raise ConfigurationError(str(error)) from error
        if self.configured:
            self._after_scene_change()
        self._advance(Stage.OBJECT_FRAMES)

    def add_virtual_kinematic_chain(
        self,
        name: str,
        o1: str,
        o2: str,
        chain: str | ChainDefinition = "cartesian",
        *,
        initial: Sequence[float] | None = None,
        **chain_parameters: float,
    ) -> VirtualKinematicChain:
        """Add a VKC between object frames ``o1`` and ``o2`` (a ready chain or your own);
        on a configured application its loop is closed at once."""
        self._check_stage(Stage.VKCS, f"add VKC {name!r}")
        self._check_unused(name)
        call = VKCCall(o1, o2, chain, initial, dict(chain_parameters))
        vkc = self._make_vkc(name, call)
        if self.configured:
            self._start_vkc(vkc)
        self.vkcs[name] = vkc
        self._vkc_calls[name] = call
        if self.configured:
            self._link_uncertainty()
        self._advance(Stage.VKCS)
        return vkc

    def add_constraint_controller(
        self,
        name: str,
        o1: str | None,
        o2: str | None,
        vkc: str | None,
        priority: int,
        *,
        outputs: Sequence[str] | None = None,
        kp: float | Sequence[float] = 1.0,
        weights: float | Sequence[float] = 1.0,
        active: bool = False,
        trajectory: TrajectoryGenerator | None = None,
        max_error: float | Sequence[float] | None = None,
        ranges: Mapping[str, tuple[float | None, float | None]] | None = None,
    ) -> ConstraintController:
        """Add a CC on ``vkc`` (between ``o1`` and ``o2``) at ``priority`` (1 = highest).

        ``outputs`` defaults to all feature coordinates of the VKC. A CC on joints only
        passes ``None`` for ``o1``, ``o2`` and ``vkc``. Outputs named in ``ranges``
        (``{output: (ymin, ymax)}``, None = open side) are range outputs
        ``ymin ≤ y ≤ ymax`` instead of equalities. On a configured application the CC's
        trajectory starts now and the priority levels are laid out again.
        """
        self._check_stage(Stage.CCS, f"add constraint-controller {name!r}")
        self._check_unused(name)
        call = CCCall(o1, o2, vkc, priority, outputs, kp, weights, active, trajectory,
                      max_error, ranges)
        cc = self._make_cc(name, call)
        self.ccs[name] = cc
        self._cc_calls[name] = call
        if self.configured:
            cc.trajectory_start_time = self.time
            self._relayout()
        self._advance(Stage.CCS)
        return cc

    def add_solver(
        self,
        name: str = "Solver",
        kind: str = "wdls",
        *,
        joint_limits: JointLimitSettings | None = None,
        **options: Any,
    ) -> None:
        """Choose the solver (``wdls``, ``weighted_qp``, ``cascade_qp``); options go to the
        solver's constructor. ``joint_limits`` (default: on, margin 0.02, gain 10) is used
        by solvers that take bounds (the QP solvers). A configured application replaces
        its solver with :meth:`replace_solver`.
        """
        self._check_stage(Stage.SOLVER, f"add solver {name!r}")
        if self.solver is not None:
            raise ConfigurationError(f"a solver ({self.solver_name!r}) was added already")
        self.solver = self._new_solver(kind, options)
        self.solver_name = name
        self.solver_options = dict(options)
        if joint_limits is not None:
            self.joint_limit_settings = joint_limits
        self._advance(Stage.SOLVER)

    @staticmethod
    def _new_solver(kind: str, options: dict[str, Any]) -> Any:
        try:
            return make_solver(kind, **options)
        except (TypeError, ValueError) as error:
            raise ConfigurationError(str(error)) from error

    # ======================================================================== configure
    def configure(self) -> None:
        """Size the priority levels, start the simulated robots and close every loop."""
        if self._stage == Stage.CONFIGURED:
            return
        if self.solver is None:
            raise ConfigurationError("add a solver before configure() (add_solver('Solver'))")
        if not self.scene.robots:
            raise ConfigurationError("the scene has no robot: add one with add_robot()")
        self._start_robots({})
        self._relayout()
        self._remake_joint_limits()
        self._remake_moving_objects()
        self.remake_estimation()
        assert self.robots is not None
        self.scene.update(self.robots.q)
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

    @property
    def configured(self) -> bool:
        """Whether :meth:`configure` has run."""
        return self._stage == Stage.CONFIGURED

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
        multiply = np.multiply
        estimator = self.estimator
        for slot in self._layout.slots:
            cc = slot.cc
            cc.write_jacobian(slot.A)
            slot.ydot[:] = cc.ydot_desired
            multiply(cc.wy_local, cc.wy_global, out=slot.wy)
            if slot.ydot_min is not None and slot.ydot_max is not None:
                slot.ydot_min[:] = cc.ydot_min
                slot.ydot_max[:] = cc.ydot_max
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
        if limits is not None:
            lower, upper = limits.velocity_bounds(q)
            qdot_desired = solver.solve(
                self.levels, wq=self.joint_weights, lower=lower, upper=upper
            )
            self.last_tick_bounds = (lower, upper)
        else:
            qdot_desired = solver.solve(self.levels, wq=self.joint_weights)
            self.last_tick_bounds = None
        self.qdot_desired = qdot_desired
        self.last_tick_step = self.steps
        self.last_tick_q = q
        self.last_tick_qdot = qdot_desired
        return qdot_desired

    def _actuate(self, qdot_desired: FloatArray, dt: float) -> FloatArray:
        """The simulated robots apply ``q̇d`` (saturated); each VKC keeps its ``χ̇f`` for the
        next prediction; time advances. Returns the applied ``q̇``."""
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
