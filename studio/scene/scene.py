"""The scene: robots, objects, their poses in the world, and the object frames on them."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

import numpy as np
import pinocchio as pin

from studio.scene.frames import ObjectFrame
from studio.scene.objects import SceneObject
from studio.scene.robot import Robot
from studio.spatial import FloatArray


def joint_column(joint: str, joint_names: Sequence[str]) -> int | None:
    """Column in ``q`` of a qualified (``Robot.joint``) or unique bare joint name, else None."""
    if joint in joint_names:
        return list(joint_names).index(joint)
    matches = [i for i, name in enumerate(joint_names) if name.split(".", 1)[-1] == joint]
    return matches[0] if len(matches) == 1 else None


class Scene:
    """Robots and objects placed in the world, and the object frames attached to them.

    The joints of all robots are stacked in the order the robots were added:
    ``q = [q_robot1, q_robot2, ...]``. :meth:`update` runs forward kinematics once per robot
    and refreshes the pose and world Jacobian of every object frame.
    """

    def __init__(self) -> None:
        self.robots: dict[str, Robot] = {}
        self.objects: dict[str, SceneObject] = {}
        self.object_frames: dict[str, ObjectFrame] = {}
        self._joint_columns: dict[str, slice] = {}
        self.n_joints = 0
        self._frame_serial = 0
        #: called after every :meth:`update` (e.g. frames on a robot whose base is
        #: estimated move to the estimate: studio/estimation/robot_base.py)
        self.after_update: list[Callable[[], None]] = []
        #: what :meth:`update` runs through, made again after every change of the robots
        #: or the frames (None: to be made): the robots with their columns of ``q``, the
        #: frames on robots with their robot
        self._kinematics_plan: tuple[list[tuple[Robot, slice]],
                                     list[tuple[ObjectFrame, Robot]]] | None = None

    # ----------------------------------------------------------------------------- building
    def add_robot(self, robot: Robot) -> None:
        """Add a robot; its joints are appended to the stacked joint vector."""
        self._kinematics_plan = None
        self._check_new_body(robot.name)
        self.robots[robot.name] = robot
        self._joint_columns[robot.name] = slice(self.n_joints, self.n_joints + robot.n_joints)
        self.n_joints += robot.n_joints
        for frame in self.object_frames.values():
            frame.J_world_frame = np.zeros((6, self.n_joints))

    def add_object(self, obj: SceneObject) -> None:
        """Add an object (a body without controlled joints)."""
        self._check_new_body(obj.name)
        self.objects[obj.name] = obj

    def add_object_frame(
        self, name: str, segment: str, body: str, T_segment_frame: pin.SE3 | None = None
    ) -> ObjectFrame:
        """Attach object frame ``name`` to ``segment`` of robot or object ``body``.

        The argument order follows the manual's ``addObjectFrame(name, segment, robot)``.
        """
        if name in self.object_frames:
            raise ValueError(f"duplicate object frame {name!r}")
        frame = self.make_object_frame(name, segment, body, T_segment_frame)
        self.object_frames[name] = frame
        self._kinematics_plan = None
        return frame

    def make_object_frame(
        self, name: str, segment: str, body: str, T_segment_frame: pin.SE3 | None = None
    ) -> ObjectFrame:
        """A frame on ``segment`` of ``body``, not (yet) one of the scene's frames (see
        :meth:`set_object_frame`)."""
        offset = pin.SE3.Identity() if T_segment_frame is None else T_segment_frame
        frame = ObjectFrame(name, body, segment, offset)
        self._kinematics_plan = None  # a robot's data is made again with a new frame
        if body in self.robots:
            robot = self.robots[body]
            # a serial keeps the pinocchio name unique when a frame is made again
            self._frame_serial += 1
            frame.pin_frame_id = robot.add_frame(
                f"itasc/{name}#{self._frame_serial}", segment, offset
            )
            frame.joint_columns = self._joint_columns[body]
        elif body in self.objects:
            obj = self.objects[body]
            frame.T_world_frame = obj.segment_pose(segment) * offset
        else:
            raise ValueError(
                f"object frame {name!r}: unknown robot or object {body!r}; the scene has "
                + (", ".join([*self.robots, *self.objects]) or "no robots or objects yet")
            )
        frame.J_world_frame = np.zeros((6, self.n_joints))
        return frame

    def set_object_frame(self, frame: ObjectFrame) -> None:
        """Make ``frame`` the scene's frame of its name (in the place of the one it
        replaces, else last)."""
        self._kinematics_plan = None
        self.object_frames[frame.name] = frame

    # ------------------------------------------------------------------------------ editing
    def remove_body(self, name: str) -> None:
        """Remove robot or object ``name`` (no object frame may be on it); a robot's joints
        leave the stacked joint vector (the later robots' columns move up)."""
        on_it = [f.name for f in self.object_frames.values() if f.body == name]
        if on_it:
            raise ValueError(f"{name!r} carries object frames ({', '.join(on_it)}): "
                             "remove them first")
        if name in self.objects:
            del self.objects[name]
            return
        if name not in self.robots:
            raise ValueError(f"unknown robot or object {name!r}")
        del self.robots[name]
        self._stack_joints()

    def rename_body(self, old: str, new: str) -> None:
        """Rename robot or object ``old`` (the frames on it follow); order is kept."""
        self._check_new_body(new)
        if old not in self.robots and old not in self.objects:
            raise ValueError(f"unknown robot or object {old!r}")
        for frame in self.object_frames.values():
            if frame.body == old:
                frame.body = new
        if old in self.robots:
            robot = self.robots[old]
            robot.name = new
            self.robots = {new if k == old else k: v for k, v in self.robots.items()}
            self._stack_joints()
        elif old in self.objects:
            obj = self.objects[old]
            obj.name = new
            renamed = {new if k == old else k: v for k, v in self.objects.items()}
            self.objects.clear()  # the same dict: the estimator holds it
            self.objects.update(renamed)

    def remove_object_frame(self, name: str) -> ObjectFrame:
        """Remove object frame ``name``; returns it."""
        self._kinematics_plan = None
        frame = self.frame(name)
        del self.object_frames[name]
        return frame

    def rename_object_frame(self, old: str, new: str) -> None:
        """Rename object frame ``old`` (its place in the order is kept)."""
        if new in self.object_frames:
            raise ValueError(f"duplicate object frame {new!r}")
        frame = self.frame(old)
        frame.name = new
        self.object_frames = {new if k == old else k: v for k, v in self.object_frames.items()}
        self._kinematics_plan = None

    def _stack_joints(self) -> None:
        """Columns of every robot's joints in the stacked vector, in the robots' order."""
        self._kinematics_plan = None
        self._joint_columns = {}
        self.n_joints = 0
        for robot in self.robots.values():
            self._joint_columns[robot.name] = slice(self.n_joints,
                                                    self.n_joints + robot.n_joints)
            self.n_joints += robot.n_joints
        for frame in self.object_frames.values():
            frame.J_world_frame = np.zeros((6, self.n_joints))
            if frame.on_robot:
                frame.joint_columns = self._joint_columns[frame.body]

    def _check_new_body(self, name: str) -> None:
        if name in self.robots or name in self.objects:
            raise ValueError(f"duplicate robot or object name {name!r}")
        if not name:
            raise ValueError("robots and objects need a non-empty name")

    # ------------------------------------------------------------------------------ queries
    def joint_columns(self, robot: str) -> slice:
        """Columns (entries of ``q``) that belong to ``robot``."""
        return self._joint_columns[robot]

    def joint_names(self) -> list[str]:
        """Qualified names ``Robot.joint`` of the stacked joints."""
        return [f"{r.name}.{j}" for r in self.robots.values() for j in r.joint_names]

    def stacked(self, attribute: str) -> FloatArray:
        """Stack a per-joint attribute of all robots (``lower``, ``upper``, ``home``, ...)."""
        parts: Iterable[FloatArray] = (getattr(r, attribute) for r in self.robots.values())
        return np.concatenate([np.zeros(0), *parts])

    def frame(self, name: str) -> ObjectFrame:
        """The object frame ``name`` (clear error when unknown)."""
        try:
            return self.object_frames[name]
        except KeyError:
            known = ", ".join(self.object_frames) or "none yet"
            raise ValueError(f"unknown object frame {name!r}; object frames: {known}") from None

    def refresh_object_frame(self, name: str) -> None:
        """Recompute a frame's placement after its offset or its object's pose changed."""
        frame = self.frame(name)
        if frame.on_robot:
            self.robots[frame.body].set_frame_offset(
                frame.pin_frame_id, frame.segment, frame.T_segment_frame
            )
        else:
            obj = self.objects[frame.body]
            frame.T_world_frame = obj.segment_pose(frame.segment) * frame.T_segment_frame

    # --------------------------------------------------------------------------- control tick
    def _make_kinematics_plan(self) -> tuple[list[tuple[Robot, slice]],
                                             list[tuple[ObjectFrame, Robot]]]:
        robots = [(robot, self._joint_columns[name]) for name, robot in self.robots.items()]
        frames = [(frame, self.robots[frame.body]) for frame in self.object_frames.values()
                  if frame.on_robot]
        self._kinematics_plan = (robots, frames)
        return robots, frames

    def update(self, q: FloatArray) -> None:
        """Forward kinematics of every robot at ``q`` and every object frame's pose/Jacobian.

        Runs through the plan made after the last change of the robots or frames: one
        ``computeJointJacobians`` + ``updateFramePlacements`` per robot, then each frame on
        a robot takes its pose and its ``WORLD`` Jacobian (into its robot's columns)."""
        # the same calls as Robot.update_kinematics / frame_pose / frame_jacobian_world,
        # inlined: this runs every tick
        plan = self._kinematics_plan
        robots, frames = plan if plan is not None else self._make_kinematics_plan()
        for robot, columns in robots:
            pin.computeJointJacobians(robot.model, robot.data, q[columns])
            pin.updateFramePlacements(robot.model, robot.data)
        world = pin.WORLD
        for frame, robot in frames:
            frame_id = frame.pin_frame_id
            data = robot.data
            frame.T_world_frame = data.oMf[frame_id]
            frame.J_world_frame[:, frame.joint_columns] = pin.getFrameJacobian(
                robot.model, data, frame_id, world
            )
        for hook in self.after_update:
            hook()
