"""A link placed exactly on its safety distance, pulled towards the obstacle by a lower
priority, never comes closer; the WDLS solver refuses collision pairs."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from studio.application import Application, ConfigurationError
from studio.collision.pairs import CollisionPair
from studio.scene.objects import make_sphere
from studio.tasks.trajectories import Setpoint

Q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785])
D_S = 0.03


def _application(solver: str, sphere_at: np.ndarray) -> Application:
    app = Application(rate_hz=500)
    app.add_robot("R", "panda", q=Q0)
    app.add_object("Ball", make_sphere("Ball", radius=0.05,
                                       T_world_base=pin.SE3(np.eye(3), sphere_at)))
    app.add_object_frame("tcp", "panda_hand_tcp", "R")
    app.add_object_frame("ball", "center", "Ball")
    app.add_virtual_kinematic_chain("VKC", "tcp", "ball", "cartesian")
    # pull the tool onto the ball's centre (through the ball): the pair must hold it off
    app.add_constraint_controller(
        "CC_Pull", "tcp", "ball", "VKC", 2, outputs=["x", "y", "z"], kp=5.0, active=True,
        trajectory=Setpoint(np.zeros(3)),
    )
    app.collisions.add_pair(
        CollisionPair("hand_ball", "R", "Ball", link1="panda_hand", d_s=D_S, d_i=0.10, xi=0.3)
    )
    app.add_solver("Solver", solver)
    return app


def _sphere_on_safety_distance() -> np.ndarray:
    """Where the ball's centre puts the hand exactly at d_s from it."""
    guess = np.array([0.55, 0.0, 0.35])
    app = _application("weighted_qp", guess)
    app.configure()
    collisions = app.collisions
    index = next(i for i, c in enumerate(collisions.couples) if c.piece1.link == "panda_hand")
    result = collisions.couples[index].result
    d0 = float(collisions.couple_distance[index])
    normal = np.asarray(result.normal)  # from the hand to the ball
    return guess + (D_S - d0) * normal


@pytest.mark.parametrize("solver", ["weighted_qp", "cascade_qp"])
def test_a_link_on_its_safety_distance_never_goes_below(solver: str) -> None:
    app = _application(solver, _sphere_on_safety_distance())
    app.configure()
    app.tick()
    assert app.collisions.pair_distance[0] == pytest.approx(D_S, abs=1e-9)
    distances = []
    for _ in range(1000):
        app.tick()
        distances.append(float(app.collisions.pair_distance[0]))
    assert min(distances) >= D_S - 1e-6
    # the pull was real: without the pair the tool goes through the ball
    free = _application(solver, _sphere_on_safety_distance())
    free.collisions.pairs.clear()
    free.configure()
    for _ in range(1000):
        free.tick()
    assert float(np.linalg.norm(free.ccs["CC_Pull"].error)) < 0.01


def test_wdls_refuses_collision_pairs() -> None:
    app = _application("wdls", np.array([0.55, 0.0, 0.35]))
    with pytest.raises(ConfigurationError, match=r"cannot keep collision pairs.*weighted_qp"):
        app.configure()
