"""A session whose project has skills: events move the FSMs, the stream shows them."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from backend_helpers import TWO_STEPS_COMPOSITE, fsm_of_stream
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.session import Session
from studio.project.io import load_project


@pytest.fixture
def skilled(project_dir: Path) -> Iterator[TestClient]:
    (project_dir / "skills").mkdir()
    (project_dir / "skills" / "composite_task.yaml").write_text(TWO_STEPS_COMPOSITE)
    with TestClient(create_app(Session.open(project_dir))) as client:
        yield client



def test_an_event_moves_the_fsm(skilled: TestClient) -> None:
    assert "e_next" in skilled.get("/api/skills").json()["events"]
    skilled.post("/api/run/step", json={"count": 5})
    assert "itasc:Tracing" in fsm_of_stream(skilled)
    assert skilled.post("/api/events", json={"name": "e_next"}).status_code == 202
    skilled.post("/api/run/step")
    states = fsm_of_stream(skilled)
    assert "itasc:Holding" in states and "itasc:Tracing" not in states
    assert skilled.get("/api/skills").json()["active_states"] == states


def test_reserved_events_are_refused(skilled: TestClient) -> None:
    answer = skilled.post("/api/events", json={"name": "e_done"})
    assert answer.status_code == 422 and answer.json()["error"]["path"] == "name"
    assert skilled.get("/api/events").json() == []


def test_reset_restarts_the_fsms(skilled: TestClient) -> None:
    skilled.post("/api/run/step")
    skilled.post("/api/events", json={"name": "e_next"})
    skilled.post("/api/run/step")
    skilled.post("/api/run/reset")
    skilled.post("/api/run/step")
    assert "itasc:Tracing" in fsm_of_stream(skilled)


def test_a_project_without_skills(client: TestClient) -> None:
    assert client.get("/api/skills").json() == {
        "present": False, "active_states": [], "events": [], "off": None, "problems": []
    }


def test_invalid_skill_files_are_refused_headless(project_dir: Path) -> None:
    """``itasc-studio run``/``validate`` load the project strictly: a CI must fail."""
    from studio.cli import main

    (project_dir / "skills").mkdir()
    (project_dir / "skills" / "composite_task.yaml").write_text("format: 1\nkind: nonsense\n")
    with pytest.raises(ValueError):
        load_project(project_dir)
    assert main(["validate", str(project_dir)]) != 0
    # the studio opens it all the same, with its skills off
    session = Session.open(project_dir)
    assert session.skills_off is not None and session.runner.skills is None
