"""Object frames: named frames rigidly attached to a segment of a robot or an object."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from studio.spatial import FloatArray


class ObjectFrame:
    """A named frame on a segment (link or frame) of a robot or object, with a fixed offset.

    After each :meth:`studio.scene.scene.Scene.update` the frame holds

    * ``T_world_frame``: its pose in the world,
    * ``J_world_frame``: its spatial Jacobian (6 × n, all robots' joints stacked) in the
      world: ``[v; ω] = J q̇`` with ``v`` the velocity of the body point at the world origin
      (pinocchio's ``WORLD`` convention). Zero for frames on objects.

    Attributes:
        name: frame name (``endEffector_robot``).
        body: name of the robot or object carrying it.
        segment: link or segment of that body.
        T_segment_frame: fixed offset from the segment to the frame.
    """

    def __init__(self, name: str, body: str, segment: str, T_segment_frame: pin.SE3) -> None:
        self.name = name
        self.body = body
        self.segment = segment
        self.T_segment_frame = T_segment_frame.copy()
        self.T_world_frame = pin.SE3.Identity()
        self.J_world_frame: FloatArray = np.zeros((6, 0))
        #: pinocchio frame id in the robot's model (robots only; −1 on objects).
        self.pin_frame_id = -1
        #: Columns of the stacked joint vector owned by the carrying robot.
        self.joint_columns = slice(0, 0)

    @property
    def on_robot(self) -> bool:
        """Whether the frame moves with robot joints."""
        return self.pin_frame_id >= 0
