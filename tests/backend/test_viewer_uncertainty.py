"""Geometric uncertainty in the 3D view: the snapshot's nominal / estimated / true poses of
every uncertain body, an uncertain object drawn at its true pose with a ghost at the
estimate, an uncertain robot's links at its true base with a ghost base marker."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from backend_helpers import wait_for

from backend.server import free_port
from backend.session import Session, save_spec
from backend.viewer import SIGMA_LIFT_M, SIGMA_MIN_M, SceneMirror, pose_of_handle
from studio.project.io import load_project
from studio.project.schema import ProjectSpec
from studio.snapshot import EngineSnapshot, SnapshotTaker

PROJECTS = Path(__file__).resolve().parents[2] / "projects"
UNCERTAIN = PROJECTS / "laser_tracing_uncertain"
#: the right arm's base truth of the robot-base case [m]
ROBOT_TRUTH = {"x": 0.02, "y": -0.015}


def _robot_base_spec() -> ProjectSpec:
    """laser_tracing_uncertain with the uncertainty moved from the barrel (now certain) to
    the right arm's base (x, y; true offsets ROBOT_TRUTH), as
    tests/studio/estimation/estimation_helpers.py builds it."""
    data = load_project(UNCERTAIN).model_dump()
    barrel = next(o for o in data["objects"] if o["name"] == "Barrel")
    uncertainty = barrel.pop("uncertainty")
    uncertainty["truth"] = dict(ROBOT_TRUTH)
    right = next(r for r in data["robots"] if r["name"] == "RightArm")
    right["uncertainty"] = uncertainty
    return ProjectSpec.model_validate(data)


def _open(tmp_path: Path, spec: ProjectSpec | None = None) -> Session:
    target = tmp_path / "project"
    shutil.copytree(UNCERTAIN, target)
    if spec is not None:
        save_spec(target, spec, target / "project.yaml")
    return Session.open(target)


def _run_mirror(session: Session, ticks: int) -> Iterator[SceneMirror]:
    session.start()
    view = SceneMirror(session, port=free_port(), meshes=False)
    view.start()
    try:
        wait_for(lambda: len(view.update_times_s) > 1)
        session.submit("step", lambda r: r.step(ticks)).result(60)
        yield view
    finally:
        view.close()
        session.close()


@pytest.fixture
def object_mirror(tmp_path: Path) -> Iterator[SceneMirror]:
    """laser_tracing_uncertain after 1 s: the barrel's estimate has moved (100 Hz readings)."""
    yield from _run_mirror(_open(tmp_path), 500)


@pytest.fixture
def robot_mirror(tmp_path: Path) -> Iterator[SceneMirror]:
    yield from _run_mirror(_open(tmp_path, _robot_base_spec()), 500)


def _estimator_poses(session: Session) -> dict[str, Any]:
    """The estimator's poses and σ, read in the control thread (the runner is paused)."""

    def read(runner: Any) -> dict[str, Any]:
        estimator = runner.app.estimator
        sigma = estimator.ekf.sigma()
        return {
            body.name: (
                np.array(body.T_world_nominal.homogeneous),
                np.array(body.T_world_estimate.homogeneous),
                np.array(body.T_world_true.homogeneous),
                sigma[body.columns].copy(),
                estimator.estimate[body.columns].copy(),
            )
            for body in estimator.bodies
        }

    result: dict[str, Any] = session.submit("read", read).result(20)
    return result


def _assert_snapshot_matches(snapshot: EngineSnapshot, expected: dict[str, Any]) -> None:
    assert set(snapshot.uncertain_bodies) == set(expected)
    for name, (nominal, estimate, true, sigma, chi) in expected.items():
        body = snapshot.uncertain_bodies[name]
        np.testing.assert_allclose(body.T_world_nominal, nominal, atol=1e-12)
        np.testing.assert_allclose(body.T_world_estimate, estimate, atol=1e-12)
        np.testing.assert_allclose(body.T_world_true, true, atol=1e-12)
        np.testing.assert_allclose(body.sigma, sigma, atol=1e-12)
        np.testing.assert_allclose(body.estimate, chi, atol=1e-12)


def _handle_pose(view: SceneMirror, node: str) -> np.ndarray:
    handle = view.handles[node]
    return np.array(pose_of_handle(handle.wxyz, handle.position).homogeneous)


def _wait_for_pose(view: SceneMirror, node: str, T: np.ndarray, atol: float = 1e-6) -> None:
    wait_for(lambda: np.allclose(_handle_pose(view, node), T, atol=atol))


# --------------------------------------------------------------------------- objects
def test_the_snapshot_carries_the_estimators_poses(object_mirror: SceneMirror) -> None:
    session = object_mirror.session
    expected = _estimator_poses(session)
    snapshot = session.frame.snapshot
    _assert_snapshot_matches(snapshot, expected)
    barrel = snapshot.uncertain_bodies["Barrel"]
    assert barrel.kind == "object"
    assert barrel.coordinates == ("x", "y") and barrel.axes == ("x", "y")
    # the truth is the project's: 1 cm, 2.8 cm off the nominal pose
    np.testing.assert_allclose(
        barrel.T_world_true[:3, 3] - barrel.T_world_nominal[:3, 3], [0.01, 0.028, 0.0],
        atol=1e-12,
    )
    # the readings moved the estimate off the nominal pose and shrank σ (x: along the beam)
    assert np.linalg.norm(barrel.estimate) > 1e-3
    assert barrel.sigma[0] < 0.05
    # the object frame on the barrel sits at the estimate
    T_axis_in_base = np.linalg.inv(barrel.T_world_estimate) @ snapshot.frame_poses["barrel_axis"]
    np.testing.assert_allclose(T_axis_in_base[:3, 3], [0.0, 0.0, 0.7], atol=1e-9)
    # translation σ along the world axes: x, y from the coordinates, none along z
    np.testing.assert_allclose(barrel.translation_sigma(), [*barrel.sigma, 0.0], atol=1e-15)


