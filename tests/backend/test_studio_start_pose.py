"""The routes of the studio's start pose and segment picking (``backend.routes.start_pose``):
a model's links without a session, the reachability check of a draft's start pose; and the
live stream's units of each output (``backend.live``)."""

from __future__ import annotations

import copy
from typing import Any

from fastapi.testclient import TestClient

from backend.live import hello_message
from backend.session import Session


def test_links_of_a_robot_model_not_running(client: TestClient) -> None:
    ur5 = client.get("/api/studio/links", params={"kind": "robot", "model": "ur5"}).json()
    assert "tool0" in ur5["links"] and "wrist_3_link" in ur5["links"]
    assert not [link for link in ur5["links"] if "joint" in link]  # links only
    assert ur5["joints"][0] == "shoulder_pan_joint" and len(ur5["joints"]) == 6
    assert len(ur5["lower"]) == len(ur5["upper"]) == len(ur5["home"]) == 6
    table = client.get("/api/studio/links", params={"kind": "object", "model": "table"}).json()
    assert table["links"] == ["base", "top"] and table["joints"] == []


def test_links_of_an_unknown_model_are_refused(client: TestClient) -> None:
    answer = client.get("/api/studio/links", params={"kind": "object", "model": "teapot"})
    assert answer.status_code == 404 and "teapot" in answer.json()["error"]["message"]
    answer = client.get("/api/studio/links", params={"kind": "robot", "model": "no_such_bot"})
    assert answer.status_code == 404


def _reach(client: TestClient, project: dict[str, Any]) -> dict[str, Any]:
    answer = client.post("/api/studio/reach", json={"project": project, "seconds": 1.5})
    assert answer.status_code == 200, answer.text
    return dict(answer.json())


def test_reach_check_of_the_start_pose(client: TestClient, session: Session) -> None:
    steps = session.frame.snapshot.steps
    draft = client.get("/api/studio/saved").json()
    ok = _reach(client, draft)
    assert ok["reachable"] and ok["outside_limits"] == []
    line = next(t for t in ok["tasks"] if t["name"] == "CC_TraceLine")
    assert line["active"] and line["reached"] and line["end"]["m"] < 0.005
    # the line moved 3 m away from the robot: out of reach, the error stays large
    far = copy.deepcopy(draft)
    table = next(o for o in far["objects"] if o["name"] == "Table")
    table.setdefault("base", {})["xyz"] = [3.5, 0.0, 0.4]
    out = _reach(client, far)
    assert not out["reachable"]
    line = next(t for t in out["tasks"] if t["name"] == "CC_TraceLine")
    assert not line["reached"] and line["end"]["m"] > 1.0
    # a start pose outside the joint limits is named
    bent = copy.deepcopy(draft)
    robot = bent["robots"][0]
    q = client.get("/api/studio/bodies").json()["Robot"]["home"]
    q[3] = 1.0  # panda_joint4 must be negative
    robot["q"] = q
    bad = _reach(client, bent)
    assert bad["outside_limits"] == ["Robot.panda_joint4"] and not bad["reachable"]
    # the session was not touched
    assert session.frame.snapshot.steps == steps


def test_reach_of_a_draft_that_does_not_build(client: TestClient) -> None:
    draft = client.get("/api/studio/saved").json()
    draft["object_frames"][0]["segment"] = "no_such_link"
    answer = client.post("/api/studio/reach", json={"project": draft})
    assert answer.status_code == 422 and "no_such_link" in answer.json()["error"]["message"]


def test_hello_gives_the_unit_of_each_output(session: Session) -> None:
    hello = hello_message(session, session.frame)
    outputs = hello["tasks"]["CC_TraceLine"]
    units = hello["units"]["CC_TraceLine"]
    assert len(units) == len(outputs)
    assert {o: u for o, u in zip(outputs, units, strict=True)} == {
        o: ("rad" if o.startswith("r") else "m") for o in outputs}
    assert hello["joint_units"] == ["rad"] * 7
