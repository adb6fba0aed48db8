"""Tests for :mod:`studio.application`: configuration, the control tick, activation, gains,
the simulated robots and the ``trace_line`` example project.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from studio.application import Application, ConfigurationError
from studio.project.io import load_project, open_project
from studio.scene.models import example_robot_data_dir
from studio.scene.robot import Robot
from studio.sim.robots import SimulatedRobots
from studio.spatial import pose_from_xyz_rpy, wrap_angle
from studio.tasks.constraint import ConstraintController
from studio.tasks.trajectories import Setpoint
from studio.tasks.vkc import (
    ChainDefinition,
    LoopClosureError,
    VirtualJoint,
    VirtualKinematicChain,
)

REPO = Path(__file__).resolve().parents[2]
TRACE_LINE = REPO / "projects" / "trace_line"
PANDA_HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
# the trace_line start configuration: tool 5 cm above the table, pointing down
Q_OVER_TABLE = [-0.08197, -0.39602, -0.25369, -2.41234, -0.10797, 2.02545, 0.51619]
H = 1e-6


# ------------------------------------------------------------------------------ helpers
def two_pandas(rng: np.random.Generator) -> tuple[Application, VirtualKinematicChain]:
    """Two Pandas facing each other, a cartesian VKC from the left hand to the right hand."""
    app = Application(rate_hz=500)
    app.add_robot(
        "Left",
        "panda",
        T_world_base=pose_from_xyz_rpy((0.0, 0.0, 0.0), (0.0, 0.0, 0.1)),
        q=PANDA_HOME + rng.uniform(-0.3, 0.3, 7),
    )
    app.add_robot(
        "Right",
        "panda",
        T_world_base=pose_from_xyz_rpy((1.1, 0.1, 0.05), (0.0, 0.0, math.pi)),
        q=PANDA_HOME + rng.uniform(-0.3, 0.3, 7),
    )
    app.add_object_frame(
        "hand_left",
        "panda_hand_tcp",
        "Left",
        pose_from_xyz_rpy((0.01, 0.02, 0.03), (0.1, 0.2, 0.3)),
    )
    app.add_object_frame(
        "hand_right",
        "panda_hand_tcp",
        "Right",
        pose_from_xyz_rpy((-0.02, 0.01, 0.04), (0.3, -0.2, 0.1)),
    )
    vkc = app.add_virtual_kinematic_chain("VKC_Hands", "hand_left", "hand_right", "cartesian")
    app.add_constraint_controller(
        "CC_Hands", "hand_left", "hand_right", "VKC_Hands", 1, active=True
    )
    app.add_constraint_controller(
        "CC_Mixed",
        "hand_left",
        "hand_right",
        "VKC_Hands",
        2,
        outputs=["x", "rz", "Right.panda_joint3", "ry"],
        active=True,
    )
    app.add_solver("Solver")
    app.configure()
    return app, vkc


def closed_loop_chi(app: Application, vkc: VirtualKinematicChain, q: np.ndarray) -> np.ndarray:
    """χf with the loop closed from scratch at ``q``."""
    app.scene.update(q)
    vkc.initialize()
    assert vkc.residual < 1e-12
    return vkc.feature_coordinates.copy()


def chi_rate(
    app: Application, vkc: VirtualKinematicChain, q: np.ndarray, direction: np.ndarray
) -> np.ndarray:
    """Central difference of the closed-loop χf along ``direction`` (angle steps wrapped)."""
    step = closed_loop_chi(app, vkc, q + H * direction) - closed_loop_chi(
        app, vkc, q - H * direction
    )
    step = np.where(vkc.angular > 0, wrap_angle(step), step)
    return step / (2.0 * H)


def panda_over_table(
    *, kp: float = 10.0, active: bool = True, q: list[float] | None = None, **solver: object
) -> tuple[Application, VirtualKinematicChain, ConstraintController]:
    """The manual's scene: a Panda, a table, a cartesian VKC from the tool to the table top."""
    app = Application(rate_hz=500)
    app.add_robot("Robot", "panda", q=Q_OVER_TABLE if q is None else q)
    app.add_object(
        "Table",
        "table",
        T_world_base=pose_from_xyz_rpy((0.4, 0.0, 0.0)),
        parameters={"size": [0.6, 0.8], "height": 0.3},
    )
    app.add_object_frame("endEffector_robot", "panda_hand_tcp", "Robot")
    app.add_object_frame("top_table", "top", "Table")
    vkc = app.add_virtual_kinematic_chain("VKC_TraceLine", "endEffector_robot", "top_table")
    cc = app.add_constraint_controller(
        "CC_TraceLine",
        "endEffector_robot",
        "top_table",
        "VKC_TraceLine",
        1,
        kp=kp,
        active=active,
    )
    app.add_solver("Solver", **solver)
    app.configure()
    return app, vkc, cc


