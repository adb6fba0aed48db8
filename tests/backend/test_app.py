"""The REST API and the live WebSocket through FastAPI's test client."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import yaml
from backend_helpers import wait_for
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from backend.session import Session


def error_of(response: Any) -> dict[str, Any]:
    body = response.json()
    assert set(body) == {"error"}, body
    assert {"code", "message", "path"} <= set(body["error"])
    return dict(body["error"])


def next_frame(ws: Any) -> dict[str, Any]:
    while True:
        message = json.loads(ws.receive_text())
        if message["type"] == "frame":
            return dict(message)


# ------------------------------------------------------------------------------ fixed points
def test_health_and_openapi_fixed_points(client: TestClient) -> None:
    health = client.get("/api/health").json()
    assert health["status"] == "ok" and health["project"] == "trace_line"
    paths = client.get("/openapi.json").json()["paths"]
    for path in ("/api/health", "/api/run/start", "/api/run/stop", "/api/events"):
        assert path in paths
    assert "iTaSC Studio" in client.get("/").text


def test_start_stop_pause_step_reset(client: TestClient) -> None:
    assert client.post("/api/run/start").json()["state"] == "running"
    wait_for(lambda: client.get("/api/run").json()["steps"] > 50)
    assert client.post("/api/run/pause").json()["state"] == "paused"
    stepped = client.post("/api/run/step", json={"count": 3}).json()
    assert stepped["state"] == "paused"
    before = client.get("/api/run").json()["steps"]
    assert client.post("/api/run/step").json()["steps"] == before + 1
    stopped = client.post("/api/run/stop").json()
    assert stopped["state"] == "idle" and stopped["stats"]["ticks"] > 50
    reset = client.post("/api/run/reset").json()
    assert reset["state"] == "idle" and reset["steps"] == 0 and reset["stats"]["ticks"] == 0


def test_events_are_logged_and_streamed(client: TestClient) -> None:
    answer = client.post("/api/events", json={"name": "e_start"})
    assert answer.status_code == 202 and answer.json()["name"] == "e_start"
    assert [e["name"] for e in client.get("/api/events").json()] == ["e_start"]
    with client.websocket_connect("/api/live?rate=60") as ws:
        hello = json.loads(ws.receive_text())
        assert hello["type"] == "hello" and len(hello["joints"]) == 7
        frame = next_frame(ws)
        assert [e["name"] for e in frame["events"]] == ["e_start"]
        assert frame["fsm"] == []


def test_stream_frame_content(client: TestClient) -> None:
    client.post("/api/run/step", json={"count": 2})
    with client.websocket_connect("/api/live") as ws:
        frame = next_frame(ws)
    assert frame["steps"] == 2 and len(frame["q"]) == 7 and len(frame["qdot"]) == 7
    task = frame["tasks"]["CC_TraceLine"]
    assert set(task) >= {"y", "yd", "e", "w", "kp"} and len(task["y"]) == 6
    assert len(frame["features"]["VKC_TraceLine"]) == 6
    assert set(frame["stats"]) >= {"ticks", "late", "worst_lateness_ms"}


@pytest.mark.parametrize("rate", ["0", "500", "fast"])
def test_stream_rate_out_of_range_is_refused(client: TestClient, rate: str) -> None:
    with pytest.raises(WebSocketDisconnect) as refused, \
            client.websocket_connect(f"/api/live?rate={rate}") as ws:
        ws.receive_text()
    assert refused.value.code == 1008


# ---------------------------------------------------------------------------------- errors
def test_errors_have_the_common_format(client: TestClient) -> None:
    missing = client.get("/api/tasks/CC_Nope")
    assert missing.status_code == 404 and error_of(missing)["code"] == "not_found"
    invalid = client.post("/api/events", json={"name": ""})
    assert invalid.status_code == 422 and error_of(invalid)["path"] == "body.name"
    json_header = {"content-type": "application/json"}
    not_json = client.post("/api/events", content=b"{", headers=json_header)
    assert not_json.status_code == 422
    assert client.get("/api/nowhere").status_code == 404
    wrong_method = client.delete("/api/health")
    assert wrong_method.status_code == 405 and error_of(wrong_method)["code"]
    bad_gain = client.patch("/api/tasks/CC_TraceLine", json={"kp": [1, 2]})
    assert bad_gain.status_code == 422 and error_of(bad_gain)["path"] == "kp"
    assert client.patch("/api/tasks/CC_TraceLine", json={"kp": -1}).status_code == 422


# --------------------------------------------------------------------------------- project
def test_project_read_schema_validate(client: TestClient) -> None:
    project = client.get("/api/project").json()
    assert project["name"] == "trace_line"
    schema = client.get("/api/project/schema").json()
    assert schema["title"] == "ProjectSpec" and "robots" in schema["properties"]
    assert client.post("/api/project/validate", json=project).json() == {
        "valid": True, "errors": []
    }
    broken = dict(project, object_frames=[])
    verdict = client.post("/api/project/validate", json=broken).json()
    assert not verdict["valid"] and verdict["errors"]
    assert not client.post("/api/project/validate", json={"nom": 1}).json()["valid"]


def test_the_solvers_come_from_the_engines_registry(
    client: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``GET /api/project/solvers`` lists :data:`studio.solvers.SOLVERS` in its order with
    what each supports; a solver added to the registry is listed with no other change."""
    import studio.solvers as solvers
    from studio.solvers.weighted_qp import WeightedQPSolver

    listed = client.get("/api/project/solvers").json()
    assert [s["name"] for s in listed] == list(solvers.SOLVERS)
    by_name = {s["name"]: s for s in listed}
    assert by_name["wdls"]["priorities"] == "strict"
    assert by_name["wdls"]["joint_velocity_bounds"] is False
    assert by_name["weighted_qp"]["priorities"] == "weighted"
    assert by_name["cascade_qp"]["inequalities"] is True
    assert by_name["cascade_qp"]["joint_velocity_bounds"] is True

    class BoxSolver(WeightedQPSolver):
        """A made-up solver that only a test registers."""

        priorities = "strict"

    monkeypatch.setitem(solvers.SOLVERS, "box_qp", BoxSolver)
    added = client.get("/api/project/solvers").json()[-1]
    assert added == {"name": "box_qp", "summary": "A made-up solver that only a test registers.",
                     "priorities": "strict", "joint_velocity_bounds": True,
                     "inequalities": True}


