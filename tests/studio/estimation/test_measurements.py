"""The laser distance model h and its Jacobian/Hessian against finite differences, and the
simulated sensor's ray cast (trimesh) against the analytic model."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from estimation_helpers import laser_pose, make_estimator

from studio.estimation.measurements import LaserDistanceModel, ray_cylinder
from studio.sim.sensors import ray_backend


def _random_rays(rng: np.random.Generator, count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    rays = []
    while len(rays) < count:
        origin = rng.uniform(-0.6, 0.6, 3)
        target = rng.uniform(-0.1, 0.1, 3)
        direction = target - origin
        direction /= np.linalg.norm(direction)
        rays.append((origin, direction))
    return rays


def test_ray_cylinder_gradient_matches_finite_differences() -> None:
    rng = np.random.default_rng(0)
    checked = 0
    for origin, direction in _random_rays(rng, 200):
        T = pin.SE3(pin.utils.rpyToMatrix(*rng.uniform(-0.5, 0.5, 3)), rng.uniform(-0.02, 0.02, 3))
        hit = ray_cylinder(origin, direction, T, 0.15, 0.3)
        if hit is None:
            continue
        t, gradient = hit
        assert t == pytest.approx(_distance_along(origin, direction, T), abs=1e-12)
        eps = 1e-7
        numeric = np.zeros(3)
        for k in range(3):
            shifted = []
            for sign in (1.0, -1.0):
                Tk = T.copy()
                Tk.translation = T.translation + sign * eps * np.eye(3)[k]
                other = ray_cylinder(origin, direction, Tk, 0.15, 0.3)
                assert other is not None
                shifted.append(other[0])
            numeric[k] = (shifted[0] - shifted[1]) / (2 * eps)
        np.testing.assert_allclose(gradient, numeric, atol=1e-6)
        checked += 1
    assert checked > 40


def _distance_along(origin: np.ndarray, direction: np.ndarray, T: pin.SE3) -> float:
    """The hit point lies on the cylinder: |radial| = r (independent check of t)."""
    hit = ray_cylinder(origin, direction, T, 0.15, 0.3)
    assert hit is not None
    point = T.actInv(origin + hit[0] * direction)
    assert math.hypot(point[0], point[1]) == pytest.approx(0.15, abs=1e-12)
    return hit[0]


def test_model_jacobian_and_hessian_match_finite_differences() -> None:
    estimator, _ = make_estimator()
    obj = estimator.objects[0]
    model = LaserDistanceModel([obj], 2)
    for angle in np.linspace(-0.8, 0.8, 9):
        # aim a little beside the axis, so that the lateral terms are not zero
        T = laser_pose(float(angle)) * pin.SE3(np.eye(3), np.array([0.0, 0.03, 0.0]))
        origin, direction = T.translation, T.rotation[:, 2]
        chi = np.array([0.004, -0.006])

        def h(c: np.ndarray, origin: np.ndarray = origin, direction: np.ndarray = direction
              ) -> float:
            prediction = model.predict(origin, direction, {"Barrel": obj.pose_at(c)})
            assert prediction is not None
            return prediction.distance

        prediction = model.predict(origin, direction, {"Barrel": obj.pose_at(chi)}, hessian=True)
        assert prediction is not None and prediction.hessian_u is not None
        eps = 1e-6
        numeric = np.array([(h(chi + eps * e) - h(chi - eps * e)) / (2 * eps) for e in np.eye(2)])
        np.testing.assert_allclose(prediction.jacobian_u, numeric, atol=1e-7)
        eps = 1e-4
        hessian = np.array([
            [(h(chi + eps * (ei + ej)) - h(chi + eps * (ei - ej)) - h(chi - eps * (ei - ej))
              + h(chi - eps * (ei + ej))) / (4 * eps * eps) for ej in np.eye(2)]
            for ei in np.eye(2)
        ])
        np.testing.assert_allclose(prediction.hessian_u, hessian, atol=1e-4)
        # the lateral curvature of a cylinder is about 1/r
        assert abs(prediction.hessian_u).max() > 1.0


def test_sensor_ray_cast_agrees_with_the_analytic_model_at_the_truth() -> None:
    estimator, laser = make_estimator(truth=(0.02, -0.01))
    obj = estimator.objects[0]
    assert ray_backend() in ("embree", "triangle")
    for angle in np.linspace(-1.0, 1.0, 11):
        laser.T_world_frame = laser_pose(float(angle))
        origin, direction = laser.T_world_frame.translation, laser.T_world_frame.rotation[:, 2]
        cast = estimator.geometry.cast(origin, direction)
        assert cast is not None and cast[1] == "Barrel"
        prediction = estimator.model.predict(origin, direction, {"Barrel": obj.T_world_true})
        assert prediction is not None
        # 512 facets: the polygon is within 3 µm of the circle
        assert cast[0] == pytest.approx(prediction.distance, abs=1e-5)
    # a beam into empty space hits nothing
    assert estimator.geometry.cast(np.array([0.0, 0.0, 0.5]), np.array([-1.0, 0.0, 0.0])) is None
