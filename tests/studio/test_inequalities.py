"""Inequality tasks in the application: range outputs in the priority levels, joint limits
handed to the QP solvers, solver selection, and objects with a known motion.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from studio.application import (
    Application,
    ConfigurationError,
    JointLimitOverride,
    JointLimitSettings,
)
from studio.project.io import ProjectError, load_project, open_project
from studio.run import run_application
from studio.spatial import pose_from_xyz_rpy
from studio.tasks.trajectories import Circle, Line, Setpoint

REPO = Path(__file__).resolve().parents[2]
TRACE_LINE = REPO / "projects" / "trace_line"
KEEP_DISTANCE = REPO / "projects" / "keep_distance"
PANDA_J4_UPPER = -0.0698  # panda_joint4's upper limit in the URDF [rad]


# ----------------------------------------------------------------------- priority levels
def test_equality_levels_carry_no_inequality_rows() -> None:
    app = open_project(TRACE_LINE)
    assert all(level.inequality is None for level in app.levels)


def test_range_rows_are_written_into_the_level_buffers() -> None:
    app = open_project(KEEP_DISTANCE, solver="wdls")
    top, orientation = app.levels
    assert orientation.inequality is None
    assert top.inequality is not None and top.inequality.tolist() == [True]
    assert top.ydot_min is not None and top.ydot_max is not None
    app.tick()
    cc = app.ccs["CC_KeepDistance"]
    distance = float(cc.y[0])
    assert 0.2 < distance < 0.3
    assert top.ydot_min[0] == pytest.approx(100.0 * (0.20 - distance))
    assert top.ydot_max[0] == pytest.approx(100.0 * (0.30 - distance))
    assert app.row_labels == [
        ["CC_KeepDistance.distance"],
        ["CC_ToolDown.rx", "CC_ToolDown.ry", "CC_ToolDown.rz"],
    ]
    assert app.slack_label(1, 2, "equality") == "CC_ToolDown.rz"
    assert app.slack_label(-1, 0, "bound") == "joint Robot.shoulder_pan_joint"


# -------------------------------------------------------------------------- joint limits
def push_joint4(
    solver: str, *, settings: JointLimitSettings | None = None, seconds: float = 4.0
) -> Application:
    """A Panda whose CC drives joint 4 towards 0.5 rad, beyond its upper limit."""
    app = Application(rate_hz=200)
    app.add_robot("Robot", "panda")
    app.add_constraint_controller(
        "CC_Joint4",
        None,
        None,
        None,
        1,
        outputs=["Robot.panda_joint4"],
        kp=2.0,
        max_error=0.5,  # ≤ 1 rad/s: no velocity saturation
        active=True,
        trajectory=Setpoint([0.5]),
    )
    app.add_solver("Solver", solver, joint_limits=settings)
    app.configure()
    for _ in range(round(seconds * app.rate_hz)):
        app.tick()
    return app


@pytest.mark.parametrize("solver", ["weighted_qp", "cascade_qp"])
def test_qp_solvers_stop_a_joint_at_its_limit_minus_the_margin(solver: str) -> None:
    app = push_joint4(solver)
    assert app.robots is not None
    assert app.joint_limits is not None  # on by default
    assert app.robots.q[3] == pytest.approx(PANDA_J4_UPPER - 0.02, abs=1e-3)
    assert app.robots.q[3] <= PANDA_J4_UPPER - 0.02 + 1e-6
    assert app.robots.total_saturations == 0


def test_wdls_lets_the_simulated_robot_saturate() -> None:
    app = push_joint4("wdls")
    assert app.robots is not None
    assert app.joint_limits is None
    assert app.robots.q[3] == pytest.approx(PANDA_J4_UPPER, abs=1e-4)
    assert app.robots.position_saturations[3] > 0


def test_a_per_joint_override_changes_the_margin() -> None:
    settings = JointLimitSettings(overrides={"panda_joint4": JointLimitOverride(margin=0.1)})
    app = push_joint4("weighted_qp", settings=settings)
    assert app.robots is not None
    assert app.robots.q[3] == pytest.approx(PANDA_J4_UPPER - 0.1, abs=1e-3)


def test_joint_limits_can_be_switched_off() -> None:
    app = push_joint4("weighted_qp", settings=JointLimitSettings(enabled=False), seconds=3.0)
    assert app.joint_limits is None
    assert app.robots is not None and app.robots.position_saturations[3] > 0


def test_an_unknown_joint_in_the_overrides_is_an_error() -> None:
    settings = JointLimitSettings(overrides={"panda_joint9": JointLimitOverride(margin=0.1)})
    with pytest.raises(ConfigurationError, match="unknown joint 'panda_joint9'"):
        push_joint4("weighted_qp", settings=settings, seconds=0.01)


@pytest.mark.parametrize("solver", ["wdls", "weighted_qp", "cascade_qp"])
def test_the_bounds_reach_solve_only_for_solvers_that_take_them(solver: str) -> None:
    app = open_project(TRACE_LINE, solver=solver)
    assert app.solver is not None
    calls: list[dict[str, Any]] = []
    original = app.solver.solve

    def spy(levels: Any, **kwargs: Any) -> Any:
        calls.append(kwargs)
        return original(levels, **kwargs)

    app.solver.solve = spy  # type: ignore[method-assign]
    app.tick()
    (kwargs,) = calls
    if solver == "wdls":
        assert kwargs.get("lower") is None and kwargs.get("upper") is None
    else:
        assert app.robots is not None and app.joint_limits is not None
        lower, upper = kwargs["lower"], kwargs["upper"]
        assert lower.shape == upper.shape == (7,)
        assert np.all(lower < 0) and np.all(upper > 0)  # trace_line starts inside the limits
        assert np.all(upper <= app.robots.velocity_limit)


# ------------------------------------------------------------------------ solver choice
@pytest.mark.parametrize("solver", ["wdls", "weighted_qp", "cascade_qp"])
def test_the_solver_can_be_overridden(solver: str) -> None:
    app = open_project(KEEP_DISTANCE, solver=solver)
    assert app.solver is not None and app.solver.name == solver
    assert app.solver.supports_bounds == (solver != "wdls")


def test_the_project_chooses_the_solver() -> None:
    assert load_project(KEEP_DISTANCE).solver.type == "cascade_qp"
    app = open_project(KEEP_DISTANCE)
    assert app.solver is not None and app.solver.name == "cascade_qp"


def test_an_unknown_solver_name_is_a_clear_error() -> None:
    with pytest.raises(ProjectError, match="unknown solver 'qp'; solvers: wdls, weighted_qp"):
        open_project(TRACE_LINE, solver="qp")
    app = Application()
    app.add_robot("Robot", "panda")
    with pytest.raises(ConfigurationError, match="unknown solver 'fast'"):
        app.add_solver("Solver", "fast")


# ---------------------------------------------------------------------- moving objects
def test_a_moving_object_carries_its_frames() -> None:
    app = Application(rate_hz=100)
    app.add_robot("Robot", "panda")
    motion = Circle([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.1, 0.05)
    app.add_object(
        "Ball",
        "sphere",
        T_world_base=pose_from_xyz_rpy((0.5, 0.0, 0.4), (0.0, 0.0, 0.3)),
        motion=motion,
    )
    app.add_object_frame("hand", "panda_hand_tcp", "Robot")
    app.add_object_frame("ball", "center", "Ball", pose_from_xyz_rpy((0.0, 0.0, 0.05)))
    app.add_virtual_kinematic_chain("VKC", "hand", "ball", "cartesian")
    app.add_constraint_controller("CC", "hand", "ball", "VKC", 1, outputs=["x"])
    app.add_solver("Solver", "wdls")
    app.configure()
    frame = app.scene.object_frames["ball"]
    for _ in range(50):
        app.tick()
    t = app.time - app.dt  # the last tick's time
    centre = np.array([0.5, 0.0, 0.4]) + motion.sample(t)[0]
    np.testing.assert_allclose(frame.T_world_frame.translation, centre + np.array([0, 0, 0.05]))
    assert not frame.J_world_frame.any()  # not driven by q
    assert app.vkcs["VKC"].residual < 1e-9  # the loop closure followed the object
    with pytest.raises(ConfigurationError, match="only objects can have a known motion"):
        Application().add_robot("Robot", "panda", motion=motion)


def test_an_invalid_motion_in_a_project_names_the_object(tmp_path: Path) -> None:
    text = (KEEP_DISTANCE / "project.yaml").read_text()
    assert "radius: 0.1\n" in text
    (tmp_path / "project.yaml").write_text(text.replace("radius: 0.1\n", "radius: -0.1\n"))
    with pytest.raises(ProjectError, match=r"object 'Ball': motion: .*radius"):
        open_project(tmp_path)


def test_a_ball_that_comes_too_close_is_kept_at_a_distance() -> None:
    """With a QP the range holds also when the ball moves straight at the tool."""
    app = open_project(KEEP_DISTANCE, solver="weighted_qp")
    ball = app.moving_objects[0]
    direction = app.scene.object_frames["tool"].T_world_frame.translation - ball.position
    direction /= np.linalg.norm(direction)
    ball.motion = Line(np.zeros(3), 0.15 * direction, 0.04)
    ball.nominal = ball.position.copy()
    result = run_application(app, 5.0)
    ranged = result.report["ranges"]["CC_KeepDistance.distance"]
    assert ranged["y_min"] >= 0.2 - 1e-3
    assert ranged["y_min"] < 0.201  # it did get pushed to the bound
    assert result.report["finite"]
    assert math.isclose(result.report["duration_s"], 5.0)


# ------------------------------------------------------------- a range below an equality
def range_over_setpoint(solver: str, target: float) -> float:
    """Joint 4 in [-2.5, -1.0] at priority 1, a setpoint for it at priority 2: where it ends."""
    app = Application(rate_hz=200)
    app.add_robot("Robot", "panda")  # joint 4 starts at -2.356
    common: dict[str, Any] = {"outputs": ["Robot.panda_joint4"], "active": True}
    app.add_constraint_controller(
        "CC_Range", None, None, None, 1, kp=20.0, ranges={"Robot.panda_joint4": (-2.5, -1.0)},
        **common,
    )
    app.add_constraint_controller(
        "CC_Target", None, None, None, 2, kp=2.0, trajectory=Setpoint([target]), **common
    )
    app.add_solver("Solver", solver)
    app.configure()
    for _ in range(800):
        app.tick()
    assert app.robots is not None
    return float(app.robots.q[3])


@pytest.mark.parametrize("solver", ["weighted_qp", "cascade_qp"])
def test_inside_its_range_an_output_is_free_for_lower_levels(solver: str) -> None:
    assert range_over_setpoint(solver, -1.5) == pytest.approx(-1.5, abs=1e-3)
    # beyond the range the lower level gives way at the bound
    assert range_over_setpoint(solver, -0.5) == pytest.approx(-1.0, abs=1e-3)


def test_wdls_approximates_the_range() -> None:
    """WDLS: the range row is off inside the range, an equality to the bound outside."""
    assert range_over_setpoint("wdls", -1.5) == pytest.approx(-1.5, abs=1e-3)
    assert range_over_setpoint("wdls", -0.5) == pytest.approx(-1.0, abs=5e-3)
