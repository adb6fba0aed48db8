"""The VKC chains of the 3D view (teaching mode): virtual joints drawn from o1 to o2, shown
and hidden from viser's checkbox or over ``PUT /api/studio/viewer``."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from backend_helpers import wait_for
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.server import free_port
from backend.session import Session
from backend.viewer import SceneMirror, chain_drawing, chain_label_groups, viewer_options
from studio.snapshot import EngineSnapshot

PROJECTS = Path(__file__).resolve().parents[2] / "projects"


def _open(tmp_path: Path, project: str, steps: int) -> Session:
    target = tmp_path / project
    shutil.copytree(PROJECTS / project, target)
    session = Session.open(target)
    session.start()
    session.submit("step", lambda r: r.step(steps)).result(30)
    return session


@pytest.fixture
def laser_session(tmp_path: Path) -> Iterator[Session]:
    session = _open(tmp_path, "laser_tracing", 50)
    yield session
    session.close()


@pytest.fixture
def line_session(tmp_path: Path) -> Iterator[Session]:
    session = _open(tmp_path, "trace_line", 200)
    yield session
    session.close()


def _chain_snapshot(session: Session) -> EngineSnapshot:
    """A snapshot with the VKCs' joint frames, taken in the runner thread."""
    return session.submit("snapshot", lambda r: r.taker.take(links=True, chains=True)).result(20)


def _world_chain(vkc: object, T1: np.ndarray, chi: np.ndarray) -> np.ndarray:
    """The chain's joint frames (and o2 last) in the world, evaluated here (the test's own
    kinematics: the viewer has none)."""
    return np.array([T1 @ T.homogeneous for T in vkc.joint_poses(chi)])  # type: ignore[attr-defined]


def _check_chain_ends(session: Session, vkc_name: str, chain_type: str) -> None:
    vkc = session.runner.app.vkcs[vkc_name]
    assert vkc.chain.name == chain_type
    snapshot = _chain_snapshot(session)
    T1 = snapshot.frame_poses[vkc.o1.name]
    T2 = snapshot.frame_poses[vkc.o2.name]
    poses = snapshot.chain_joint_poses[vkc_name]
    assert poses.shape == (vkc.n_features + 1, 4, 4)
    # the snapshot's joint frames are the chain model's at the current feature coordinates
    expected = _world_chain(vkc, T1, snapshot.features[vkc_name])
    assert np.allclose(poses, expected, rtol=0.0, atol=1e-12)
    drawing = chain_drawing(T1, poses, vkc.feature_names)
    assert drawing.names == tuple(vkc.feature_names)
    assert drawing.points.shape == (vkc.n_features + 2, 3)
    assert drawing.joint_poses.shape == (vkc.n_features, 4, 4)
    assert np.allclose(drawing.points[0], T1[:3, 3], rtol=0.0, atol=1e-9)
    assert np.allclose(drawing.points[-1], T2[:3, 3], rtol=0.0, atol=1e-9)
    # the joints lie between the ends: their points are the joint frames' origins
    assert np.array_equal(drawing.points[1:-1], drawing.joint_poses[:, :3, 3])
    # the chain is not a straight o1 -> o2 line: the joints move with the features
    chi = snapshot.features[vkc_name].copy()
    chi[0] += 0.05
    moved = chain_drawing(T1, _world_chain(vkc, T1, chi), vkc.feature_names)
    assert not np.allclose(moved.points[-1], drawing.points[-1], atol=1e-3)


def test_a_cartesian_chain_runs_from_o1_to_o2(line_session: Session) -> None:
    _check_chain_ends(line_session, "VKC_TraceLine", "cartesian")


def test_a_laser_chain_runs_from_o1_to_o2(laser_session: Session) -> None:
    _check_chain_ends(laser_session, "VKC_LaserOnTable", "laser_on_plane")
    _check_chain_ends(laser_session, "VKC_LaserOnBarrel", "laser_on_cylinder")


