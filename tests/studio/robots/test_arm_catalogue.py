"""Every arm of example-robot-data runs trace_line's task on its end effector.

For each model of the catalogue's ``arm`` category, trace_line's project (projects/
trace_line) is taken with the robot replaced: the Panda becomes the arm (at its home
configuration, its curated end effector as ``endEffector_robot``) and the table is placed
so that the line's start lies 1 cm and 0.05 rad off the tool's home pose, with the line
scaled to the arm's reach (a quarter of the distance base → tool at home, 4 to 30 cm)
and its speed with it (3 s per line, as in trace_line: the SO-ARMs' servos are slow). A short
headless run must converge: the final tracking error is a small fraction of the initial
offset (the WDLS solver with a damping threshold below the smallest arm's singular
values, :data:`BOUND_MAX`). Arms with 5 joints (SO-ARM100, SO-101) cannot hold a full
6-D pose along a line; they trace the line's position (outputs x, y, z).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
import yaml

from studio.project.build import build_application
from studio.project.schema import ProjectSpec
from studio.robots.catalogue import catalogue_sources
from studio.run import run_application
from studio.scene.robot import Robot
from studio.spatial import pose_from_xyz_rpy

TRACE_LINE = Path(__file__).resolve().parents[3] / "projects" / "trace_line"
ARMS = sorted(n for n, s in catalogue_sources().items() if s.curated.category == "arm")
#: Arms of example-robot-data that cannot be loaded at all, and why.
BROKEN = {"ur_ur3": "ur_description/urdf/ur3.urdf has no <robot name>: pinocchio refuses it"}
OFFSET = pose_from_xyz_rpy([0.006, -0.005, 0.006], [0.03, -0.03, 0.02])
DURATION_S = 1.0
LENGTH_PER_REACH = 0.25
#: WDLS's velocity bound of its variable damping, dλ = 1 / bound_max: the default (5.75
#: rad/s, dλ = 0.17) damps the small arms (UR3, Z1, Kinova: smallest singular value of the
#: tool's Jacobian at home 0.11 to 0.12) so that they lag the line by millimetres.
BOUND_MAX = 20.0


def _rpy(R: np.ndarray) -> list[float]:
    return [float(v) for v in pin.rpy.matrixToRpy(R)]


def arm_project(model: str) -> tuple[dict[str, Any], float]:
    """trace_line's project data with the arm ``model``; and the line's length [m]."""
    robot = Robot.from_model_name("Robot", model)
    source = catalogue_sources()[model]
    ee = source.curated.end_effector
    robot.update_kinematics(robot.home)
    T_world_ee = robot.frame_pose(robot.model.getFrameId(ee))
    length = float(np.clip(LENGTH_PER_REACH * np.linalg.norm(T_world_ee.translation), 0.04, 0.3))
    data = yaml.safe_load((TRACE_LINE / "project.yaml").read_text())
    height = 0.3
    start = pose_from_xyz_rpy([0.0, -length / 2, 0.05], [np.pi, 0.0, 0.0])
    T_world_top = T_world_ee * OFFSET * start
    T_world_table = T_world_top * pose_from_xyz_rpy([0.0, 0.0, -height], [0.0, 0.0, 0.0])
    data["robots"][0].update(model=model, q=[float(v) for v in robot.home])
    data["objects"][0]["base"] = {"xyz": [float(v) for v in T_world_table.translation],
                                  "rpy": _rpy(T_world_table.rotation)}
    data["objects"][0]["parameters"]["height"] = height
    data["object_frames"][0]["segment"] = ee
    cc = data["constraint_controllers"][0]
    trajectory = cc["trajectory"]
    trajectory["start"][1], trajectory["end"][1] = -length / 2, length / 2
    trajectory["speed"] = trajectory["speed"] * length / 0.3  # 3 s per line, as trace_line
    data["solver"]["options"] = {"bound_max": BOUND_MAX}
    if robot.n_joints < 6:
        cc["outputs"] = ["x", "y", "z"]
        trajectory["start"], trajectory["end"] = trajectory["start"][:3], trajectory["end"][:3]
    return data, length


def test_every_arm_of_the_catalogue_is_listed() -> None:
    assert {"panda", "ur5", "xarm7", "z1", "kinova", "so100", "so101", "talos_left_arm"} <= set(
        ARMS)


@pytest.mark.parametrize("model", [a for a in ARMS if a not in BROKEN])
def test_arm_runs_trace_line(model: str) -> None:
    data, length = arm_project(model)
    spec = ProjectSpec.model_validate(data)
    app = build_application(spec, TRACE_LINE)
    result = run_application(app, DURATION_S, project_name=model)
    assert result.report["finite"]
    cc = result.report["tasks"]["CC_TraceLine"]
    errors = cc["by_unit"]
    print(model, length, errors)
    assert errors["m"]["final_error"] < 1e-3, errors
    if "rad" in errors:
        assert errors["rad"]["final_error"] < 5e-3, errors


@pytest.mark.parametrize("model", sorted(BROKEN))
def test_broken_arm_is_refused_with_its_file_and_line(model: str) -> None:
    with pytest.raises(ValueError, match=r"ur3\.urdf:\d+: <robot> has no name"):
        Robot.from_model_name("Robot", model)
