"""Shared helpers of the estimation tests: a barrel with uncertain x, y and a laser frame."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from studio.estimation.estimator import Estimator
from studio.estimation.uncertainty import UncertainObject, UncertaintyCoordinate
from studio.scene.frames import ObjectFrame
from studio.scene.objects import make_barrel
from studio.sim.sensors import LaserDistanceSensor
from studio.spatial import pose_from_xyz_rpy

BARREL_XY = np.array([0.95, -0.5])
RADIUS = 0.15


def laser_pose(angle: float, height: float = 0.5, standoff: float = 0.3) -> pin.SE3:
    """A laser at ``standoff`` from the NOMINAL barrel surface, at ``angle`` about its axis
    (0 = on the −x side), its +z pointing at the nominal axis."""
    direction = np.array([math.cos(angle), math.sin(angle), 0.0])  # from the laser to the axis
    origin = np.array([*BARREL_XY, height]) - (RADIUS + standoff) * direction
    z = direction
    x = np.array([0.0, 0.0, 1.0])
    y = np.cross(z, x)
    return pin.SE3(np.column_stack([x, y, z]), origin)


def make_estimator(
    truth: tuple[float, float] = (0.01, 0.028),
    *,
    sigma0: float = 0.05,
    noise: float = 0.0,
    dropout: float = 0.0,
    seed: int = 3,
    rate_hz: float = 100.0,
) -> tuple[Estimator, ObjectFrame]:
    barrel = make_barrel("Barrel", radius=RADIUS, height=0.9,
                         T_world_base=pose_from_xyz_rpy((*BARREL_XY, 0.0)))
    axis = ObjectFrame("barrel_axis", "Barrel", "base", pose_from_xyz_rpy((0, 0, 0.7)))
    laser = ObjectFrame("laser", "Arm", "hand", pin.SE3.Identity())
    laser.T_world_frame = laser_pose(0.0)
    coordinates = [
        UncertaintyCoordinate("x", "x", sigma=sigma0, truth=truth[0]),
        UncertaintyCoordinate("y", "y", sigma=sigma0, truth=truth[1]),
    ]
    obj = UncertainObject(barrel, coordinates, [axis], slice(0, 2), 2)
    sensor = LaserDistanceSensor("laser", laser, sigma=noise, rate_hz=rate_hz,
                                 dropout=dropout, seed=seed)
    return Estimator([obj], [sensor], {"Barrel": barrel}), laser
