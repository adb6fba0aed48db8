"""The skill editor's API on a copy of laser_tracing: the model, the engine's catalogue,
validation with elements, and a save that keeps comments and reloads the session's skills."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.session import Session
from studio.skills.actions import ACTION_KINDS

LASER_TRACING = Path(__file__).resolve().parents[2] / "projects" / "laser_tracing"


@pytest.fixture
def laser_dir(tmp_path: Path) -> Path:
    target = tmp_path / "laser_tracing"
    shutil.copytree(LASER_TRACING, target)
    return target


@pytest.fixture
def laser(laser_dir: Path) -> Iterator[TestClient]:
    with TestClient(create_app(Session.open(laser_dir))) as client:
        yield client


def composite(machines: list[dict[str, Any]]) -> dict[str, Any]:
    return next(m for m in machines if m["kind"] == "composite_task")


def state(machine: dict[str, Any], name: str) -> dict[str, Any]:
    return next(s for s in machine["states"] if s["name"] == name)


def active_states(client: TestClient) -> list[str]:
    return list(client.get("/api/skills").json()["active_states"])


def test_the_model_of_the_skill_files(laser: TestClient) -> None:
    answer = laser.get("/api/skills/model")
    assert answer.status_code == 200
    body = answer.json()
    assert body["folder"] == "skills" and body["issues"] == []
    assert [m["file"] for m in body["machines"]] == [
        "composite_task.yaml",
        "tasks/trace_on_barrel.yaml",
        "tasks/trace_on_table.yaml",
    ]
    first = state(composite(body["machines"]), "TraceFigureOnTable")
    assert first["entry"] == [
        {"action": "send", "args": {"event": "e_traceCircleOnTable"}},
        {"action": "activate", "args": {"task": "CC_PostureLeft", "weight": 0.001, "ramp": 0.5}},
    ]
    assert first["transitions"][0]["after"] == 6.0
    assert composite(body["machines"])["monitors"][0]["raise"] == "e_circleOnTrack"


def test_the_catalogue_comes_from_the_engine_and_the_application(laser: TestClient) -> None:
    catalogue = laser.get("/api/skills/catalogue").json()
    assert [a["name"] for a in catalogue["actions"]] == list(ACTION_KINDS)
    assert catalogue["tasks"]["CC_LaserOnTable"] == ["x", "y"]
    assert "VKC_Table.d" in catalogue["features"] or any(
        f.endswith(".d") for f in catalogue["features"]
    )
    assert set(catalogue["trajectories"]) >= {"circle", "polygon", "setpoint"}
    assert [m["name"] for m in catalogue["lifecycle"]] == ["application", "itasc"]
    events = catalogue["events"]
    assert events["external"] == ["e_next"]
    assert set(events["per_task"]) == {"TraceOnBarrel", "TraceOnTable"}


def test_validation_names_the_element_at_fault(laser: TestClient) -> None:
    machines = laser.get("/api/skills/model").json()["machines"]
    valid = laser.post("/api/skills/validate", json={"machines": machines}).json()
    assert valid["valid"] is True
    # the HoldStill states are intended ends (end: true): no warning
    assert valid["issues"] == []
    state(composite(machines), "TraceFigureOnTable")["transitions"][1]["event"] = "e_nobody"
    state(composite(machines), "HoldStill")["entry"].append(
        {"action": "set_setpoint", "args": {"task": "CC_LaserOnTable", "value": [1.0]}}
    )
    answer = laser.post("/api/skills/validate", json={"machines": machines}).json()
    assert answer["valid"] is False
    errors = [i for i in answer["issues"] if i["severity"] == "error"]
    assert len(errors) == 2
    by_message = {("e_nobody" in i["message"]): i for i in errors}
    assert by_message[True]["element"] == {
        "machine": "composite_task.yaml",
        "state": "TraceFigureOnTable",
        "transition": 1,
        "monitor": None,
    }
    setpoint = by_message[False]
    assert "set_setpoint needs 2 values" in setpoint["message"]
    assert setpoint["element"]["state"] == "HoldStill" and setpoint["line"] > 0
    assert "e_nobody" not in answer["events"]["known"]


def test_bad_models_are_refused_with_4xx(laser: TestClient) -> None:
    bad_file = {"machines": [{"file": "../../etc/x.yaml", "kind": "task", "name": "x"}]}
    answer = laser.post("/api/skills/validate", json=bad_file)
    assert answer.status_code == 422 and answer.json()["error"]["path"].startswith("body.")
    wrong_kind = {"machines": [{"file": "composite_task.yaml", "kind": "task", "name": "x"}]}
    answer = laser.put("/api/skills/model", json=wrong_kind)
    assert answer.status_code == 422
    assert "composite_task FSM" in answer.json()["error"]["message"]
    assert laser.put("/api/skills/model", json={"machines": []}).status_code == 422


def test_a_model_with_errors_is_not_saved(laser: TestClient, laser_dir: Path) -> None:
    path = laser_dir / "skills" / "composite_task.yaml"
    before = path.read_text()
    machines = laser.get("/api/skills/model").json()["machines"]
    state(composite(machines), "HoldStill")["transitions"] = [
        {"event": "e_nobody", "target": "HoldStill"}
    ]
    answer = laser.put("/api/skills/model", json={"machines": machines})
    assert answer.status_code == 422
    assert "nothing was saved" in answer.json()["error"]["message"]
    assert path.read_text() == before


def test_save_keeps_comments_and_reloads_the_running_skills(
    laser: TestClient, laser_dir: Path
) -> None:
    laser.post("/api/run/step", json={"count": 5})
    assert "itasc:TraceFigureOnTable" in active_states(laser)
    machines = laser.get("/api/skills/model").json()["machines"]
    main = composite(machines)
    main["initial"] = "TraceFigureOnTableAndBarrel"
    state(main, "TraceFigureOnTableAndBarrel")["transitions"][0]["after"] = 12.0
    # (the first state stays reachable: HoldStill goes back to it on e_next)
    state(main, "HoldStill")["transitions"] = [{"event": "e_next", "target": "TraceFigureOnTable"}]
    answer = laser.put("/api/skills/model", json={"machines": machines})
    assert answer.status_code == 200, answer.text
    body = answer.json()
    assert body["written"] == ["composite_task.yaml"] and body["reloaded"] is True
    text = (laser_dir / "skills" / "composite_task.yaml").read_text()
    assert text.startswith("# The composite task of the iTaSC 2.0 manual's")
    assert "# informative (in the report's events)" in text
    assert "initial: TraceFigureOnTableAndBarrel\n" in text
    assert "{after: 12.0, target: HoldStill}" in text
    assert "    transitions:\n      - {event: e_next, target: TraceFigureOnTable}\n" in text
    # the session runs the saved FSMs: they start again in the new initial state
    laser.post("/api/run/step", json={"count": 5})
    states = active_states(laser)
    assert "itasc:TraceFigureOnTableAndBarrel" in states
    assert "itasc:TraceFigureOnTable" not in states
    assert "TraceOnBarrel:TraceSquareOnBarrel" in states
    # and events still move them (live monitoring keeps working after the reload)
    assert laser.post("/api/events", json={"name": "e_next"}).status_code == 202
    laser.post("/api/run/step")
    assert "itasc:HoldStill" in active_states(laser)
    # saving the same model again writes nothing
    again = laser.put("/api/skills/model", json={"machines": body["machines"]}).json()
    assert again["written"] == [] and again["reloaded"] is False


def test_a_new_task_fsm_file(laser: TestClient, laser_dir: Path) -> None:
    machines = laser.get("/api/skills/model").json()["machines"]
    machines.append(
        {
            "file": "tasks/relax_left.yaml",
            "kind": "task",
            "name": "RelaxLeft",
            "task": "CC_PostureLeft",
            "states": [
                {"name": "Waiting", "transitions": [{"event": "e_holdStill", "target": "Relaxed"}]},
                {"name": "Relaxed", "entry": [{"action": "activate", "args": {"weight": 0.5}}]},
            ],
        }
    )
    answer = laser.put("/api/skills/model", json={"machines": machines})
    assert answer.status_code == 200, answer.text
    assert answer.json()["written"] == ["tasks/relax_left.yaml"]
    assert (laser_dir / "skills" / "tasks" / "relax_left.yaml").is_file()
    laser.post("/api/run/step", json={"count": 3})
    assert "RelaxLeft:Waiting" in active_states(laser)