OFFSET = np.array([0.01, -0.02, 0.015, 0.02, -0.03, 0.01])


# ------------------------------------------------------------- two robots, closed loop
def test_two_robot_vkc_prediction_matches_the_closed_loop() -> None:
    """χ̇f = Jf⁻¹ J_rel q̇, the second robot's Jacobian entering with the opposite sign."""
    rng = np.random.default_rng(0)
    app, vkc = two_pandas(rng)
    assert app.scene.n_joints == 14
    assert abs(vkc.feature_coordinates[4]) < 1.2  # away from the gimbal lock
    for _ in range(3):
        q = app.robots.q + rng.uniform(-0.05, 0.05, 14)  # type: ignore[union-attr]
        qdot = rng.normal(size=14)
        chi = closed_loop_chi(app, vkc, q)
        app.scene.update(q)
        vkc.update(app.dt)
        assert vkc.residual < 1e-10
        np.testing.assert_allclose(vkc.feature_coordinates, chi, atol=1e-10)
        Hq = vkc.H @ qdot
        fd = chi_rate(app, vkc, q, qdot)
        np.testing.assert_allclose(Hq, fd, atol=1e-6, rtol=0)
        # both robots take part; each robot's columns alone also match
        for columns in (slice(0, 7), slice(7, 14)):
            part = np.zeros(14)
            part[columns] = qdot[columns]
            closed_loop_chi(app, vkc, q)
            app.scene.update(q)
            vkc.update(app.dt)
            H_part = vkc.H @ part
            fd = chi_rate(app, vkc, q, part)
            np.testing.assert_allclose(H_part, fd, atol=1e-6, rtol=0)
            assert np.abs(H_part).max() > 1e-2


def test_mixed_cc_rows_match_finite_differences_of_the_outputs() -> None:
    rng = np.random.default_rng(1)
    app, vkc = two_pandas(rng)
    cc = app.ccs["CC_Mixed"]
    assert cc.output_names == ["x", "rz", "Right.panda_joint3", "ry"]
    q = app.robots.q.copy()  # type: ignore[union-attr]
    app.tick()  # assembles the levels at q
    A = app.levels[app.level_priorities.index(2)].A.copy()
    assert A.shape == (4, 14)
    np.testing.assert_allclose(cc.y, cc.measure(q), atol=1e-12)

    def outputs(qq: np.ndarray) -> np.ndarray:
        closed_loop_chi(app, vkc, qq)
        return cc.measure(qq)

    def output_rate(direction: np.ndarray) -> np.ndarray:
        step = outputs(q + H * direction) - outputs(q - H * direction)
        return np.where(cc.angular > 0, wrap_angle(step), step) / (2.0 * H)

    fd = np.column_stack([output_rate(e) for e in np.eye(14)])
    np.testing.assert_allclose(A, fd, atol=1e-6, rtol=0)
    # the joint row is a plain selection of Right.panda_joint3 (column 7 + 2)
    expected = np.zeros(14)
    expected[9] = 1.0
    np.testing.assert_array_equal(A[2], expected)
    qdot = rng.normal(size=14)
    fd_dir = output_rate(qdot)
    np.testing.assert_allclose(A @ qdot, fd_dir, atol=1e-6, rtol=0)


