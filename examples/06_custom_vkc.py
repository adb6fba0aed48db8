"""06 — A custom VKC from a joint list: circles on a tilted plane.

What it teaches
    A virtual kinematic chain (VKC) is a list of 1-DOF virtual joints from object frame o1
    to object frame o2; the joint values are the *feature coordinates* ``χf`` that CCs can
    constrain. Choosing the joints is choosing the coordinates a task is easy to say in.
    The ready chains (cartesian, cylindrical, …) are such lists; your own is built from
    ``VirtualJoint(name, kind, axis, T_before=...)``: joint ``i`` sits at ``T_before`` in
    the frame of joint ``i − 1`` (o1's for the first), so

        T_o1_o2(χf) = Π_i (T_before_i · M_i(χf_i)) · T_tip

    with ``M_i`` a translation along, or a rotation about, the joint's axis. A project file
    writes the same list under a VKC's ``joints:`` (docs/projects.md, "Custom chains").

The chain here: polar coordinates on a plane tilted by 0.25 rad about the table's x axis —
``theta`` (rotation about the tilted normal), ``r`` (radius), ``h`` (height above the
plane), then the tool's angles ``rx ry rz`` in that frame. A circle on the tilted plane is
then simply "theta moves, r and h stay": ``CC_OnCircle`` holds ``r = 0.12 m``,
``h = 0.06 m`` and the tool perpendicular to the plane, ``CC_Sweep`` moves ``theta``.

It prints the chain's rank, and checks the feature coordinates against the same numbers
computed from the object frames' world poses with plain numpy (``r``, ``h``, ``theta`` of
the tool in the tilted frame), while the tool sweeps half a circle.

Run:  python examples/06_custom_vkc.py [--duration 8]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from studio.application import Application
from studio.project.chains import structural_rank
from studio.spatial import pose_from_xyz_rpy
from studio.tasks.trajectories import Line, Setpoint
from studio.tasks.vkc import ChainDefinition, VirtualJoint

TILT = 0.25  # [rad] about the table top's x axis
RADIUS, HEIGHT = 0.12, 0.06  # [m]

TILTED_POLAR = ChainDefinition(
    "tilted_polar",
    (
        VirtualJoint("theta", "rotation", "z", T_before=pose_from_xyz_rpy((0, 0, 0), (TILT, 0, 0))),
        VirtualJoint("r", "translation", "x"),
        VirtualJoint("h", "translation", "z"),
        VirtualJoint("rx", "rotation", "x"),
        VirtualJoint("ry", "rotation", "y"),
        VirtualJoint("rz", "rotation", "z"),
    ),
    description="polar coordinates theta [rad], r, h [m] on a tilted plane, then rx, ry, rz",
)


def build() -> Application:
    app = Application(rate_hz=500)
    app.add_robot("Robot", "panda",
                  q=[-0.08197, -0.39602, -0.25369, -2.41234, -0.10797, 2.02545, 0.51619])
    app.add_object("Table", "table", T_world_base=pose_from_xyz_rpy((0.4, 0.0, 0.0)),
                   parameters={"size": [0.6, 0.8], "height": 0.3})
    app.add_object_frame("tool", "panda_hand_tcp", "Robot")
    app.add_object_frame("top", "top", "Table")
    # a custom chain has no closed-form first guess: give one near the pose (the tool is
    # at theta = −π/2 from the table's centre, 0.15 m away, 5 cm up, pointing down)
    app.add_virtual_kinematic_chain("VKC_Polar", "top", "tool", TILTED_POLAR,
                                    initial=[-math.pi / 2, 0.15, 0.05, math.pi, 0.0, 0.0])
    app.add_constraint_controller("CC_OnCircle", "top", "tool", "VKC_Polar", 1,
                                  outputs=["r", "h", "rx", "ry"], kp=10.0, max_error=0.05,
                                  active=True, trajectory=Setpoint([RADIUS, HEIGHT, math.pi, 0]))
    app.add_constraint_controller("CC_Sweep", "top", "tool", "VKC_Polar", 1,
                                  outputs=["theta"], kp=10.0, active=True)
    app.add_solver("Solver", "wdls")
    app.configure()
    return app


def measured_polar(app: Application) -> tuple[float, float, float]:
    """theta, r, h of the tool in the tilted frame, from the frames' world poses alone."""
    T_top_tool = app.scene.frame("top").T_world_frame.actInv(
        app.scene.frame("tool").T_world_frame)
    c, s = math.cos(TILT), math.sin(TILT)
    R_top_tilted = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    x, y, z = R_top_tilted.T @ T_top_tool.translation
    return math.atan2(y, x), math.hypot(x, y), z


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=8.0, help="simulated time [s]")
    duration = parser.parse_args().duration
    print(f"rank of Jf at generic coordinates: {structural_rank(TILTED_POLAR)} (6 needed)")
    app = build()
    vkc = app.vkcs["VKC_Polar"]
    theta0 = vkc.feature_coordinates[0]
    print("feature coordinates at the start: "
          + " ".join(f"{n}={v:+.4f}" for n, v in zip(vkc.feature_names, vkc.feature_coordinates,
                                                     strict=True)))
    # sweep theta by π (half a circle) at 0.5 rad/s, starting where the chain is now
    app.ccs["CC_Sweep"].start_trajectory(app.time, Line([theta0], [theta0 + math.pi], 0.5))
    worst = 0.0  # largest |χf − measured| of theta, r, h
    radii, heights = [], []
    for _ in range(round(duration * app.rate_hz)):
        app.tick()
        theta, r, h = measured_polar(app)
        chi = vkc.feature_coordinates
        worst = max(worst, abs(math.remainder(chi[0] - theta, math.tau)), abs(chi[1] - r),
                    abs(chi[2] - h))
        if app.time > 1.0:  # once on the circle
            radii.append(r)
            heights.append(h)
    theta, r, h = measured_polar(app)
    print(f"largest |chi_f - measured| (theta, r, h): {worst:.3e}")
    print(f"loop closure residual: {vkc.residual:.3e}")
    print(f"theta swept: {theta - theta0:.4f} rad")
    print(f"radius after 1 s: {min(radii):.6f} .. {max(radii):.6f} m (asked {RADIUS})")
    print(f"height after 1 s: {min(heights):.6f} .. {max(heights):.6f} m (asked {HEIGHT})")
    tool_z = app.scene.frame("tool").T_world_frame.rotation[:, 2]
    normal = app.scene.frame("top").T_world_frame.rotation @ np.array(
        [0.0, -math.sin(TILT), math.cos(TILT)])
    angle = math.degrees(math.acos(min(1.0, float(-tool_z @ normal))))
    print(f"angle between the tool axis and the plane's normal: {angle:.4f} deg")


if __name__ == "__main__":
    main()
