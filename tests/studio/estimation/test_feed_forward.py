"""``Hu = Jf⁻¹ J_rel_u`` and the feed-forward ``−B χ̂̇u`` (``B = Cf Hu``) for a moving
uncertain object: finite differences, and a CC that holds the hand at a moving ball."""

from __future__ import annotations

import numpy as np
import pytest

from studio.application import Application
from studio.estimation.uncertainty import UncertaintyCoordinate
from studio.spatial import pose_from_xyz_rpy

SPEED = (0.03, -0.04, 0.02)  # [m/s] the ball's true (and estimated) velocity
KP = 10.0


def _app(*, moving: bool = True) -> Application:
    app = Application(rate_hz=500)
    app.add_robot("Arm", "panda")
    app.add_object("Ball", "sphere", T_world_base=pose_from_xyz_rpy((0.55, 0.1, 0.35)),
                   parameters={"radius": 0.05})
    app.add_uncertainty("Ball", [
        UncertaintyCoordinate(axis, axis, sigma=0.0, process="constant_velocity",
                              velocity=v if moving else 0.0, truth_velocity=v if moving else 0.0)
        for axis, v in zip("xyz", SPEED, strict=True)
    ])
    app.add_object_frame("ee", "panda_hand_tcp", "Arm")
    app.add_object_frame("ball", "center", "Ball", pose_from_xyz_rpy((0, 0, 0), (0.3, -0.2, 0.5)))
    app.add_virtual_kinematic_chain("VKC", "ball", "ee", "cartesian")
    app.add_constraint_controller("CC", "ball", "ee", "VKC", 1, outputs=["x", "y", "z"],
                                  kp=KP, active=True)
    app.add_solver("Solver", "wdls")
    app.configure()
    return app


def test_hu_matches_finite_differences_of_the_loop_closure() -> None:
    app = _app(moving=False)
    vkc = app.vkcs["VKC"]
    estimator = app.estimator
    assert estimator is not None and vkc.Hu is not None
    app.scene.update(app.robots.q)  # type: ignore[union-attr]
    vkc.update(0.0)
    chi0 = vkc.feature_coordinates.copy()
    Hu = vkc.Hu.copy()
    eps = 1e-6
    for k in range(3):
        columns = []
        for sign in (1.0, -1.0):
            estimator.ekf.x[:] = 0.0
            estimator.ekf.x[2 * k] = sign * eps  # position entries: 0, 2, 4
            estimator.ekf.refresh()
            estimator.apply()
            vkc.update(0.0)
            columns.append(vkc.feature_coordinates.copy())
        np.testing.assert_allclose((columns[0] - columns[1]) / (2 * eps), Hu[:, k], atol=1e-6)
    estimator.ekf.x[:] = 0.0
    estimator.ekf.refresh()
    estimator.apply()
    vkc.update(0.0)
    np.testing.assert_allclose(vkc.feature_coordinates, chi0, atol=1e-9)
    # the ball's translation moves the hand relative to it the opposite way
    cc = app.ccs["CC"]
    B = cc.Cf @ Hu
    assert np.linalg.norm(B) > 0.5


def _hold_error(feed_forward: bool, duration: float = 2.0) -> float:
    app = _app()
    app.feed_forward = feed_forward
    errors = []
    for _ in range(round(duration * app.rate_hz)):
        app.tick()
        errors.append(float(np.linalg.norm(app.ccs["CC"].error)))
    estimator = app.estimator
    assert estimator is not None
    np.testing.assert_allclose(estimator.estimate, estimator.truth(app.time - app.dt), atol=1e-12)
    return float(np.max(errors[len(errors) // 2 :]))


def test_feed_forward_removes_the_lag_behind_a_moving_uncertain_object() -> None:
    """Without the feed-forward the hand lags by |v| / Kp (5.4 mm); with ``−B χ̂̇u`` on the
    right-hand side it does not (a wrong sign would double the lag)."""
    lag = float(np.linalg.norm(SPEED)) / KP
    without = _hold_error(False)
    with_ff = _hold_error(True)
    assert without == pytest.approx(lag, rel=0.05)
    assert with_ff < 1e-3 * lag