def test_the_rest_toggle_shows_and_hides_the_chains(laser_session: Session) -> None:
    view = SceneMirror(laser_session, port=free_port(), meshes=False)
    view.start()
    try:
        with TestClient(create_app(laser_session)) as client:
            assert client.get("/api/studio/viewer").json() == {"show_vkc_chains": False}
            wait_for(lambda: len(view.update_times_s) > 2)
            group = view.handles["/vkc_chains"]
            assert not group.visible and view.chain_drawings == {}

            answer = client.put("/api/studio/viewer", json={"show_vkc_chains": True})
            assert answer.status_code == 200 and answer.json() == {"show_vkc_chains": True}
            assert viewer_options(laser_session).show_vkc_chains
            wait_for(lambda: set(view.chain_drawings) == {"VKC_LaserOnTable",
                                                          "VKC_LaserOnBarrel"})
            wait_for(lambda: bool(group.visible))
            assert view.checkbox is not None
            wait_for(lambda: view.checkbox.value is True)  # viser's checkbox follows
            # what viser was sent: the segments o1 -> joints -> o2 (float32)
            drawing = view.chain_drawings["VKC_LaserOnTable"]
            links = np.asarray(view.handles["/vkc_chains/VKC_LaserOnTable/links"].points)
            assert links.shape == (len(drawing.names) + 1, 2, 3)
            assert np.allclose(links[0, 0], drawing.points[0], atol=1e-6)
            assert np.allclose(links[-1, 1], drawing.points[-1], atol=1e-6)
            label = view.handles["/vkc_chains/VKC_LaserOnTable/labels/d"]
            assert np.allclose(label.position, drawing.points[-2], atol=1e-6)
            assert view.chain_times_s

            assert client.put("/api/studio/viewer",
                              json={"show_vkc_chains": False}).status_code == 200
            assert client.get("/api/studio/viewer").json() == {"show_vkc_chains": False}
            wait_for(lambda: not group.visible)
            wait_for(lambda: view.checkbox.value is False)
    finally:
        view.close()


def test_the_checkbox_sets_the_option(laser_session: Session) -> None:
    view = SceneMirror(laser_session, port=free_port(), meshes=False)
    view.start()
    try:
        wait_for(lambda: len(view.update_times_s) > 1)
        assert view.checkbox is not None
        view.checkbox.value = True
        view.checkbox_changed(None)  # what viser calls after a click
        assert viewer_options(laser_session).show_vkc_chains
        wait_for(lambda: "VKC_LaserOnTable" in view.chain_drawings)
    finally:
        view.close()


@pytest.mark.parametrize(
    "body, path",
    [
        ({"show_vkc_chains": "yes"}, "body.show_vkc_chains"),
        ({"show_vkc_chains": 1}, "body.show_vkc_chains"),
        ({}, "body.show_vkc_chains"),
        ({"show_vkc_chains": True, "colour": "red"}, "body.colour"),
        ([True], "body"),
    ],
)
def test_bad_viewer_settings_are_422(client: TestClient, body: object, path: str) -> None:
    answer = client.put("/api/studio/viewer", json=body)
    assert answer.status_code == 422
    error = answer.json()["error"]
    assert error["code"] == "validation_error" and error["message"]
    assert error["path"] == path
    assert client.get("/api/studio/viewer").json() == {"show_vkc_chains": False}


def test_joints_on_one_point_share_a_label(laser_session: Session) -> None:
    vkcs = laser_session.runner.app.vkcs
    assert chain_label_groups(vkcs["VKC_LaserOnTable"]) == [
        (0, "x"), (1, "y, beam_rx, beam_ry, beam_rz"), (5, "d")  # the beam turns at the spot
    ]
    barrel = chain_label_groups(vkcs["VKC_LaserOnBarrel"])
    assert [text for _index, text in barrel] == ["theta", "h", "beam_rx, beam_ry, beam_rz", "d"]
    # and they do share the point, at any feature coordinates
    vkc = vkcs["VKC_LaserOnBarrel"]
    chi = np.array([0.3, 0.05, 0.1, -0.2, 0.4, 0.25])
    drawing = chain_drawing(np.eye(4), _world_chain(vkc, np.eye(4), chi), vkc.feature_names)
    assert np.allclose(drawing.points[3], drawing.points[4], atol=1e-12)
    assert np.allclose(drawing.points[3], drawing.points[5], atol=1e-12)
    assert not np.allclose(drawing.points[2], drawing.points[3])


def test_the_chains_follow_a_rebuilt_application(laser_session: Session) -> None:
    """A reset rebuilds the engine with the same chains: the chain nodes stay (no element
    is rebuilt) and keep following the new engine's snapshots."""
    viewer_options(laser_session).show_vkc_chains = True
    view = SceneMirror(laser_session, port=free_port(), meshes=False)
    view.start()
    try:
        with TestClient(create_app(laser_session)) as client:
            wait_for(lambda: "VKC_LaserOnTable" in view.chain_drawings)
            assert view.nodes is not None
            built = view.nodes.rebuilt_elements
            handle = view.handles["/vkc_chains/VKC_LaserOnTable/links"]
            before = laser_session.runner.app
            assert client.post("/api/run/reset").status_code == 200
            assert laser_session.runner.app is not before
            laser_session.submit("step", lambda r: r.step(100)).result(30)
            wait_for(lambda: view.structure is not None and view.app is laser_session.runner.app)
            assert view.handles["/vkc_chains/VKC_LaserOnTable/links"] is handle
            assert view.nodes.rebuilt_elements == built
            snapshot = laser_session.frame.snapshot

            def follows() -> bool:
                drawing = view.chain_drawings["VKC_LaserOnTable"]
                T2 = snapshot.frame_poses["laser_left"]
                return bool(np.allclose(drawing.points[-1], T2[:3, 3], atol=1e-6))

            wait_for(follows)
    finally:
        view.close()
