"""Tests for :mod:`studio.scene.robot` and :mod:`studio.scene.models`."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from studio.scene.models import ROBOT_MODELS, example_robot_data_dir, resolve_robot_model
from studio.scene.robot import Robot

PANDA_URDF = "panda_description/urdf/panda.urdf"
UR5_URDF = "ur_description/urdf/ur5_robot.urdf"


def urdf_limits(path: Path) -> dict[str, dict[str, float]]:
    """``{joint: {lower, upper, velocity}}`` of the movable joints of a URDF."""
    limits: dict[str, dict[str, float]] = {}
    for joint in ET.parse(path).getroot().iter("joint"):
        if joint.get("type") in ("revolute", "prismatic"):
            limit = joint.find("limit")
            assert limit is not None
            limits[str(joint.get("name"))] = {
                key: float(limit.get(key, "nan")) for key in ("lower", "upper", "velocity")
            }
    return limits


def random_pose(rng: np.random.Generator) -> pin.SE3:
    return pin.exp6(pin.Motion(np.concatenate([rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3)])))


def random_q(robot: Robot, rng: np.random.Generator) -> np.ndarray:
    lower = np.maximum(robot.lower, -3.0)
    upper = np.minimum(robot.upper, 3.0)
    return rng.uniform(lower + 0.1, upper - 0.1)


# ------------------------------------------------------------------------------ loading
def test_panda_by_short_name_has_seven_joints_and_locked_fingers() -> None:
    robot = Robot.from_model_name("Robot", "panda")
    assert robot.n_joints == 7
    assert robot.model.nq == 7
    assert robot.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    assert not any("finger" in name for name in robot.joint_names)
    np.testing.assert_array_equal(robot.home, ROBOT_MODELS["panda"].home)
    # the locked fingers stay as segments, opened to the locked value 0.02 m each
    assert robot.has_segment("panda_leftfinger")
    assert robot.has_segment("panda_hand_tcp")
    robot.update_kinematics(robot.home)
    hand = robot.data.oMf[robot.model.getFrameId("panda_hand")]
    left = robot.data.oMf[robot.model.getFrameId("panda_leftfinger")]
    right = robot.data.oMf[robot.model.getFrameId("panda_rightfinger")]
    np.testing.assert_allclose(hand.actInv(left).translation, [0.0, 0.02, 0.0584], atol=1e-12)
    np.testing.assert_allclose(hand.actInv(right).translation, [0.0, -0.02, 0.0584], atol=1e-12)


def test_ur5_by_short_name_has_six_joints() -> None:
    robot = Robot.from_model_name("Arm", "ur5")
    assert robot.n_joints == 6
    assert robot.joint_names == [
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "elbow_joint",
        "wrist_1_joint",
        "wrist_2_joint",
        "wrist_3_joint",
    ]
    np.testing.assert_array_equal(robot.home, ROBOT_MODELS["ur5"].home)


@pytest.mark.parametrize("short", ["ur3", "ur10"])
def test_other_ur_models_load(short: str) -> None:
    assert Robot.from_model_name("Arm", short).n_joints == 6


def test_robot_by_urdf_path() -> None:
    path = example_robot_data_dir() / UR5_URDF
    robot = Robot.from_model_name("Arm", str(path))
    by_name = Robot.from_model_name("Arm", "ur5")
    assert robot.joint_names == by_name.joint_names
    np.testing.assert_array_equal(robot.lower, by_name.lower)
    np.testing.assert_array_equal(robot.velocity_limit, by_name.velocity_limit)
    # a plain URDF path locks nothing: the Panda keeps its finger joints
    panda = Robot.from_model_name("P", str(example_robot_data_dir() / PANDA_URDF))
    assert panda.n_joints == 9
    assert panda.joint_names[-2:] == ["panda_finger_joint1", "panda_finger_joint2"]


def test_robot_by_relative_urdf_path_uses_the_project_dir() -> None:
    robots = example_robot_data_dir()
    robot = Robot.from_model_name("Arm", UR5_URDF, project_dir=robots)
    assert robot.n_joints == 6
    path, info = resolve_robot_model(UR5_URDF, robots)
    assert path == robots / UR5_URDF
    assert info.short_name == "ur5_robot"


@pytest.mark.parametrize("model", ["kuka", "Panda", "panda.urdf", "/no/such/robot.urdf"])
def test_unknown_robot_model_lists_the_short_names(model: str) -> None:
    with pytest.raises(ValueError, match=r"unknown robot model") as info:
        Robot.from_model_name("Robot", model)
    for short in ROBOT_MODELS:
        assert short in str(info.value)
    assert ".urdf" in str(info.value)


def test_existing_file_that_is_not_a_urdf_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "robot.txt"
    path.write_text("not a robot")
    with pytest.raises(ValueError, match="unknown robot model"):
        Robot.from_model_name("Robot", str(path))


def test_broken_urdf_raises_value_error(tmp_path: Path) -> None:
    path = tmp_path / "broken.urdf"
    path.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'>")
    with pytest.raises(ValueError, match="cannot load URDF"):
        Robot.from_model_name("Robot", str(path))


def test_model_without_joints_is_rejected() -> None:
    with pytest.raises(ValueError, match="has no joints"):
        Robot("Empty", pin.Model())


def test_home_of_wrong_size_is_rejected() -> None:
    with pytest.raises(ValueError, match=r"home configuration needs 7 values"):
        Robot.from_model_name("Robot", "panda", home=np.zeros(6))


# ------------------------------------------------------------------------ joint limits
def test_panda_limits_equal_the_urdf() -> None:
    robot = Robot.from_model_name("Robot", "panda")
    limits = urdf_limits(example_robot_data_dir() / PANDA_URDF)
    for i, name in enumerate(robot.joint_names):
        assert robot.lower[i] == limits[name]["lower"], name
        assert robot.upper[i] == limits[name]["upper"], name
        assert robot.velocity_limit[i] == limits[name]["velocity"], name
    assert np.all(robot.lower < robot.upper)


def test_ur5_limits_equal_the_urdf() -> None:
    robot = Robot.from_model_name("Arm", "ur5")
    limits = urdf_limits(example_robot_data_dir() / UR5_URDF)
    for i, name in enumerate(robot.joint_names):
        assert robot.lower[i] == pytest.approx(limits[name]["lower"], abs=1e-12), name
        assert robot.upper[i] == pytest.approx(limits[name]["upper"], abs=1e-12), name
        assert robot.velocity_limit[i] == pytest.approx(limits[name]["velocity"]), name


def test_missing_limits_become_infinite() -> None:
    model = pin.Model()
    model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "j")
    model.lowerPositionLimit[:] = 0.0
    model.upperPositionLimit[:] = 0.0
    model.velocityLimit[:] = 0.0
    robot = Robot("R", model)
    assert robot.lower[0] == -np.inf
    assert robot.upper[0] == np.inf
    assert robot.velocity_limit[0] == np.inf


# --------------------------------------------------------------------------- base pose
@pytest.mark.parametrize("short", ["panda", "ur5"])
def test_base_pose_is_baked_into_the_model(short: str) -> None:
    rng = np.random.default_rng(3)
    reference = Robot.from_model_name("R", short)
    T = random_pose(rng)
    moved = Robot.from_model_name("R", short, T_world_base=T)
    assert moved.T_world_base.isApprox(T, 1e-14)
    offset = random_pose(rng)
    segment = "panda_link5" if short == "panda" else "forearm_link"
    ids = [robot.add_frame("tool", segment, offset) for robot in (reference, moved)]
    base = "panda_link0" if short == "panda" else "base_link"
    for _ in range(3):
        q = random_q(reference, rng)
        reference.update_kinematics(q)
        moved.update_kinematics(q)
        for name in (segment, base, reference.segments()[-1]):
            fid = reference.model.getFrameId(name)
            expected = T * reference.frame_pose(fid)
            np.testing.assert_allclose(
                moved.frame_pose(fid).homogeneous, expected.homogeneous, atol=1e-12
            )
        expected = T * reference.frame_pose(ids[0])
        np.testing.assert_allclose(
            moved.frame_pose(ids[1]).homogeneous, expected.homogeneous, atol=1e-12
        )
        # WORLD Jacobians transform with the base pose: J_moved = Ad(T) J_reference
        np.testing.assert_allclose(
            moved.frame_jacobian_world(ids[1]),
            T.toActionMatrix() @ reference.frame_jacobian_world(ids[0]),
            atol=1e-12,
        )


@pytest.mark.parametrize("short", ["panda", "ur5"])
def test_set_base_pose_twice_moves_the_robot_again(short: str) -> None:
    rng = np.random.default_rng(4)
    reference = Robot.from_model_name("R", short)
    robot = Robot.from_model_name("R", short, T_world_base=random_pose(rng))
    offset = random_pose(rng)
    segment = "panda_hand" if short == "panda" else "wrist_3_link"
    ref_id = reference.add_frame("tool", segment, offset)
    robot_id = robot.add_frame("tool", segment, offset)
    q = random_q(reference, rng)
    reference.update_kinematics(q)
    for _ in range(2):
        T = random_pose(rng)
        robot.set_base_pose(T)
        assert robot.T_world_base.isApprox(T, 1e-14)
        robot.update_kinematics(q)
        expected = T * reference.frame_pose(ref_id)
        np.testing.assert_allclose(
            robot.frame_pose(robot_id).homogeneous, expected.homogeneous, atol=1e-12
        )
        link0 = robot.model.getFrameId(robot.segments()[0])
        expected = T * reference.frame_pose(link0)
        np.testing.assert_allclose(
            robot.frame_pose(link0).homogeneous, expected.homogeneous, atol=1e-12
        )
    robot.set_base_pose(pin.SE3.Identity())
    robot.update_kinematics(q)
    np.testing.assert_allclose(
        robot.frame_pose(robot_id).homogeneous,
        reference.frame_pose(ref_id).homogeneous,
        atol=1e-12,
    )


def test_frame_on_the_base_link_follows_set_base_pose() -> None:
    rng = np.random.default_rng(6)
    robot = Robot.from_model_name("R", "panda", T_world_base=random_pose(rng))
    offset = random_pose(rng)
    fid = robot.add_frame("base_marker", "panda_link0", offset)
    q = random_q(robot, rng)
    for _ in range(2):
        T = random_pose(rng)
        robot.set_base_pose(T)
        robot.update_kinematics(q)
        np.testing.assert_allclose(
            robot.frame_pose(fid).homogeneous, (T * offset).homogeneous, atol=1e-12
        )
        np.testing.assert_array_equal(robot.frame_jacobian_world(fid), 0.0)
    new_offset = random_pose(rng)
    robot.set_frame_offset(fid, "panda_link0", new_offset)
    robot.update_kinematics(q)
    np.testing.assert_allclose(
        robot.frame_pose(fid).homogeneous, (T * new_offset).homogeneous, atol=1e-12
    )


# ------------------------------------------------------------------------------ frames
def test_add_frame_places_the_offset_on_the_segment() -> None:
    rng = np.random.default_rng(5)
    robot = Robot.from_model_name("Robot", "panda", T_world_base=random_pose(rng))
    offset = random_pose(rng)
    fid = robot.add_frame("tool", "panda_hand_tcp", offset)
    q = random_q(robot, rng)
    robot.update_kinematics(q)
    tcp = robot.frame_pose(robot.model.getFrameId("panda_hand_tcp"))
    np.testing.assert_allclose(
        robot.frame_pose(fid).homogeneous, (tcp * offset).homogeneous, atol=1e-12
    )
    new_offset = random_pose(rng)
    robot.set_frame_offset(fid, "panda_hand_tcp", new_offset)
    robot.update_kinematics(q)
    np.testing.assert_allclose(
        robot.frame_pose(fid).homogeneous, (tcp * new_offset).homogeneous, atol=1e-12
    )


def test_add_frame_on_unknown_segment_lists_the_segments() -> None:
    robot = Robot.from_model_name("Robot", "panda")
    with pytest.raises(ValueError, match=r"robot 'Robot' has no segment 'ee'") as info:
        robot.add_frame("tool", "ee", pin.SE3.Identity())
    for segment in ("panda_link0", "panda_hand", "panda_hand_tcp"):
        assert segment in str(info.value)
    assert "universe" not in robot.segments()
