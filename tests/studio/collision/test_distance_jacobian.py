"""The distance Jacobian of every kind of pair against finite differences of coal distances."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from studio.collision.constraints import DistanceConstraints
from studio.collision.pairs import CollisionPair
from studio.scene.objects import make_box, make_sphere
from studio.scene.robot import Robot
from studio.scene.scene import Scene
from studio.solvers.levels import PriorityLevel
from studio.spatial import pose_from_xyz_rpy

Q_A = np.array([0.3, -0.2, 0.25, -2.0, 0.3, 1.6, 0.5])


def _constraints(scene: Scene, pairs: list[CollisionPair]) -> DistanceConstraints:
    constraints = DistanceConstraints()
    constraints.max_rows = 1000
    for pair in pairs:
        constraints.add_pair(pair)
    constraints.configure(scene)
    for priority in constraints.priorities():
        m = constraints.rows_at(priority)
        n = scene.n_joints
        level = PriorityLevel(np.zeros((m, n)), np.zeros(m), np.zeros(m), np.zeros(m, bool),
                              np.zeros(m), np.zeros(m))
        constraints.bind(priority, level, slice(0, m))
    return constraints


def _points(constraints: DistanceConstraints, index: int) -> np.ndarray:
    result = constraints.couples[index].result
    return np.concatenate([result.getNearestPoint1(), result.getNearestPoint2()])


def _check_fd(
    scene: Scene, constraints: DistanceConstraints, q: np.ndarray, limit: int = 12
) -> int:
    """Compare J_d of every couple with central differences; return the couples checked.

    A couple whose closest points jump under the perturbation (more than 1e-3 m for a step
    of 1e-5 rad: parallel faces, a switch of the closest features) is skipped: there the
    distance is not differentiable (or its closest points not unique)."""
    scene.update(q)
    constraints.update()
    n = q.size
    checked = 0
    for index in range(len(constraints.couples)):
        if checked >= limit:
            break
        d0 = float(constraints.couple_distance[index])
        if d0 <= 1e-3:
            continue  # touching or penetrating: the closest points may switch
        scene.update(q)
        constraints.update()
        jacobian = constraints.distance_jacobian(index, np.zeros(n))
        points = _points(constraints, index)
        numeric = np.zeros(n)
        h = 1e-5
        switch = False
        for k in range(n):
            step = np.zeros(n)
            step[k] = h
            scene.update(q + step)
            constraints.update()
            plus = float(constraints.couple_distance[index])
            switch |= bool(np.abs(_points(constraints, index) - points).max() > 1e-3)
            scene.update(q - step)
            constraints.update()
            minus = float(constraints.couple_distance[index])
            switch |= bool(np.abs(_points(constraints, index) - points).max() > 1e-3)
            numeric[k] = (plus - minus) / (2 * h)
        if switch:
            continue
        couple = constraints.couples[index]
        np.testing.assert_allclose(
            jacobian, numeric, atol=1e-6, err_msg=f"{couple.piece1.name} vs {couple.piece2.name}"
        )
        checked += 1
    return checked


def test_link_against_object_primitives() -> None:
    scene = Scene()
    robot = Robot.from_model_name("R", "panda")
    scene.add_robot(robot)
    scene.add_object(make_box("Box", size=(0.1, 0.2, 0.15),
                              T_world_base=pose_from_xyz_rpy((0.5, 0.1, 0.2), (0.2, 0.1, 0.3))))
    scene.add_object(make_sphere("Ball", radius=0.06,
                                 T_world_base=pose_from_xyz_rpy((0.3, -0.4, 0.5))))
    pairs = [
        CollisionPair("box", "R", "Box", d_s=0.0, d_i=5.0),
        CollisionPair("ball", "R", "Ball", link1="panda_hand", d_s=0.0, d_i=5.0),
    ]
    constraints = _constraints(scene, pairs)
    assert _check_fd(scene, constraints, Q_A, limit=10) >= 10


def test_link_against_another_robot() -> None:
    scene = Scene()
    scene.add_robot(Robot.from_model_name("A", "panda"))
    scene.add_robot(Robot.from_model_name("B", "panda", T_world_base=pose_from_xyz_rpy(
        (0.9, 0.1, 0.0), (0.0, 0.0, np.pi))))
    pairs = [CollisionPair("ab", "A", "B", link1="panda_link5", d_s=0.0, d_i=5.0)]
    constraints = _constraints(scene, pairs)
    q = np.concatenate([Q_A, Q_A[::-1] * 0.5 + np.array([0, 0, 0, -1.5, 0, 1.0, 0])])
    assert _check_fd(scene, constraints, q) >= 5
    # both robots' columns appear in the Jacobian
    scene.update(q)
    constraints.update()
    index = next(i for i, c in enumerate(constraints.couples) if c.piece2.joint >= 4)
    row = constraints.distance_jacobian(index, np.zeros(14))
    assert np.abs(row[:7]).max() > 0 and np.abs(row[7:]).max() > 0


def test_self_pairs_exclude_adjacent_links_and_match_fd() -> None:
    scene = Scene()
    scene.add_robot(Robot.from_model_name("R", "panda"))
    pairs = [CollisionPair("self", "R", "R", d_s=0.0, d_i=5.0,
                           allow=[("panda_link0", "panda_link2")])]
    constraints = _constraints(scene, pairs)
    links = {(c.piece1.link, c.piece2.link) for c in constraints.couples}
    assert ("panda_link3", "panda_link4") not in links  # adjacent
    assert ("panda_link0", "panda_link2") not in links  # allowed
    assert ("panda_link0", "panda_link1") not in links
    assert ("panda_link1", "panda_link3") in links or ("panda_link3", "panda_link1") in links
    assert _check_fd(scene, constraints, Q_A, limit=10) >= 10


def test_robot_on_a_moved_base() -> None:
    scene = Scene()
    scene.add_robot(Robot.from_model_name("R", "panda", T_world_base=pin.SE3(
        pin.utils.rpyToMatrix(0.0, 0.0, 0.7), np.array([0.2, -0.3, 0.1]))))
    scene.add_object(make_box("Box", T_world_base=pose_from_xyz_rpy((0.7, -0.1, 0.0))))
    constraints = _constraints(scene, [CollisionPair("b", "R", "Box", d_s=0.0, d_i=5.0)])
    assert _check_fd(scene, constraints, Q_A) >= 5


def test_unknown_link_is_refused_with_the_links_listed() -> None:
    scene = Scene()
    scene.add_robot(Robot.from_model_name("R", "panda"))
    scene.add_object(make_box("Box"))
    constraints = DistanceConstraints()
    constraints.add_pair(CollisionPair("b", "R", "Box", link1="gripper"))
    with pytest.raises(ValueError, match="panda_hand"):
        constraints.configure(scene)
    with pytest.raises(ValueError, match="d_i"):
        DistanceConstraints().add_pair(CollisionPair("c", "R", "Box", d_s=0.1, d_i=0.05))
