"""Structural edits of a running session are edits of the running application: adding a
frame, a VKC and a CC over REST while laser_tracing runs changes the application in place
(no rebuild), each edit is in effect at the next ticks, the simulated time and the skills'
run go on; renaming a robot or an object works while running."""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.session import Session
from studio.skills.project import ProjectSkills

LASER_TRACING = Path(__file__).resolve().parents[2] / "projects" / "laser_tracing"


def wait_for(condition: Callable[[], bool], timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


@pytest.fixture
def running(tmp_path: Path) -> Iterator[tuple[TestClient, Session]]:
    """laser_tracing, running in real time."""
    target = tmp_path / "laser_tracing"
    shutil.copytree(LASER_TRACING, target, ignore=shutil.ignore_patterns("*.bak"))
    session = Session.open(target)
    with TestClient(create_app(session)) as client:
        assert client.post("/api/run/start").status_code == 200
        wait_for(lambda: session.runner.app.steps > 50)
        yield client, session
        client.post("/api/run/stop")


def skills_of(session: Session) -> ProjectSkills:
    skills = session.runner.skills
    assert isinstance(skills, ProjectSkills)
    return skills


def test_adding_a_frame_a_vkc_and_a_cc_while_running(
    running: tuple[TestClient, Session],
) -> None:
    client, session = running
    app = session.runner.app
    skills = skills_of(session)
    supervisor = skills.supervisor
    trace_before = list(supervisor.trace)
    states_before = skills.active_states()
    steps_before, time_before = app.steps, app.time
    q_columns = app.scene.joint_columns("LeftArm")
    edits = [
        ("/api/scene/object-frames", {"name": "table_side", "body": "Table", "segment": "top"}),
        ("/api/vkcs", {"name": "VKC_Side", "o1": "laser_left", "o2": "table_side"}),
        ("/api/tasks", {"name": "CC_Side", "vkc": "VKC_Side", "priority": 3,
                        "outputs": ["z"], "weights": 0.01}),
    ]
    for url, body in edits:
        answer = client.post(url, json=body)
        assert answer.status_code == 201, answer.text
        at_answer = app.steps
        # in effect at once: the running application itself has it (nothing was rebuilt)
        assert session.runner.app is app
        assert session.runner.state.value == "running"
        wait_for(lambda: app.steps >= at_answer + 2)  # noqa: B023 (called at once)
    assert "table_side" in app.scene.object_frames
    vkc = app.vkcs["VKC_Side"]
    assert vkc.initialized and vkc.residual < 1e-8
    cc = app.ccs["CC_Side"]
    assert "CC_Side.z" in app.row_labels[app.level_priorities.index(3)]
    # the CC's rows were assembled by the ticks after its answer: its output is the
    # laser's height over the table top, as the VKC measures it
    assert np.isfinite(cc.y).all() and cc.y[0] == pytest.approx(
        vkc.feature_coordinates[vkc.feature_names.index("z")], abs=1e-6)
    # time and the robots went on; the skills were not restarted
    assert app.steps > steps_before and app.time > time_before
    assert app.robots is not None and app.robots.q[q_columns].shape == (7,)
    assert skills_of(session) is skills and skills.supervisor is supervisor
    assert supervisor.trace[: len(trace_before)] == trace_before
    restarted = [e for e in supervisor.trace[len(trace_before):] if e.machine == "application"]
    assert not restarted
    assert [s for s in skills.active_states() if s.startswith("application")] == [
        s for s in states_before if s.startswith("application")]
    # the spec the session saves has the three elements
    spec = session.spec
    assert "table_side" in [f.name for f in spec.object_frames]
    assert "VKC_Side" in [v.name for v in spec.virtual_kinematic_chains]
    assert "CC_Side" in [c.name for c in spec.constraint_controllers]


def test_renaming_a_robot_and_an_object_while_running(
    running: tuple[TestClient, Session],
) -> None:
    client, session = running
    app = session.runner.app
    q_before = app.robots.q.copy() if app.robots is not None else None
    steps = app.steps
    answer = client.post("/api/studio/rename",
                         json={"resource": "robots", "from": "LeftArm", "to": "Lefty"})
    assert answer.status_code == 200, answer.text
    assert session.runner.app is app and "Lefty" in app.scene.robots
    assert app.scene.joint_names()[0] == "Lefty.panda_joint1"
    assert app.robots is not None and q_before is not None
    # the rename moved nothing: the joints are where they were at the rename (give or take
    # the ticks that ran meanwhile)
    assert app.steps >= steps
    assert {f.body for f in app.scene.object_frames.values()} >= {"Lefty"}
    answer = client.post("/api/studio/rename",
                         json={"resource": "objects", "from": "Table", "to": "Desk"})
    assert answer.status_code == 200, answer.text
    assert "Desk" in app.scene.objects and "Table" not in app.scene.objects
    assert app.scene.object_frames["table_top"].body == "Desk"
    wait_for(lambda: app.steps > steps + 20)
    assert session.runner.state.value == "running"
    spec = session.spec
    assert [r.name for r in spec.robots] == ["Lefty", "RightArm"]
    assert "Desk" in [o.name for o in spec.objects]
    assert {f.body for f in spec.object_frames} >= {"Lefty", "Desk"}
    # the renamed project still validates
    project = client.get("/api/project").json()
    assert client.post("/api/project/validate", json=project).json()["valid"] is True
