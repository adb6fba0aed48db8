"""Known motions of objects: the base position of an object as a function of time.

An object (a body without controlled joints) may move along a known path, e.g. a sphere on
a circle. Its base position is ``p(t) = p0 + r(t)`` with ``p0`` the object's nominal base
position and ``r(t)`` a trajectory generator of :mod:`studio.tasks.trajectories` with three
outputs (x, y, z in world axes [m]); its orientation stays that of its base pose. The
application moves the object and refreshes the object frames on it at the start of each
tick (only for moving objects).

The frames on an object keep a zero Jacobian with respect to ``q`` (no robot drives them).
The known velocity ``ṙ(t)`` is not fed forward into the constraint-controllers yet (that is
the ``Ju χ̇u`` term of the uncertainty issue): a task on a moving object lags by about its
speed divided by the task's gain.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pinocchio as pin

from studio.scene.frames import ObjectFrame
from studio.scene.objects import SceneObject
from studio.spatial import FloatArray
from studio.tasks.trajectories import TrajectoryGenerator, trajectory_from_spec


def motion_from_spec(spec: Mapping[str, object]) -> TrajectoryGenerator:
    """A motion (a 3-D trajectory generator) from a project file's ``motion:`` mapping.

    Raises:
        ValueError: the mapping is not a valid 3-D trajectory (the message says why).
    """
    return trajectory_from_spec(spec, 3)


class MovingObject:
    """An object moved along a known path, with the object frames attached to it.

    Args:
        obj: the object; its base pose at construction is the nominal pose ``p0``.
        motion: the displacement ``r(t)`` (3 outputs [m], world axes) of the base.
        frames: the object frames on ``obj`` (refreshed by :meth:`move_to`).
    """

    def __init__(
        self, obj: SceneObject, motion: TrajectoryGenerator, frames: list[ObjectFrame]
    ) -> None:
        if motion.dimension != 3:
            raise ValueError(
                f"object {obj.name!r}: a motion needs 3 outputs (x, y, z), "
                f"got {motion.dimension}"
            )
        self.obj = obj
        self.motion = motion
        self.nominal: FloatArray = np.array(obj.T_world_base.translation, dtype=float)
        self.frames = frames
        # the frames' fixed poses in the object's base: T_base_frame = T_base_segment T_offset
        self._T_base_frames = [obj.segments[f.segment] * f.T_segment_frame for f in frames]
        self.position: FloatArray = self.nominal.copy()
        self.velocity: FloatArray = np.zeros(3)

    def move_to(self, t: float) -> None:
        """Place the base at ``p0 + r(t)`` and refresh the poses of the frames on it."""
        displacement, velocity = self.motion.sample(t)
        position = self.nominal + displacement
        T_world_base: pin.SE3 = self.obj.T_world_base
        T_world_base.translation = position
        self.position = position
        self.velocity = velocity
        for frame, T_base_frame in zip(self.frames, self._T_base_frames, strict=True):
            frame.T_world_frame = T_world_base * T_base_frame
