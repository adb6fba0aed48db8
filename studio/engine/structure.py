"""What an application derives from its configuration, and how it is derived again.

:class:`Structure` is the state of an :class:`~studio.application.Application` and the
steps that (re)derive its parts: the simulated robots of the stacked joints, the priority
levels, the joint limits, the known motions and the estimation. ``configure()`` runs them
once; the edits of :class:`~studio.engine.edits.LiveEdits` run only those their change
needs, so everything else keeps its state.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from studio.collision.constraints import DistanceConstraints
from studio.drivers.base import DriverFault
from studio.drivers.registry import DriverChoice
from studio.drivers.stack import RobotDrivers
from studio.engine.config import (
    CCCall,
    ConfigurationError,
    JointLimitSettings,
    Stage,
    VKCCall,
    joint_angular,
    make_joint_limits,
)
from studio.engine.estimation import EstimationSetup, link_uncertain_vkcs, make_estimation
from studio.engine.levels import LevelLayout, layout_levels
from studio.estimation.estimator import Estimator
from studio.estimation.uncertainty import UncertaintyCoordinate
from studio.scene.motion import MovingObject
from studio.scene.scene import Scene
from studio.solvers.base import PrioritySolver
from studio.solvers.joint_weights import JointWeights
from studio.solvers.levels import PriorityLevel
from studio.solvers.limits import JointLimits
from studio.spatial import FloatArray
from studio.tasks.constraint import ConstraintController
from studio.tasks.library import make_chain
from studio.tasks.trajectories import TrajectoryGenerator
from studio.tasks.vkc import ChainDefinition, VirtualKinematicChain

#: Per robot: its joint positions, joint weights and locked joints (carried across a
#: re-stacking).
JointState = dict[str, tuple[FloatArray, dict[str, float], list[str]]]


class Structure:
    """The state of an application (see :class:`~studio.application.Application`)."""

    rate_hz: float
    dt: float
    scene: Scene
    vkcs: dict[str, VirtualKinematicChain]
    ccs: dict[str, ConstraintController]
    solver: PrioritySolver | None
    solver_name: str
    solver_options: dict[str, Any]
    #: the robots' drivers, stacked (after configure; docs/drivers.md)
    robots: RobotDrivers | None
    #: every driver fault so far, in order; each also goes to :attr:`fault_listeners`
    driver_faults: list[DriverFault]
    fault_listeners: list[Any]
    time: float
    steps: int
    #: ``Wq`` per joint and the locked joints (:mod:`studio.solvers.joint_weights`)
    joint_weight_settings: JointWeights
    #: joint weights set before the robots were started: (robot, weights, locked)
    _pending_joint_weights: list[tuple[str, Any, Any]]
    #: the priority levels (the list object stays the same across edits)
    levels: list[PriorityLevel]
    level_priorities: list[int]
    #: per level, per row: ``CC.output`` (to name what gave way in slack reports)
    row_labels: list[list[str]]
    qdot_desired: FloatArray
    #: objects with a known motion (after configure)
    moving_objects: list[MovingObject]
    joint_limit_settings: JointLimitSettings
    #: the joint limits handed to the solver (None: the solver takes no bounds)
    joint_limits: JointLimits | None
    #: the estimation (after configure, if any body has uncertainty coordinates)
    estimator: Estimator | None
    #: collision pairs as distance constraints (docs/collisions.md)
    collisions: DistanceConstraints
    project_dir: Any
    _stage: Stage
    _layout: LevelLayout
    _initial_q: dict[str, FloatArray]
    #: each robot's driver (robots not named: the default, ``kinematic``)
    _drivers: dict[str, DriverChoice]
    _motions: dict[str, TrajectoryGenerator]
    _uncertainty: dict[str, list[UncertaintyCoordinate]]
    _sensor_options: list[tuple[str, str, dict[str, Any]]]
    _estimation: EstimationSetup
    _vkc_calls: dict[str, VKCCall]
    _cc_calls: dict[str, CCCall]

    @property
    def configured(self) -> bool:
        """Whether :meth:`configure` has run."""
        return self._stage == Stage.CONFIGURED

    # ------------------------------------------------------------------- names and makes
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

    def _make_vkc(self, name: str, call: VKCCall) -> VirtualKinematicChain:
        """A new VKC of ``call`` on the scene's frames (its loop not yet closed)."""
        try:
            o1_frame = self.scene.frame(call.o1)
            o2_frame = self.scene.frame(call.o2)
            if call.o1 == call.o2:
                raise ValueError(f"VKC {name!r}: o1 and o2 are the same frame {call.o1!r}")
            definition = (
                call.chain if isinstance(call.chain, ChainDefinition)
                else make_chain(call.chain, **call.parameters)
            )
            return VirtualKinematicChain(
                name, o1_frame, o2_frame, definition, self.scene.n_joints, initial=call.initial
            )
        except ValueError as error:
            raise ConfigurationError(str(error)) from error

    def _make_cc(self, name: str, call: CCCall) -> ConstraintController:
        """A new CC of ``call`` on the application's VKCs and stacked joints."""
        chain = None
        if call.vkc is not None:
            if call.vkc not in self.vkcs:
                known = ", ".join(self.vkcs) or "none yet"
                raise ConfigurationError(
                    f"CC {name!r}: unknown VKC {call.vkc!r} (add the VKC first; VKCs: {known})"
                )
            chain = self.vkcs[call.vkc]
            if (call.o1, call.o2) != (chain.o1.name, chain.o2.name):
                raise ConfigurationError(
                    f"CC {name!r}: its object frames ({call.o1}, {call.o2}) are not those of "
                    f"VKC {call.vkc!r} ({chain.o1.name}, {chain.o2.name})"
                )
        elif call.outputs is None:
            raise ConfigurationError(f"CC {name!r}: a CC without a VKC must name its joint outputs")
        outputs = list(call.outputs) if call.outputs is not None else None
        if outputs is None:
            assert chain is not None
            outputs = chain.feature_names
        try:
            return ConstraintController(
                name, priority=call.priority, vkc=chain, outputs=outputs,
                joint_names=self.scene.joint_names(), joint_angular=joint_angular(self.scene),
                kp=call.kp, weights=call.weights, active=call.active,
                trajectory=call.trajectory, max_error=call.max_error, ranges=call.ranges,
            )
        except ValueError as error:
            raise ConfigurationError(str(error)) from error

    # -------------------------------------------------------------------- derived parts
    def _joint_state(self) -> JointState:
        """Each robot's current joint positions and weights (before the scene changes)."""
        if self.robots is None:
            return {}
        settings = self.joint_weight_settings
        return {
            name: (self.robots.q[self.scene.joint_columns(name)].copy(),
                   settings.robot_weights(name), settings.robot_locked(name))
            for name in self.scene.robots
        }

    def _start_robots(self, state: JointState) -> None:
        """The robots' drivers (started, the old ones stopped): each robot at its
        ``state`` (else its initial ``q``, else its home), joint weights and locks carried
        (else those set before configure, else 1 and none)."""
        scene = self.scene
        q0 = scene.stacked("home")
        settings = JointWeights({name: robot.joint_names for name, robot in scene.robots.items()})
        for name in scene.robots:
            columns = scene.joint_columns(name)
            if name in state:
                q0[columns], weights, locked = state[name]
                settings.set_robot(name, weights, locked)
            elif name in self._initial_q:
                q0[columns] = self._initial_q[name]
        for name, weights, locked in self._pending_joint_weights:
            if name in scene.robots and name not in state:
                settings.set_robot(name, weights, locked)
        self._pending_joint_weights = []
        if self.robots is not None:
            self.robots.stop()
        try:
            self.robots = RobotDrivers.start(scene, q0, self._drivers, self.dt,
                                             self.project_dir, on_fault=self._driver_fault)
        except ValueError as error:
            raise ConfigurationError(str(error)) from error
        self.joint_weight_settings = settings
        self.qdot_desired = np.zeros(scene.n_joints)

    def _driver_fault(self, fault: DriverFault) -> None:
        """A driver faulted (its robot stopped): keep it and tell the listeners (the
        skills raise ``e_emergency``)."""
        self.driver_faults.append(fault)
        for listener in self.fault_listeners:
            listener(fault)

    def _relayout(self) -> None:
        """Lay the priority levels out again (unchanged levels are kept; in place)."""
        layout = layout_levels(self.ccs.values(), self.scene.n_joints, self._layout,
                               self.collisions)
        self._layout = layout
        self.levels[:] = layout.levels
        self.level_priorities[:] = layout.priorities
        self.row_labels[:] = layout.row_labels
        self._mark_uncertain_slots()

    def _mark_uncertain_slots(self) -> None:
        for slot in self._layout.slots:
            slot.uncertain = slot.cc.vkc is not None and slot.cc.vkc.Hu is not None

    def _remake_joint_limits(self) -> None:
        supports = self.solver is not None and self.solver.supports_bounds
        self.joint_limits = (
            make_joint_limits(self.scene, self.joint_limit_settings) if supports else None
        )

    def _remake_moving_objects(self) -> None:
        scene = self.scene
        self.moving_objects = [
            MovingObject(scene.objects[name], motion,
                         [f for f in scene.object_frames.values() if f.body == name])
            for name, motion in self._motions.items()
        ]
        for moving in self.moving_objects:
            moving.move_to(self.time)
        self.collisions.set_moving_objects(self.moving_objects)

    def remake_estimation(self) -> None:
        """Make the estimation again from the uncertainty coordinates and sensors (the
        estimate starts again from the initial values)."""
        setup = make_estimation(self.scene, self._uncertainty, self._sensor_options,
                                self.vkcs.values(), self._estimation.hooks)
        self._estimation = setup
        self.estimator = setup.estimator
        self._mark_uncertain_slots()

    def _link_uncertainty(self) -> None:
        """Link the VKCs on uncertain bodies to the estimator (after VKCs were added)."""
        if self.estimator is not None:
            self._estimation.uncertain_vkcs = link_uncertain_vkcs(
                self.vkcs.values(), self.estimator.bodies)
            self._mark_uncertain_slots()

    def _update_scene(self) -> None:
        """Kinematics at the current ``q`` (poses of frames that were added or moved)."""
        if self.robots is not None:
            self.scene.update(self.robots.q)

    def _after_scene_change(self) -> None:
        """After a body or frame was added or removed: known motions and estimation follow
        the frames, and the scene is computed at the current ``q``."""
        if self._motions:
            self._remake_moving_objects()
        if self._uncertainty:
            self.remake_estimation()
        self._update_scene()

    def _start_vkc(self, vkc: VirtualKinematicChain) -> None:
        """Close a new VKC's loop at the current ``q`` (raises ``LoopClosureError``)."""
        self._update_scene()
        vkc.initialize()

    def _rebuilt_ccs(self, names: set[str], *, tuning: bool) -> dict[str, ConstraintController]:
        """The CCs ``names`` built again from their calls (every CC in order; the others
        as they are), each continuing its former self's run (and with ``tuning`` its
        live-tuned ``Kp`` and ``Wy_local``). Nothing is committed."""
        rebuilt: dict[str, ConstraintController] = {}
        for name, cc in self.ccs.items():
            if name not in names:
                rebuilt[name] = cc
                continue
            new = self._make_cc(name, self._cc_calls[name])
            new.continue_from(cc, trajectory=True, tuning=tuning)
            rebuilt[name] = new
        return rebuilt

    def _restack(self, state: JointState) -> None:
        """After a robot came or went: robots, VKCs, CCs, limits and levels for the new
        stacked joints; each robot keeps its ``q`` and weights, VKCs and CCs their state."""
        ccs = self._rebuilt_ccs(set(self.ccs), tuning=True)
        self._start_robots(state)
        for vkc in self.vkcs.values():
            vkc.resize_joints(self.scene.n_joints)
        self.ccs = ccs
        self._remake_joint_limits()
        self._relayout()
        self._after_scene_change()
