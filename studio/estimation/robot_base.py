"""Uncertainty coordinates on a robot's base: the controller's scene sees the robot at its
estimated base, the simulated sensors at its true one.

The robot's pinocchio model keeps the NOMINAL base (the project's ``base``, baked into the
model: :class:`studio.scene.robot.Robot`), so forward kinematics gives every frame on the
robot at the nominal base. With ``ΔT = T_estimate · T_nominal⁻¹`` (``R_Δ``, ``p_Δ``) the
frame at the estimated base is ``ΔT · T_world_frame`` and its ``WORLD`` Jacobian is
``Ad(ΔT) J``:

    Jω' = R_Δ Jω,        Jv' = R_Δ Jv + p_Δ × Jω'

(``[v; ω]``, ``v`` the velocity of the body point at the world origin). This runs after
every :meth:`studio.scene.scene.Scene.update` (a hook of the scene), and when the estimate
moves in between, the frames move by ``δ = ΔT_new · ΔT_old⁻¹`` the same way; so
``Robot.T_world_base`` stays nominal and nominal / estimated / true sit side by side:

| pose | where |
|---|---|
| nominal | ``Robot.T_world_base``, ``UncertainRobot.T_world_nominal`` |
| estimated | ``UncertainRobot.T_world_estimate``: the frames on the robot, the VKCs, tasks |
| true | ``UncertainRobot.T_world_true``: the simulated sensors on the robot, the report |

A sensor on the robot casts its beam from ``T_true · T_estimate⁻¹ · T_world_frame`` (the
frame where the robot really is). ``Ju`` of every frame on the robot is that of the base
(:class:`~studio.estimation.uncertainty.UncertainBody`): ``[a_k; 0]`` per translation,
``[c × e_z; e_z]`` for the yaw.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from studio.estimation.uncertainty import UncertainBody, UncertaintyCoordinate
from studio.scene.frames import ObjectFrame
from studio.scene.robot import Robot
from studio.spatial import FloatArray


class UncertainRobot(UncertainBody):
    """A robot whose base pose has uncertainty coordinates (see the module docstring).

    Args:
        robot: the robot (its model and ``T_world_base`` stay nominal).
        coordinates: the base's uncertainty coordinates.
        frames: the object frames on ``robot``.
        columns: the entries of the scene's stacked ``χu`` that belong to this robot.
        n_uncertain: size of the stacked ``χu``.
    """

    def __init__(
        self,
        robot: Robot,
        coordinates: Sequence[UncertaintyCoordinate],
        frames: Sequence[ObjectFrame],
        columns: slice,
        n_uncertain: int,
    ) -> None:
        self.robot = robot
        self.frames = list(frames)
        #: ``ΔT = T_estimate · T_nominal⁻¹`` of the estimate
        self.correction: pin.SE3 = pin.SE3.Identity()
        #: the ``ΔT`` the frames are at now (identity right after forward kinematics)
        self._applied_correction: pin.SE3 = pin.SE3.Identity()
        self._applied: list[float] | None = None
        self._skew = np.zeros((3, 3))
        self._cached_views: list[tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None] = [
            None for _ in self.frames
        ]
        super().__init__(robot.name, "robot", robot.T_world_base, coordinates, columns,
                         n_uncertain)

    def apply_estimate(self, chi_u: FloatArray) -> None:
        """Move the estimated base (and the frames on the robot) to ``chi_u`` (this robot's
        entries); nothing to do when it has not moved (the scene hook re-applies it after
        every forward kinematics)."""
        values = chi_u.tolist()
        if values == self._applied:
            return
        self._applied = values
        super().apply_estimate(chi_u)

    def after_kinematics(self) -> None:
        """Scene hook after forward kinematics (the frames at the nominal base): move the
        frames to the estimated base."""
        self._move_frames(self.correction)
        self._applied_correction = self.correction

    def _follow_estimate(self) -> None:
        correction = self.T_world_estimate * self.T_world_nominal.inverse()
        self._move_frames(correction * self._applied_correction.inverse())
        self.correction = self._applied_correction = correction

    def _move_frames(self, delta: pin.SE3) -> None:
        """Frames ``T ← δ T`` and Jacobians ``J ← Ad(δ) J`` (``Jω ← R Jω``,
        ``Jv ← R Jv + p × Jω``); for translations only ``R = I``: ``Jv += [p]× Jω``."""
        p = delta.translation
        skew = self._skew
        skew[0, 1], skew[0, 2], skew[1, 2] = -p[2], p[1], -p[0]
        skew[1, 0], skew[2, 0], skew[2, 1] = p[2], -p[1], p[0]
        translation_only = self.yaw is None
        R = delta.rotation
        for i, frame in enumerate(self.frames):
            frame.T_world_frame = delta * frame.T_world_frame
            Jv, Jw, buffer = self._views(i, frame)
            if not translation_only:
                np.matmul(R, Jw, out=buffer)
                Jw[:] = buffer
                np.matmul(R, Jv, out=buffer)
                Jv[:] = buffer
            np.matmul(skew, Jw, out=buffer)
            np.add(Jv, buffer, out=Jv)

    def _views(self, i: int, frame: ObjectFrame) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The linear and angular rows of the frame's Jacobian columns (views, made once per
        Jacobian array) and a 3 × n buffer."""
        J = frame.J_world_frame
        cached = self._cached_views[i]
        if cached is None or cached[0] is not J:
            columns = frame.joint_columns
            cached = (J, J[:3, columns], J[3:, columns],
                      np.zeros((3, columns.stop - columns.start)))
            self._cached_views[i] = cached
        return cached[1], cached[2], cached[3]