def test_replace_project_keeps_the_robots_where_they_are(client: TestClient) -> None:
    client.post("/api/run/step", json={"count": 50})
    q_before = client.get("/api/run").json()
    project = client.get("/api/project").json()
    project["description"] = "edited"
    assert client.put("/api/project", json=project).json()["description"] == "edited"
    with client.websocket_connect("/api/live") as ws:
        frame = next_frame(ws)
    assert frame["steps"] == q_before["steps"]
    invalid = dict(project, virtual_kinematic_chains=[])
    answer = client.put("/api/project", json=invalid)
    assert answer.status_code == 422 and error_of(answer)["code"] == "invalid_project"
    assert client.get("/api/project").json()["description"] == "edited"


def test_save_stays_inside_the_project_folder(client: TestClient, session: Session) -> None:
    client.patch("/api/tasks/CC_TraceLine", json={"kp": 12.5})
    saved = client.post("/api/project/save", json={"path": "copy.yaml"})
    assert saved.json() == {"path": "copy.yaml"}
    data = yaml.safe_load((session.project_dir / "copy.yaml").read_text())
    assert data["constraint_controllers"][0]["kp"] == 12.5
    for bad in ("../evil.yaml", "/tmp/evil.yaml", "sub/../../evil.yaml"):
        refused = client.post("/api/project/save", json={"path": bad})
        assert refused.status_code == 403, bad
        assert error_of(refused)["code"] == "forbidden"
    assert not (session.project_dir.parent / "evil.yaml").exists()
    assert client.post("/api/project/save", json={"path": "x.txt"}).status_code == 422


# ------------------------------------------------------------------------ elements, edits
def test_scene_and_live_pose_edits(client: TestClient) -> None:
    scene = client.get("/api/scene").json()
    assert [f["spec"]["name"] for f in scene["object_frames"]] == ["endEffector_robot", "top_table"]
    moved = client.put("/api/scene/objects/Table/base", json={"xyz": [0.42, 0.0, 0.0]})
    assert moved.status_code == 200
    top = client.get("/api/scene/object-frames/top_table").json()
    assert top["pose"]["xyz"] == pytest.approx([0.42, 0.0, 0.3], abs=1e-9)
    assert client.get("/api/scene/objects").json()[0]["base"]["xyz"] == [0.42, 0.0, 0.0]
    offset = client.put("/api/scene/object-frames/top_table/offset", json={"xyz": [0, 0, 0.01]})
    assert offset.status_code == 200
    top = client.get("/api/scene/object-frames/top_table").json()
    assert top["pose"]["xyz"] == pytest.approx([0.42, 0.0, 0.31], abs=1e-9)
    assert client.put("/api/scene/objects/Nope/base", json={}).status_code == 404