@pytest.mark.parametrize(
    "chain,o1,o2",
    [
        ("cartesian", "endEffector_robot", "top_table"),
        ("cartesian", "top_table", "endEffector_robot"),
        ("laser_on_plane", "top_table", "endEffector_robot"),
        ("cylindrical", "top_table", "endEffector_robot"),
        ("distance", "endEffector_robot", "top_table"),
    ],
)
def test_robot_and_object_vkc_prediction_matches_the_closed_loop(
    chain: str, o1: str, o2: str
) -> None:
    """One end on the robot, the other on the table (in either order)."""
    rng = np.random.default_rng(3)
    app = Application(rate_hz=500)
    app.add_robot(
        "Robot",
        "panda",
        T_world_base=pose_from_xyz_rpy((0.05, -0.1, 0.02), (0.0, 0.0, 0.3)),
        q=Q_OVER_TABLE,
    )
    app.add_object(
        "Table",
        "table",
        T_world_base=pose_from_xyz_rpy((0.4, 0.0, 0.0)),
        parameters={"height": 0.3},
    )
    app.add_object_frame(
        "endEffector_robot",
        "panda_hand_tcp",
        "Robot",
        pose_from_xyz_rpy((0.0, 0.01, 0.02), (0.05, 0.1, 0.2)),
    )
    app.add_object_frame("top_table", "top", "Table")
    vkc = app.add_virtual_kinematic_chain("VKC", o1, o2, chain)
    app.add_solver("Solver")
    app.configure()
    assert vkc.residual < 1e-10
    assert not vkc.near_singular
    q = app.robots.q.copy()  # type: ignore[union-attr]
    for _ in range(3):
        qdot = rng.normal(size=7)
        chi = closed_loop_chi(app, vkc, q)
        fd = chi_rate(app, vkc, q, qdot)
        vkc.feature_coordinates = chi
        app.scene.update(q)
        vkc.update(app.dt)
        np.testing.assert_allclose(vkc.H @ qdot, fd, atol=1e-6, rtol=0)
        assert np.abs(fd).max() > 1e-2


def test_full_cc_rows_are_H() -> None:
    rng = np.random.default_rng(2)
    app, vkc = two_pandas(rng)
    app.tick()
    A = app.levels[app.level_priorities.index(1)].A
    assert A.shape == (6, 14)
    np.testing.assert_allclose(A, vkc.H, atol=1e-12)


# ------------------------------------------------------------------ configuration order
def _scene_app() -> Application:
    app = Application()
    app.add_robot("Robot", "panda")
    app.add_object("Table", "table", T_world_base=pose_from_xyz_rpy((0.5, 0.0, 0.0)))
    app.add_object_frame("ee", "panda_hand_tcp", "Robot")
    app.add_object_frame("top", "top", "Table")
    return app


def test_robot_after_vkc_is_rejected() -> None:
    app = _scene_app()
    app.add_virtual_kinematic_chain("VKC", "ee", "top")
    with pytest.raises(ConfigurationError, match=r"cannot add robot 'R2' after virtual kinematic"):
        app.add_robot("R2", "ur5")
    with pytest.raises(ConfigurationError, match=r"cannot add object frame 'f'.*robots →"):
        app.add_object_frame("f", "panda_hand", "Robot")
    assert "R2" not in app.scene.robots


def test_cc_before_its_vkc_is_rejected() -> None:
    app = _scene_app()
    with pytest.raises(ConfigurationError, match=r"CC 'CC': unknown VKC 'VKC'.*add the VKC first"):
        app.add_constraint_controller("CC", "ee", "top", "VKC", 1)
    app2 = _scene_app()
    app2.add_virtual_kinematic_chain("VKC", "ee", "top")
    app2.add_constraint_controller("CC", "ee", "top", "VKC", 1)
    with pytest.raises(ConfigurationError, match=r"cannot add VKC 'VKC2' after constraint"):
        app2.add_virtual_kinematic_chain("VKC2", "ee", "top")


