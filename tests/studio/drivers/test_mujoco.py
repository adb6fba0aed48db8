"""The ``mujoco`` driver: the robot's dynamics, its joint servo, delay, noise, limits, and
trace_line with dynamics (tracking at the project's Kp, instability at 20x with a delay)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from studio.drivers import DriverChoice, DriverSetup, DriverStatus
from studio.drivers.mujoco_model import prepare_urdf
from studio.project.build import build_application
from studio.project.io import load_project
from studio.project.schema import ProjectSpec
from studio.run import run_application
from studio.scene.models import resolve_robot_model
from studio.scene.objects import make_object
from studio.scene.robot import Robot
from studio.spatial import pose_from_xyz_rpy

mujoco = pytest.importorskip("mujoco")

REPOSITORY = Path(__file__).resolve().parents[3]
PROJECT = REPOSITORY / "projects" / "trace_line_mujoco"
#: trace_line's start pose (tool at the line's first end)
Q_START = [-0.08197, -0.39602, -0.25369, -2.41234, -0.10797, 2.02545, 0.51619]


def panda_driver(options: dict[str, Any] | None = None, *, base: pin.SE3 | None = None,
                 objects: list[Any] | None = None, dt: float = 0.002) -> Any:
    robot = Robot.from_model_name("Robot", "panda", T_world_base=base)
    driver = DriverChoice.parse({"type": "mujoco", **(options or {})}).make()
    driver.configure(DriverSetup(
        robot="Robot", model="panda", project_dir=None, joint_names=robot.joint_names,
        q0=np.array(Q_START), lower=robot.lower, upper=robot.upper,
        velocity_limit=robot.velocity_limit, T_world_base=robot.T_world_base, period_s=dt,
        objects=objects or []))
    driver.start()
    return driver


def hold_for(driver: Any, seconds: float, dt: float = 0.002) -> None:
    for _ in range(round(seconds / dt)):
        driver.write(np.zeros(7))
        driver.advance(dt)


# --------------------------------------------------------------------- the URDF for MuJoCo
def test_the_urdf_keeps_inertias_and_readable_collision_meshes_only() -> None:
    urdf, _ = resolve_robot_model("panda")
    joints = [f"panda_joint{i}" for i in range(1, 8)]
    prepared = prepare_urdf(urdf, joints, contacts=True)
    assert "<visual" not in prepared.xml and ".dae" not in prepared.xml
    assert prepared.xml.count(".stl") >= 8 and not prepared.dropped
    assert 'name="panda_finger_joint1" type="fixed"' in prepared.xml
    assert prepared.effort == {**dict.fromkeys(joints[:4], 87.0), **dict.fromkeys(joints[4:], 12.0)}
    assert "<collision" not in prepare_urdf(urdf, joints, contacts=False).xml


def test_mujocos_kinematics_agree_with_pinocchios_on_a_moved_base() -> None:
    base = pose_from_xyz_rpy((0.3, -0.2, 0.1), (0.0, 0.0, 0.7))
    driver = panda_driver(base=base)
    robot = Robot.from_model_name("Robot", "panda", T_world_base=base)
    robot.update_kinematics(np.array(Q_START))
    model, data = driver.model, driver.data
    for link in ("panda_link0", "panda_link4", "panda_link7"):
        frame = robot.model.getFrameId(link)
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, link)
        np.testing.assert_allclose(data.xpos[body], robot.frame_pose(frame).translation,
                                   atol=1e-9)
        np.testing.assert_allclose(data.xmat[body].reshape(3, 3),
                                   robot.frame_pose(frame).rotation, atol=1e-9)
    # the robot's mass is the URDF's (links, hand and fingers), gravity is on
    assert model.body_mass.sum() == pytest.approx(
        sum(inertia.mass for inertia in robot.model.inertias), rel=1e-6)
    np.testing.assert_allclose(model.opt.gravity, [0.0, 0.0, -9.81])


def test_objects_are_static_geoms_the_robot_touches() -> None:
    table = make_object("table", "Table", T_world_base=pose_from_xyz_rpy((0.4, 0.0, 0.0)),
                        parameters={"size": [0.6, 0.8], "height": 0.3})
    driver = panda_driver(objects=[table])
    model = driver.model
    geoms = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) for i in range(model.ngeom)]
    table_geoms = [i for i, name in enumerate(geoms) if name and name.startswith("Table/")]
    assert table_geoms and all(model.geom_bodyid[i] == 0 for i in table_geoms)  # the world
    assert all(model.geom_contype[i] == 0 and model.geom_conaffinity[i] == 1
               for i in table_geoms)
    robot_geoms = [i for i in range(model.ngeom) if model.geom_bodyid[i] != 0]
    assert robot_geoms and all(model.geom_contype[i] == 1 and model.geom_conaffinity[i] == 0
                               for i in robot_geoms)


# ------------------------------------------------------------------------ the joint servo
def test_the_servo_holds_against_gravity_and_sags_without_compensation() -> None:
    compensated = panda_driver()
    hold_for(compensated, 0.5)
    uncompensated = panda_driver({"gravity_compensation": False})
    hold_for(uncompensated, 0.5)
    q0 = np.array(Q_START)
    assert np.abs(compensated.read().q - q0).max() < 1e-6
    # without c + g the servo's stiffness ω² alone carries the arm: it sags by ~M⁻¹g/ω²
    sag = np.abs(uncompensated.read().q - q0).max()
    assert sag > 1e-3
    no_gravity = panda_driver({"gravity_compensation": False, "gravity": False})
    hold_for(no_gravity, 0.5)
    assert np.abs(no_gravity.read().q - q0).max() < 1e-6


def test_the_command_reaches_the_servo_after_the_delay() -> None:
    command = np.array([0.2, 0, 0, 0, 0, 0, 0])

    def joint1_velocities(delay: float) -> list[float]:
        driver = panda_driver({"command_delay": delay}, dt=0.001)
        velocities = []
        for _ in range(12):
            driver.write(command)
            driver.advance(0.001)
            velocities.append(float(driver.read().qdot[0]))
        return velocities

    prompt, late = joint1_velocities(0.0), joint1_velocities(0.004)
    assert prompt[0] > 1e-3  # the first physics step already accelerates joint 1
    assert max(abs(v) for v in late[:4]) < 1e-9  # nothing for 4 ms
    assert late[4] > 1e-3
    np.testing.assert_allclose(late[4:], prompt[:8], rtol=1e-9, atol=1e-12)  # then the same


def test_torques_are_clipped_at_the_effort_limits() -> None:
    driver = panda_driver({"torque_limit_scale": 0.05})
    limit = 0.05 * np.array([87.0] * 4 + [12.0] * 3)
    for _ in range(50):
        driver.write(np.full(7, 1.0))
        driver.advance(0.002)
        assert np.all(np.abs(driver.data.qfrc_applied) <= limit + 1e-12)
    assert driver.report()["torque_saturations"]  # some joints could not follow
    assert np.any(driver.saturations()["velocity"] == 0)  # 1 rad/s is inside the limits


def test_the_velocity_command_is_saturated_at_the_limits() -> None:
    driver = panda_driver()
    driver.write(np.full(7, 100.0))
    assert driver.saturations()["velocity"].tolist() == [1] * 7


def test_sensor_noise_has_the_configured_spread_and_seed() -> None:
    driver = panda_driver({"noise_q": 1e-3, "noise_qdot": 1e-2, "seed": 3})
    readings = [driver.read() for _ in range(2000)]
    q = np.array([r.q for r in readings]) - np.array(Q_START)
    qdot = np.array([r.qdot for r in readings])
    assert q.std() == pytest.approx(1e-3, rel=0.05)
    assert qdot.std() == pytest.approx(1e-2, rel=0.05)
    again = panda_driver({"noise_q": 1e-3, "noise_qdot": 1e-2, "seed": 3})
    np.testing.assert_array_equal(again.read().q, readings[0].q)


def test_a_stopped_or_faulted_driver_holds_and_ignores_commands() -> None:
    driver = panda_driver()
    driver.write(np.full(7, 0.3))
    driver.advance(0.002)
    driver.fault("test fault", 0.002)
    q = driver.read().q
    for _ in range(100):
        driver.write(np.full(7, 0.3))
        driver.advance(0.002)
    assert driver.status is DriverStatus.FAULT
    # the servo brought it to rest near where it faulted and holds it there
    assert np.abs(driver.read().q - q).max() < 2e-3
    assert np.abs(driver.read().qdot).max() < 1e-3


def test_without_mujoco_the_driver_says_which_extra_to_install(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(ValueError, match="install the extra 'sim'"):
        panda_driver()


# ------------------------------------------------------------------- trace_line, dynamics
def position_errors(spec: ProjectSpec, seconds: float) -> np.ndarray[Any, Any]:
    """Per tick, the norm of trace_line's position error ``yd − y`` [m]."""
    app = build_application(spec, PROJECT)
    cc = app.ccs["CC_TraceLine"]
    errors = np.empty(round(seconds * app.rate_hz))
    for k in range(errors.size):
        app.tick()
        errors[k] = np.linalg.norm(cc.error[:3])
    return errors


