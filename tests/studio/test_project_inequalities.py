"""Project files with range outputs, joint limits, solver types and moving objects, and the
example projects with the QP solvers (``keep_distance``; ``trace_line`` with each QP solver).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from studio.project.io import ProjectError, load_project, open_project
from studio.run import run_application

REPO = Path(__file__).resolve().parents[2]
TRACE_LINE = REPO / "projects" / "trace_line"
KEEP_DISTANCE = REPO / "projects" / "keep_distance"
UR5_JOINTS = (
    "shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
    "wrist_1_joint", "wrist_2_joint", "wrist_3_joint",
)


def write_variant(tmp_path: Path, source: Path, old: str, new: str) -> Path:
    text = (source / "project.yaml").read_text()
    assert old in text, old
    (tmp_path / "project.yaml").write_text(text.replace(old, new))
    return tmp_path


# ---------------------------------------------------------------------------- the format
def test_ranges_are_read_from_the_project() -> None:
    spec = load_project(KEEP_DISTANCE)
    cc = spec.constraint_controllers[0]
    assert cc.ranges == {"distance": [0.20, 0.30]}
    app = open_project(KEEP_DISTANCE)
    built = app.ccs["CC_KeepDistance"]
    assert built.kinds == ["range"]
    assert built.ymin.tolist() == [0.20] and built.ymax.tolist() == [0.30]


def test_an_open_side_is_null(tmp_path: Path) -> None:
    path = write_variant(
        tmp_path,
        KEEP_DISTANCE,
        "ranges: {distance: [0.20, 0.30]}",
        "ranges: {distance: [0.2, null]}",
    )
    cc = open_project(path).ccs["CC_KeepDistance"]
    assert cc.ymin[0] == 0.2 and cc.ymax[0] == math.inf


@pytest.mark.parametrize(
    ("ranges", "message"),
    [
        ("{distance: [0.30, 0.20]}", "ymin 0.3 > ymax 0.2"),
        ("{distance: [0.2]}", "must be [ymin, ymax]"),
        ("{distance: [null, null]}", "open on both sides"),
        ("{alpha: [0.0, 1.0]}", "'alpha' not among the outputs (distance)"),
    ],
)
def test_invalid_ranges_name_the_field(tmp_path: Path, ranges: str, message: str) -> None:
    path = write_variant(
        tmp_path, KEEP_DISTANCE, "ranges: {distance: [0.20, 0.30]}", f"ranges: {ranges}"
    )
    with pytest.raises(ProjectError) as raised:
        open_project(path)
    text = str(raised.value)
    assert "constraint_controllers.0" in text
    assert message in text


def test_a_range_on_an_unknown_output_without_an_output_list(tmp_path: Path) -> None:
    path = write_variant(
        tmp_path,
        KEEP_DISTANCE,
        "    outputs: [distance]\n    ranges: {distance: [0.20, 0.30]}",
        "    ranges: {dist: [0.20, 0.30]}",
    )
    with pytest.raises(ProjectError, match="range for unknown output 'dist'"):
        open_project(path)


def test_an_unknown_solver_type_in_the_project(tmp_path: Path) -> None:
    path = write_variant(tmp_path, KEEP_DISTANCE, "type: cascade_qp", "type: hqp")
    with pytest.raises(ProjectError, match=r"solver\.type"):
        open_project(path)


def test_joint_limit_overrides_from_the_project(tmp_path: Path) -> None:
    path = write_variant(
        tmp_path,
        KEEP_DISTANCE,
        "joint_limits: {margin: 0.02, gain: 10.0}",
        "joint_limits:\n    margin: 0.05\n    gain: 5.0\n    overrides:\n"
        "      Robot.elbow_joint: {margin: 0.3, velocity: 1.0}\n"
        "      wrist_3_joint: {enabled: false}",
    )
    limits = open_project(path).joint_limits
    assert limits is not None
    np.testing.assert_allclose(limits.margin, [0.05, 0.05, 0.3, 0.05, 0.05, 0.05])
    np.testing.assert_allclose(limits.gain, 5.0)
    assert limits.velocity_limit[2] == 1.0
    assert limits.enabled.tolist() == [True] * 5 + [False]


@pytest.mark.parametrize(
    ("joint_limits", "message"),
    [
        ("{margin: -0.1}", "margin"),
        ("{overrides: {Robot.nope: {margin: 0.1}}}", "unknown joint 'Robot.nope'"),
        ("{overrides: {elbow_joint: {lower: 1.0, upper: 0.0}}}", "lower 1.0 > upper 0.0"),
        ("{overrides: {elbow_joint: {speed: 1.0}}}", "speed"),
    ],
)
def test_invalid_joint_limits(tmp_path: Path, joint_limits: str, message: str) -> None:
    path = write_variant(
        tmp_path, KEEP_DISTANCE, "joint_limits: {margin: 0.02, gain: 10.0}",
        f"joint_limits: {joint_limits}",
    )
    with pytest.raises(ProjectError, match="joint_limits") as raised:
        open_project(path)
    assert message in str(raised.value)


def test_the_solver_override_drops_the_options_of_another_solver(tmp_path: Path) -> None:
    path = write_variant(
        tmp_path, TRACE_LINE, "  type: wdls", "  type: wdls\n  options: {bound_max: 3.0}"
    )
    assert open_project(path).solver.bound_max == 3.0  # type: ignore[union-attr]
    app = open_project(path, solver="cascade_qp")  # bound_max is not a cascade option
    assert app.solver is not None and app.solver.name == "cascade_qp"


# ------------------------------------------------------------------------ keep_distance
@pytest.mark.parametrize("solver", ["cascade_qp", "weighted_qp"])
def test_keep_distance_keeps_the_distance_in_range(solver: str) -> None:
    """20 s: the ball turns 1.6 times; the tool stays 0.20-0.30 m away (± 1 mm)."""
    app = open_project(KEEP_DISTANCE, solver=solver)
    report = run_application(app, 20.0, project_name="keep_distance").report
    assert report["finite"]
    assert report["solver"] == solver
    ranged = report["ranges"]["CC_KeepDistance.distance"]
    assert ranged["range"] == [0.20, 0.30]
    assert ranged["y_min"] >= 0.20 - 1e-3 and ranged["y_max"] <= 0.30 + 1e-3
    # the ball did push and pull: the distance reached both ends of the range
    assert ranged["y_min"] < 0.2005 and ranged["y_max"] > 0.2995
    assert ranged["outside_max"] <= 1e-3
    assert report["tasks"]["CC_KeepDistance"]["max_error"] <= 1e-3
    assert report["tasks"]["CC_ToolDown"]["max_error"] < 1e-3  # the tool keeps pointing down
    assert "slacks" in report and isinstance(report["slacks"], dict)
    assert report["joint_limits"] is True
    assert report["limit_saturations"]["total"] == 0
    assert report["loop_closure_residual_max"] < 1e-9


def test_keep_distance_runs_with_wdls() -> None:
    report = run_application(open_project(KEEP_DISTANCE, solver="wdls"), 5.0).report
    assert report["finite"] and report["solver"] == "wdls"
    assert report["joint_limits"] is False
    assert report["slacks"] == {}
    ranged = report["ranges"]["CC_KeepDistance.distance"]
    assert 0.19 < ranged["y_min"] <= ranged["y_max"] < 0.31


def test_the_slack_report_names_the_cc_and_output_that_gave_way(tmp_path: Path) -> None:
    """The tool-down task at priority 1 with a new target and every joint limited to
    0.01 rad/s: the orientation rows cannot be met, and the report says so."""
    path = write_variant(
        tmp_path,
        KEEP_DISTANCE,
        "    priority: 2\n    outputs: [rx, ry, rz]\n    kp: 10.0",
        "    priority: 1\n    outputs: [rx, ry, rz]\n    kp: 10.0",
    )
    path = write_variant(
        tmp_path, tmp_path, "joint_limits: {margin: 0.02, gain: 10.0}",
        "joint_limits: {margin: 0.02, gain: 10.0, overrides: {"
        + ", ".join(f"{joint}: {{velocity: 0.01}}" for joint in UR5_JOINTS)
        + "}}",
    )
    path = write_variant(
        tmp_path, tmp_path, "value: [3.141592653589793, 0.0, 1.5707963267948966]",
        "value: [3.141592653589793, 0.0, 2.5]",
    )
    report = run_application(open_project(path, solver="weighted_qp"), 0.2).report
    assert report["finite"]
    assert "CC_ToolDown.rz" in report["slacks"]
    slack = report["slacks"]["CC_ToolDown.rz"]
    assert slack["ticks"] > 0 and slack["max"] > 0


# ----------------------------------------------------------------- trace_line with QPs
@pytest.mark.parametrize("solver", ["weighted_qp", "cascade_qp"])
def test_trace_line_with_the_qp_solvers(solver: str) -> None:
    """10 s at 500 Hz (three legs of the line)."""
    report = run_application(open_project(TRACE_LINE, solver=solver), 10.0).report
    assert report["finite"] and report["steps"] == 5000
    assert report["solver"] == solver
    task = report["tasks"]["CC_TraceLine"]
    for errors in task["by_unit"].values():  # m and rad
        assert errors["rms_error"] <= 1e-3
        assert errors["max_error"] <= 2e-3
    assert report["limit_saturations"]["total"] == 0
