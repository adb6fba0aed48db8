"""``GET /api/teaching/tick``: the last tick seen from a task, against the engine."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from fastapi.testclient import TestClient

from studio.introspection import inspect_tick
from studio.project.io import build_application, load_project


def engine_after(project_dir: Path, ticks: int, task: str):  # type: ignore[no-untyped-def]
    """The same project built and ticked in this process: the engine's own report."""
    app = build_application(load_project(project_dir), project_dir)
    for _ in range(ticks):
        app.tick()
    return inspect_tick(app, task)


def test_no_tick_yet_is_a_conflict(client: TestClient) -> None:
    response = client.get("/api/teaching/tick", params={"task": "CC_TraceLine"})
    assert response.status_code == 409
    error = response.json()["error"]
    assert error["code"] == "conflict" and "step one tick" in error["message"]


def test_three_steps_match_the_engine(client: TestClient, project_dir: Path) -> None:
    for _ in range(3):
        assert client.post("/api/run/step", json={"count": 1}).json()["state"] == "paused"
    response = client.get("/api/teaching/tick", params={"task": "CC_TraceLine"})
    assert response.status_code == 200, response.text
    body = response.json()
    assert body["tick"] == 2 and body["steps"] == 3 and not body["stale"]
    assert body["state"] == "paused" and body["solver"] == "wdls"
    assert body["tasks"] == ["CC_TraceLine"]
    task = body["task"]
    assert task["feature_names"] == ["x", "y", "z", "rx", "ry", "rz"]
    assert task["Jf_rows"] == ["vx", "vy", "vz", "wx", "wy", "wz"]
    assert len(task["A"]) == 6 and len(task["A"][0]) == 7
    engine = engine_after(project_dir, 3, "CC_TraceLine")
    np.testing.assert_allclose(task["chi_f"], engine.task.chi_f, atol=1e-12)
    np.testing.assert_allclose(task["y"], engine.task.y, atol=1e-12)
    np.testing.assert_allclose(task["yd"], engine.task.yd, atol=1e-12)
    np.testing.assert_allclose(task["ydot_desired"], engine.task.ydot_desired, atol=1e-10)
    np.testing.assert_allclose(task["A"], engine.task.A, atol=1e-10)
    np.testing.assert_allclose(task["Jf"], engine.task.Jf, atol=1e-12)
    np.testing.assert_allclose(body["qdot"], engine.qdot, atol=1e-10)
    assert len(body["levels"]) == 1
    np.testing.assert_allclose(body["levels"][0]["delta_qdot"], body["qdot"], atol=1e-12)
    assert body["sum_error"] < 1e-9
    assert task["closure"]["residual"] < 1e-9
    assert body["closures"]["VKC_TraceLine"] == task["closure"]
    # no range outputs and WDLS: no bounds, open inequality bounds are null in the JSON
    assert body["bounds"] is None
    assert body["levels"][0]["ydot_min"] == [None] * 6
    # the default task is the first CC
    assert client.get("/api/teaching/tick").json()["task"]["name"] == "CC_TraceLine"


def test_unknown_task_and_running_session_are_refused(client: TestClient) -> None:
    client.post("/api/run/step", json={"count": 1})
    response = client.get("/api/teaching/tick", params={"task": "CC_Nope"})
    assert response.status_code == 404
    error = response.json()["error"]
    assert error["path"] == "query.task" and "CC_TraceLine" in error["message"]
    assert client.post("/api/run/start").status_code == 200
    try:
        running = client.get("/api/teaching/tick", params={"task": "CC_TraceLine"})
        assert running.status_code == 409
        assert "pause it" in running.json()["error"]["message"]
    finally:
        client.post("/api/run/pause")
    paused = client.get("/api/teaching/tick", params={"task": "CC_TraceLine"})
    assert paused.status_code == 200
    assert paused.json()["tick"] == paused.json()["steps"] - 1
