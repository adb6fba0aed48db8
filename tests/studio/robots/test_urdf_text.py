"""Reading URDFs: messages with the file and line, continuous joints, planar bases."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from studio.robots.catalogue import catalogue_sources
from studio.robots.entries import end_effector_candidates
from studio.robots.urdf_text import PlanarBase, UrdfError, prepared_urdf_text, read_urdf
from studio.scene.robot import Robot

TWO = """<robot name="two">
  <link name="a"/>
  <link name="b"/>
  <link name="c"/>
  <joint name="j1" type="continuous">
    <parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="j2" type="prismatic">
    <parent link="b"/><child link="c"/><origin xyz="0.5 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.2" effort="1" velocity="0.3"/>
  </joint>
</robot>
"""


@pytest.mark.parametrize(("text", "message"), [
    (TWO.replace('<robot name="two">', "<robot>"), r"two\.urdf:1: <robot> has no name"),
    (TWO.replace('<link name="c"/>', '<link name="b"/>'),
     r"two\.urdf:4: a second link named 'b' \(the first is on line 3\)"),
    (TWO.replace('type="prismatic"', 'type="sliding"'),
     r"two\.urdf:8: joint 'j2' has type 'sliding'"),
    (TWO.replace('<limit lower="0" upper="0.2" effort="1" velocity="0.3"/>', ""),
     r"two\.urdf:8: prismatic joint 'j2' has no <limit>"),
    (TWO.replace('upper="0.2"', 'upper="high"'), r"two\.urdf:10: .*upper='high'> is not a number"),
    (TWO.replace('<parent link="b"/>', '<parent link="z"/>'),
     r"two\.urdf:9: joint 'j2': parent link 'z' does not exist"),
    (TWO.replace('<child link="c"/>', '<child link="b"/>'),
     r"two\.urdf:8: link 'b' has two parent joints"),
    (TWO.replace('<axis xyz="1 0 0"/>', '<axis xyz="1 0"/>'), r"two\.urdf:9: .*needs three"),
    (TWO.replace("</robot>", ""), r"two\.urdf:13:1: not well-formed XML"),
    ('<!DOCTYPE r [<!ENTITY x "y">]>' + TWO, r"two\.urdf:1: a document type declaration"),
])
def test_a_malformed_urdf_is_refused_at_its_line(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "two.urdf"
    path.write_text(text)
    with pytest.raises(UrdfError, match=message):
        Robot.from_model_name("R", str(path))


def test_a_continuous_joint_is_an_unlimited_revolute_joint(tmp_path: Path) -> None:
    path = tmp_path / "two.urdf"
    path.write_text(TWO)
    robot = Robot.from_model_name("R", str(path))
    assert robot.joint_names == ["j1", "j2"] and robot.model.nq == robot.model.nv == 2
    assert robot.lower[0] == -np.inf and robot.upper[0] == np.inf
    assert (robot.lower[1], robot.upper[1]) == (0.0, 0.2)
    robot.update_kinematics(np.array([np.pi / 2, 0.1]))
    tip = robot.frame_pose(robot.model.getFrameId("c")).translation
    np.testing.assert_allclose(tip, [0.0, 0.6, 0.0], atol=1e-12)  # turned a quarter about z


def test_a_planar_base_moves_the_robot_in_the_plane(tmp_path: Path) -> None:
    path = tmp_path / "two.urdf"
    path.write_text(TWO)
    text = prepared_urdf_text(read_urdf(path), PlanarBase(0.5, 0.8))
    model = pin.buildModelFromXML(text)
    robot = Robot("R", model)
    assert robot.joint_names == ["base_x", "base_y", "base_yaw", "j1", "j2"]
    np.testing.assert_allclose(robot.velocity_limit[:3], [0.5, 0.5, 0.8])
    assert np.all(np.isinf(robot.lower[:3])) and np.all(np.isinf(robot.upper[:3]))
    x, y, yaw = 1.0, -2.0, np.pi / 2
    robot.update_kinematics(np.array([x, y, yaw, 0.0, 0.1]))
    tip = robot.frame_pose(robot.model.getFrameId("c")).translation
    # c lies 0.6 m along the base's x; the base at (1, -2) turned a quarter about z
    np.testing.assert_allclose(tip, [1.0, -1.4, 0.0], atol=1e-12)


def test_pr2_and_tiago_have_a_planar_base_with_velocity_limits() -> None:
    for name in ("pr2", "tiago"):
        robot = Robot.from_model_name("R", name)
        assert robot.joint_names[:3] == ["base_x", "base_y", "base_yaw"]
        assert np.all(np.isfinite(robot.velocity_limit[:3]))
        assert not any("wheel" in j or "caster" in j for j in robot.joint_names)
        ee = catalogue_sources()[name].curated.end_effector
        assert end_effector_candidates(robot.model, ee)[0] == ee


def test_a_joint_named_like_a_link_is_renamed_so_that_it_can_be_locked() -> None:
    robot = Robot.from_model_name("R", "so100")  # joint and link "gripper", the joint locked
    assert robot.n_joints == 5 and "gripper" not in robot.joint_names
    assert robot.has_segment("gripper")
