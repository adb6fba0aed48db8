"""03 — Two priorities: what the lower task gets in the null space of the higher one.

What it teaches
    CCs of priority 1 are met first; a priority-2 CC gets only what is left, the joint
    velocities that do not disturb priority 1 (its *null space*). Each CC asks its outputs
    to move at ``ẏ°d = ẏd + Kp (yd − y)``; the solver returns one ``q̇``, and a level's rows
    achieve ``A q̇``. Where the two levels want different things, the lower one gives way —
    there and nowhere else.

The scene: a Panda above a table, one cartesian VKC from the table top to the tool.

* priority 1, ``CC_Height``: the tool's height ``z`` above the table is 0.10 m;
* priority 2, ``CC_Reach``: the tool goes to ``(x, y, z) = (0.10, 0.15, 0.00)`` — on the
  table, so it conflicts with priority 1 in z, and only in z.

At the end it prints, for every row of each level, the desired ``ẏ°d``, the achieved
``A q̇`` and the residual ``ẏ°d − A q̇``. Priority 1 is met exactly. Priority 2's z row is
the same row as priority 1's, so in z it achieves exactly what priority 1 achieves (about
0 m/s) and its residual is all it asked for; that is the direction of the conflict.

Two solvers, two answers in x and y:

* ``cascade_qp`` (one QP per level, strict hierarchy, no damping): priority 2 meets x and
  y exactly; its residual is nonzero in z only.
* ``wdls`` (the weighted damped least-squares solver of iTaSC 2.0): in the null space of
  priority 1 the z row of priority 2 has no direction left, a singular value 0, so the
  variable damping (Maciejewski–Klein) switches on for the *whole* level: x and y get a
  little less than they ask (``σ/(σ² + λ²)`` instead of ``1/σ``) and converge a little
  more slowly; z gives way as before.

Run:  python examples/03_two_priorities_null_space.py [--duration 3]
"""

from __future__ import annotations

import argparse

import numpy as np

from studio.application import Application
from studio.spatial import pose_from_xyz_rpy
from studio.tasks.trajectories import Setpoint


def build(solver: str) -> Application:
    app = Application(rate_hz=500)
    app.add_robot("Robot", "panda",
                  q=[-0.08197, -0.39602, -0.25369, -2.41234, -0.10797, 2.02545, 0.51619])
    app.add_object("Table", "table", T_world_base=pose_from_xyz_rpy((0.4, 0.0, 0.0)),
                   parameters={"size": [0.6, 0.8], "height": 0.3})
    app.add_object_frame("tool", "panda_hand_tcp", "Robot")
    app.add_object_frame("top", "top", "Table")
    app.add_virtual_kinematic_chain("VKC_Tool", "top", "tool", "cartesian")
    # max_error: at most kp · 0.1 = 0.4 m/s per output, however far the goal
    app.add_constraint_controller("CC_Height", "top", "tool", "VKC_Tool", 1, outputs=["z"],
                                  kp=4.0, max_error=0.1, active=True,
                                  trajectory=Setpoint([0.10]))
    app.add_constraint_controller("CC_Reach", "top", "tool", "VKC_Tool", 2,
                                  outputs=["x", "y", "z"], kp=4.0, max_error=0.1,
                                  active=True, trajectory=Setpoint([0.10, 0.15, 0.00]))
    app.add_solver("Solver", solver)
    app.configure()
    return app


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=3.0, help="simulated time [s]")
    duration = parser.parse_args().duration
    for solver in ("wdls", "cascade_qp"):
        app = build(solver)
        for _ in range(round(duration * app.rate_hz)):
            app.tick()
        qdot = app.last_tick_qdot  # the solver's answer in the last tick
        print(f"--- solver {solver}, t = {app.time:.2f} s")
        print(f"  {'row':<14}{'desired':>12}{'achieved':>12}{'residual':>12}   [m/s]")
        for index, level in enumerate(app.levels):
            achieved = level.A @ qdot  # what this level's rows get from q̇
            residual = level.ydot - achieved
            print(f"  priority {app.level_priorities[index]}")
            for row, label in enumerate(app.row_labels[index]):
                print(f"  {label:<14}{level.ydot[row]:+12.6f}{achieved[row]:+12.6f}"
                      f"{residual[row]:+12.6f}")
        reach = app.ccs["CC_Reach"]
        print(f"  CC_Height error: {app.ccs['CC_Height'].error[0]:+.6f} m")
        print(f"  CC_Reach error x, y, z: {reach.error[0]:+.6f} {reach.error[1]:+.6f} "
              f"{reach.error[2]:+.6f} m")
        print(f"  tool height: {reach.y[2]:.6f} m")
        print(f"  joint speed |qdot|: {np.linalg.norm(qdot):.6f} rad/s")


if __name__ == "__main__":
    main()
