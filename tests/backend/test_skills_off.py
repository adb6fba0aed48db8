"""A project whose skill files fail the engine's checks opens with its skills off; fixing
them in the skill editor (PUT /api/skills/model) turns them on."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from backend_helpers import TWO_STEPS_COMPOSITE, fsm_of_stream
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.session import Session

#: A composite task whose transition names a state that does not exist (line 10).
BROKEN = TWO_STEPS_COMPOSITE.replace("target: Holding", "target: Holdin")


@pytest.fixture
def broken(project_dir: Path) -> Path:
    (project_dir / "skills").mkdir()
    (project_dir / "skills" / "composite_task.yaml").write_text(BROKEN)
    return project_dir


@pytest.fixture
def broken_client(broken: Path) -> Iterator[TestClient]:
    with TestClient(create_app(Session.open(broken))) as client:
        yield client



def fixed_model(client: TestClient) -> dict[str, Any]:
    """The editor's model of the skill files with the wrong target corrected."""
    document = client.get("/api/skills/model").json()
    machines = document["machines"]
    (composite,) = [m for m in machines if m["kind"] == "composite_task"]
    (tracing,) = [s for s in composite["states"] if s["name"] == "Tracing"]
    assert tracing["transitions"][0]["target"] == "Holdin"
    tracing["transitions"][0]["target"] = "Holding"
    return {"machines": machines}


def test_broken_skills_open_with_skills_off(broken_client: TestClient) -> None:
    status = broken_client.get("/api/skills").json()
    assert status["present"] is False
    assert status["off"] == "skills off: 2 problems in skills/composite_task.yaml"
    assert len(status["problems"]) == 2
    assert any(p.startswith("skills/composite_task.yaml:10:") and "'Holdin'" in p
               for p in status["problems"])
    assert any("'Holding' is unreachable" in p for p in status["problems"])
    # the skill editor lists them too, on the machine's file
    issues = broken_client.get("/api/skills/model").json()["issues"]
    assert {(i["element"]["machine"], i["line"]) for i in issues} >= {
        ("composite_task.yaml", 10)}
    # the tasks run without a supervisor: time goes on, no FSM state
    broken_client.post("/api/run/step", json={"count": 5})
    assert broken_client.get("/api/run").json()["steps"] == 5
    assert fsm_of_stream(broken_client) == []


def test_fixing_the_skills_in_the_editor_turns_them_on(broken_client: TestClient) -> None:
    answer = broken_client.put("/api/skills/model", json=fixed_model(broken_client))
    assert answer.status_code == 200, answer.text
    assert answer.json()["reloaded"] is True
    status = broken_client.get("/api/skills").json()
    assert status["present"] is True and status["off"] is None and status["problems"] == []
    assert broken_client.get("/api/skills/model").json()["issues"] == []
    broken_client.post("/api/run/step", json={"count": 3})
    assert "itasc:Tracing" in fsm_of_stream(broken_client)
    assert broken_client.post("/api/events", json={"name": "e_next"}).status_code == 202
    broken_client.post("/api/run/step")
    states = fsm_of_stream(broken_client)
    assert "itasc:Holding" in states and "itasc:Tracing" not in states


def test_a_structural_edit_keeps_working_while_the_skills_are_off(
    broken_client: TestClient,
) -> None:
    frames = broken_client.get("/api/project").json()["object_frames"]
    old = frames[0]["name"]
    answer = broken_client.post("/api/studio/rename",
                                json={"resource": "object_frames", "from": old, "to": "F_new"})
    assert answer.status_code == 200, answer.text
    assert broken_client.get("/api/skills").json()["off"] is not None
    broken_client.post("/api/run/reset")
    assert len(broken_client.get("/api/skills").json()["problems"]) == 2


def test_switching_to_a_project_with_broken_skills(
    client: TestClient, broken: Path, tmp_path: Path
) -> None:
    # the client's session has the projects root tmp_path; make a second, broken project
    other = tmp_path / "broken_copy"
    shutil.copytree(broken, other)
    answer = client.post("/api/studio/open", json={"path": "broken_copy"})
    assert answer.status_code == 200, answer.text
    status = client.get("/api/skills").json()
    assert status["off"] == "skills off: 2 problems in skills/composite_task.yaml"
    assert client.put("/api/skills/model", json=fixed_model(client)).status_code == 200
    client.post("/api/run/step")
    assert "itasc:Tracing" in fsm_of_stream(client)


def test_a_broken_project_file_is_still_refused(project_dir: Path) -> None:
    """Only problems of the skill files degrade gracefully; the project file's do not."""
    (project_dir / "skills").mkdir()
    (project_dir / "skills" / "composite_task.yaml").write_text(BROKEN)
    text = (project_dir / "project.yaml").read_text()
    (project_dir / "project.yaml").write_text(text.replace("kp:", "kp_typo:", 1))
    with pytest.raises(ValueError):
        Session.open(project_dir)
