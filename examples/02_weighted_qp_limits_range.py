"""02 — A weighted QP with joint limits and a range output.

What it teaches
    * A **range output** ``ymin ≤ y ≤ ymax`` asks nothing while ``y`` is inside the range
      and becomes a hard inequality at its ends: here the tool's height above the table
      must stay in [0.04, 0.40] m (priority 1).
    * The **weighted QP** solver (``weighted_qp``): priority 1 is hard, the lower levels
      are soft: it minimises ``Σ wy ‖A q̇ − ẏ°d‖²`` over their rows (weights ``wy``), so a
      lower task that conflicts with level 1 gives way only where it must.
    * **Joint limits**: the QP solvers enforce the position limits as velocity bounds
      ``gain (lower + margin − q) ≤ q̇ ≤ gain (upper − margin − q)``; one joint's limit can
      be overridden (``JointLimitSettings(overrides={...})``).

The scene: a Panda above a table. Priority 2 asks the tool to reach a point 2 cm *below*
the table's surface (a sloppy goal), pointing down. The height range stops the tool 4 cm
above the table: the reach task gives way in z only, and reaches x and y. The run is done
twice: with the URDF's limits, and with joint 1 (the base) limited to 0.15 rad; the
redundant arm then reaches the same point with its other joints.

Run:  python examples/02_weighted_qp_limits_range.py [--duration 4]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from studio.application import Application, JointLimitOverride, JointLimitSettings
from studio.spatial import pose_from_xyz_rpy
from studio.tasks.trajectories import Setpoint

GOAL = (0.15, 0.25, -0.02)  # tool position in the table-top frame [m]; z < 0: in the table
HEIGHT_RANGE = (0.04, 0.40)  # allowed tool height above the table [m]


def build(joint_limits: JointLimitSettings) -> Application:
    app = Application(rate_hz=500)
    app.add_robot("Robot", "panda",
                  q=[-0.08197, -0.39602, -0.25369, -2.41234, -0.10797, 2.02545, 0.51619])
    app.add_object("Table", "table", T_world_base=pose_from_xyz_rpy((0.4, 0.0, 0.0)),
                   parameters={"size": [0.6, 0.8], "height": 0.3})
    app.add_object_frame("tool", "panda_hand_tcp", "Robot")
    app.add_object_frame("top", "top", "Table")
    # cartesian chain from the table top (o1) to the tool (o2): x, y, z of the tool, angles
    app.add_virtual_kinematic_chain("VKC_Tool", "top", "tool", "cartesian")
    app.add_constraint_controller("CC_Clearance", "top", "tool", "VKC_Tool", 1,
                                  outputs=["z"], ranges={"z": HEIGHT_RANGE}, kp=10.0,
                                  active=True)
    # max_error clips yd − y before the gain: at most kp · 0.08 = 0.4 m/s towards the goal
    app.add_constraint_controller("CC_Reach", "top", "tool", "VKC_Tool", 2,
                                  outputs=["x", "y", "z"], kp=5.0, max_error=0.08,
                                  weights=[1.0, 1.0, 1.0], active=True,
                                  trajectory=Setpoint(GOAL))
    app.add_constraint_controller("CC_PointDown", "top", "tool", "VKC_Tool", 2,
                                  outputs=["rx", "ry"], kp=5.0, active=True,
                                  trajectory=Setpoint([math.pi, 0.0]))
    app.add_solver("Solver", "weighted_qp", joint_limits=joint_limits)
    app.configure()
    return app


def run(title: str, joint_limits: JointLimitSettings, duration: float) -> None:
    app = build(joint_limits)
    reach = app.ccs["CC_Reach"]
    clearance = app.ccs["CC_Clearance"]
    q_start = app.robots.q.copy()
    heights, q_path = [], []
    for _ in range(round(duration * app.rate_hz)):
        app.tick()
        heights.append(float(clearance.y[0]))
        q_path.append(app.robots.q.copy())
    q_path = np.array(q_path)
    error = reach.error  # yd − y of x, y, z [m]
    print(f"--- {title}")
    print(f"  reach error x: {error[0]:+.6f} m")
    print(f"  reach error y: {error[1]:+.6f} m")
    print(f"  reach error z: {error[2]:+.6f} m   (gave way: the goal is in the table)")
    print(f"  tool height min: {min(heights):.6f} m   (range {HEIGHT_RANGE[0]} .. "
          f"{HEIGHT_RANGE[1]})")
    print(f"  final tool height: {heights[-1]:.6f} m")
    print(f"  joint1 max: {q_path[:, 0].max():.6f} rad")
    travel = np.abs(q_path[-1] - q_start)
    print("  joint travel [rad]: " + " ".join(f"{value:.3f}" for value in travel))
    print(f"  joint3 travel: {travel[2]:.6f} rad")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=4.0, help="simulated time [s]")
    duration = parser.parse_args().duration
    run("URDF joint limits", JointLimitSettings(margin=0.02, gain=10.0), duration)
    limited = JointLimitSettings(
        margin=0.02, gain=10.0, overrides={"panda_joint1": JointLimitOverride(upper=0.15)}
    )
    run("joint1 limited to 0.15 rad (held at 0.15 − margin 0.02 = 0.13)", limited, duration)


if __name__ == "__main__":
    main()
