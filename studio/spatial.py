"""Small helpers for poses, twists and angles shared by the engine.

Poses are pinocchio ``SE3`` objects inside the engine and ``{"xyz": [..], "rpy": [..]}``
in files; ``rpy`` follows the URDF convention ``R = Rz(yaw) · Ry(pitch) · Rx(roll)`` [rad].
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def pose_from_xyz_rpy(
    xyz: Sequence[float] | FloatArray = (0.0, 0.0, 0.0),
    rpy: Sequence[float] | FloatArray = (0.0, 0.0, 0.0),
) -> pin.SE3:
    """Build ``T`` from a translation [m] and URDF roll-pitch-yaw angles [rad]."""
    xyz_array = np.asarray(xyz, dtype=float)
    rpy_array = np.asarray(rpy, dtype=float)
    if xyz_array.shape != (3,) or rpy_array.shape != (3,):
        raise ValueError(f"a pose needs 3 xyz and 3 rpy values, got {list(xyz)} and {list(rpy)}")
    if not (np.all(np.isfinite(xyz_array)) and np.all(np.isfinite(rpy_array))):
        raise ValueError(f"a pose must be finite, got xyz={list(xyz)} rpy={list(rpy)}")
    rotation = pin.rpy.rpyToMatrix(float(rpy_array[0]), float(rpy_array[1]), float(rpy_array[2]))
    return pin.SE3(rotation, xyz_array)


def xyz_rpy_from_pose(T: pin.SE3) -> tuple[list[float], list[float]]:
    """Inverse of :func:`pose_from_xyz_rpy`: translation [m] and URDF rpy [rad]."""
    rpy = pin.rpy.matrixToRpy(T.rotation)
    return [float(v) for v in T.translation], [float(v) for v in rpy]


def wrap_angle(angle: FloatArray) -> FloatArray:
    """Wrap angles [rad] to the interval [−π, π)."""
    return np.asarray((angle + math.pi) % (2.0 * math.pi) - math.pi, dtype=float)
