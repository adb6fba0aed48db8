"""Tests for :mod:`studio.scene.scene`: object frames, stacked joints, world Jacobians."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from studio.scene.objects import make_barrel, make_table
from studio.scene.robot import Robot
from studio.scene.scene import Scene

H = 1e-6


def random_pose(rng: np.random.Generator, scale: float = 1.0) -> pin.SE3:
    twist = np.concatenate([rng.uniform(-scale, scale, 3), rng.uniform(-2, 2, 3)])
    return pin.exp6(pin.Motion(twist))


def random_q(scene: Scene, rng: np.random.Generator) -> np.ndarray:
    lower = np.maximum(scene.stacked("lower"), -3.0)
    upper = np.minimum(scene.stacked("upper"), 3.0)
    return rng.uniform(lower + 0.1, upper - 0.1)


def finite_difference_world_jacobian(scene: Scene, name: str, q: np.ndarray) -> np.ndarray:
    """Columns ``log6(T(q ± h e_k) T(q)⁻¹) / (±h)``: spatial differences, in world."""
    scene.update(q)
    T = scene.frame(name).T_world_frame.copy()
    J = np.zeros((6, q.shape[0]))
    for k in range(q.shape[0]):
        step = np.zeros_like(q)
        step[k] = H
        scene.update(q + step)
        plus = pin.log6(scene.frame(name).T_world_frame * T.inverse()).vector
        scene.update(q - step)
        minus = pin.log6(scene.frame(name).T_world_frame * T.inverse()).vector
        J[:, k] = (plus - minus) / (2.0 * H)
    scene.update(q)
    return J


def two_robot_scene(rng: np.random.Generator) -> Scene:
    scene = Scene()
    scene.add_robot(Robot.from_model_name("Panda", "panda", T_world_base=random_pose(rng)))
    scene.add_robot(Robot.from_model_name("UR5", "ur5", T_world_base=random_pose(rng)))
    scene.add_object(make_table("Table", T_world_base=random_pose(rng)))
    scene.add_object_frame("tool_panda", "panda_hand_tcp", "Panda", random_pose(rng, 0.2))
    scene.add_object_frame("elbow_panda", "panda_link4", "Panda", random_pose(rng, 0.2))
    scene.add_object_frame("tool_ur5", "tool0", "UR5", random_pose(rng, 0.2))
    scene.add_object_frame("forearm_ur5", "forearm_link", "UR5", random_pose(rng, 0.2))
    scene.add_object_frame("top_table", "top", "Table", random_pose(rng, 0.2))
    return scene


# ------------------------------------------------------------------- world Jacobians
@pytest.mark.parametrize(
    "model,segment",
    [
        ("panda", "panda_hand_tcp"),
        ("ur5", "tool0"),
        ("panda", "panda_link3"),
        ("ur5", "wrist_1_link"),
    ],
)
def test_object_frame_jacobian_matches_finite_differences(model: str, segment: str) -> None:
    rng = np.random.default_rng(1)
    scene = Scene()
    scene.add_robot(Robot.from_model_name("R", model, T_world_base=random_pose(rng)))
    offset = random_pose(rng, 0.3)
    scene.add_object_frame("f", segment, "R", offset)
    for _ in range(3):
        q = random_q(scene, rng)
        scene.update(q)
        J = scene.frame("f").J_world_frame.copy()
        assert J.shape == (6, scene.n_joints)
        np.testing.assert_allclose(
            J, finite_difference_world_jacobian(scene, "f", q), atol=1e-6, rtol=0
        )


def test_jacobians_in_a_scene_with_two_robots() -> None:
    rng = np.random.default_rng(2)
    scene = two_robot_scene(rng)
    assert scene.n_joints == 13
    panda, ur5 = scene.joint_columns("Panda"), scene.joint_columns("UR5")
    assert (panda, ur5) == (slice(0, 7), slice(7, 13))
    for _ in range(2):
        q = random_q(scene, rng)
        scene.update(q)
        for name, own, other in [
            ("tool_panda", panda, ur5),
            ("elbow_panda", panda, ur5),
            ("tool_ur5", ur5, panda),
            ("forearm_ur5", ur5, panda),
        ]:
            J = scene.frame(name).J_world_frame.copy()
            fd = finite_difference_world_jacobian(scene, name, q)
            np.testing.assert_allclose(J, fd, atol=1e-6, rtol=0, err_msg=name)
            np.testing.assert_array_equal(J[:, other], 0.0)
            assert np.abs(J[:, own]).max() > 0.1
        # the frame on the table does not move with any joint
        np.testing.assert_array_equal(scene.frame("top_table").J_world_frame, 0.0)
        assert scene.frame("top_table").J_world_frame.shape == (6, 13)


def test_frame_poses_follow_the_robots_in_a_two_robot_scene() -> None:
    rng = np.random.default_rng(3)
    scene = two_robot_scene(rng)
    alone = Robot.from_model_name("UR5", "ur5", T_world_base=scene.robots["UR5"].T_world_base)
    q = random_q(scene, rng)
    scene.update(q)
    frame = scene.frame("tool_ur5")
    fid = alone.add_frame("x", "tool0", frame.T_segment_frame)
    alone.update_kinematics(q[scene.joint_columns("UR5")])
    np.testing.assert_allclose(
        frame.T_world_frame.homogeneous, alone.frame_pose(fid).homogeneous, atol=1e-12
    )


def test_frame_on_object_is_segment_pose_times_offset() -> None:
    rng = np.random.default_rng(4)
    scene = Scene()
    T_table = random_pose(rng)
    scene.add_object(make_table("Table", height=0.7, T_world_base=T_table))
    offset = random_pose(rng, 0.2)
    frame = scene.add_object_frame("top_table", "top", "Table", offset)
    assert not frame.on_robot
    top = T_table * pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.7]))
    np.testing.assert_allclose(
        frame.T_world_frame.homogeneous, (top * offset).homogeneous, atol=1e-12
    )
    # moving the object and refreshing the frame
    T_new = random_pose(rng)
    scene.objects["Table"].T_world_base = T_new
    scene.refresh_object_frame("top_table")
    top = T_new * pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.7]))
    np.testing.assert_allclose(
        frame.T_world_frame.homogeneous, (top * offset).homogeneous, atol=1e-12
    )


def test_refresh_object_frame_on_robot_uses_the_new_offset() -> None:
    rng = np.random.default_rng(5)
    scene = Scene()
    scene.add_robot(Robot.from_model_name("R", "panda", T_world_base=random_pose(rng)))
    frame = scene.add_object_frame("f", "panda_hand", "R", random_pose(rng, 0.2))
    q = random_q(scene, rng)
    scene.update(q)
    hand = scene.robots["R"].frame_pose(scene.robots["R"].model.getFrameId("panda_hand"))
    frame.T_segment_frame = random_pose(rng, 0.2)
    scene.refresh_object_frame("f")
    scene.update(q)
    np.testing.assert_allclose(
        frame.T_world_frame.homogeneous, (hand * frame.T_segment_frame).homogeneous, atol=1e-12
    )


def test_stacked_joint_names_and_limits() -> None:
    scene = Scene()
    panda = Robot.from_model_name("A", "panda")
    ur5 = Robot.from_model_name("B", "ur5")
    scene.add_robot(panda)
    scene.add_robot(ur5)
    names = scene.joint_names()
    assert names[:2] == ["A.panda_joint1", "A.panda_joint2"]
    assert names[7:] == [f"B.{n}" for n in ur5.joint_names]
    np.testing.assert_array_equal(scene.stacked("upper"), np.concatenate([panda.upper, ur5.upper]))
    np.testing.assert_array_equal(scene.stacked("home"), np.concatenate([panda.home, ur5.home]))


def test_frames_added_before_a_second_robot_get_its_columns() -> None:
    scene = Scene()
    scene.add_robot(Robot.from_model_name("A", "panda"))
    scene.add_object_frame("f", "panda_hand", "A")
    scene.add_robot(Robot.from_model_name("B", "ur5"))
    scene.add_object_frame("g", "tool0", "B")
    q = scene.stacked("home")
    scene.update(q)
    assert scene.frame("f").J_world_frame.shape == (6, 13)
    np.testing.assert_array_equal(scene.frame("f").J_world_frame[:, 7:], 0.0)
    np.testing.assert_array_equal(scene.frame("g").J_world_frame[:, :7], 0.0)
    assert np.abs(scene.frame("f").J_world_frame[:, :7]).max() > 0.1


# ------------------------------------------------------------------------------ errors
def test_duplicate_body_names_are_rejected() -> None:
    scene = Scene()
    scene.add_robot(Robot.from_model_name("Robot", "panda"))
    scene.add_object(make_table("Table"))
    with pytest.raises(ValueError, match="duplicate robot or object name 'Robot'"):
        scene.add_robot(Robot.from_model_name("Robot", "ur5"))
    with pytest.raises(ValueError, match="duplicate robot or object name 'Robot'"):
        scene.add_object(make_barrel("Robot"))
    with pytest.raises(ValueError, match="duplicate robot or object name 'Table'"):
        scene.add_object(make_barrel("Table"))
    with pytest.raises(ValueError, match="duplicate robot or object name 'Table'"):
        scene.add_robot(Robot.from_model_name("Table", "ur5"))
    assert scene.n_joints == 7


def test_duplicate_object_frame_is_rejected() -> None:
    scene = Scene()
    scene.add_robot(Robot.from_model_name("Robot", "panda"))
    scene.add_object(make_table("Table"))
    scene.add_object_frame("f", "panda_hand", "Robot")
    with pytest.raises(ValueError, match="duplicate object frame 'f'"):
        scene.add_object_frame("f", "top", "Table")


def test_unknown_body_lists_the_bodies() -> None:
    scene = Scene()
    with pytest.raises(ValueError, match=r"unknown robot or object 'Robot'.*no robots"):
        scene.add_object_frame("f", "top", "Robot")
    scene.add_robot(Robot.from_model_name("Robot", "panda"))
    scene.add_object(make_table("Table"))
    with pytest.raises(ValueError, match=r"unknown robot or object 'Bench'.*Robot, Table"):
        scene.add_object_frame("f", "top", "Bench")


def test_unknown_segment_lists_the_segments() -> None:
    scene = Scene()
    scene.add_robot(Robot.from_model_name("Robot", "panda"))
    scene.add_object(make_table("Table"))
    with pytest.raises(ValueError, match="robot 'Robot' has no segment 'ee'") as info:
        scene.add_object_frame("f", "ee", "Robot")
    assert "panda_hand_tcp" in str(info.value)
    assert "panda_link0" in str(info.value)
    with pytest.raises(ValueError, match="object 'Table' has no segment 'lid'") as info:
        scene.add_object_frame("g", "lid", "Table")
    assert "top" in str(info.value)
    assert "base" in str(info.value)
    assert not scene.object_frames


def test_unknown_frame_lists_the_frames() -> None:
    scene = Scene()
    scene.add_object(make_table("Table"))
    with pytest.raises(ValueError, match="unknown object frame 'f'; object frames: none"):
        scene.frame("f")
    scene.add_object_frame("top_table", "top", "Table")
    with pytest.raises(ValueError, match="unknown object frame 'f'; object frames: top_table"):
        scene.frame("f")


def test_empty_body_name_is_rejected() -> None:
    with pytest.raises(ValueError, match="non-empty name"):
        Scene().add_object(make_table(""))
