"""Shared helpers of the estimation tests: a barrel with uncertain x, y and a laser frame;
the laser-tracing project with an uncertain robot base instead."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from studio.application import Application
from studio.estimation.estimator import Estimator
from studio.estimation.uncertainty import UncertainObject, UncertaintyCoordinate
from studio.project.io import build_application, load_project
from studio.project.schema import ProjectSpec
from studio.scene.frames import ObjectFrame
from studio.scene.objects import make_barrel
from studio.sim.sensors import LaserDistanceSensor
from studio.spatial import pose_from_xyz_rpy

PROJECT = Path(__file__).resolve().parents[3] / "projects" / "laser_tracing_uncertain"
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


# ------------------------------------------------------------------- uncertain robot bases
#: the right arm of projects/laser_tracing_uncertain: base, and q with the laser on the
#: barrel (the square's first corner, beam perpendicular, d = 0.3 m)
RIGHT_ARM_BASE = (0.0, -0.5, 0.0)
RIGHT_ARM_Q = (-0.906974, -0.906941, 0.850297, -2.395425, -0.161525, 3.28422, 0.785)
SQUARE = [[-0.26666667, -0.04], [0.26666667, -0.04], [0.26666667, 0.04], [-0.26666667, 0.04]]


def robot_base_spec(
    truth: dict[str, float],
    *,
    yaw_sigma: float | None = None,
    noise: float = 0.0,
    dropout: float = 0.0,
    seed: int = 7,
) -> ProjectSpec:
    """projects/laser_tracing_uncertain with the uncertainty moved from the barrel (now
    certain, at its nominal pose) to the RIGHT ARM's base: coordinates x, y (σ 5 cm; and a
    yaw of σ ``yaw_sigma`` if given), true offsets ``truth``; the right laser's distance
    sensor (``noise``, ``dropout``) corrects the base. The square on the barrel is traced
    from t = 0 (no skills: CC_LaserOnBarrel active with the polygon), so that the beam
    sweeps at once (the right arm's posture task at weight 0.001, as while tracing)."""
    data = load_project(PROJECT).model_dump()
    barrel = next(o for o in data["objects"] if o["name"] == "Barrel")
    uncertainty = barrel.pop("uncertainty")
    if yaw_sigma is not None:
        uncertainty["coordinates"].append({"name": "yaw", "axis": "yaw", "sigma": yaw_sigma})
    uncertainty["truth"] = dict(truth)
    sensor = uncertainty["sensors"][0]
    sensor.update(sigma=noise, dropout=dropout, seed=seed)
    right = next(r for r in data["robots"] if r["name"] == "RightArm")
    right["uncertainty"] = uncertainty
    for cc in data["constraint_controllers"]:
        if cc["name"] == "CC_LaserOnBarrel":
            cc["active"] = True
            cc["trajectory"] = {"type": "polygon", "vertices": SQUARE, "speed": 0.125}
        if cc["name"] == "CC_PostureRight":
            cc["weights"] = 0.001  # as the skill sets it while the square is traced
    return ProjectSpec.model_validate(data)


def robot_base_app(truth: dict[str, float], **options: Any) -> Application:
    """The application of :func:`robot_base_spec`."""
    return build_application(robot_base_spec(truth, **options), PROJECT)
