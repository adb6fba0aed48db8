"""The collision pairs in the studio: the snapshot's closest points drawn as segments
coloured by margin, and GET /api/collisions (distances and the links with geometry)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
from backend_helpers import wait_for
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.server import free_port
from backend.session import Session
from backend.viewer import SceneMirror
from backend.viewer_collisions import margin_colour, segment_arrays
from studio.collision.constraints import ClosestPoints

AVOID = Path(__file__).resolve().parents[2] / "projects" / "avoid_obstacle"


def test_margin_colours_run_from_red_to_green() -> None:
    assert margin_colour(-0.2) == (255, 0, 0)
    assert margin_colour(0.0) == (255, 0, 0)
    assert margin_colour(0.5) == (255, 255, 0)
    assert margin_colour(1.0) == (0, 255, 0)
    assert margin_colour(0.25) == (255, 128, 0)
    points = [ClosestPoints("a", np.array([0.0, 0, 0]), np.array([0.1, 0, 0]), 0.1, 1.0)]
    segments, colours = segment_arrays(points)
    assert segments.shape == (1, 2, 3) and colours.shape == (1, 2, 3)
    np.testing.assert_allclose(segments[0, 1], [0.1, 0, 0])
    assert tuple(colours[0, 0]) == (0, 255, 0)


def test_pairs_inside_their_influence_distance_are_drawn_and_served(tmp_path: Path) -> None:
    target = tmp_path / "avoid_obstacle"
    shutil.copytree(AVOID, target)
    session = Session.open(target)
    with TestClient(create_app(session)) as client:
        state = client.get("/api/collisions").json()
        assert [p["name"] for p in state["pairs"]] == [
            "hand_box", "forearm_box", "elbow_box", "hand_self"]
        assert "panda_hand" in state["links"]["Robot"]
        assert state["links"]["Obstacle"] == ["base"]
        view = SceneMirror(session, port=free_port(), meshes=False)
        view.start()
        try:
            wait_for(lambda: len(view.update_times_s) > 1)
            session.submit("pause", lambda r: r.pause()).result(20)
            for _ in range(40):  # until the box is inside some pair's d_i (about 11 s)
                session.submit("step", lambda r: r.step(250)).result(120)
                if session.frame.snapshot.collisions:
                    break
            snapshot = session.frame.snapshot
            assert snapshot.collisions
            for item in snapshot.collisions:
                assert abs(np.linalg.norm(item.p2 - item.p1) - abs(item.distance)) < 1e-6
                assert item.margin < 1.0
            wait_for(lambda: view.collisions.count == len(session.frame.snapshot.collisions))
            assert view.collisions.handle is not None
            pairs = client.get("/api/collisions").json()["pairs"]
            served = {p["name"]: p["distance"] for p in pairs}
            near = {item.pair for item in session.frame.snapshot.collisions}
            for name in near:
                assert served[name] is not None and served[name] < 0.1
        finally:
            view.close()
    session.close()
