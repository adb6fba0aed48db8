"""Structural edits of a running session (a rename, a Configure of a gain) are applied to the
running application in place: the skills' FSMs go on in the same state, and a CC or VKC
rename that the skills name continues their run under the new names."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.session import Session
from studio.skills.project import ProjectSkills

LASER_TRACING = Path(__file__).resolve().parents[2] / "projects" / "laser_tracing"
BOTH = "itasc:TraceFigureOnTableAndBarrel"


@pytest.fixture
def laser(tmp_path: Path) -> Iterator[tuple[TestClient, Session]]:
    """laser_tracing moved on to TraceFigureOnTableAndBarrel with e_next, paused."""
    target = tmp_path / "laser_tracing"
    shutil.copytree(LASER_TRACING, target, ignore=shutil.ignore_patterns("*.bak"))
    session = Session.open(target)
    with TestClient(create_app(session)) as client:
        client.post("/api/run/step", json={"count": 20})
        assert client.post("/api/events", json={"name": "e_next"}).status_code == 202
        client.post("/api/run/step", json={"count": 30})
        assert BOTH in skills_of(session).active_states()
        yield client, session


def skills_of(session: Session) -> ProjectSkills:
    skills = session.runner.skills
    assert isinstance(skills, ProjectSkills)
    return skills


def itasc_entry(session: Session) -> float:
    """When the iTaSC FSM entered its innermost active state [s]."""
    run = skills_of(session).supervisor.machine("itasc")
    return run.entered_at[id(run.chain[-1])]


def run_state(client: TestClient) -> dict[str, Any]:
    answer: dict[str, Any] = client.get("/api/run").json()
    return answer


def test_renaming_a_frame_keeps_the_skill_state(laser: tuple[TestClient, Session]) -> None:
    client, session = laser
    before = run_state(client)
    entered = itasc_entry(session)
    trace = len(skills_of(session).supervisor.trace)
    old_skills = skills_of(session)
    barrel_before = session.runner.app.ccs["CC_LaserOnBarrel"]
    weight, square = barrel_before.wy_global, barrel_before.trajectory
    t0 = barrel_before.trajectory_start_time
    assert 0.0 < weight < 1.0  # its skill's 0.5 s ramp is under way
    answer = client.post("/api/studio/rename",
                         json={"resource": "object_frames", "from": "barrel_axis",
                               "to": "barrel_centre_line"})
    assert answer.status_code == 200, answer.text
    skills = skills_of(session)
    assert skills is old_skills  # a frame rename does not touch the skills at all
    assert BOTH in skills.active_states()
    assert itasc_entry(session) == entered
    assert len(skills.supervisor.trace) == trace  # no restart recorded
    barrel = session.runner.app.ccs["CC_LaserOnBarrel"]
    assert barrel.wy_global == weight and barrel.trajectory_running
    assert barrel is barrel_before  # edited in place, not rebuilt
    # the square the skill started (a polygon generator), on its own clock
    assert barrel.trajectory is square and square is not None and square.kind == "polygon"
    assert barrel.trajectory_start_time == t0 > 0.0
    assert "CC_LaserOnBarrel" in skills.supervisor.executor.ramps
    # time continues from where it was, and the FSM still ticks on from there
    assert run_state(client)["steps"] == before["steps"]
    client.post("/api/run/step", json={"count": 10})
    after = run_state(client)
    assert after["steps"] == before["steps"] + 10 and after["time"] > before["time"]
    assert BOTH in skills.active_states() and itasc_entry(session) == entered
    assert barrel.wy_global > weight  # the ramp goes on
    client.post("/api/run/step", json={"count": 250})
    assert barrel.wy_global == 1.0 and not skills.supervisor.executor.ramps
    assert "itasc:Running" in skills.active_states()
    assert "application:Running" in skills.active_states()


def test_configuring_a_gain_edit_keeps_the_skill_state(
    laser: tuple[TestClient, Session],
) -> None:
    client, session = laser
    entered = itasc_entry(session)
    project = client.get("/api/project").json()
    for cc in project["constraint_controllers"]:
        if cc["name"] == "CC_LaserOnTable":
            cc["kp"] = 12.5
    table_before = session.runner.app.ccs["CC_LaserOnTable"]
    t0 = table_before.trajectory_start_time
    answer = client.put("/api/project", json=project)
    assert answer.status_code == 200, answer.text
    assert BOTH in skills_of(session).active_states()
    assert itasc_entry(session) == entered
    table = session.runner.app.ccs["CC_LaserOnTable"]
    assert table is not table_before
    assert list(table.kp) == [12.5, 12.5]  # the edit applies ...
    # ... and the skill's circle goes on from its own start, its weight where it was
    assert table.wy_global == table_before.wy_global > 0.0 and table.trajectory_running
    assert table.trajectory is table_before.trajectory is not None
    assert table.trajectory.kind == "circle"
    assert table.trajectory_start_time == t0
    client.post("/api/run/step", json={"count": 5})
    assert BOTH in skills_of(session).active_states()


def test_an_event_after_the_rebuild_still_moves_the_fsm(
    laser: tuple[TestClient, Session],
) -> None:
    client, session = laser
    client.post("/api/studio/rename",
                json={"resource": "object_frames", "from": "table_top", "to": "table_plane"})
    client.post("/api/events", json={"name": "e_next"})
    client.post("/api/run/step")
    states = skills_of(session).active_states()
    assert "itasc:HoldStill" in states and BOTH not in states


def test_renaming_a_cc_the_skills_name_renames_it_in_the_running_skills(
    laser: tuple[TestClient, Session],
) -> None:
    client, session = laser
    skills_folder = session.project_dir / "skills"
    table_file = skills_folder / "tasks" / "trace_on_table.yaml"
    composite_file = skills_folder / "composite_task.yaml"
    table_text, composite_text = table_file.read_text(), composite_file.read_text()
    entered = itasc_entry(session)
    answer = client.post("/api/studio/rename",
                         json={"resource": "tasks", "from": "CC_PostureLeft", "to": "CC_HoldLeft"})
    assert answer.status_code == 200, answer.text
    skills = skills_of(session)
    assert skills.carried and BOTH in skills.active_states()
    assert itasc_entry(session) == entered
    # the skill's cross-fade of the posture weight goes on under the new name
    assert "CC_HoldLeft" in skills.supervisor.executor.ramps
    assert "CC_PostureLeft" not in session.runner.app.ccs
    # the editor edits what runs: the model names the new CC
    model = client.get("/api/skills/model").json()
    assert "CC_HoldLeft" in str(model["machines"]) and "CC_PostureLeft" not in str(
        model["machines"])
    # the composite task fades the scene's posture CC (a task FSM touches only its task)
    assert composite_file.read_text() == composite_text  # the files follow only on save
    # the save preview lists the skill file's diff
    project = client.get("/api/project").json()
    preview = client.post("/api/studio/preview", json={"project": project}).json()
    assert [f["file"] for f in preview["skill_files"]] == ["skills/composite_task.yaml"]
    assert "-      - activate: {task: CC_PostureLeft, weight: 0.001, ramp: 0.5}" in (
        preview["diff"])
    assert "+      - activate: {task: CC_HoldLeft, weight: 0.001, ramp: 0.5}" in preview["diff"]
    saved = client.post("/api/studio/save", json={"project": project}).json()
    assert saved == {"path": "project.yaml", "skill_files": ["skills/composite_task.yaml"]}
    # only the name changed: comments and layout kept byte for byte
    assert composite_file.read_text() == composite_text.replace("CC_PostureLeft", "CC_HoldLeft")
    assert table_file.read_text() == table_text
    assert (skills_folder / "composite_task.yaml.bak").read_text() == composite_text
    assert session.skill_renames == {}
    # the saved project opens and runs with its renamed skills, and later edits still carry
    Session.open(session.project_dir)
    client.post("/api/studio/rename",
                json={"resource": "object_frames", "from": "table_top", "to": "table_plane"})
    assert skills_of(session).carried and BOTH in skills_of(session).active_states()


def test_renaming_a_cc_named_in_conditions_and_task_keys(
    laser: tuple[TestClient, Session],
) -> None:
    client, session = laser
    answer = client.post("/api/studio/rename",
                         json={"resource": "tasks", "from": "CC_LaserOnTable", "to": "CC_T"})
    assert answer.status_code == 200, answer.text
    assert session.skill_renames == {"CC_LaserOnTable": "CC_T"}
    client.post("/api/run/step", json={"count": 5})
    assert BOTH in skills_of(session).active_states()
    # the monitor's condition and the task file's task: follow (checked by the engine)
    project = client.get("/api/project").json()
    assert client.post("/api/project/validate", json=project).json()["valid"] is True
    preview = client.post("/api/studio/preview", json={"project": project}).json()
    assert [f["file"] for f in preview["skill_files"]] == [
        "skills/composite_task.yaml", "skills/tasks/trace_on_table.yaml"]
    assert '+    when: "error(CC_T) < 0.001 for 0.5 s"' in preview["diff"]
    assert "+task: CC_T" in preview["diff"]
    # renamed back: nothing is pending any more
    client.post("/api/studio/rename",
                json={"resource": "tasks", "from": "CC_T", "to": "CC_LaserOnTable"})
    assert session.skill_renames == {}
    assert BOTH in skills_of(session).active_states() and skills_of(session).carried


def test_changed_skill_files_start_afresh(laser: tuple[TestClient, Session]) -> None:
    client, session = laser
    composite = session.project_dir / "skills" / "composite_task.yaml"
    composite.write_text(composite.read_text().replace("after: 6.0", "after: 7.0"))
    client.post("/api/studio/rename",
                json={"resource": "object_frames", "from": "table_top", "to": "table_plane"})
    assert BOTH in skills_of(session).active_states()  # an edit does not read the files
    assert client.portal is not None
    client.portal.call(session.reload_skills)  # what the skill editor's save does
    skills = skills_of(session)
    assert not skills.carried
    client.post("/api/run/step")
    assert "itasc:TraceFigureOnTable" in skills.active_states()