def test_an_uncertain_object_is_drawn_true_with_a_ghost_at_the_estimate(
    object_mirror: SceneMirror,
) -> None:
    barrel = object_mirror.session.frame.snapshot.uncertain_bodies["Barrel"]
    _wait_for_pose(object_mirror, "/objects/Barrel", barrel.T_world_true)
    _wait_for_pose(object_mirror, "/uncertainty/Barrel/estimate", barrel.T_world_estimate)
    # the two differ (the estimate has not converged to 1e-6 in 1 s), and the gizmo stays
    # at the nominal pose (dragging it edits the project's pose)
    assert not np.allclose(barrel.T_world_true, barrel.T_world_estimate, atol=1e-4)
    _wait_for_pose(object_mirror, "/gizmos/objects/Barrel", barrel.T_world_nominal)
    # the ±1σ ellipsoid: on top of the estimated barrel, half axes = σx, σy and a flat z
    sigma = object_mirror.handles["/uncertainty/Barrel/sigma"]
    wait_for(lambda: np.allclose(
        sigma.scale, [barrel.sigma[0], barrel.sigma[1], SIGMA_MIN_M], atol=1e-6
    ))
    centre = barrel.T_world_estimate[:3, 3] + np.array([0.0, 0.0, 0.9 + SIGMA_LIFT_M])  # h 0.9
    wait_for(lambda: np.allclose(sigma.position, centre, atol=1e-6))
    # certain objects are drawn as before: at the project's pose, without a ghost
    table = object_mirror.session.spec.objects[0]
    assert table.name == "Table"
    assert np.allclose(_handle_pose(object_mirror, "/objects/Table")[:3, 3], table.base.xyz)
    assert not any(n.startswith("/uncertainty/Table") for n in object_mirror.handles)


def test_the_ghost_follows_the_estimate(object_mirror: SceneMirror) -> None:
    session = object_mirror.session
    before = session.frame.snapshot.uncertain_bodies["Barrel"]
    session.submit("step", lambda r: r.step(500)).result(60)
    after = session.frame.snapshot.uncertain_bodies["Barrel"]
    assert np.linalg.norm(after.estimate - before.estimate) > 1e-5  # it moved
    _wait_for_pose(object_mirror, "/uncertainty/Barrel/estimate", after.T_world_estimate)
    sigma = object_mirror.handles["/uncertainty/Barrel/sigma"]
    wait_for(lambda: np.allclose(sigma.scale[:2], after.sigma, atol=1e-6))


# ------------------------------------------------------------------------ robot base
def test_an_uncertain_robot_is_drawn_at_its_true_base(robot_mirror: SceneMirror) -> None:
    session = robot_mirror.session
    expected = _estimator_poses(session)
    snapshot = session.frame.snapshot
    _assert_snapshot_matches(snapshot, expected)
    arm = snapshot.uncertain_bodies["RightArm"]
    assert arm.kind == "robot"
    offset = arm.T_world_true[:3, 3] - arm.T_world_nominal[:3, 3]
    np.testing.assert_allclose(offset, [ROBOT_TRUTH["x"], ROBOT_TRUTH["y"], 0.0], atol=1e-12)
    # the engine's links are at the nominal base; the view draws them at the true one
    link = snapshot.link_poses["RightArm"]["panda_link7"]
    true_link = arm.true_from_nominal @ link
    np.testing.assert_allclose(true_link[:3, 3] - link[:3, 3], offset, atol=1e-12)
    _wait_for_pose(robot_mirror, "/robots/RightArm/panda_link7", true_link)
    # the ghost base marker at the estimate, off the truth
    _wait_for_pose(robot_mirror, "/uncertainty/RightArm/estimate", arm.T_world_estimate)
    assert not np.allclose(arm.T_world_estimate, arm.T_world_true, atol=1e-4)
    sigma = robot_mirror.handles["/uncertainty/RightArm/sigma"]
    wait_for(lambda: np.allclose(sigma.position, arm.T_world_estimate[:3, 3], atol=1e-6))
    # the certain robot and the (now certain) barrel: as before, no ghost
    left = snapshot.link_poses["LeftArm"]["panda_link7"]
    _wait_for_pose(robot_mirror, "/robots/LeftArm/panda_link7", left)
    barrel = session.spec.objects[1]
    assert barrel.name == "Barrel" and barrel.uncertainty is None
    assert np.allclose(_handle_pose(robot_mirror, "/objects/Barrel")[:3, 3], barrel.base.xyz)
    assert {n for n in robot_mirror.handles if n.startswith("/uncertainty/")} == {
        "/uncertainty/RightArm/estimate", "/uncertainty/RightArm/estimate/label",
        "/uncertainty/RightArm/sigma",
    }


# --------------------------------------------------------------------------- certain
def test_a_certain_project_has_no_ghosts(session: Session) -> None:
    """trace_line (the back-end tests' default session): nothing uncertain, nothing new."""
    assert session.runner.app.estimator is None
    assert SnapshotTaker(session.runner.app).take(links=True).uncertain_bodies == {}
    session.start()
    view = SceneMirror(session, port=free_port(), meshes=False)
    view.start()
    try:
        wait_for(lambda: len(view.update_times_s) > 2)
        assert "/objects/Table" in view.handles
        assert not any(n.startswith("/uncertainty") for n in view.handles)
        table = session.spec.objects[0]
        assert np.allclose(_handle_pose(view, "/objects/Table")[:3, 3], table.base.xyz)
    finally:
        view.close()
        session.close()
