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

One tick (deterministic order):

1. robots: read ``q`` (simulated), forward kinematics and object-frame Jacobians;
2. scene: ``T_o1_o2`` of every VKC;
3. tasks: VKC prediction and loop closure, CC outputs, trajectories and ``ẏ°d``;
4. scene: per priority level ``A = Cq + Cf Jf⁻¹ J_rel``, ``ẏ°d`` and ``Wy``;
5. solver → ``q̇d`` (the QP solvers also get the joint limits as velocity bounds); the
   simulated robots apply it; the VKCs keep ``χ̇f = H q̇`` for the next prediction.

Objects with a known motion are moved (and the frames on them refreshed) before step 1.
With uncertainty coordinates (:meth:`Application.add_uncertainty`, docs/estimation.md) the
estimation step (the notes' step 6: readings of the simulated sensors, EKF prediction and
correction of ``χ̂u``) runs after step 1, so that the sensors see the tick's ``q`` and the
tasks of step 3 the freshest estimate; the frames on uncertain objects and robot bases
follow ``χ̂u`` (a robot's sensors see its true base), the VKCs predict
``χ̇f = H q̇ + Hu χ̂̇u`` and the CCs ask ``A q̇ = ẏ°d − Cf Hu χ̂̇u``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from studio.collision.constraints import DistanceConstraints
from studio.estimation.estimator import Estimator
from studio.estimation.robot_base import UncertainRobot
from studio.estimation.uncertainty import UncertainBody, UncertainObject, UncertaintyCoordinate
from studio.scene.motion import MovingObject
from studio.scene.objects import SceneObject, is_object_model, make_object
from studio.scene.robot import Robot
from studio.scene.scene import Scene, joint_column
from studio.sim.robots import SimulatedRobots
from studio.sim.sensors import LaserDistanceSensor
from studio.solvers.base import PrioritySolver
from studio.solvers.cascade_qp import CascadeQPSolver
from studio.solvers.joint_weights import JointWeights
from studio.solvers.levels import PriorityLevel
from studio.solvers.limits import JointLimits
from studio.solvers.wdls import WDLSPrioritySolver
from studio.solvers.weighted_qp import WeightedQPSolver
from studio.spatial import FloatArray
from studio.tasks.constraint import ConstraintController
from studio.tasks.library import make_chain
from studio.tasks.trajectories import TrajectoryGenerator
from studio.tasks.vkc import ChainDefinition, VirtualKinematicChain

SOLVERS: dict[str, type[PrioritySolver]] = {
    "wdls": WDLSPrioritySolver,
    "weighted_qp": WeightedQPSolver,
    "cascade_qp": CascadeQPSolver,
}


class Stage(IntEnum):
    """Configuration stages, in the manual's order."""

    ROBOTS = 0
    OBJECT_FRAMES = 1
    VKCS = 2
    CCS = 3
    SOLVER = 4
    CONFIGURED = 5


_STAGE_WORDS = {
    Stage.ROBOTS: "robots and objects",
    Stage.OBJECT_FRAMES: "object frames",
    Stage.VKCS: "virtual kinematic chains",
    Stage.CCS: "constraint-controllers",
    Stage.SOLVER: "the solver",
    Stage.CONFIGURED: "configure()",
}


class ConfigurationError(ValueError):
    """A configuration call is invalid (unknown name, duplicate, wrong order)."""


@dataclass(slots=True)
class _LevelSlot:
    """Where one CC's rows live in its priority level's buffers (views, made once)."""

    cc: ConstraintController
    level: int
    rows: slice
    A: FloatArray
    ydot: FloatArray
    wy: FloatArray
    #: views of the level's inequality bounds (None: the CC has no range outputs)
    ydot_min: FloatArray | None = None
    ydot_max: FloatArray | None = None
    #: ``B = Cf Hu`` needs refreshing each tick (the CC's VKC touches uncertain objects)
    uncertain: bool = False


@dataclass
class JointLimitOverride:
    """Changes of one joint's limits (None: as for all joints). ``enabled=False`` drops the
    joint's position limits; its velocity limit stays (``velocity=inf`` drops that too).
    """

    enabled: bool | None = None
    margin: float | None = None
    gain: float | None = None
    lower: float | None = None
    upper: float | None = None
    velocity: float | None = None


@dataclass
class JointLimitSettings:
    """Joint limits the QP solvers enforce: position limits as velocity bounds
    ``gain (lower + margin − q) ≤ q̇ ≤ gain (upper − margin − q)`` intersected with the
    velocity limits; the URDF's limits unless overridden per joint (``Robot.joint`` or a
    unique bare joint name). ``enabled=False`` passes no bounds at all. Solvers without
    bounds (``wdls``) get none.
    """

    enabled: bool = True
    margin: float = 0.02
    gain: float = 10.0
    overrides: dict[str, JointLimitOverride] = field(default_factory=dict)


class Application:
    """An iTaSC application: the scene, its tasks and a solver, ticked at ``rate_hz``.

    Attributes:
        scene: robots, objects and object frames.
        vkcs: virtual kinematic chains by name.
        ccs: constraint-controllers by name, in the order they were added.
        solver: the priority solver (after :meth:`add_solver`).
        robots: the simulated robots (after :meth:`configure`).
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
        self.vkcs: dict[str, VirtualKinematicChain] = {}
        self.ccs: dict[str, ConstraintController] = {}
        self.solver: PrioritySolver | None = None
        self.solver_name = ""
        self.robots: SimulatedRobots | None = None
        self.time = 0.0
        self.steps = 0
        #: ``Wq`` per joint and the locked joints (:mod:`studio.solvers.joint_weights`)
        self.joint_weight_settings = JointWeights({})
        self._pending_joint_weights: list[tuple[str, Any, Any]] = []
        self.levels: list[PriorityLevel] = []
        self.level_priorities: list[int] = []
        self._slots: list[_LevelSlot] = []
        self._initial_q: dict[str, FloatArray] = {}
        self._stage = Stage.ROBOTS
        self.qdot_desired: FloatArray = np.zeros(0)
        self._motions: dict[str, TrajectoryGenerator] = {}
        #: objects with a known motion (after configure)
        self.moving_objects: list[MovingObject] = []
        self.joint_limit_settings = JointLimitSettings()
        #: the joint limits handed to the solver (None: the solver takes no bounds)
        self.joint_limits: JointLimits | None = None
        #: per level, per row: ``CC.output`` (to name what gave way in slack reports)
        self.row_labels: list[list[str]] = []
        self._uncertainty: dict[str, list[UncertaintyCoordinate]] = {}
        self._sensor_options: list[tuple[str, str, dict[str, Any]]] = []
        #: the estimation (after configure, if any object has uncertainty coordinates)
        self.estimator: Estimator | None = None
        #: feed forward ``−B χ̂̇u`` into the CCs' right-hand sides (tests switch it off)
        self.feed_forward = True
        self._uncertain_vkcs: list[VirtualKinematicChain] = []
        #: the scene hooks of the uncertain robots (studio/estimation/robot_base.py)
        self._estimation_hooks: list[Callable[[], None]] = []
        #: the solver's constructor options (to build a twin for inspection)
        self.solver_options: dict[str, Any] = {}
        #: read-only record of the last control tick, for :mod:`studio.introspection`:
        #: its step number (None: no tick solved yet), the joint positions ``q`` it used,
        #: the solver's ``q̇d`` and the joint-velocity bounds it was given (None: none)
        self.last_tick_step: int | None = None
        self.last_tick_q: FloatArray = np.zeros(0)
        self.last_tick_qdot: FloatArray = np.zeros(0)
        self.last_tick_bounds: tuple[FloatArray, FloatArray] | None = None
        #: collision pairs as distance constraints (docs/collisions.md)
        self.collisions = DistanceConstraints()

    # ================================================================= configuration calls
    def _check_stage(self, stage: Stage, what: str) -> None:
        """Raise unless a call of ``stage`` may come now (the stage advances on success)."""
        if self._stage == Stage.CONFIGURED:
            raise ConfigurationError(
                f"cannot {what}: the application is configured already (build a new one)"
            )
        if stage < self._stage:
            raise ConfigurationError(
                f"cannot {what} after {_STAGE_WORDS[self._stage]} were added: the order is "
                "robots → object frames → VKCs → constraint-controllers → solver"
            )

    def _advance(self, stage: Stage) -> None:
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
        """
        self._check_stage(Stage.ROBOTS, f"add robot {name!r}")
        self._check_unused(name)
        body: Robot | SceneObject
        if isinstance(model, Robot | SceneObject) and model.name != name:
            raise ConfigurationError(
                f"add_robot({name!r}, ...): the given model is named {model.name!r}; "
                "use the same name"
            )
        try:
            if isinstance(model, Robot | SceneObject):
                body = model
                if T_world_base is not None:
                    body_pose_setter(body, T_world_base)
            elif is_object_model(model):
                body = make_object(model, name, T_world_base=T_world_base,
                                   parameters=parameters, project_dir=self.project_dir)
            else:
                body = Robot.from_model_name(
                    name, model, T_world_base=T_world_base, project_dir=self.project_dir
                )
        except ValueError as error:
            raise ConfigurationError(str(error)) from error
        if motion is not None:
            if isinstance(body, Robot):
                raise ConfigurationError(
                    f"robot {name!r}: only objects can have a known motion (robots move by q)"
                )
            if motion.dimension != 3:
                raise ConfigurationError(
                    f"object {name!r}: a motion needs 3 outputs (x, y, z), got {motion.dimension}"
                )
            self._motions[name] = motion
        if isinstance(body, Robot):
            if q is not None:
                q_array = np.asarray(q, dtype=float)
                if q_array.shape != (body.n_joints,) or not np.all(np.isfinite(q_array)):
                    raise ConfigurationError(
                        f"robot {name!r}: q needs {body.n_joints} finite values "
                        f"({', '.join(body.joint_names)})"
                    )
                self._initial_q[name] = q_array
            self.scene.add_robot(body)
        else:
            self.scene.add_object(body)
        self._advance(Stage.ROBOTS)
        return body

    def add_object(
        self,
        name: str,
        model: str | SceneObject = "table",
        *,
        T_world_base: pin.SE3 | None = None,
        parameters: dict[str, Any] | None = None,
        motion: TrajectoryGenerator | None = None,
    ) -> SceneObject:
        """Add an object (a ready one by name, a mesh file, an all-fixed URDF, or a
        :class:`SceneObject`), maybe moving."""
        if isinstance(model, str) and not is_object_model(model) and model.endswith(".urdf"):
            try:
                model = make_object(model, name, T_world_base=T_world_base,
                                    project_dir=self.project_dir)
            except ValueError as error:
                raise ConfigurationError(str(error)) from error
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
        estimate (a robot's sensors see its true base: docs/estimation.md)."""
        if self._stage == Stage.CONFIGURED:
            raise ConfigurationError(f"cannot add uncertainty to {name!r}: configured already")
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

    def add_laser_sensor(self, name: str, frame: str, **options: Any) -> None:
        """A simulated laser distance sensor on object frame ``frame`` (beam along +z):
        options ``sigma``, ``rate_hz``, ``dropout``, ``max_range``, ``seed``
        (:class:`~studio.sim.sensors.LaserDistanceSensor`)."""
        if self._stage == Stage.CONFIGURED:
            raise ConfigurationError(f"cannot add sensor {name!r}: configured already")
        if any(existing == name for existing, _, _ in self._sensor_options):
            raise ConfigurationError(f"duplicate sensor {name!r}")
        self._sensor_options.append((name, frame, dict(options)))

    def _make_estimator(self) -> Estimator | None:
        """The uncertain objects, sensors and EKF (None: no uncertainty coordinates)."""
        if not self._uncertainty:
            if self._sensor_options:
                raise ConfigurationError(
                    "sensors need uncertainty coordinates to correct (no object has any)"
                )
            return None
        scene = self.scene
        # a configure() retried after a failure must not leave an older robot's hook
        scene.after_update[:] = [
            hook for hook in scene.after_update if hook not in self._estimation_hooks
        ]
        self._estimation_hooks = []
        n_uncertain = sum(len(c) for c in self._uncertainty.values())
        objects: list[UncertainBody] = []
        column = 0
        for name, coordinates in self._uncertainty.items():
            frames = [f for f in scene.object_frames.values() if f.body == name]
            columns = slice(column, column + len(coordinates))
            column += len(coordinates)
            if name in scene.robots:
                robot = UncertainRobot(scene.robots[name], coordinates, frames, columns,
                                       n_uncertain)
                scene.after_update.append(robot.after_kinematics)
                self._estimation_hooks.append(robot.after_kinematics)
                objects.append(robot)
            else:
                objects.append(
                    UncertainObject(scene.objects[name], coordinates, frames, columns,
                                    n_uncertain)
                )
        sensors: list[LaserDistanceSensor] = []
        for name, frame, options in self._sensor_options:
            try:
                sensors.append(LaserDistanceSensor(name, scene.frame(frame), **options))
            except (TypeError, ValueError) as error:
                raise ConfigurationError(f"sensor {name!r}: {error}") from error
        estimator = Estimator(objects, sensors, scene.objects)
        by_body = {obj.name: obj for obj in objects}
        self._uncertain_vkcs = []
        for vkc in self.vkcs.values():
            u1 = by_body.get(vkc.o1.body)
            u2 = by_body.get(vkc.o2.body)
            if u1 is None and u2 is None:
                continue
            vkc.set_uncertainty(
                None if u1 is None else u1.Ju_world, None if u2 is None else u2.Ju_world
            )
            # share the bodies' Ju buffers: a yaw's column moves with the estimate
            if u1 is not None:
                vkc.Ju_o1 = u1.Ju_world
            if u2 is not None:
                vkc.Ju_o2 = u2.Ju_world
            self._uncertain_vkcs.append(vkc)
        for slot in self._slots:
            slot.uncertain = slot.cc.vkc is not None and slot.cc.vkc.Hu is not None
        return estimator

    def add_object_frame(
        self, name: str, segment: str, body: str, T_segment_frame: pin.SE3 | None = None
    ) -> None:
        """Attach object frame ``name`` to ``segment`` of ``body`` (a robot or object)."""
        self._check_stage(Stage.OBJECT_FRAMES, f"add object frame {name!r}")
        try:
            self.scene.add_object_frame(name, segment, body, T_segment_frame)
        except ValueError as error:
            raise ConfigurationError(str(error)) from error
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
        """Add a VKC between object frames ``o1`` and ``o2`` (a ready chain or your own)."""
        self._check_stage(Stage.VKCS, f"add VKC {name!r}")
        self._check_unused(name)
        try:
            o1_frame = self.scene.frame(o1)
            o2_frame = self.scene.frame(o2)
            if o1 == o2:
                raise ValueError(f"VKC {name!r}: o1 and o2 are the same frame {o1!r}")
            if isinstance(chain, ChainDefinition):
                definition = chain
            else:
                definition = make_chain(chain, **chain_parameters)
            vkc = VirtualKinematicChain(
                name, o1_frame, o2_frame, definition, self.scene.n_joints, initial=initial
            )
        except ValueError as error:
            raise ConfigurationError(str(error)) from error
        self.vkcs[name] = vkc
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
        ``ymin ≤ y ≤ ymax`` instead of equalities.
        """
        self._check_stage(Stage.CCS, f"add constraint-controller {name!r}")
        self._check_unused(name)
        chain = None
        if vkc is not None:
            if vkc not in self.vkcs:
                known = ", ".join(self.vkcs) or "none yet"
                raise ConfigurationError(
                    f"CC {name!r}: unknown VKC {vkc!r} (add the VKC first; VKCs: {known})"
                )
            chain = self.vkcs[vkc]
            if (o1, o2) != (chain.o1.name, chain.o2.name):
                raise ConfigurationError(
                    f"CC {name!r}: its object frames ({o1}, {o2}) are not those of VKC {vkc!r} "
                    f"({chain.o1.name}, {chain.o2.name})"
                )
        elif outputs is None:
            raise ConfigurationError(f"CC {name!r}: a CC without a VKC must name its joint outputs")
        joint_angular = self._joint_angular()
        try:
            cc = ConstraintController(
                name,
                priority=priority,
                vkc=chain,
                outputs=list(outputs) if outputs is not None else chain.feature_names,  # type: ignore[union-attr]
                joint_names=self.scene.joint_names(),
                joint_angular=joint_angular,
                kp=kp,
                weights=weights,
                active=active,
                trajectory=trajectory,
                max_error=max_error,
                ranges=ranges,
            )
        except ValueError as error:
            raise ConfigurationError(str(error)) from error
        self.ccs[name] = cc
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
        by solvers that take bounds (the QP solvers).
        """
        self._check_stage(Stage.SOLVER, f"add solver {name!r}")
        if self.solver is not None:
            raise ConfigurationError(f"a solver ({self.solver_name!r}) was added already")
        if kind not in SOLVERS:
            raise ConfigurationError(f"unknown solver {kind!r}; solvers: {', '.join(SOLVERS)}")
        try:
            self.solver = SOLVERS[kind](**options)
        except (TypeError, ValueError) as error:
            raise ConfigurationError(f"solver {kind!r}: {error}") from error
        self.solver_name = name
        self.solver_options = dict(options)
        if joint_limits is not None:
            self.joint_limit_settings = joint_limits
        self._advance(Stage.SOLVER)

    def _check_unused(self, name: str) -> None:
        if not name:
            raise ConfigurationError("names must not be empty")
        taken = (
            name in self.scene.robots
            or name in self.scene.objects
            or name in self.vkcs
            or name in self.ccs
        )
        if taken:
            raise ConfigurationError(f"duplicate name {name!r}")

    def _joint_angular(self) -> FloatArray:
        flags: list[float] = []
        for robot in self.scene.robots.values():
            for joint_id in range(1, robot.model.njoints):
                shortname = robot.model.joints[joint_id].shortname()
                flags.append(1.0 if "JointModelR" in shortname else 0.0)
        return np.array(flags)

    # ======================================================================== configure
    def configure(self) -> None:
        """Size the priority levels, start the simulated robots and close every loop."""
        if self._stage == Stage.CONFIGURED:
            return
        if self.solver is None:
            raise ConfigurationError("add a solver before configure() (add_solver('Solver'))")
        if not self.scene.robots:
            raise ConfigurationError("the scene has no robot: add one with add_robot()")
        scene = self.scene
        n = scene.n_joints
        q0 = scene.stacked("home")
        for name, q in self._initial_q.items():
            q0[scene.joint_columns(name)] = q
        self.robots = SimulatedRobots(
            q0, scene.stacked("lower"), scene.stacked("upper"), scene.stacked("velocity_limit")
        )
        self.joint_weight_settings = JointWeights(
            {name: robot.joint_names for name, robot in scene.robots.items()}
        )
        for robot_name, weights, locked in self._pending_joint_weights:
            self.joint_weight_settings.set_robot(robot_name, weights, locked)
        self.qdot_desired = np.zeros(n)
        collisions = self.collisions
        if collisions.pairs and not self.solver.supports_distance_constraints:
            raise ConfigurationError(
                f"solver {type(self.solver).name!r} cannot keep collision pairs (it has no "
                "inequality constraints): use weighted_qp or cascade_qp"
            )
        try:
            collisions.configure(scene, self.project_dir)
        except ValueError as error:
            raise ConfigurationError(str(error)) from error
        # priority levels: CCs of the same priority stacked in the order they were added,
        # then the level's collision rows
        priorities = sorted({cc.priority for cc in self.ccs.values()} | collisions.priorities())
        self.level_priorities = priorities
        self.levels = []
        self._slots = []
        self.row_labels = []
        for level_index, priority in enumerate(priorities):
            members = [cc for cc in self.ccs.values() if cc.priority == priority]
            m_ccs = sum(cc.dimension for cc in members)
            m = m_ccs + collisions.rows_at(priority)
            level = PriorityLevel(np.zeros((m, n)), np.zeros(m), np.zeros(m))
            if any(cc.has_ranges for cc in members) or m > m_ccs:
                # only levels with range outputs carry inequality rows (WDLS fast path)
                level.inequality = np.zeros(m, dtype=bool)
                level.ydot_min = np.full(m, -np.inf)
                level.ydot_max = np.full(m, np.inf)
            self.levels.append(level)
            labels: list[str] = []
            row = 0
            for cc in members:
                rows = slice(row, row + cc.dimension)
                slot = _LevelSlot(cc, level_index, rows, level.A[rows], level.ydot[rows],
                                  level.wy[rows])
                if cc.has_ranges:
                    assert level.inequality is not None
                    assert level.ydot_min is not None and level.ydot_max is not None
                    level.inequality[rows] = cc.is_range
                    slot.ydot_min = level.ydot_min[rows]
                    slot.ydot_max = level.ydot_max[rows]
                self._slots.append(slot)
                labels += [f"{cc.name}.{output}" for output in cc.output_names]
                row += cc.dimension
            if m > m_ccs:
                labels += collisions.bind(priority, level, slice(m_ccs, m))
            self.row_labels.append(labels)
        self.joint_limits = (
            self._make_joint_limits() if self.solver.supports_bounds else None
        )
        self.moving_objects = [
            MovingObject(
                scene.objects[name],
                motion,
                [f for f in scene.object_frames.values() if f.body == name],
            )
            for name, motion in self._motions.items()
        ]
        for moving in self.moving_objects:
            moving.move_to(self.time)
        collisions.set_moving_objects(self.moving_objects)
        self.estimator = self._make_estimator()
        scene.update(self.robots.q)
        collisions.update()
        for vkc in self.vkcs.values():
            vkc.initialize()  # may raise LoopClosureError: then nothing counts as configured
        for cc in self.ccs.values():
            cc.trajectory_start_time = self.time
        self._stage = Stage.CONFIGURED

    def _make_joint_limits(self) -> JointLimits | None:
        """The joint limits of the settings, per joint (overrides applied)."""
        settings = self.joint_limit_settings
        if not settings.enabled:
            return None
        scene = self.scene
        names = scene.joint_names()
        n = len(names)
        lower = scene.stacked("lower").copy()
        upper = scene.stacked("upper").copy()
        velocity = scene.stacked("velocity_limit").copy()
        margin = np.full(n, float(settings.margin))
        gain = np.full(n, float(settings.gain))
        enabled = np.ones(n, dtype=bool)
        for joint, override in settings.overrides.items():
            column = joint_column(joint, names)
            if column is None:
                raise ConfigurationError(
                    f"joint_limits: unknown joint {joint!r} (joints: {', '.join(names)})"
                )
            if override.lower is not None:
                lower[column] = override.lower
            if override.upper is not None:
                upper[column] = override.upper
            if override.velocity is not None:
                velocity[column] = override.velocity
            if override.margin is not None:
                margin[column] = override.margin
            if override.gain is not None:
                gain[column] = override.gain
            if override.enabled is not None:
                enabled[column] = override.enabled
            if lower[column] > upper[column]:
                raise ConfigurationError(
                    f"joint_limits: joint {joint!r} has lower {lower[column]} > upper "
                    f"{upper[column]}"
                )
        try:
            return JointLimits(
                lower, upper, velocity, margin=margin, gain=gain, enabled=enabled
            )
        except ValueError as error:
            raise ConfigurationError(f"joint_limits: {error}") from error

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

    @property
    def configured(self) -> bool:
        """Whether :meth:`configure` has run."""
        return self._stage == Stage.CONFIGURED

    # ====================================================================== control tick
    def tick(self) -> FloatArray:
        """One control tick (see the module docstring); returns the applied ``q̇`` (n,)."""
        robots = self.robots
        solver = self.solver
        if robots is None or solver is None:
            raise ConfigurationError("call configure() before tick()")
        dt = self.dt
        t = self.time
        q = robots.q
        # 0. objects with a known motion (the frames on them follow)
        for moving in self.moving_objects:
            moving.move_to(t)
        # 1-2. robots and scene
        self.scene.update(q)
        # (6.) estimation: readings at this q, EKF prediction and correction of χ̂u; the
        # frames on uncertain objects follow the estimate
        estimator = self.estimator
        if estimator is not None:
            estimator.step(t, dt)
        feed_forward = estimator is not None and estimator.has_rates and self.feed_forward
        # distance constraints: the rows of the collision pairs inside their d_i
        self.collisions.update()
        # 3. tasks: VKC prediction + correction, CCs
        for vkc in self.vkcs.values():
            vkc.update(dt)
        multiply = np.multiply
        for slot in self._slots:
            cc = slot.cc
            cc.update(t, q)
            # 4. the scene assembles A, ẏ°d and Wy per priority level (into the level buffers)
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
        # 5. solver (with the joint limits as velocity bounds, if it takes bounds), robots,
        # and the twist for the next prediction
        limits = self.joint_limits
        weights = self.joint_weight_settings
        if limits is not None or (weights.any_locked and solver.supports_bounds):
            lower, upper = (
                limits.velocity_bounds(q) if limits is not None else self._free_bounds()
            )
            weights.lock_bounds(lower, upper)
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
        qdot = robots.step(qdot_desired, dt)
        for vkc in self.vkcs.values():
            vkc.set_joint_velocities(qdot)
        if estimator is not None and estimator.has_rates:
            rates = estimator.rates
            for vkc in self._uncertain_vkcs:
                assert vkc.Hu is not None
                vkc.feature_velocities += vkc.Hu @ rates
        self.steps += 1
        self.time = self.steps * dt
        return qdot



def body_pose_setter(body: Robot | SceneObject, T_world_base: pin.SE3) -> None:
    """Place a robot's or object's base in the world."""
    if isinstance(body, Robot):
        body.set_base_pose(T_world_base)
    else:
        body.T_world_base = T_world_base.copy()
