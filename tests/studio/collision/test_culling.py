"""The bounding-sphere culling: 50 declared pairs, only the ones that can be inside their
influence distance get an exact query; the culled ones report a lower bound."""

from __future__ import annotations

import numpy as np

from studio.collision.constraints import DistanceConstraints
from studio.collision.pairs import CollisionPair
from studio.scene.objects import make_sphere
from studio.scene.robot import Robot
from studio.scene.scene import Scene
from studio.spatial import pose_from_xyz_rpy


def test_fifty_pairs_cost_only_the_exact_queries_of_the_near_ones() -> None:
    scene = Scene()
    robot = Robot.from_model_name("R", "panda")
    scene.add_robot(robot)
    angles = np.linspace(0.0, 2 * np.pi, 50, endpoint=False)
    for k, angle in enumerate(angles):
        radius = 3.0 if k >= 2 else 0.0  # two spheres near the hand, 48 far away
        scene.add_object(make_sphere(f"S{k}", radius=0.05, T_world_base=pose_from_xyz_rpy(
            (0.45 + radius * np.cos(angle), radius * np.sin(angle), 0.35 + 0.1 * k))))
    constraints = DistanceConstraints()
    for k in range(50):
        constraints.add_pair(CollisionPair(f"p{k}", "R", f"S{k}", link1="panda_hand",
                                           d_s=0.02, d_i=0.1))
    constraints.configure(scene)
    scene.update(robot.home)
    constraints.update()
    assert constraints.queries <= 2  # the culling bound let at most the two near ones through
    far = constraints.pair_distance[2:]
    assert np.all(far > 0.1) and not any(constraints.pair_exact[2:])
    # the bound is a lower bound of the exact distance
    couple = constraints.couples[10]
    exact = couple.functor(couple.piece1.T_world_piece, couple.piece2.T_world_piece,
                           couple.request, couple.result)
    assert constraints.couple_distance[10] <= exact
