"""laser_tracing_uncertain with the RIGHT ARM's base 2 cm off (the barrel certain): the
right laser's readings correct the base estimate, the controller traces the square from
the estimated base, and the simulated robot (an independent panda at the TRUE base) puts
the spot on the square of the true barrel.

Three 5 s runs share the module: noise-free with estimation, noise-free with the readings
taken but not used (the estimate stays nominal), and 1 mm noise with 2 % dropouts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from estimation_helpers import PROJECT, robot_base_app, robot_base_spec

from studio.application import Application
from studio.estimation.measurements import ray_cylinder
from studio.project.validation import check_spec
from studio.run import RunResult, run_application
from studio.scene.robot import Robot
from studio.spatial import pose_from_xyz_rpy

DURATION = 5.0
RADIUS = 0.15
TRUTH = {"x": 0.02, "y": -0.015}  # [m] the right arm's true base offset (2.5 cm)
SENSOR = "laser_right_distance"


@dataclass
class Run:
    app: Application
    result: RunResult
    columns: dict[str, int]
    data: np.ndarray

    def __call__(self, name: str) -> np.ndarray:
        return self.data[:, self.columns[name]]


def _run(*, correcting: bool = True, noise: float = 0.0, dropout: float = 0.0) -> Run:
    app = robot_base_app(TRUTH, noise=noise, dropout=dropout, seed=3)
    assert app.estimator is not None
    app.estimator.correcting = correcting
    result = run_application(app, DURATION, project_name="base", series_rate_hz=100.0)
    columns = {name: i for i, name in enumerate(result.series_header)}
    return Run(app, result, columns, np.array(result.series))


@pytest.fixture(scope="module")
def runs() -> dict[str, Run]:
    return {
        "estimated": _run(),
        "nominal": _run(correcting=False),
        "noisy": _run(noise=0.001, dropout=0.02),
    }


def test_the_base_estimate_converges_to_the_truth(runs: dict[str, Run]) -> None:
    run = runs["estimated"]
    report = run.result.report
    assert report["finite"] and report["warnings"] == []
    estimation = report["estimation"]
    assert set(estimation) == {"RightArm.x", "RightArm.y"}
    errors = np.column_stack([run(f"est:RightArm.{k}") - TRUTH[k] for k in ("x", "y")])
    t = run("t")
    # it starts at the nominal base, 2.5 cm off (the first row is after the first reading)
    assert estimation["RightArm.x"]["initial_estimate"] == 0.0
    assert np.abs(errors[0]).max() > 0.005
    converged = np.all(np.abs(errors) < 0.5e-3, axis=1)
    first = float(t[np.argmax(converged)])
    print(f"robot base: |error| < 0.5 mm from t = {first:.2f} s; final error "
          f"{np.abs(errors[-1]).max() * 1e6:.1f} µm")
    assert converged[t >= 1.0].all()  # within 1 s and from then on
    for name in ("x", "y"):
        item = estimation[f"RightArm.{name}"]
        assert item["truth"] == pytest.approx(TRUTH[name])
        assert abs(item["final_error"]) < 0.02e-3  # the true mesh's facets: a few µm
        assert item["final_sigma"] < item["initial_sigma"] == 0.05
    counts = report["measurements"][SENSOR]
    assert counts["readings"] == 500 and counts["used"] == 500
    # nominal, estimated and true base side by side; the nominal one is untouched
    app = run.app
    arm = app.scene.robots["RightArm"]
    np.testing.assert_allclose(arm.T_world_base.translation, [0.0, -0.5, 0.0], atol=1e-15)
    robot = app.estimator.robots[0]  # type: ignore[union-attr]
    np.testing.assert_allclose(robot.T_world_true.translation, [0.02, -0.515, 0.0])
    np.testing.assert_allclose(robot.T_world_estimate.translation, [0.02, -0.515, 0.0],
                               atol=0.02e-3)
    # without corrections the estimate stays nominal
    assert runs["nominal"].result.report["estimation"]["RightArm.y"]["final_estimate"] == 0.0


def _spot_errors_on_the_true_barrel(run: Run) -> tuple[np.ndarray, np.ndarray]:
    """(t, ‖square − spot‖ [m]) with the spot of the beam from an independent panda at the
    TRUE base (the simulated robot) on the barrel (certain: nominal = true)."""
    app = run.app
    scene = app.scene
    laser = scene.frame("laser_right")
    twin = Robot.from_model_name(
        "Twin", "panda",
        T_world_base=pose_from_xyz_rpy((TRUTH["x"], -0.5 + TRUTH["y"], 0.0)),
    )
    twin_id = twin.add_frame("twin/laser", laser.segment, laser.T_segment_frame)
    barrel = scene.objects["Barrel"]
    T_cylinder = barrel.T_world_base * barrel.shapes[0].T_base_shape
    T_axis = scene.frame("barrel_axis").T_world_frame
    joints = [f"q:{name}" for name in scene.joint_names() if name.startswith("RightArm.")]
    t = run("t")
    errors = np.full(len(t), np.nan)
    for i in range(len(t)):
        twin.update_kinematics(np.array([run(j)[i] for j in joints]))
        T_laser = twin.frame_pose(twin_id)
        origin, direction = T_laser.translation, T_laser.rotation[:, 2]
        hit = ray_cylinder(origin, direction, T_cylinder, RADIUS, 0.45)
        if hit is None:
            continue
        spot = T_axis.actInv(origin + hit[0] * direction)
        d_theta = math.remainder(math.atan2(spot[1], spot[0])
                                 - run("CC_LaserOnBarrel:yd:theta")[i], 2 * math.pi)
        d_h = spot[2] - run("CC_LaserOnBarrel:yd:h")[i]
        errors[i] = math.hypot(RADIUS * d_theta, d_h)
    return t, errors


def test_the_square_ends_up_on_the_true_barrel(runs: dict[str, Run]) -> None:
    t, estimated = _spot_errors_on_the_true_barrel(runs["estimated"])
    _, nominal = _spot_errors_on_the_true_barrel(runs["nominal"])
    late = t >= 2.0
    assert np.all(np.isfinite(estimated)) and np.all(np.isfinite(nominal))
    rms_estimated = float(np.sqrt(np.mean(estimated[late] ** 2)))
    rms_nominal = float(np.sqrt(np.mean(nominal[late] ** 2)))
    print(f"RMS on the true barrel from 2 s: with base estimation {rms_estimated * 1e3:.2f} mm, "
          f"without {rms_nominal * 1e3:.1f} mm")
    assert rms_estimated <= 2e-3
    # without estimation the spot is off by about the base's lateral (y) offset on the
    # curved surface (the x offset runs along the beam: the beam length takes it)
    assert rms_nominal >= 0.005
    assert rms_nominal > 20 * rms_estimated


def test_with_noise_and_dropouts_the_estimate_is_consistent(runs: dict[str, Run]) -> None:
    run = runs["noisy"]
    assert np.all(np.isfinite(run.data))
    counts = run.result.report["measurements"][SENSOR]
    assert counts["dropouts"] > 0 and counts["used"] + counts["dropouts"] == 500
    late = run("t") >= 1.0
    for name in ("x", "y"):
        error = run(f"est:RightArm.{name}") - TRUTH[name]
        sigma = run(f"sigma:RightArm.{name}")
        assert np.mean(np.abs(error[late]) <= 3 * sigma[late]) >= 0.95
        assert abs(error[-1]) < 1e-3 and sigma[-1] < 0.5e-3


def test_robot_uncertainty_is_validated(tmp_path: Path) -> None:
    spec = robot_base_spec(TRUTH, yaw_sigma=0.01)
    assert check_spec(spec, PROJECT) == []
    data = spec.model_dump()
    right = next(r for r in data["robots"] if r["name"] == "RightArm")
    right["uncertainty"]["truth"] = {"z": 0.1}
    right["uncertainty"]["sensors"][0]["frame"] = "nowhere"
    right["uncertainty"]["coordinates"].append({"name": "psi", "axis": "yaw"})
    bad = type(spec).model_validate(data)
    issues = check_spec(bad, PROJECT)
    messages = " ".join(issue.message for issue in issues)
    assert "robot 'RightArm': truth of unknown coordinate 'z'" in messages
    assert "'nowhere'" in messages
    assert "robot 'RightArm': at most one yaw uncertainty coordinate" in messages
    paths = {tuple(issue.path) for issue in issues}
    assert ("robots", 1, "uncertainty", "coordinates", 3, "axis") in paths


def test_a_base_yaw_is_estimated_up_to_the_turn_about_the_barrel_axis() -> None:
    """With x, y and yaw, one laser on one cylinder cannot see the robot turn about the
    barrel's axis (every distance stays): after 2 s the estimate equals the true base
    turned about that axis by the yaw's error, the covariance keeps its prior width along
    exactly that direction, and each coordinate's error is within 3σ."""
    truth = {**TRUTH, "yaw": 0.01}
    app = robot_base_app(truth, yaw_sigma=0.02)
    for _ in range(1000):
        app.tick()
    estimator = app.estimator
    assert estimator is not None
    robot = estimator.robots[0]
    error = estimator.estimate - estimator.truth()
    sigma = estimator.ekf.sigma()
    assert np.all(np.abs(error) <= 3 * sigma)
    # the turn about the barrel's axis b: (dx, dy, dψ) = (e_z × (c − b), 1) for the base c
    b = app.scene.objects["Barrel"].T_world_base.translation
    c = robot.T_world_true.translation
    unobservable = np.array([*np.cross([0.0, 0.0, 1.0], c - b)[:2], 1.0])
    unobservable /= np.linalg.norm(unobservable)
    values, vectors = np.linalg.eigh(estimator.ekf.covariance())
    assert abs(vectors[:, -1] @ unobservable) > 0.999
    assert math.sqrt(values[-1]) > 0.01 and math.sqrt(values[-2]) < 1e-4
    # the estimated base is the true one turned about b by the yaw's error
    alpha = error[2]
    turn = pose_from_xyz_rpy(b, (0.0, 0.0, alpha)) * pose_from_xyz_rpy(-b)
    expected = turn * robot.T_world_true
    np.testing.assert_allclose(robot.T_world_estimate.translation, expected.translation,
                               atol=2e-5)
    np.testing.assert_allclose(robot.T_world_estimate.rotation, expected.rotation, atol=1e-12)
    assert abs(error[2]) > 1e-3  # the yaw itself stays off (it is not observable)
    # the report gives each coordinate's unit: metres for the translations, radians for the yaw
    report = estimator.report()
    assert [report[f"RightArm.{n}"]["unit"] for n in ("x", "y", "yaw")] == ["m", "m", "rad"]
