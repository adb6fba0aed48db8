"""Uncertainty coordinates on a robot's base (x, y, yaw): the frames on the robot at the
estimated base (pose and joint Jacobian against an independent robot placed there), ``Ju``
and ``Hu`` against finite differences, the laser model's Jacobian and Hessian with the laser
on the uncertain robot, and the simulated sensor casting from the TRUE base."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from estimation_helpers import RIGHT_ARM_Q

from studio.application import Application, ConfigurationError
from studio.estimation.estimator import Estimator
from studio.estimation.measurements import ray_cylinder
from studio.estimation.robot_base import UncertainRobot
from studio.estimation.uncertainty import UncertaintyCoordinate
from studio.scene.robot import Robot
from studio.spatial import pose_from_xyz_rpy

#: the nominal base: the project's right arm, turned a little so that R_nominal ≠ I
BASE = pose_from_xyz_rpy((0.0, -0.5, 0.0), (0.0, 0.0, 0.05))
BARREL = pose_from_xyz_rpy((0.95, -0.45, 0.0))
#: a state away from zero: RightArm x, y, yaw and Barrel x, y
CHI = np.array([0.012, -0.018, 0.03, 0.004, -0.006])
TRUTH = {"x": 0.02, "y": -0.01, "yaw": 0.015}


def _app(*, barrel_uncertain: bool = True) -> Application:
    app = Application(rate_hz=500)
    app.add_robot("RightArm", "panda", T_world_base=BASE, q=RIGHT_ARM_Q)
    app.add_object("Barrel", "barrel", T_world_base=BARREL,
                   parameters={"radius": 0.15, "height": 0.9})
    app.add_uncertainty("RightArm", [
        UncertaintyCoordinate("x", "x", sigma=0.02, truth=TRUTH["x"]),
        UncertaintyCoordinate("y", "y", sigma=0.02, truth=TRUTH["y"]),
        UncertaintyCoordinate("yaw", "yaw", sigma=0.02, truth=TRUTH["yaw"]),
    ])
    if barrel_uncertain:
        app.add_uncertainty("Barrel", [
            UncertaintyCoordinate("x", "x", sigma=0.01, truth=0.003),
            UncertaintyCoordinate("y", "y", sigma=0.01, truth=-0.002),
        ])
    app.add_laser_sensor("laser_distance", "laser", sigma=0.0, rate_hz=500)
    app.add_object_frame("laser", "panda_hand_tcp", "RightArm")
    app.add_object_frame("elbow", "panda_link4", "RightArm", pose_from_xyz_rpy((0.02, 0, 0.05)))
    app.add_object_frame("barrel_axis", "base", "Barrel",
                         pose_from_xyz_rpy((0, 0, 0.7), (0, 0, np.pi)))
    app.add_virtual_kinematic_chain("VKC", "barrel_axis", "laser", "cartesian")
    app.add_solver("Solver", "wdls")
    app.configure()
    return app


def _set_estimate(app: Application, chi: np.ndarray) -> None:
    estimator = app.estimator
    assert estimator is not None
    estimator.ekf.x[: len(chi)] = chi
    estimator.ekf.refresh()
    estimator.apply()


def _robot(app: Application) -> UncertainRobot:
    estimator = app.estimator
    assert estimator is not None and len(estimator.robots) == 1
    return estimator.robots[0]


def test_frames_on_the_robot_sit_at_the_estimated_base() -> None:
    """Pose and joint Jacobian of every frame on the robot equal those of an independent
    panda whose base is placed at ``T(χ̂u)``; the robot's nominal base is not touched."""
    app = _app()
    _set_estimate(app, CHI)
    q = app.robots.q  # type: ignore[union-attr]
    app.scene.update(q)
    robot = _robot(app)
    T_estimate = robot.pose_at(CHI[:3])
    # T(χ) = [Rz(ψ) R_nominal, p_nominal + (x, y, 0)]
    expected_rotation = pin.utils.rpyToMatrix(0.0, 0.0, 0.05 + CHI[2])
    np.testing.assert_allclose(T_estimate.rotation, expected_rotation, atol=1e-12)
    np.testing.assert_allclose(T_estimate.translation, [CHI[0], -0.5 + CHI[1], 0.0], atol=1e-12)
    twin = Robot.from_model_name("Twin", "panda", T_world_base=T_estimate)
    for name in ("laser", "elbow"):
        frame = app.scene.frame(name)
        twin_id = twin.add_frame(f"twin/{name}", frame.segment, frame.T_segment_frame)
        twin.update_kinematics(q)
        np.testing.assert_allclose(frame.T_world_frame.homogeneous,
                                   twin.frame_pose(twin_id).homogeneous, atol=1e-12)
        np.testing.assert_allclose(frame.J_world_frame, twin.frame_jacobian_world(twin_id),
                                   atol=1e-12)
    # the nominal base stays: the model and Robot.T_world_base
    arm = app.scene.robots["RightArm"]
    np.testing.assert_allclose(arm.T_world_base.homogeneous, BASE.homogeneous, atol=1e-15)
    np.testing.assert_allclose(robot.T_world_nominal.homogeneous, BASE.homogeneous, atol=1e-15)
    # and after a tick (a correction, then forward kinematics at the nominal model) the
    # frames follow the new estimate
    app.tick()
    estimator = app.estimator
    assert estimator is not None
    assert not np.allclose(estimator.estimate, CHI)
    q = app.robots.q  # type: ignore[union-attr]
    app.scene.update(q)
    T_now = robot.pose_at(estimator.estimate[:3])
    np.testing.assert_allclose(T_now.homogeneous, robot.T_world_estimate.homogeneous)
    twin = Robot.from_model_name("Twin", "panda", T_world_base=T_now)
    laser = app.scene.frame("laser")
    twin_id = twin.add_frame("twin/laser", laser.segment, laser.T_segment_frame)
    twin.update_kinematics(q)
    np.testing.assert_allclose(laser.T_world_frame.homogeneous,
                               twin.frame_pose(twin_id).homogeneous, atol=1e-12)


