"""01 — The manual's first application, written in Python: a Panda traces a line.

What it teaches
    The iTaSC configuration file of the manual (``itasc_configuration.lua``) is a list of
    calls in a fixed order: robots and objects, object frames, a virtual kinematic chain
    (VKC) between two object frames, a constraint-controller (CC) on the VKC's feature
    coordinates, a solver. ``studio.application.Application`` takes the same calls, in the
    same order; ``app.tick()`` is one control tick (robots → VKCs → CCs → solver → robots).

The scene: a Panda and a table. The VKC ``VKC_TraceLine`` is a *cartesian* chain from the
tool (o1) to the centre of the table top (o2): its six feature coordinates are the table
centre's position ``x, y, z`` seen from the tool and three angles ``rx, ry, rz``. The CC
asks for a line in those coordinates: ``y`` runs from −0.15 to +0.15 m and back while the
tool stays 5 cm above the table (``z = 0.05``) pointing down (``rx = π``).

It prints the tracking error ``‖yd − y‖`` at a few instants, the path the tool travelled
along the table's y axis, its height above the table, and checks that the project file
``projects/trace_line`` (the same configuration as YAML) gives the same numbers.

Run:  python examples/01_trace_line.py [--duration 10]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from studio.application import Application
from studio.project.io import open_project
from studio.spatial import pose_from_xyz_rpy
from studio.tasks.trajectories import Line

PROJECT = Path(__file__).resolve().parent.parent / "projects" / "trace_line"


def build() -> Application:
    """The manual's configuration, call by call (robots → frames → VKC → CC → solver)."""
    app = Application(rate_hz=500)
    app.add_robot("Robot", "panda",
                  q=[-0.08197, -0.39602, -0.25369, -2.41234, -0.10797, 2.02545, 0.51619])
    app.add_robot("Table", "table", T_world_base=pose_from_xyz_rpy((0.4, 0.0, 0.0)),
                  parameters={"size": [0.6, 0.8], "height": 0.3})  # an object: no joints
    app.add_object_frame("endEffector_robot", "panda_hand_tcp", "Robot")
    app.add_object_frame("top_table", "top", "Table")
    app.add_virtual_kinematic_chain("VKC_TraceLine", "endEffector_robot", "top_table",
                                    "cartesian")
    line = Line([0, -0.15, 0.05, math.pi, 0, 0], [0, 0.15, 0.05, math.pi, 0, 0],
                speed=0.1, repeat="back_and_forth")  # [m/s] along the line
    app.add_constraint_controller("CC_TraceLine", "endEffector_robot", "top_table",
                                  "VKC_TraceLine", 1, kp=10.0, active=True, trajectory=line)
    app.add_solver("Solver", "wdls")  # the weighted damped least-squares solver of iTaSC 2.0
    app.configure()
    return app


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="simulated time [s]")
    duration = parser.parse_args().duration

    app = build()
    cc = app.ccs["CC_TraceLine"]
    tool = app.scene.frame("endEffector_robot")
    top = app.scene.frame("top_table")
    steps = round(duration * app.rate_hz)
    report_every = max(1, steps // 5)
    tool_y, height, errors = [], [], []
    print(f"{'t [s]':>6}  {'|yd - y|':>10}  {'tool y [m]':>10}")
    for step in range(1, steps + 1):
        app.tick()
        error = float(np.linalg.norm(cc.error))  # m and rad together: both tiny here
        errors.append(error)
        tool_y.append(float(tool.T_world_frame.translation[1]))
        height.append(float(tool.T_world_frame.translation[2] - top.T_world_frame.translation[2]))
        if step % report_every == 0:
            print(f"{app.time:6.2f}  {error:10.2e}  {tool_y[-1]:10.4f}")

    settled = errors[len(errors) // 10:]  # leave out the first tenth (the start)
    print(f"max error after the start: {max(settled):.3e}")
    print(f"final error: {errors[-1]:.3e}")
    print(f"tool y travelled: {min(tool_y):.4f} .. {max(tool_y):.4f} m")
    print(f"tool height above the table: {min(height):.4f} .. {max(height):.4f} m")

    # The same configuration, read from projects/trace_line/project.yaml
    twin = open_project(PROJECT)
    for _ in range(steps):
        twin.tick()
    difference = float(np.max(np.abs(twin.robots.q - app.robots.q)))
    print(f"project file vs Python, max joint difference: {difference:.3e} rad")


if __name__ == "__main__":
    main()
