"""The manual's configuration calls (``add_robot`` … ``add_solver``) of an application.

Before ``configure()`` they must come in the manual's order (robots and objects, object
frames, VKCs, CCs, the solver); on a configured application the same calls are edits that
take effect at once (see :mod:`studio.engine.edits`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from studio.drivers.registry import DriverChoice
from studio.engine.config import (
    STAGE_WORDS,
    CCCall,
    ConfigurationError,
    JointLimitSettings,
    Stage,
    VKCCall,
)
from studio.engine.edits import LiveEdits, body_pose_setter
from studio.estimation.uncertainty import UncertaintyCoordinate
from studio.scene.objects import SceneObject, is_object_model, make_object
from studio.scene.robot import Robot
from studio.solvers import make_solver
from studio.spatial import FloatArray
from studio.tasks.constraint import ConstraintController
from studio.tasks.trajectories import TrajectoryGenerator
from studio.tasks.vkc import ChainDefinition, VirtualKinematicChain


class ConfigurationCalls(LiveEdits):
    """The configuration calls of :class:`~studio.application.Application`."""

    project_dir: Any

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
        driver: str | Mapping[str, Any] | DriverChoice | None = None,
    ) -> Robot | SceneObject:
        """Add a robot (``panda``, ``ur5``, a URDF path) or an object (``table``, ``barrel``).

        As in iTaSC 2.0 an object is a robot without joints: a ready object's name as
        ``model`` adds an object. ``q`` sets the initial joint positions [rad, m]. An object
        may have a known ``motion`` of its base position (see :mod:`studio.scene.motion`).
        On a configured application the new robot's joints are appended to the stacked
        joint vector (every VKC and CC is resized, their state kept). ``driver`` is the
        robot's driver: a type name (``kinematic``, the default; ``mujoco``; a plug-in) or
        ``{"type": ..., options}`` (docs/drivers.md).
        """
        self._check_stage(Stage.ROBOTS, f"add robot {name!r}")
        self._check_unused(name)
        body = self._load_body(name, model, T_world_base, parameters)
        if motion is not None:
            self._check_motion(body, motion)
            self._motions[name] = motion
        if isinstance(body, Robot):
            try:
                self._drivers[name] = DriverChoice.parse(driver)
            except ValueError as error:
                raise ConfigurationError(f"robot {name!r}: {error}") from error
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
                    self._drivers.pop(name, None)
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
            if is_object_model(model):
                return make_object(model, name, T_world_base=T_world_base,
                                   parameters=parameters, project_dir=self.project_dir)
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
        """Add an object (a ready one by name, a mesh file, an all-fixed URDF, or a
        :class:`SceneObject`), maybe moving."""
        if isinstance(model, str) and not is_object_model(model) and model.endswith(".urdf"):
            try:
                model = make_object(model, name, T_world_base=T_world_base,
                                    project_dir=self.project_dir)
            except ValueError as error:
                raise ConfigurationError(str(error)) from error
        if isinstance(model, str) and not is_object_model(model):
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