def test_cc_frames_must_be_those_of_its_vkc() -> None:
    app = _scene_app()
    app.add_virtual_kinematic_chain("VKC", "ee", "top")
    with pytest.raises(ConfigurationError, match=r"CC 'CC'.*\(top, ee\).*not those of VKC 'VKC'"):
        app.add_constraint_controller("CC", "top", "ee", "VKC", 1)
    with pytest.raises(ConfigurationError, match="not those of VKC"):
        app.add_constraint_controller("CC", "ee", None, "VKC", 1)


def test_unknown_object_frame_is_rejected() -> None:
    app = _scene_app()
    with pytest.raises(ConfigurationError, match=r"unknown object frame 'tool'.*ee, top"):
        app.add_virtual_kinematic_chain("VKC", "tool", "top")
    with pytest.raises(ConfigurationError, match=r"unknown object frame 'lid'"):
        app.add_virtual_kinematic_chain("VKC", "ee", "lid")
    with pytest.raises(ConfigurationError, match=r"same frame"):
        app.add_virtual_kinematic_chain("VKC", "ee", "ee")
    assert not app.vkcs


def test_unknown_body_segment_and_models_are_configuration_errors() -> None:
    app = Application()
    with pytest.raises(ConfigurationError, match=r"unknown robot model 'kuka'.*panda"):
        app.add_robot("Robot", "kuka")
    app.add_robot("Robot", "panda")
    with pytest.raises(ConfigurationError, match=r"is a robot model, not an object"):
        app.add_object("Arm", "ur5")
    with pytest.raises(ConfigurationError, match=r"unknown robot or object 'Bench'"):
        app.add_object_frame("f", "top", "Bench")
    with pytest.raises(ConfigurationError, match=r"has no segment 'ee'.*panda_hand_tcp"):
        app.add_object_frame("f", "ee", "Robot")


def test_duplicate_names_are_rejected() -> None:
    app = Application()
    app.add_robot("Robot", "panda")
    app.add_object("Table", "table")
    with pytest.raises(ConfigurationError, match="duplicate name 'Robot'"):
        app.add_robot("Robot", "ur5")
    with pytest.raises(ConfigurationError, match="duplicate name 'Robot'"):
        app.add_object("Robot", "barrel")
    with pytest.raises(ConfigurationError, match="duplicate name 'Table'"):
        app.add_object("Table", "barrel")
    with pytest.raises(ConfigurationError, match="duplicate name 'Table'"):
        app.add_robot("Table", "ur5")
    assert app.scene.n_joints == 7
    app.add_object_frame("ee", "panda_hand_tcp", "Robot")
    app.add_object_frame("top", "top", "Table")
    with pytest.raises(ConfigurationError, match="duplicate object frame 'ee'"):
        app.add_object_frame("ee", "panda_hand", "Robot")
    app.add_virtual_kinematic_chain("VKC", "ee", "top")
    with pytest.raises(ConfigurationError, match="duplicate name 'VKC'"):
        app.add_virtual_kinematic_chain("VKC", "ee", "top")
    with pytest.raises(ConfigurationError, match="duplicate name 'Robot'"):
        app.add_virtual_kinematic_chain("Robot", "ee", "top")
    app.add_constraint_controller("CC", "ee", "top", "VKC", 1)
    with pytest.raises(ConfigurationError, match="duplicate name 'CC'"):
        app.add_constraint_controller("CC", "ee", "top", "VKC", 2)
    with pytest.raises(ConfigurationError, match="duplicate name 'VKC'"):
        app.add_constraint_controller("VKC", "ee", "top", "VKC", 2)