@pytest.mark.parametrize("chi", [np.zeros(5), CHI], ids=["zero", "offset"])
def test_ju_of_frames_on_the_robot_matches_finite_differences(chi: np.ndarray) -> None:
    """Column k of ``Ju`` is the world twist ``[v; ω]`` of every frame on the robot per unit
    of ``χu_k``: ``[a_k; 0]`` for x, y and ``[c × e_z; e_z]`` for the yaw."""
    app = _app()
    robot = _robot(app)
    eps = 1e-6
    for name in ("laser", "elbow"):
        frame = app.scene.frame(name)
        for k in range(5):
            poses = []
            for sign in (1.0, -1.0):
                _set_estimate(app, chi + sign * eps * np.eye(5)[k])
                poses.append(frame.T_world_frame.copy())
            twist = pin.log6(poses[0] * poses[1].inverse()).vector / (2 * eps)
            _set_estimate(app, chi)
            np.testing.assert_allclose(robot.Ju_world[:, k], twist, atol=1e-7)
    # the translations' columns and the yaw's, explicitly
    c = robot.T_world_estimate.translation
    np.testing.assert_allclose(robot.Ju_world[:, 0], [1, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(robot.Ju_world[:, 2], [*np.cross(c, [0, 0, 1]), 0, 0, 1])
    assert not robot.Ju_world[:, 3:].any()  # the barrel's coordinates do not move the robot


def test_hu_of_a_vkc_to_the_uncertain_robot_matches_finite_differences() -> None:
    """``Hu = Jf⁻¹ Ad(T_o2_world)(Ju_o2 − Ju_o1)`` with o2 on the robot and o1 on the barrel
    (both uncertain), at an estimate with a yaw: the VKC shares the bodies' ``Ju``."""
    app = _app()
    vkc = app.vkcs["VKC"]
    _set_estimate(app, CHI)
    vkc.update(0.0)
    assert vkc.Hu is not None
    assert vkc.Ju_o2 is _robot(app).Ju_world
    Hu = vkc.Hu.copy()
    eps = 1e-6
    for k in range(5):
        columns = []
        for sign in (1.0, -1.0):
            _set_estimate(app, CHI + sign * eps * np.eye(5)[k])
            vkc.update(0.0)
            columns.append(vkc.feature_coordinates.copy())
        np.testing.assert_allclose((columns[0] - columns[1]) / (2 * eps), Hu[:, k], atol=2e-6)


def _distance(estimator: Estimator, robot: UncertainRobot, chi: np.ndarray) -> float:
    """h(χ): the model's predicted beam length with the estimate at χ (frames moved)."""
    estimator.ekf.x[:5] = chi
    estimator.ekf.refresh()
    estimator.apply()
    origin, direction = estimator.sensors[0].beam()
    prediction = estimator.model.predict(origin, direction, estimator._estimated_poses,
                                         carrier=robot)
    assert prediction is not None and prediction.body == "Barrel"
    return prediction.distance


def test_laser_model_jacobian_and_hessian_with_the_laser_on_the_uncertain_robot() -> None:
    app = _app()
    estimator = app.estimator
    assert estimator is not None
    robot = _robot(app)
    for offset in (np.zeros(5), CHI, np.array([-0.01, 0.02, -0.04, 0.0, 0.01])):
        _distance(estimator, robot, offset)
        origin, direction = estimator.sensors[0].beam()
        prediction = estimator.model.predict(origin, direction, estimator._estimated_poses,
                                             carrier=robot, hessian=True)
        assert prediction is not None and prediction.hessian_u is not None
        assert prediction.informative
        eps = 1e-6
        numeric = np.array([
            (_distance(estimator, robot, offset + eps * e)
             - _distance(estimator, robot, offset - eps * e)) / (2 * eps)
            for e in np.eye(5)
        ])
        np.testing.assert_allclose(prediction.jacobian_u, numeric, atol=1e-6)
        # the robot's x moves the laser towards the barrel: the beam shortens as the
        # barrel's x lengthens it (the same world axis, opposite signs)
        assert prediction.jacobian_u[0] == pytest.approx(-prediction.jacobian_u[3], abs=1e-12)
        assert prediction.jacobian_u[0] < -0.5
        eps = 1e-4
        E = np.eye(5)
        hessian = np.array([
            [(_distance(estimator, robot, offset + eps * (E[i] + E[j]))
              - _distance(estimator, robot, offset + eps * (E[i] - E[j]))
              - _distance(estimator, robot, offset - eps * (E[i] - E[j]))
              + _distance(estimator, robot, offset - eps * (E[i] + E[j]))) / (4 * eps * eps)
             for j in range(5)]
            for i in range(5)
        ])
        np.testing.assert_allclose(prediction.hessian_u, hessian, atol=2e-3)
        assert abs(prediction.hessian_u).max() > 1.0


def test_the_sensor_casts_from_the_true_base_and_the_nominal_barrel() -> None:
    """The controller's frames sit at the estimate, the simulated beam leaves the laser
    where the robot truly is (an independent panda at the true base), and reads the
    distance to the true geometry; a certain barrel is modelled at its nominal pose."""
    app = _app(barrel_uncertain=False)
    estimator = app.estimator
    assert estimator is not None
    robot = _robot(app)
    _set_estimate(app, CHI[:3])
    q = app.robots.q  # type: ignore[union-attr]
    app.scene.update(q)
    truth = np.array([TRUTH["x"], TRUTH["y"], TRUTH["yaw"]])
    np.testing.assert_allclose(estimator.truth(), truth)
    twin = Robot.from_model_name("Twin", "panda", T_world_base=robot.pose_at(truth))
    frame = app.scene.frame("laser")
    twin_id = twin.add_frame("twin/laser", frame.segment, frame.T_segment_frame)
    twin.update_kinematics(q)
    T_true_laser = twin.frame_pose(twin_id)
    sensor = estimator.sensors[0]
    origin, direction = sensor.true_beam()
    np.testing.assert_allclose(origin, T_true_laser.translation, atol=1e-12)
    np.testing.assert_allclose(direction, T_true_laser.rotation[:, 2], atol=1e-12)
    assert not np.allclose(origin, frame.T_world_frame.translation, atol=1e-3)
    barrel = app.scene.objects["Barrel"]
    shape = barrel.shapes[0]
    hit = ray_cylinder(origin, direction, barrel.T_world_base * shape.T_base_shape, 0.15, 0.45)
    assert hit is not None
    reading = sensor.read(1.0, estimator.geometry)
    assert reading.status == "ok" and reading.body == "Barrel"
    assert reading.value == pytest.approx(hit[0], abs=1e-5)  # 512 facets: < 3 µm
    # the model predicts from the estimated frames (the certain barrel, nominal pose)
    beam = sensor.beam()
    prediction = estimator.model.predict(*beam, estimator._estimated_poses, carrier=robot)
    expected = ray_cylinder(*beam, barrel.T_world_base * shape.T_base_shape, 0.15, 0.45)
    assert prediction is not None and expected is not None
    assert prediction.distance == pytest.approx(expected[0], abs=1e-12)
    assert prediction.informative and prediction.jacobian_u[0] < -0.5


def test_robot_uncertainty_configuration_errors() -> None:
    app = Application(rate_hz=500)
    app.add_robot("RightArm", "panda", T_world_base=BASE)
    with pytest.raises(ConfigurationError, match="unknown robot or object 'Left'"):
        app.add_uncertainty("Left", [UncertaintyCoordinate("x", "x")])
    with pytest.raises(ConfigurationError, match="at most one yaw"):
        app.add_uncertainty("RightArm", [UncertaintyCoordinate("a", "yaw"),
                                         UncertaintyCoordinate("b", "yaw")])
    with pytest.raises(ValueError, match="axis must be x, y, z or yaw"):
        UncertaintyCoordinate("roll", "roll")


def test_the_scene_hook_is_registered_once() -> None:
    """One forward-kinematics hook per uncertain robot, also when the estimator is made
    again (a configure() retried after a failure): two would move the frames twice."""
    app = _app()
    assert len(app.scene.after_update) == 1
    app.remake_estimation()
    assert len(app.scene.after_update) == 1
    _set_estimate(app, CHI)
    app.scene.update(app.robots.q)  # type: ignore[union-attr]
    robot = _robot(app)
    twin = Robot.from_model_name("Twin", "panda", T_world_base=robot.pose_at(CHI[:3]))
    laser = app.scene.frame("laser")
    twin_id = twin.add_frame("twin/laser", laser.segment, laser.T_segment_frame)
    twin.update_kinematics(app.robots.q)  # type: ignore[union-attr]
    np.testing.assert_allclose(laser.T_world_frame.homogeneous,
                               twin.frame_pose(twin_id).homogeneous, atol=1e-12)