def test_structural_edits_of_frames_vkcs_and_tasks(client: TestClient) -> None:
    frame = {"name": "corner", "body": "Table", "segment": "top",
             "offset": {"xyz": [0.1, 0.1, 0.0]}}
    assert client.post("/api/scene/object-frames", json=frame).status_code == 201
    assert client.post("/api/scene/object-frames", json=frame).status_code == 409
    vkc = {"name": "VKC_Corner", "o1": "endEffector_robot", "o2": "corner"}
    assert client.post("/api/vkcs", json=vkc).status_code == 201
    task = {"name": "CC_Corner", "vkc": "VKC_Corner", "priority": 2, "outputs": ["z"],
            "kp": 1.0}
    assert client.post("/api/tasks", json=task).status_code == 201
    with client.websocket_connect("/api/live") as ws:
        hello = json.loads(ws.receive_text())
    assert set(hello["tasks"]) == {"CC_TraceLine", "CC_Corner"}
    in_use = client.delete("/api/vkcs/VKC_Corner")
    assert in_use.status_code == 422
    assert client.delete("/api/tasks/CC_Corner").status_code == 204
    assert client.delete("/api/vkcs/VKC_Corner").status_code == 204
    assert client.delete("/api/scene/object-frames/corner").status_code == 204
    assert [t["spec"]["name"] for t in client.get("/api/tasks").json()] == ["CC_TraceLine"]
    renamed = client.put("/api/vkcs/VKC_TraceLine", json={"name": "X", "o1": "a", "o2": "b"})
    assert renamed.status_code == 422
    assert client.get("/api/solver").json()["type"] == "wdls"
    assert client.put("/api/solver", json={"name": "Solver", "type": "wdls"}).status_code == 200


def test_trajectory_and_setpoint_edits(client: TestClient) -> None:
    faster = client.patch("/api/tasks/CC_TraceLine", json={"trajectory": {"speed": 0.2}})
    assert faster.json()["spec"]["trajectory"]["speed"] == 0.2
    bad = client.patch("/api/tasks/CC_TraceLine", json={"trajectory": {"speed": -1}})
    assert bad.status_code == 422 and error_of(bad)["path"] == "trajectory"
    hold = [0.0, 0.0, 0.05, 3.14159, 0.0, 0.0]
    fixed = client.patch("/api/tasks/CC_TraceLine", json={"setpoint": hold}).json()
    assert fixed["spec"]["trajectory"] == {"type": "setpoint", "value": hold}
    off = client.patch("/api/tasks/CC_TraceLine", json={"active": False}).json()
    assert off["spec"]["active"] is False
    client.post("/api/run/step")
    assert client.get("/api/tasks/CC_TraceLine").json()["live"]["active"] is False


def test_changing_kp_shows_in_the_streamed_error(client: TestClient) -> None:
    """With kp = 0 the robot does not move toward a new setpoint; raising kp closes it."""
    client.post("/api/run/step")
    y = client.get("/api/tasks/CC_TraceLine").json()["live"]["y"]
    target = [y[0], y[1] + 0.04, *y[2:]]
    assert client.patch("/api/tasks/CC_TraceLine", json={"kp": 0.0, "setpoint": target}).is_success
    client.post("/api/run/start")
    with client.websocket_connect("/api/live?rate=60") as ws:
        def streamed_error(after_steps: int = 0) -> float:
            frame = next_frame(ws)
            while frame["steps"] <= after_steps:
                frame = next_frame(ws)
            error = frame["tasks"]["CC_TraceLine"]["e"]
            return float(sum(e * e for e in error) ** 0.5)

        assert streamed_error(after_steps=100) == pytest.approx(0.04, abs=1e-3)
        client.patch("/api/tasks/CC_TraceLine", json={"kp": 20.0})
        wait_for(lambda: streamed_error() < 0.004, timeout=30.0)
    client.post("/api/run/stop")