def test_tick_before_configure_and_configure_without_solver() -> None:
    app = _scene_app()
    app.add_virtual_kinematic_chain("VKC", "ee", "top")
    app.add_constraint_controller("CC", "ee", "top", "VKC", 1)
    with pytest.raises(ConfigurationError, match=r"configure\(\) before tick"):
        app.tick()
    with pytest.raises(ConfigurationError, match=r"add a solver before configure"):
        app.configure()
    app.add_solver("Solver")
    with pytest.raises(ConfigurationError, match=r"configure\(\) before tick"):
        app.tick()
    with pytest.raises(ConfigurationError, match=r"solver.*added already"):
        app.add_solver("Solver2")
    app.configure()
    app.tick()
    # a configured application takes further robots as an edit (studio/engine/edits.py):
    # their joints are appended, the others keep their q
    assert app.robots is not None
    q_before = app.robots.q.copy()
    app.add_robot("R2", "ur5")
    assert app.robots.q.shape == (q_before.size + 6,)
    np.testing.assert_array_equal(app.robots.q[: q_before.size], q_before)
    app.tick()


def test_other_configuration_errors() -> None:
    with pytest.raises(ConfigurationError, match="rate_hz"):
        Application(rate_hz=0.0)
    app = Application()
    with pytest.raises(ConfigurationError, match=r"unknown solver 'qp'"):
        app.add_solver("Solver", "qp")
    app = Application()
    app.add_solver("Solver")
    with pytest.raises(ConfigurationError, match="no robot"):
        app.configure()
    app = Application()
    with pytest.raises(ConfigurationError, match=r"q needs 7 finite values"):
        app.add_robot("Robot", "panda", q=[0.0] * 6)
    app = _scene_app()
    app.add_virtual_kinematic_chain("VKC", "ee", "top")
    with pytest.raises(ConfigurationError, match="must name its joint outputs"):
        app.add_constraint_controller("CC", None, None, None, 1)
    with pytest.raises(ConfigurationError, match=r"unknown output 'w'.*x, y, z"):
        app.add_constraint_controller("CC", "ee", "top", "VKC", 1, outputs=["x", "w"])


@pytest.mark.parametrize("case", ["cc", "object_frame"])
def test_failed_call_does_not_advance_the_stage(case: str) -> None:
    """A rejected call leaves the application as it was (nothing was added)."""
    app = _scene_app()
    if case == "cc":
        with pytest.raises(ConfigurationError, match="unknown VKC"):
            app.add_constraint_controller("CC", "ee", "top", "VKC", 1)
        assert not app.ccs
        app.add_virtual_kinematic_chain("VKC", "ee", "top")  # no CC was added
        assert "VKC" in app.vkcs
    else:
        app2 = Application()
        app2.add_robot("Robot", "panda")
        with pytest.raises(ConfigurationError, match="unknown robot or object"):
            app2.add_object_frame("f", "top", "Table")
        assert not app2.scene.object_frames
        app2.add_object("Table", "table")  # no object frame was added
        assert "Table" in app2.scene.objects


def test_robot_instance_with_another_name_is_handled() -> None:
    """Either the mismatch is a ConfigurationError, or the robot starts at the given q."""
    q = PANDA_HOME + 0.1
    app = Application()
    robot = Robot.from_model_name("B", "panda")
    try:
        app.add_robot("A", robot, q=q)
    except ConfigurationError as error:
        assert "'A'" in str(error) and "'B'" in str(error)
        return
    app.add_solver("Solver")
    app.configure()
    assert app.robots is not None
    np.testing.assert_allclose(app.robots.q, q)


def test_failed_configure_leaves_the_application_unconfigured() -> None:
    joints = tuple(
        VirtualJoint(name, "translation", axis)
        for name, axis in zip("abcdef", ["x", "y", "z", "-x", "-y", "-z"], strict=True)
    )
    app = _scene_app()
    vkc = app.add_virtual_kinematic_chain("VKC", "ee", "top", ChainDefinition("slides", joints))
    app.add_solver("Solver")
    with pytest.raises(LoopClosureError, match="does not close"):
        app.configure()
    assert not vkc.initialized
    assert not app.configured


