"""Compute the initial joint positions of the laser_tracing project (run once, by hand).

Each arm starts with its laser pointing at the start spot of its figure, the beam
perpendicular to the surface, at the middle of the beam-distance range:

* LeftArm: the circle's first point on the table top, ``x = 0.1, y = 0`` (table-top
  frame), beam length 0.3 m;
* RightArm: the square's first corner on the barrel, ``theta = -0.04/0.15 rad,
  h = -0.04 m`` (frame on the barrel's axis), beam length 0.3 m.

For each arm this adds an "aim" object frame at the wanted laser pose (z along the beam)
and runs a setpoint task on the cartesian chain aim → laser (x, y, z, rx, ry = 0; the roll
about the beam, rz, is left free) at priority 1 with a joint posture towards the Panda's
home at priority 2, on the cascade QP with the joint limits. It prints the ``q:`` lines
for ``project.yaml``. Usage::

    .venv/bin/python projects/laser_tracing/compute_initial_q.py
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from studio.application import Application
from studio.project.io import load_project
from studio.spatial import pose_from_xyz_rpy

PROJECT = Path(__file__).resolve().parent
BEAM = 0.3  # [m] beam length at the start, the middle of the range [0.15, 0.45]
RADIUS = 0.15  # [m] the barrel's radius
SIDE = 0.08  # [m] the square's side on the barrel's surface
CIRCLE_START = (0.1, 0.0)  # [m] the circle's first point in the table-top frame
SQUARE_START = (-SIDE / 2 / RADIUS, -SIDE / 2)  # (theta [rad], h [m]): the first corner


def aim_on_plane(x: float, y: float, d: float) -> pin.SE3:
    """Laser pose in the plane frame: ``d`` above the spot (x, y), beam (z) pointing down."""
    return pin.SE3(pin.utils.rotate("x", math.pi), np.array([x, y, d]))


def aim_on_cylinder(theta: float, h: float, d: float, radius: float) -> pin.SE3:
    """Laser pose in the axis frame: ``d`` outside the spot (theta, h), beam to the axis."""
    outward = np.array([math.cos(theta), math.sin(theta), 0.0])
    z = -outward
    x = np.array([0.0, 0.0, -1.0])
    rotation = np.column_stack([x, np.cross(z, x), z])
    return pin.SE3(rotation, (radius + d) * outward + np.array([0.0, 0.0, h]))


def main() -> None:
    spec = load_project(PROJECT)
    app = Application(rate_hz=spec.rate_hz)
    for robot in spec.robots:
        app.add_robot(robot.name, robot.model,
                      T_world_base=pose_from_xyz_rpy(robot.base.xyz, robot.base.rpy))
    for obj in spec.objects:
        app.add_object(obj.name, obj.model,
                       T_world_base=pose_from_xyz_rpy(obj.base.xyz, obj.base.rpy),
                       parameters=obj.parameters)
    frames = {frame.name: frame for frame in spec.object_frames}
    for frame in spec.object_frames:
        app.add_object_frame(frame.name, frame.segment, frame.body,
                             pose_from_xyz_rpy(frame.offset.xyz, frame.offset.rpy))
    table_top = frames["table_top"]
    barrel_axis = frames["barrel_axis"]
    T_top = pose_from_xyz_rpy(table_top.offset.xyz, table_top.offset.rpy)
    T_axis = pose_from_xyz_rpy(barrel_axis.offset.xyz, barrel_axis.offset.rpy)
    app.add_object_frame("aim_left", "top", "Table", T_top * aim_on_plane(*CIRCLE_START, BEAM))
    app.add_object_frame(
        "aim_right", "base", "Barrel", T_axis * aim_on_cylinder(*SQUARE_START, BEAM, RADIUS)
    )
    for side in ("left", "right"):
        app.add_virtual_kinematic_chain(f"VKC_aim_{side}", f"aim_{side}", f"laser_{side}")
    # posture targets: the Panda's home (hand down) for the table, hand forward for the barrel
    home = {"left": [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
            "right": [0.0, -0.5, 0.0, -2.3, 0.0, 3.4, 0.785]}
    for side, arm in (("left", "LeftArm"), ("right", "RightArm")):
        app.add_constraint_controller(
            f"CC_aim_{side}", f"aim_{side}", f"laser_{side}", f"VKC_aim_{side}", 1,
            outputs=["x", "y", "z", "rx", "ry"], kp=5.0, active=True,
            trajectory=None,
        )
        app.add_constraint_controller(
            f"CC_posture_{side}", None, None, None, 2,
            outputs=[f"{arm}.panda_joint{i}" for i in range(1, 8)], kp=1.0, active=True,
        )
    app.add_solver("Solver", "cascade_qp")
    app.configure()
    from studio.tasks.trajectories import Setpoint

    for side in ("left", "right"):
        app.ccs[f"CC_aim_{side}"].start_trajectory(0.0, Setpoint([0.0, 0.0, 0.0, 0.0, 0.0]))
        app.ccs[f"CC_posture_{side}"].start_trajectory(0.0, Setpoint(home[side]))
    for _ in range(round(15.0 * app.rate_hz)):
        app.tick()
    assert app.robots is not None
    for side, arm in (("left", "LeftArm"), ("right", "RightArm")):
        error = float(np.abs(app.ccs[f"CC_aim_{side}"].error).max())
        q = app.robots.q[app.scene.joint_columns(arm)]
        print(f"{arm}: aim error {error:.2e}")
        print(f"    q: [{', '.join(f'{v:.6f}' for v in q)}]")


if __name__ == "__main__":
    main()