# ------------------------------------------------------------------------------- faults
def test_a_fault_in_a_tick_leaves_the_server_up(client: TestClient, session: Session) -> None:
    def boom(t: float, q: Any) -> None:
        raise RuntimeError("injected fault in CC_TraceLine")

    session.submit("arm", lambda r: setattr(r.app.ccs["CC_TraceLine"], "update", boom)).result(20)
    client.post("/api/run/start")
    status = wait_for(lambda: (s := client.get("/api/run").json())["state"] == "error" and s)
    assert status["error"]["message"] == "injected fault in CC_TraceLine"
    assert status["error"]["tick"] == 0
    assert client.get("/api/health").json() == {
        "status": "ok", "version": client.get("/api/health").json()["version"],
        "project": "trace_line", "state": "error",
    }
    with client.websocket_connect("/api/live") as ws:
        frame = next_frame(ws)
    assert frame["state"] == "error" and frame["error"]["tick"] == 0
    refused = client.post("/api/run/start")
    assert refused.status_code == 409 and error_of(refused)["code"] == "conflict"
    assert client.post("/api/run/reset").json()["state"] == "idle"
    assert client.post("/api/run/step", json={"count": 5}).json()["steps"] == 5


def test_openapi_documents_examples_and_errors(client: TestClient) -> None:
    spec = client.get("/openapi.json").json()
    events = spec["paths"]["/api/events"]["post"]
    assert "422" in events["responses"]
    schemas = spec["components"]["schemas"]
    assert "ErrorResponse" in schemas and schemas["EventRequest"]["properties"]["name"]["examples"]


def test_project_dir_paths_do_not_leak(client: TestClient, session: Session) -> None:
    project = client.get("/api/project").json()
    answer = client.put("/api/project", json=dict(project, object_frames=[]))
    assert str(session.project_dir) not in error_of(answer)["message"]
    assert isinstance(session.project_dir, Path)


def test_structural_edit_while_running_resumes_the_run(client: TestClient) -> None:
    client.post("/api/run/start")
    wait_for(lambda: client.get("/api/run").json()["steps"] > 20)
    frame = {"name": "side", "body": "Table", "segment": "top"}
    assert client.post("/api/scene/object-frames", json=frame).status_code == 201
    status = client.get("/api/run").json()
    assert status["state"] == "running"
    wait_for(lambda: client.get("/api/run").json()["steps"] > status["steps"] + 20)
    moved = client.put("/api/scene/robots/Robot/base", json={"xyz": [0.0, 0.01, 0.0]})
    assert moved.status_code == 200
    assert client.get("/api/scene/robots").json()[0]["base"]["xyz"] == [0.0, 0.01, 0.0]
    client.post("/api/run/stop")


def test_a_refused_structural_edit_resumes_the_run(client: TestClient) -> None:
    client.post("/api/run/start")
    bad = {"name": "VKC_Bad", "o1": "endEffector_robot", "o2": "nowhere"}
    answer = client.post("/api/vkcs", json=bad)
    assert answer.status_code == 422 and error_of(answer)["code"] == "invalid_project"
    assert client.get("/api/run").json()["state"] == "running"
    assert [v["name"] for v in client.get("/api/vkcs").json()] == ["VKC_TraceLine"]
    client.post("/api/run/stop")


def test_save_defaults_to_project_yaml(client: TestClient, session: Session) -> None:
    assert client.post("/api/project/save").json() == {"path": "project.yaml"}
    reloaded = Session.open(session.project_dir)
    assert reloaded.spec.name == "trace_line"


def test_save_keeps_the_users_comments_and_changes_only_the_edit(
    client: TestClient, session: Session
) -> None:
    project_file = session.project_dir / "project.yaml"
    before = project_file.read_text()
    project = client.get("/api/project").json()
    project["constraint_controllers"][0]["kp"] = 25.0
    assert client.put("/api/project", json=project).status_code == 200
    assert client.post("/api/project/save").json() == {"path": "project.yaml"}
    after = project_file.read_text()
    removed = [line for line in before.splitlines() if line not in after.splitlines()]
    added = [line for line in after.splitlines() if line not in before.splitlines()]
    assert len(removed) == 1 and "kp: 10.0" in removed[0]
    assert len(added) == 1 and "kp: 25.0" in added[0] and "# [1/s]" in added[0]
    assert (session.project_dir / "project.yaml.bak").read_text() == before
    assert yaml.safe_load(after)["constraint_controllers"][0]["kp"] == 25.0