# ------------------------------------------------------------------------- activation
def test_inactive_cc_does_not_move_the_robot_until_activated() -> None:
    app, vkc, cc = panda_over_table(active=False)
    assert cc.wy_global == 0.0
    assert not cc.active
    np.testing.assert_array_equal(cc.weights, 0.0)
    cc.start_trajectory(app.time, Setpoint(vkc.feature_coordinates + OFFSET))
    q0 = app.robots.q.copy()  # type: ignore[union-attr]
    for _ in range(10):
        qdot = app.tick()
        np.testing.assert_array_equal(qdot, 0.0)
    np.testing.assert_array_equal(app.robots.q, q0)  # type: ignore[union-attr]
    assert np.linalg.norm(cc.error) > 0.03  # it would have something to do
    cc.activate()
    assert cc.active
    assert cc.wy_global == 1.0
    error_before = np.linalg.norm(cc.error)
    for _ in range(10):
        qdot = app.tick()
        assert np.abs(qdot).max() > 1e-3
    assert np.linalg.norm(cc.error) < error_before
    cc.deactivate()
    assert cc.wy_global == 0.0
    app.tick()
    q_stopped = app.robots.q.copy()  # type: ignore[union-attr]
    for _ in range(5):
        np.testing.assert_array_equal(app.tick(), 0.0)
    np.testing.assert_array_equal(app.robots.q, q_stopped)  # type: ignore[union-attr]


# --------------------------------------------------------------------- the simulation
def test_simulated_robots_saturate_velocity() -> None:
    sim = SimulatedRobots(np.zeros(3), -np.ones(3), np.ones(3), np.array([1.0, 2.0, 0.5]))
    qdot = sim.step(np.array([3.0, -1.0, -2.0]), 0.1)
    np.testing.assert_allclose(qdot, [1.0, -1.0, -0.5])
    np.testing.assert_allclose(sim.q, [0.1, -0.1, -0.05])
    np.testing.assert_array_equal(sim.velocity_saturations, [1, 0, 1])
    np.testing.assert_array_equal(sim.position_saturations, [0, 0, 0])
    np.testing.assert_allclose(sim.qdot, qdot)
    sim.step(np.array([0.5, 5.0, 0.0]), 0.1)
    np.testing.assert_array_equal(sim.velocity_saturations, [1, 1, 1])
    assert sim.total_saturations == 3


def test_simulated_robots_saturate_position() -> None:
    sim = SimulatedRobots(np.array([0.95, -0.98]), -np.ones(2), np.ones(2), np.full(2, 10.0))
    qdot = sim.step(np.array([1.0, -1.0]), 0.1)
    np.testing.assert_allclose(sim.q, [1.0, -1.0])
    np.testing.assert_allclose(qdot, [0.5, -0.2])  # the velocity actually applied
    np.testing.assert_array_equal(sim.position_saturations, [1, 1])
    np.testing.assert_array_equal(sim.velocity_saturations, [0, 0])
    # pushing further against the limit: no motion, counted again
    qdot = sim.step(np.array([1.0, 0.5]), 0.1)
    np.testing.assert_allclose(qdot, [0.0, 0.5])
    np.testing.assert_allclose(sim.q, [1.0, -0.95])
    np.testing.assert_array_equal(sim.position_saturations, [2, 1])
    assert sim.total_saturations == 3


def test_simulated_robots_clip_the_initial_configuration() -> None:
    sim = SimulatedRobots(np.array([2.0, -3.0]), -np.ones(2), np.ones(2), np.ones(2))
    np.testing.assert_array_equal(sim.q, [1.0, -1.0])