def variant(kp_factor: float, command_delay: float | None = None) -> ProjectSpec:
    data = load_project(PROJECT).model_dump(mode="json", exclude_none=True)
    data["constraint_controllers"][0]["kp"] *= kp_factor
    if command_delay is not None:
        data["robots"][0]["driver"]["command_delay"] = command_delay
    return ProjectSpec.model_validate(data)


def test_trace_line_with_dynamics_tracks_within_5_mm_at_the_projects_kp() -> None:
    spec = load_project(PROJECT)
    assert spec.robots[0].driver is not None
    report = run_application(build_application(spec, PROJECT), 10.0).report
    assert report["duration_s"] == 10.0 and report["finite"]
    assert report["drivers"]["Robot"]["type"] == "mujoco"
    assert report["tasks"]["CC_TraceLine"]["by_unit"]["m"]["rms_error"] < 5e-3


def test_at_20x_kp_the_4_ms_delay_makes_the_error_grow() -> None:
    baseline = position_errors(variant(1.0), 2.0)
    delayed = position_errors(variant(20.0), 2.0)  # the project's 4 ms delay
    prompt = position_errors(variant(20.0, command_delay=0.0), 2.0)
    rms = {name: float(np.sqrt(np.mean(e * e)))
           for name, e in (("1x", baseline), ("20x", delayed), ("20x, no delay", prompt))}
    # without the delay 20x tracks (better than 1x); with it, the loop is unstable
    assert rms["1x"] < 5e-3 and rms["20x, no delay"] < 5e-3, rms
    assert rms["20x"] > 5e-3 and rms["20x"] > 100 * rms["1x"], rms
    first, last = delayed[:250], delayed[-250:]  # the first and the last half second
    assert last.max() > 10 * first.max(), (first.max(), last.max())
