"""Edits of a configured, running application, valid between two ticks.

Adding is the configuration calls themselves (``add_robot``, ``add_object_frame``, …, on a
configured application). This module adds replace, remove and rename for robots, objects,
object frames, VKCs and CCs, the solver's replacement, ``set_body_pose`` and
``set_frame_offset`` (which close the affected loops again) and ``hold()``.

What an edit does not touch keeps its state: the joint positions ``q``, the VKCs' ``χf``,
the CCs' trajectory clocks, activations and live-tuned gains and weights; an edit builds
what it needs first and changes the application only when that worked, so a refused edit
changes nothing. Allocations happen here, never in the tick: the priority levels are laid
out again only when the CCs change.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from studio.engine.config import CCCall, ConfigurationError, JointLimitSettings, VKCCall
from studio.engine.structure import Structure
from studio.estimation.uncertainty import UncertaintyCoordinate
from studio.scene.objects import SceneObject
from studio.scene.robot import Robot
from studio.solvers import make_solver
from studio.tasks.constraint import ConstraintController
from studio.tasks.trajectories import TrajectoryGenerator
from studio.tasks.vkc import ChainDefinition, LoopClosureError, VirtualKinematicChain


def body_pose_setter(body: Robot | SceneObject, T_world_base: pin.SE3) -> None:
    """Place a robot's or object's base in the world."""
    if isinstance(body, Robot):
        body.set_base_pose(T_world_base)
    else:
        body.T_world_base = T_world_base.copy()


def _renamed_keys(items: Mapping[str, Any], old: str, new: str) -> dict[str, Any]:
    """``items`` with key ``old`` renamed ``new``, in the same order."""
    return {new if key == old else key: value for key, value in items.items()}


class LiveEdits(Structure):
    """Replace, remove and rename on a configured application (see the module docstring)."""

    # ------------------------------------------------------------------------ hold still
    def hold(self) -> None:
        """Stand still: zero the applied joint velocities, ``q̇d`` and every VKC's feature
        velocity (so the next prediction starts from rest)."""
        if self.robots is not None:
            self.robots.hold()
        self.qdot_desired = np.zeros_like(self.qdot_desired)
        for vkc in self.vkcs.values():
            vkc.feature_velocities = np.zeros_like(vkc.feature_velocities)

    def set_rate_hz(self, rate_hz: float) -> None:
        """Change the control rate; the simulated time goes on from where it is."""
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise ConfigurationError(f"rate_hz must be a positive number, got {rate_hz}")
        self.rate_hz = float(rate_hz)
        self.dt = 1.0 / self.rate_hz
        self.steps = round(self.time * self.rate_hz)
        self.time = self.steps * self.dt

    # ------------------------------------------------------------------- robots, objects
    def _require_configured(self, what: str) -> None:
        if self.robots is None:
            raise ConfigurationError(f"cannot {what}: configure() the application first")

    def _body(self, name: str) -> Robot | SceneObject:
        scene = self.scene
        body = scene.robots.get(name) or scene.objects.get(name)
        if body is None:
            known = ", ".join([*scene.robots, *scene.objects]) or "none"
            raise ConfigurationError(f"unknown robot or object {name!r} (robots and objects: "
                                     f"{known})")
        return body

    def remove_body(self, name: str) -> None:
        """Remove robot or object ``name`` (no frame, no CC output may use it), with its
        known motion, uncertainty coordinates and joint limits' overrides."""
        self._require_configured(f"remove {name!r}")
        body = self._body(name)
        if isinstance(body, Robot):
            joints = {f"{name}.{joint}" for joint in body.joint_names}
            users = [cc.name for cc in self.ccs.values() if joints & set(cc.output_names)]
            if users:
                raise ConfigurationError(f"robot {name!r}: CCs {', '.join(users)} use its "
                                         "joints: remove them first")
        state = self._joint_state()
        try:
            self.scene.remove_body(name)
        except ValueError as error:
            raise ConfigurationError(str(error)) from error
        self._initial_q.pop(name, None)
        self._drivers.pop(name, None)
        self._motions.pop(name, None)
        if self._uncertainty.pop(name, None) is not None:
            self.remake_estimation()
        if isinstance(body, Robot):
            self._restack(state)
        else:
            self._after_scene_change()

    def rename_body(self, old: str, new: str) -> None:
        """Rename robot or object ``old``: its frames follow; a robot's joints become
        ``new.joint`` in every CC's outputs and in the joint limits' overrides."""
        body = self._body(old)
        if new == old:
            return
        self._check_unused(new)
        try:
            self.scene.rename_body(old, new)
        except ValueError as error:
            raise ConfigurationError(str(error)) from error
        self._initial_q = _renamed_keys(self._initial_q, old, new)
        self._drivers = _renamed_keys(self._drivers, old, new)
        if self.robots is not None:
            self.robots.rename(old, new)
        self._motions = _renamed_keys(self._motions, old, new)
        self._uncertainty = _renamed_keys(self._uncertainty, old, new)
        for uncertain in self.estimator.bodies if self.estimator is not None else ():
            if uncertain.name == old:
                uncertain.name = new
        if not isinstance(body, Robot) or self.robots is None:
            return
        prefix = f"{old}."

        def renamed(joint: str) -> str:
            return f"{new}.{joint[len(prefix):]}" if joint.startswith(prefix) else joint

        users = set()
        for name, call in self._cc_calls.items():
            if call.outputs is not None and any(o.startswith(prefix) for o in call.outputs):
                call.outputs = [renamed(o) for o in call.outputs]
                if call.ranges is not None:
                    call.ranges = {renamed(o): r for o, r in call.ranges.items()}
                users.add(name)
        overrides = self.joint_limit_settings.overrides
        self.joint_limit_settings.overrides = {renamed(j): o for j, o in overrides.items()}
        self.ccs = self._rebuilt_ccs(users, tuning=True)
        self._remake_joint_limits()
        self._relayout()

    def set_body_pose(self, name: str, T_world_base: pin.SE3) -> None:
        """Move a robot's base or an object; the loops on its frames close again (if they
        do not, the body goes back and ``LoopClosureError`` is raised)."""
        body = self._body(name)
        T_old = body.T_world_base.copy()
        frames = {f.name for f in self.scene.object_frames.values() if f.body == name}

        def place(T: pin.SE3) -> None:
            body_pose_setter(body, T)
            if isinstance(body, SceneObject):
                for frame in frames:
                    self.scene.refresh_object_frame(frame)

        self._moved(frames, lambda: place(T_world_base), lambda: place(T_old))
        if self._motions:
            self._remake_moving_objects()

    def set_frame_offset(self, name: str, T_segment_frame: pin.SE3) -> None:
        """Change object frame ``name``'s offset on its segment; its loops close again."""
        frame = self.scene.object_frames.get(name)
        if frame is None:
            raise ConfigurationError(f"unknown object frame {name!r}")
        T_old = frame.T_segment_frame

        def place(T: pin.SE3) -> None:
            frame.T_segment_frame = T.copy()
            self.scene.refresh_object_frame(name)

        self._moved({name}, lambda: place(T_segment_frame), lambda: place(T_old))
        if self._motions:
            self._remake_moving_objects()

    def _moved(self, frames: set[str], move: Callable[[], None],
               back: Callable[[], None]) -> None:
        """``move()``, then close the loops of the VKCs on ``frames`` again; if one does
        not close, ``back()`` and close them where they were."""
        move()
        try:
            self._reclose(frames)
        except LoopClosureError:
            back()
            self._reclose(frames)
            raise

    def _reclose(self, frames: set[str]) -> None:
        self._update_scene()
        if self.robots is None:
            return
        for vkc in self.vkcs.values():
            if vkc.o1.name in frames or vkc.o2.name in frames:
                vkc.initialize()

    # --------------------------------------------------------------------- object frames
    def replace_object_frame(
        self, name: str, segment: str, body: str, T_segment_frame: pin.SE3 | None = None
    ) -> None:
        """Attach object frame ``name`` elsewhere; the VKCs on it (and their CCs) are built
        again on the new frame, continuing their run."""
        old = self.scene.frame(name)
        offset = pin.SE3.Identity() if T_segment_frame is None else T_segment_frame
        if (old.body, old.segment) == (body, segment):
            self.set_frame_offset(name, offset)
            return
        try:
            self.scene.set_object_frame(self.scene.make_object_frame(name, segment, body, offset))
        except ValueError as error:
            raise ConfigurationError(str(error)) from error
        try:
            self._rebuild_vkcs({v for v, c in self._vkc_calls.items() if name in (c.o1, c.o2)})
        except (ConfigurationError, LoopClosureError):
            self.scene.set_object_frame(old)
            raise
        self._after_scene_change()

    def remove_object_frame(self, name: str) -> None:
        """Remove object frame ``name`` (no VKC or sensor may use it)."""
        frame = self.scene.frame(name)
        users = [v for v, call in self._vkc_calls.items() if name in (call.o1, call.o2)]
        users += [s for s, frame_name, _ in self._sensor_options if frame_name == name]
        if users:
            raise ConfigurationError(f"object frame {name!r} is used by {', '.join(users)}: "
                                     "remove them first")
        self.scene.remove_object_frame(frame.name)
        self._after_scene_change()

    def rename_object_frame(self, old: str, new: str) -> None:
        """Rename object frame ``old``; the VKCs, CCs and sensors on it follow."""
        if new == old:
            return
        try:
            self.scene.rename_object_frame(old, new)
        except ValueError as error:
            raise ConfigurationError(str(error)) from error
        for vkc_call in self._vkc_calls.values():
            vkc_call.o1 = new if vkc_call.o1 == old else vkc_call.o1
            vkc_call.o2 = new if vkc_call.o2 == old else vkc_call.o2
        for cc_call in self._cc_calls.values():
            cc_call.o1 = new if cc_call.o1 == old else cc_call.o1
            cc_call.o2 = new if cc_call.o2 == old else cc_call.o2
        self._sensor_options = [(s, new if f == old else f, o)
                                for s, f, o in self._sensor_options]

    # ------------------------------------------------------------------------------ VKCs
    def replace_virtual_kinematic_chain(
        self,
        name: str,
        o1: str,
        o2: str,
        chain: str | ChainDefinition = "cartesian",
        *,
        initial: Sequence[float] | None = None,
        **chain_parameters: float,
    ) -> VirtualKinematicChain:
        """Replace VKC ``name`` (its loop is closed at once); the CCs on it are built again
        on the new chain, continuing their run."""
        self._vkc_of(name)
        previous = self._vkc_calls[name]
        self._vkc_calls[name] = VKCCall(o1, o2, chain, initial, dict(chain_parameters))
        try:
            self._rebuild_vkcs({name})
        except (ConfigurationError, LoopClosureError):
            self._vkc_calls[name] = previous
            raise
        return self.vkcs[name]

    def _rebuild_vkcs(self, names: set[str]) -> None:
        """Build VKCs ``names`` again from their calls and the CCs on them; commit only
        when every one was built and closed its loop."""
        vkcs = {n: self._make_vkc(n, self._vkc_calls[n]) if n in names else v
                for n, v in self.vkcs.items()}
        if self.robots is not None:
            self._update_scene()
            for n in names:
                vkcs[n].initialize()
        old_vkcs, self.vkcs = self.vkcs, vkcs
        users = {n for n, call in self._cc_calls.items() if call.vkc in names}
        frames_before = {n: (self._cc_calls[n].o1, self._cc_calls[n].o2) for n in users}
        try:
            for n in users:  # the CCs' frames follow their VKC's
                call = self._cc_calls[n]
                chain = self._vkc_calls[call.vkc or ""]
                call.o1, call.o2 = chain.o1, chain.o2
            ccs = self._rebuilt_ccs(users, tuning=True)
        except ConfigurationError:
            self.vkcs = old_vkcs
            for n, (o1, o2) in frames_before.items():
                self._cc_calls[n].o1, self._cc_calls[n].o2 = o1, o2
            raise
        self.ccs = ccs
        self._relayout()
        self._link_uncertainty()

    def remove_virtual_kinematic_chain(self, name: str) -> None:
        """Remove VKC ``name`` (no CC may use it)."""
        self._vkc_of(name)
        users = [n for n, call in self._cc_calls.items() if call.vkc == name]
        if users:
            raise ConfigurationError(f"VKC {name!r} is used by {', '.join(users)}: "
                                     "remove them first")
        del self.vkcs[name]
        del self._vkc_calls[name]
        self._link_uncertainty()

    def rename_virtual_kinematic_chain(self, old: str, new: str) -> None:
        """Rename VKC ``old``; the CCs on it follow."""
        vkc = self._vkc_of(old)
        if new == old:
            return
        self._check_unused(new)
        vkc.name = new
        self.vkcs = _renamed_keys(self.vkcs, old, new)
        self._vkc_calls = _renamed_keys(self._vkc_calls, old, new)
        for call in self._cc_calls.values():
            call.vkc = new if call.vkc == old else call.vkc

    def _vkc_of(self, name: str) -> VirtualKinematicChain:
        if name not in self.vkcs:
            raise ConfigurationError(f"unknown VKC {name!r} (VKCs: {', '.join(self.vkcs)})")
        return self.vkcs[name]

    # ------------------------------------------------------------------------------- CCs
    def replace_constraint_controller(
        self,
        name: str,
        o1: str | None,
        o2: str | None,
        vkc: str | None,
        priority: int,
        *,
        keep_trajectory: bool = False,
        outputs: Sequence[str] | None = None,
        kp: float | Sequence[float] = 1.0,
        weights: float | Sequence[float] = 1.0,
        active: bool = False,
        trajectory: TrajectoryGenerator | None = None,
        max_error: float | Sequence[float] | None = None,
        ranges: Mapping[str, tuple[float | None, float | None]] | None = None,
    ) -> ConstraintController:
        """Replace CC ``name`` (same place in its level's order). The new CC keeps the old
        one's activation ``Wy_global``; with ``keep_trajectory`` also its running
        trajectory generator and clock (when the outputs agree in number)."""
        previous = self._cc_of(name)
        call = CCCall(o1, o2, vkc, priority, outputs, kp, weights, active, trajectory,
                      max_error, ranges)
        cc = self._make_cc(name, call)
        cc.trajectory_start_time = self.time
        cc.continue_from(previous, trajectory=keep_trajectory)
        self.ccs[name] = cc
        self._cc_calls[name] = call
        self._relayout()
        return cc

    def remove_constraint_controller(self, name: str) -> None:
        """Remove CC ``name`` (its priority level shrinks, or goes)."""
        self._cc_of(name)
        del self.ccs[name]
        del self._cc_calls[name]
        self._relayout()

    def rename_constraint_controller(self, old: str, new: str) -> None:
        """Rename CC ``old`` (its rows' labels follow)."""
        cc = self._cc_of(old)
        if new == old:
            return
        self._check_unused(new)
        cc.name = new
        self.ccs = _renamed_keys(self.ccs, old, new)
        self._cc_calls = _renamed_keys(self._cc_calls, old, new)
        self._relayout()

    def _cc_of(self, name: str) -> ConstraintController:
        if name not in self.ccs:
            raise ConfigurationError(
                f"unknown constraint-controller {name!r} (CCs: {', '.join(self.ccs)})")
        return self.ccs[name]

    # ----------------------------------------------------------- solver, motion, estimation
    def replace_solver(
        self,
        name: str,
        kind: str,
        *,
        joint_limits: JointLimitSettings | None = None,
        **options: Any,
    ) -> None:
        """Replace the solver (a new one of ``kind`` with ``options``) and its joint-limit
        settings; the next tick solves with it."""
        try:
            solver = make_solver(kind, **options)
        except ValueError as error:
            raise ConfigurationError(str(error)) from error
        settings_before = self.joint_limit_settings
        solver_before = self.solver
        self.solver = solver
        if joint_limits is not None:
            self.joint_limit_settings = joint_limits
        try:
            self._remake_joint_limits()
        except ConfigurationError:
            self.solver, self.joint_limit_settings = solver_before, settings_before
            raise
        self.solver_name = name
        self.solver_options = dict(options)

    def set_motion(self, name: str, motion: TrajectoryGenerator | None) -> None:
        """Give object ``name`` a known motion of its base position (None: none)."""
        body = self._body(name)
        if motion is None:
            self._motions.pop(name, None)
        else:
            if name in self._uncertainty:
                raise ConfigurationError(f"object {name!r}: a known motion and uncertainty "
                                         "coordinates together are not supported")
            self._check_motion(body, motion)
            self._motions[name] = motion
        self._remake_moving_objects()

    @staticmethod
    def _check_motion(body: Robot | SceneObject, motion: TrajectoryGenerator) -> None:
        if isinstance(body, Robot):
            raise ConfigurationError(
                f"robot {body.name!r}: only objects can have a known motion (robots move by q)"
            )
        if motion.dimension != 3:
            raise ConfigurationError(
                f"object {body.name!r}: a motion needs 3 outputs (x, y, z), got "
                f"{motion.dimension}"
            )

    def set_estimation(
        self,
        uncertainty: Mapping[str, Sequence[UncertaintyCoordinate]],
        sensors: Sequence[tuple[str, str, dict[str, Any]]],
    ) -> None:
        """Replace every body's uncertainty coordinates and the sensors (``(name, frame,
        options)``); the estimation starts again from the initial estimates."""
        before = (self._uncertainty, self._sensor_options)
        self._uncertainty = {name: list(c) for name, c in uncertainty.items()}
        self._sensor_options = [(s, f, dict(o)) for s, f, o in sensors]
        try:
            self.remake_estimation()
        except (ConfigurationError, ValueError):
            self._uncertainty, self._sensor_options = before
            self.remake_estimation()
            raise
