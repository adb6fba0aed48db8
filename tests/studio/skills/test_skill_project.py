"""A project's skills: finding and loading them, ProjectSkills, standing still, emergencies."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import run_until

from studio.project.io import open_project
from studio.skills import (
    Activate,
    RecordingContext,
    Send,
    SkillError,
    SkillFileError,
    StateMachine,
    Supervisor,
)
from studio.skills.project import (
    ProjectSkills,
    check_project_skills,
    has_skills,
    load_project_skills,
    skills_dir,
    stand_still,
)

REPOSITORY = Path(__file__).resolve().parents[3]
LASER = REPOSITORY / "projects" / "laser_tracing"
TRACE_LINE = REPOSITORY / "projects" / "trace_line"


@pytest.fixture(scope="module")
def trace_line_app():  # type: ignore[no-untyped-def]
    return open_project(TRACE_LINE)


def test_skills_dir_and_has_skills(tmp_path: Path) -> None:
    assert skills_dir(LASER) == LASER / "skills"
    assert skills_dir(LASER / "project.yaml") == LASER / "skills"
    assert skills_dir(tmp_path, "behaviour") == tmp_path / "behaviour"
    assert has_skills(LASER / "skills")
    assert not has_skills(tmp_path)
    (tmp_path / "tasks").mkdir()
    assert not has_skills(tmp_path)
    (tmp_path / "tasks" / "a.yaml").write_text("format: 1\n")
    assert has_skills(tmp_path)


def test_a_project_without_skills_has_no_supervisor(tmp_path: Path, trace_line_app) -> None:  # type: ignore[no-untyped-def]
    assert load_project_skills(TRACE_LINE, trace_line_app) is None
    (tmp_path / "skills").mkdir()  # an empty folder is no skills either
    assert load_project_skills(tmp_path, trace_line_app) is None
    assert check_project_skills(tmp_path, trace_line_app) == []


def test_a_skills_file_instead_of_a_folder_is_an_error(tmp_path: Path, trace_line_app) -> None:  # type: ignore[no-untyped-def]
    (tmp_path / "skills").write_text("not a folder")
    with pytest.raises(SkillFileError, match="not a folder"):
        load_project_skills(tmp_path, trace_line_app)


def test_the_laser_skills_load_and_name_the_projects_tasks() -> None:
    app = open_project(LASER)
    supervisor = load_project_skills(LASER, app)
    assert isinstance(supervisor, Supervisor)
    assert set(supervisor.machines) == {"application", "itasc", "TraceOnBarrel", "TraceOnTable"}
    assert check_project_skills(LASER, app) == []


def test_skills_are_checked_against_the_application(tmp_path: Path) -> None:
    project = tmp_path / "laser"
    shutil.copytree(LASER, project)
    composite = project / "skills" / "composite_task.yaml"
    composite.write_text(
        composite.read_text().replace("error(CC_LaserOnTable)", "error(CC_LaserOnTabel)")
    )
    app = open_project(LASER)  # the same names (the broken copy would not load)
    with pytest.raises(SkillFileError) as raised:
        load_project_skills(project, app)
    (issue,) = raised.value.issues
    assert issue.pos is not None and Path(issue.pos.file) == composite
    line = next(i for i, text in enumerate(composite.read_text().splitlines(), 1)
                if "CC_LaserOnTabel" in text)
    assert issue.pos.line == line
    assert "CC_LaserOnTabel" in issue.message
    assert f"{composite}:{line}:" in str(raised.value)
    assert [str(i) for i in check_project_skills(project, app)] == [str(issue)]
    # the skills folder can be named (project.yaml's skills:)
    shutil.move(project / "skills", project / "behaviour")
    assert load_project_skills(project, app) is None
    with pytest.raises(SkillFileError):
        load_project_skills(project, app, folder="behaviour")


def test_project_skills_drive_the_application_tick_by_tick() -> None:
    app = open_project(LASER)
    supervisor = load_project_skills(LASER, app)
    assert supervisor is not None
    session = ProjectSkills(app, supervisor)
    assert "e_next" in session.known_events
    session.start()
    assert supervisor.running
    assert "itasc:TraceFigureOnTable" in session.active_states()
    assert "TraceOnTable:TraceCircleOnTable" in session.active_states()
    session.post_event("e_next", "test")
    qdot = session.tick()
    assert qdot.shape == (14,)
    assert app.steps == 1
    assert "itasc:TraceFigureOnTableAndBarrel" in session.active_states()
    assert "TraceOnBarrel:TraceSquareOnBarrel" in session.active_states()
    with pytest.raises(SkillError, match="e_done"):
        session.post_event("e_done")
    session.stop()
    assert supervisor.active_states()["application"] == ["Stopped"]
    session.stop()  # stopping twice is harmless
    # the iTaSC FSM is not Running any more: a tick only lets time pass
    assert app.robots is not None
    q = app.robots.q.copy()
    session.tick()
    assert app.steps == 2 and np.array_equal(app.robots.q, q)
    report = session.report()
    assert report["fsm_trace"] and report["events"]


def test_stand_still_lets_time_pass(trace_line_app) -> None:  # type: ignore[no-untyped-def]
    app = trace_line_app
    app.tick()
    assert app.robots is not None
    q = app.robots.q.copy()
    steps = app.steps
    qdot = stand_still(app)
    assert np.all(qdot == 0) and np.all(app.robots.qdot == 0)
    assert np.array_equal(app.robots.q, q)
    assert app.steps == steps + 1 and app.time == pytest.approx(app.steps * app.dt)
    assert all(np.all(v.feature_velocities == 0) for v in app.vkcs.values())


def test_an_emergency_cancels_running_ramps(ctx: RecordingContext) -> None:
    composite = StateMachine("c")
    composite.state("S", entry=[Activate("CC_other", ramp=1.0), Send("e_x")])
    task = StateMachine("T", task="CC_mine")
    waiting = task.state("Waiting")
    waiting.on("e_x", "On")
    task.state("On", entry=[Activate(ramp=1.0)])
    supervisor = Supervisor(ctx, composite, [task])
    supervisor.configure()
    supervisor.start()
    run_until(supervisor, ctx, 0.2)
    assert 0 < ctx.weights["CC_other"] < 0.3 and 0 < ctx.weights["CC_mine"] < 0.3
    ctx.weights["CC_other"] = 0.0  # what ApplicationContext's emergency does to every task
    supervisor.emergency()
    assert supervisor.in_emergency
    assert ctx.weights["CC_mine"] == 0.0
    run_until(supervisor, ctx, 2.0)
    assert ctx.weights == {"CC_other": 0.0, "CC_mine": 0.0}