def test_application_with_huge_gain_saturates_velocity() -> None:
    app, vkc, cc = panda_over_table(kp=1e4)
    cc.start_trajectory(app.time, Setpoint(vkc.feature_coordinates + 3 * OFFSET))
    limit = app.scene.stacked("velocity_limit")
    for _ in range(20):
        qdot = app.tick()
        assert np.all(np.abs(qdot) <= limit * (1 + 1e-12))
    assert app.robots is not None
    assert app.robots.velocity_saturations.sum() > 0
    assert app.robots.total_saturations >= app.robots.velocity_saturations.sum()
    assert np.abs(app.qdot_desired).max() > limit.max()


def test_application_joint_cc_saturates_at_the_position_limit() -> None:
    q = list(Q_OVER_TABLE)
    q[3] = -0.3  # panda_joint4, upper limit −0.0698
    app = Application(rate_hz=500)
    robot = app.add_robot("Robot", "panda", q=q)
    app.add_constraint_controller(
        "CC_Joint",
        None,
        None,
        None,
        1,
        outputs=["panda_joint4"],
        kp=1e4,
        active=True,
        trajectory=Setpoint([0.5]),
    )
    app.add_solver("Solver")
    app.configure()
    assert app.robots is not None
    upper = robot.upper[3]  # type: ignore[union-attr]
    for _ in range(100):
        app.tick()
        assert app.robots.q[3] <= upper
    assert app.robots.q[3] == upper
    assert app.robots.position_saturations[3] > 0
    assert app.robots.velocity_saturations[3] > 0
    np.testing.assert_array_equal(app.robots.position_saturations[[0, 1, 2, 4, 5, 6]], 0)
    np.testing.assert_allclose(app.robots.q[[0, 1, 2, 4, 5, 6]], np.array(q)[[0, 1, 2, 4, 5, 6]])


# -------------------------------------------------------------------------------- gains
def _decay(kp_first: float, kp_second: float, ticks: int) -> np.ndarray:
    """‖error‖ per tick: a setpoint offset, ``ticks`` with one gain, then with another."""
    app, vkc, cc = panda_over_table(kp=kp_first, damping=0.0)
    cc.start_trajectory(app.time, Setpoint(vkc.feature_coordinates + OFFSET))
    errors = []
    for k in range(2 * ticks + 1):
        if k == ticks:
            cc.kp = kp_second  # changed between two ticks
        app.tick()
        errors.append(float(np.linalg.norm(cc.error)))
    assert app.robots is not None
    assert app.robots.total_saturations == 0
    return np.array(errors)


def test_gain_change_between_ticks_changes_the_decay_rate() -> None:
    ticks, dt = 100, 1.0 / 500
    T = ticks * dt
    errors = _decay(2.0, 8.0, ticks)
    assert errors[0] == pytest.approx(np.linalg.norm(OFFSET), rel=1e-9)
    first = errors[ticks] / errors[0]
    second = errors[2 * ticks] / errors[ticks]
    assert first == pytest.approx(math.exp(-2.0 * T), rel=0.05)
    assert second == pytest.approx(math.exp(-8.0 * T), rel=0.05)
    # the same run without the change keeps the slow rate
    slow = _decay(2.0, 2.0, ticks)
    np.testing.assert_allclose(slow[: ticks + 1], errors[: ticks + 1], rtol=1e-9, atol=1e-15)
    assert slow[2 * ticks] / slow[ticks] == pytest.approx(math.exp(-2.0 * T), rel=0.05)
    assert errors[2 * ticks] < 0.5 * slow[2 * ticks]


def test_larger_gain_reduces_the_error_faster_after_a_fixed_time() -> None:
    ticks, dt = 100, 1.0 / 500
    for kp in (1.0, 5.0):
        errors = _decay(kp, kp, ticks)
        assert errors[ticks] / errors[0] == pytest.approx(math.exp(-kp * ticks * dt), rel=0.05)


