"""The 3D mirror follows structural edits element by element (adding a frame adds its nodes;
nothing else is rebuilt), frames the scene and the selected element, and shows only the
selected element's gizmo."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from backend_helpers import wait_for
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.server import free_port
from backend.session import Session
from backend.viewer import SceneMirror, bounding_sphere, camera_for, merged_labels
from backend.viewer.geometry import CAMERA_FOV_RAD


@pytest.fixture
def mirrored(session: Session) -> Iterator[tuple[SceneMirror, TestClient]]:
    view = SceneMirror(session, port=free_port(), meshes=False)
    with TestClient(create_app(session)) as client:
        view.start()
        try:
            wait_for(lambda: len(view.update_times_s) > 2)
            yield view, client
        finally:
            view.close()


def test_adding_and_removing_a_frame_touches_only_its_nodes(
    mirrored: tuple[SceneMirror, TestClient]
) -> None:
    view, client = mirrored
    assert view.nodes is not None
    before = dict(view.handles)
    built = view.nodes.rebuilt_elements
    frame = {"name": "corner", "body": "Table", "segment": "top",
             "offset": {"xyz": [0.1, 0.1, 0.0]}}
    assert client.post("/api/scene/object-frames", json=frame).status_code == 201
    nodes = view.nodes
    wait_for(lambda: "frame:corner" in nodes.keys)  # set once all its nodes are built
    added = set(view.handles) - set(before)
    assert added == {"/frames/corner", "/frames/corner/label", "/gizmos/frames/corner"}
    assert view.nodes.rebuilt_elements == built + 1
    # every node that was there is the same node (not rebuilt)
    assert all(view.handles[name] is handle for name, handle in before.items())
    # placed at the engine's pose of the new frame
    wait_for(lambda: "corner" in view.session.frame.snapshot.frame_poses)
    T = view.session.frame.snapshot.frame_poses["corner"]
    wait_for(lambda: np.allclose(view.handles["/frames/corner"].position, T[:3, 3], atol=1e-6))

    assert client.delete("/api/scene/object-frames/corner").status_code == 204
    wait_for(lambda: "frame:corner" not in nodes.keys)
    assert set(view.handles) == set(before)
    assert all(view.handles[name] is handle for name, handle in before.items())


def test_only_the_selected_gizmo_is_shown(mirrored: tuple[SceneMirror, TestClient]) -> None:
    view, client = mirrored
    gizmos = {n: h for n, h in view.handles.items() if n.startswith("/gizmos/")}
    assert gizmos and not any(h.visible for h in gizmos.values())
    answer = client.put("/api/studio/viewer/selection", json={"element": "object:Table"})
    assert answer.status_code == 200
    wait_for(lambda: bool(gizmos["/gizmos/objects/Table"].visible))
    assert [n for n, h in gizmos.items() if h.visible] == ["/gizmos/objects/Table"]
    assert client.put("/api/studio/viewer/selection",
                      json={"element": "nonsense"}).status_code == 422
    client.put("/api/studio/viewer/selection", json={"element": None})
    wait_for(lambda: not any(h.visible for h in gizmos.values()))


def test_the_camera_frames_the_scene_and_an_element(
    mirrored: tuple[SceneMirror, TestClient]
) -> None:
    view, client = mirrored
    wait_for(lambda: view.last_camera is not None)
    snapshot = view.session.frame.snapshot
    # the whole scene: every link, frame and the table inside the view cone
    position, look_at = view.camera_pose(snapshot, "fit", None)
    points = [T[:3, 3] for T in snapshot.link_poses["Robot"].values()]
    points += [T[:3, 3] for T in snapshot.frame_poses.values()]
    axis = (look_at - position) / np.linalg.norm(look_at - position)
    for p in points:
        to_point = p - position
        angle = np.arccos(np.dot(to_point, axis) / np.linalg.norm(to_point))
        assert angle < CAMERA_FOV_RAD / 2
    answer = client.post("/api/studio/viewer/camera",
                         json={"preset": "top", "element": "frame:top_table"})
    assert answer.status_code == 200 and answer.json()["seq"] >= 1
    top = snapshot.frame_poses["top_table"][:3, 3]
    wait_for(lambda: view.last_camera is not None
             and np.allclose(view.last_camera[1], top, atol=1e-9))
    position, look_at = view.last_camera
    assert position[2] > look_at[2] and np.allclose(position[:2], look_at[:2], atol=0.01)
    assert client.post("/api/studio/viewer/camera", json={"preset": "up"}).status_code == 422


def test_every_preset_shows_the_whole_box() -> None:
    corners = [np.array([x, y, z]) for x in (-0.5, 0.5) for y in (-0.3, 0.3) for z in (0, 0.4)]
    centre, radius = bounding_sphere(corners)
    assert centre == pytest.approx([0, 0, 0.2])
    assert radius == pytest.approx(0.5 * np.linalg.norm([1.0, 0.6, 0.4]))
    for preset in ("fit", "front", "side", "top", "iso"):
        position, look_at = camera_for(centre, radius, preset)
        axis = (look_at - position) / np.linalg.norm(look_at - position)
        for corner in corners:
            ray = corner - position
            angle = np.arccos(np.dot(ray, axis) / np.linalg.norm(ray))
            assert angle < CAMERA_FOV_RAD / 2, (preset, corner)


def test_labels_of_frames_that_meet_are_merged() -> None:
    groups = merged_labels({"tool": np.zeros(3), "laser": np.array([0.01, 0, 0]),
                            "table": np.array([0.5, 0, 0])})
    assert groups == {"tool": ("tool", "laser"), "table": ("table",)}
