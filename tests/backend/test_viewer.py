"""The viser mirror: scene built from the session, poses from the engine, gizmo edits."""

from __future__ import annotations

from collections.abc import Iterator
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
from backend_helpers import wait_for

from backend.server import free_port
from backend.session import Session
from backend.viewer import SceneMirror, pose_of_handle, wxyz_position


@pytest.fixture
def mirror(session: Session) -> Iterator[SceneMirror]:
    session.start()
    view = SceneMirror(session, port=free_port(), meshes=False)
    view.start()
    yield view
    view.close()
    session.close()


def test_quaternion_round_trip() -> None:
    T = pin.SE3(pin.rpy.rpyToMatrix(0.1, -0.2, 0.3), np.array([0.1, 0.2, 0.3]))
    wxyz, position = wxyz_position(T.homogeneous)
    back = pose_of_handle(wxyz, position)
    assert np.allclose(back.homogeneous, T.homogeneous)


def test_the_mirror_shows_the_scene_bound_to_loopback(mirror: SceneMirror) -> None:
    assert mirror.server is not None and mirror.server.get_host() == "127.0.0.1"
    wait_for(lambda: len(mirror.update_times_s) > 3)
    names = set(mirror.handles)
    assert "/robots/Robot/panda_link7" in names
    assert {"/frames/endEffector_robot", "/frames/top_table", "/vkcs/VKC_TraceLine"} <= names
    assert {"/objects/Table", "/gizmos/objects/Table", "/gizmos/frames/top_table"} <= names


def test_link_poses_follow_the_engine(mirror: SceneMirror, session: Session) -> None:
    wait_for(lambda: len(mirror.update_times_s) > 1)
    session.submit("step", lambda r: r.step(200)).result(20)
    expected = session.frame.snapshot.link_poses["Robot"]["panda_link7"]
    handle = mirror.handles["/robots/Robot/panda_link7"]
    wait_for(lambda: np.allclose(handle.position, expected[:3, 3], atol=1e-6))


def test_a_gizmo_drag_is_an_edit_through_the_queue(mirror: SceneMirror, session: Session) -> None:
    target = SimpleNamespace(wxyz=np.array([1.0, 0, 0, 0]), position=np.array([0.45, 0.0, 0.0]))
    mirror.drags.object_dragged("Table", "/gizmos/objects/Table", SimpleNamespace(target=target))
    wait_for(lambda: session.spec.objects[0].base.xyz == pytest.approx([0.45, 0.0, 0.0]))
    frame_target = SimpleNamespace(
        wxyz=np.array([1.0, 0, 0, 0]), position=np.array([0.45, 0.05, 0.3])
    )
    mirror.drags.frame_dragged("top_table", "/gizmos/frames/top_table",
                          SimpleNamespace(target=frame_target))
    wait_for(lambda: session.spec.object_frames[1].offset.xyz == pytest.approx([0, 0.05, 0]))


def test_the_mirror_loads_robot_meshes(session: Session) -> None:
    view = SceneMirror(session, port=free_port(), meshes=True)
    view.start()
    try:
        wait_for(lambda: len(view.update_times_s) > 0, timeout=60)
        assert view.server is not None
    finally:
        view.close()


def test_pose_sender_does_not_deadlock_when_the_command_is_done_at_once() -> None:
    """A command the runner finished before the callback was added runs the callback in the
    sender's own thread: it must not wait for the sender's lock (it used to hang)."""
    import threading
    from concurrent.futures import Future
    from typing import Any

    from backend.viewer import LatestPoseSender

    submitted: list[str] = []

    class DoneAtOnce:
        def submit(self, name: str, action: Any) -> Future[Any]:
            submitted.append(name)
            future: Future[Any] = Future()
            future.set_result(None)
            return future

    sender = LatestPoseSender(DoneAtOnce())  # type: ignore[arg-type]
    worker = threading.Thread(
        target=lambda: [sender.send(f"pose{i}", None) for i in range(3)], daemon=True
    )
    worker.start()
    worker.join(5.0)
    assert not worker.is_alive(), "send() deadlocked"
    assert submitted == ["pose0", "pose1", "pose2"]


def test_a_trace_keeps_its_shape_with_zero_length_padding() -> None:
    from backend.viewer import TRACE_POINTS, trace_segments

    points = [np.array([0.0, 0, 0]), np.array([1.0, 0, 0]), np.array([1.0, 2.0, 0])]
    segments = trace_segments(points)
    assert segments.shape == (TRACE_POINTS - 1, 2, 3) and segments.dtype == np.float32
    assert np.array_equal(segments[0], [[0, 0, 0], [1, 0, 0]])
    assert np.array_equal(segments[1], [[1, 0, 0], [1, 2, 0]])
    assert np.all(segments[2:] == np.array([1.0, 2.0, 0], dtype=np.float32))
    full = trace_segments([np.array([float(i), 0, 0]) for i in range(TRACE_POINTS + 5)])
    assert full[0, 0, 0] == 5.0 and full[-1, 1, 0] == TRACE_POINTS + 4