# ----------------------------------------------------------------- the trace_line project
@pytest.mark.slow
def test_trace_line_project_runs_10_s() -> None:
    spec = load_project(TRACE_LINE)
    app = open_project(TRACE_LINE)
    assert app.rate_hz == 500
    cc = app.ccs["CC_TraceLine"]
    vkc = app.vkcs["VKC_TraceLine"]
    tool = app.scene.frame("endEffector_robot")
    table = app.scene.objects["Table"]
    table_height = float(spec.objects[0].parameters["height"])
    top = table.segment_pose("top")
    assert top.translation[2] == pytest.approx(table_height, abs=1e-12)
    assert app.robots is not None
    errors, positions, axes = [], [], []
    for _ in range(5000):
        app.tick()
        assert np.all(np.isfinite(app.robots.q))
        assert vkc.residual < 1e-10
        assert vkc.iterations <= 3
        errors.append(float(np.linalg.norm(cc.error)))
        positions.append(tool.T_world_frame.translation.copy())
        axes.append(tool.T_world_frame.rotation[:, 2].copy())
    assert app.time == pytest.approx(10.0)
    rms = math.sqrt(float(np.mean(np.square(errors))))
    assert rms <= 1e-3
    p = np.array(positions)
    z_axis = np.array(axes)
    # 5 cm above the table top, over the table's centre line, tool pointing down
    np.testing.assert_allclose(p[:, 2], table_height + 0.05, atol=1e-3)
    np.testing.assert_allclose(p[:, 0], top.translation[0], atol=1e-3)
    assert np.all(z_axis @ np.array([0.0, 0.0, -1.0]) > math.cos(1e-3))
    # back and forth along the world y axis between −0.15 and 0.15 m
    assert p[:, 1].min() == pytest.approx(-0.15, abs=1e-3)
    assert p[:, 1].max() == pytest.approx(0.15, abs=1e-3)
    leg = cc.trajectory.leg_duration  # type: ignore[union-attr]
    turns = [round(k * leg * app.rate_hz) for k in (1, 2)]
    assert turns[-1] < 5000
    assert p[turns[0], 1] == pytest.approx(0.15, abs=1e-3)
    assert p[turns[1], 1] == pytest.approx(-0.15, abs=1e-3)
    dy = np.diff(p[:, 1])
    moving = np.abs(dy) > 1e-6
    reversals = np.count_nonzero(np.diff(np.sign(dy[moving])) != 0)
    assert reversals == 2
    assert np.all(dy[: turns[0] - 5] >= -1e-6)
    assert np.all(dy[turns[0] + 5 : turns[1] - 5] <= 1e-6)


def test_trace_line_path_does_not_depend_on_the_cwd(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    app = open_project(TRACE_LINE)
    assert set(app.ccs) == {"CC_TraceLine"}
    frame = app.scene.frame("endEffector_robot")
    # the start configuration puts the tool above the line's first end
    np.testing.assert_allclose(frame.T_world_frame.translation, [0.4, -0.15, 0.35], atol=2e-3)
    assert isinstance(frame.T_world_frame, pin.SE3)


def test_joint_outputs_wrap_revolute_but_not_prismatic_errors() -> None:
    app = Application()
    app.add_robot("Robot", str(example_robot_data_dir() / "panda_description/urdf/panda.urdf"))
    cc = app.add_constraint_controller(
        "CC",
        None,
        None,
        None,
        1,
        outputs=["panda_joint1", "Robot.panda_finger_joint1"],
        active=True,
    )
    app.add_solver("Solver")
    app.configure()
    np.testing.assert_array_equal(cc.angular, [1.0, 0.0])
    assert app.robots is not None
    q = app.robots.q.copy()
    cc.start_trajectory(app.time, Setpoint([q[0] + 2 * math.pi + 0.1, q[7] + 0.01]))
    app.tick()
    np.testing.assert_allclose(cc.error, [0.1, 0.01], atol=1e-12)
    np.testing.assert_allclose(cc.ydot_desired, [0.1, 0.01], atol=1e-12)  # kp = 1
