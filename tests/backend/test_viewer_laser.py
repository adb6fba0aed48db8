"""The 3D view of a laser VKC: its beam up to the spot, and the spot's desired path."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from backend_helpers import wait_for

from backend.server import free_port
from backend.session import Session
from backend.viewer import SceneMirror, beam_endpoints

LASER_TRACING = Path(__file__).resolve().parents[2] / "projects" / "laser_tracing"
BARREL_RADIUS = 0.15


@pytest.fixture
def laser_session(tmp_path: Path) -> Iterator[Session]:
    target = tmp_path / "laser_tracing"
    shutil.copytree(LASER_TRACING, target)
    session = Session.open(target)
    session.start()
    session.submit("step", lambda r: r.step(2)).result(20)
    yield session
    session.close()


def _in(T_world_frame: np.ndarray, point: np.ndarray) -> np.ndarray:
    """``point`` in the frame's coordinates."""
    return (np.linalg.inv(T_world_frame) @ np.r_[point, 1.0])[:3]


def test_the_beam_runs_d_along_the_lasers_z_axis() -> None:
    T = pin.SE3(pin.rpy.rpyToMatrix(0.3, -0.7, 1.1), np.array([0.2, -0.1, 0.8])).homogeneous
    start, spot = beam_endpoints(T, 0.25)
    assert start == pytest.approx(T[:3, 3])
    assert spot == pytest.approx(T[:3, 3] + 0.25 * T[:3, 2])
    assert np.linalg.norm(spot - start) == pytest.approx(0.25)


def test_the_spots_lie_on_the_table_and_on_the_barrel(laser_session: Session) -> None:
    snapshot = laser_session.frame.snapshot
    beams = snapshot.laser_beams  # the engine's snapshot carries the beams
    assert set(beams) == {"VKC_LaserOnTable", "VKC_LaserOnBarrel"}

    start, spot = beams["VKC_LaserOnTable"]
    assert start == pytest.approx(snapshot.frame_poses["laser_left"][:3, 3])
    on_table = _in(snapshot.frame_poses["table_top"], spot)
    assert on_table[2] == pytest.approx(0.0, abs=1e-6)  # on the table's plane
    x, y = snapshot.features["VKC_LaserOnTable"][:2]
    assert on_table[:2] == pytest.approx([x, y], abs=1e-6)  # at the spot coordinates
    assert np.linalg.norm(spot - start) == pytest.approx(
        snapshot.features["VKC_LaserOnTable"][5], abs=1e-9
    )

    start, spot = beams["VKC_LaserOnBarrel"]
    on_barrel = _in(snapshot.frame_poses["barrel_axis"], spot)
    assert np.hypot(on_barrel[0], on_barrel[1]) == pytest.approx(BARREL_RADIUS, abs=1e-6)
    theta, h = snapshot.features["VKC_LaserOnBarrel"][:2]
    assert np.arctan2(on_barrel[1], on_barrel[0]) == pytest.approx(theta, abs=1e-6)
    assert on_barrel[2] == pytest.approx(h, abs=1e-6)


def test_the_desired_spot_substitutes_the_tracked_coordinates(laser_session: Session) -> None:
    laser_session.submit("step", lambda r: r.step(300)).result(30)
    snapshot = laser_session.frame.snapshot
    tasks = {t.name: t for t in snapshot.tasks}
    table = tasks["CC_LaserOnTable"]
    assert set(table.outputs) == {"x", "y"}
    T_top = snapshot.frame_poses["table_top"]
    wanted = dict(zip(table.outputs, table.yd, strict=True))
    # the desired spot: on the table plane at (xd, yd), not where the spot is now
    desired = snapshot.desired_points["CC_LaserOnTable"]
    assert _in(T_top, desired) == pytest.approx([wanted["x"], wanted["y"], 0.0], abs=1e-9)
    assert snapshot.traced_points["CC_LaserOnTable"] == pytest.approx(
        snapshot.laser_beams["VKC_LaserOnTable"][1])

    barrel = tasks["CC_LaserOnBarrel"]
    wanted = dict(zip(barrel.outputs, barrel.yd, strict=True))
    T_axis = snapshot.frame_poses["barrel_axis"]
    desired = snapshot.desired_points["CC_LaserOnBarrel"]
    expected = [BARREL_RADIUS * np.cos(wanted["theta"]), BARREL_RADIUS * np.sin(wanted["theta"]),
                wanted["h"]]
    assert _in(T_axis, desired) == pytest.approx(expected, abs=1e-9)
    # CCs on the beam length only (ranges) and joint postures are not traced
    assert "CC_TableDistance" not in snapshot.desired_points
    assert "CC_PostureLeft" not in snapshot.traced_points


def test_the_mirror_draws_laser_tracing_beams_and_desired_spots(laser_session: Session) -> None:
    view = SceneMirror(laser_session, port=free_port(), meshes=False)
    view.start()
    try:
        wait_for(lambda: len(view.update_times_s) > 2)
        assert {"/vkcs/VKC_LaserOnTable", "/vkcs/VKC_LaserOnBarrel"} <= set(view.handles)
        laser_session.submit("start", lambda r: r.start()).result(20)
        wait_for(lambda: len(view.desired.get("CC_LaserOnTable", ())) >= 3, timeout=20)
        laser_session.submit("stop", lambda r: r.stop()).result(20)
        # the beam ends at the spot, on the table: not at the table-top frame's origin
        snapshot = laser_session.frame.snapshot
        wait_for(lambda: view.drawings.sent.get("/vkcs/VKC_LaserOnTable") is not None)
        T_top = snapshot.frame_poses["table_top"]

        def beam_at_spot() -> bool:
            start, end = np.asarray(view.handles["/vkcs/VKC_LaserOnTable"].points)[0]
            spot = _in(T_top, end.astype(float))
            now = laser_session.frame.snapshot
            x, y = now.features["VKC_LaserOnTable"][:2]
            laser = now.frame_poses["laser_left"][:3, 3]
            return bool(np.allclose(spot, [x, y, 0.0], atol=1e-4)
                        and np.allclose(start, laser, atol=1e-4))

        wait_for(beam_at_spot)
        # the desired path of the table's spot lies on the table (the circle's points)
        for point in view.desired["CC_LaserOnTable"]:
            assert _in(T_top, point)[2] == pytest.approx(0.0, abs=1e-6)
        for point in view.traces["CC_LaserOnTable"]:
            assert _in(T_top, point)[2] == pytest.approx(0.0, abs=1e-4)
        # CCs on the beam length only (ranges) and joint postures get no trace
        assert "CC_TableDistance" not in view.traces
        assert "CC_PostureLeft" not in view.traces
    finally:
        view.close()
