"""The iTaSC application: scene + tasks + solver, and the control tick of ITASC-NOTES.md.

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
5. solver → ``q̇d``; the simulated robots apply it; the VKCs keep ``χ̇f = H q̇`` for the
   next prediction.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from studio.scene.objects import READY_OBJECTS, SceneObject, make_ready_object
from studio.scene.robot import Robot
from studio.scene.scene import Scene
from studio.sim.robots import SimulatedRobots
from studio.solvers.base import PrioritySolver
from studio.solvers.levels import PriorityLevel
from studio.solvers.wdls import WDLSPrioritySolver
from studio.spatial import FloatArray
from studio.tasks.constraint import ConstraintController
from studio.tasks.library import make_chain
from studio.tasks.trajectories import TrajectoryGenerator
from studio.tasks.vkc import ChainDefinition, VirtualKinematicChain

SOLVERS: dict[str, type[PrioritySolver]] = {"wdls": WDLSPrioritySolver}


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


class Application:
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
        self.vkcs: dict[str, VirtualKinematicChain] = {}
        self.ccs: dict[str, ConstraintController] = {}
        self.solver: PrioritySolver | None = None
        self.solver_name = ""
        self.robots: SimulatedRobots | None = None
        self.time = 0.0
        self.steps = 0
        self.joint_weights: FloatArray = np.zeros(0)
        self.levels: list[PriorityLevel] = []
        self.level_priorities: list[int] = []
        self._slots: list[_LevelSlot] = []
        self._initial_q: dict[str, FloatArray] = {}
        self._stage = Stage.ROBOTS
        self.qdot_desired: FloatArray = np.zeros(0)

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
    ) -> Robot | SceneObject:
        """Add a robot (``panda``, ``ur5``, a URDF path) or an object (``table``, ``barrel``).

        As in iTaSC 2.0 an object is a robot without joints: a ready object's name as
        ``model`` adds an object. ``q`` sets the initial joint positions [rad, m].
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
            elif model in READY_OBJECTS:
                body = make_ready_object(
                    model, name, T_world_base=T_world_base, parameters=parameters
                )
            else:
                body = Robot.from_model_name(
                    name, model, T_world_base=T_world_base, project_dir=self.project_dir
                )
        except ValueError as error:
            raise ConfigurationError(str(error)) from error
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
    ) -> SceneObject:
        """Add an object (a ready one by name, or a :class:`SceneObject`)."""
        body = self.add_robot(name, model, T_world_base=T_world_base, parameters=parameters)
        if not isinstance(body, SceneObject):
            raise ConfigurationError(f"{model!r} is a robot model, not an object")
        return body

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
    ) -> ConstraintController:
        """Add a CC on ``vkc`` (between ``o1`` and ``o2``) at ``priority`` (1 = highest).

        ``outputs`` defaults to all feature coordinates of the VKC. A CC on joints only
        passes ``None`` for ``o1``, ``o2`` and ``vkc``.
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
            )
        except ValueError as error:
            raise ConfigurationError(str(error)) from error
        self.ccs[name] = cc
        self._advance(Stage.CCS)
        return cc

    def add_solver(self, name: str = "Solver", kind: str = "wdls", **options: Any) -> None:
        """Choose the solver (``wdls``); options go to the solver's constructor."""
        self._check_stage(Stage.SOLVER, f"add solver {name!r}")
        if self.solver is not None:
            raise ConfigurationError(f"a solver ({self.solver_name!r}) was added already")
        if kind not in SOLVERS:
            raise ConfigurationError(f"unknown solver {kind!r}; solvers: {', '.join(SOLVERS)}")
        try:
            self.solver = SOLVERS[kind](**options)
        except TypeError as error:
            raise ConfigurationError(f"solver {kind!r}: {error}") from error
        self.solver_name = name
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
        self.joint_weights = np.ones(n)
        self.qdot_desired = np.zeros(n)
        # priority levels: CCs of the same priority stacked in the order they were added
        priorities = sorted({cc.priority for cc in self.ccs.values()})
        self.level_priorities = priorities
        self.levels = []
        self._slots = []
        for level_index, priority in enumerate(priorities):
            members = [cc for cc in self.ccs.values() if cc.priority == priority]
            m = sum(cc.dimension for cc in members)
            level = PriorityLevel(np.zeros((m, n)), np.zeros(m), np.zeros(m))
            self.levels.append(level)
            row = 0
            for cc in members:
                rows = slice(row, row + cc.dimension)
                views = (level.A[rows], level.ydot[rows], level.wy[rows])
                self._slots.append(_LevelSlot(cc, level_index, rows, *views))
                row += cc.dimension
        scene.update(self.robots.q)
        for vkc in self.vkcs.values():
            vkc.initialize()  # may raise LoopClosureError: then nothing counts as configured
        for cc in self.ccs.values():
            cc.trajectory_start_time = self.time
        self._stage = Stage.CONFIGURED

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
        # 1-2. robots and scene
        self.scene.update(q)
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
        # 5. solver, robots, and the twist for the next prediction
        qdot_desired = solver.solve(self.levels, wq=self.joint_weights)
        self.qdot_desired = qdot_desired
        qdot = robots.step(qdot_desired, dt)
        for vkc in self.vkcs.values():
            vkc.set_joint_velocities(qdot)
        self.steps += 1
        self.time = self.steps * dt
        return qdot


def body_pose_setter(body: Robot | SceneObject, T_world_base: pin.SE3) -> None:
    """Place a robot's or object's base in the world."""
    if isinstance(body, Robot):
        body.set_base_pose(T_world_base)
    else:
        body.T_world_base = T_world_base.copy()
