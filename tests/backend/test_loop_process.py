"""The control loop in a process of its own (``Session(loop="process")``): a real child
process on a copy of a project, driven over the REST API and the session's commands."""

from __future__ import annotations

import os
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import cloudpickle  # type: ignore[import-untyped]
import numpy as np
import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.commands import CommandError
from backend.loop_client import LoopProcess
from backend.runner import Runner
from backend.session import Session
from backend.state import RunState

PROJECTS = Path(__file__).resolve().parents[2] / "projects"

# the actions defined here travel to the child by value (it cannot import this module)
cloudpickle.register_pickle_by_value(sys.modules[__name__])


def wait_until(predicate: Callable[[], Any], what: str, timeout: float = 30.0) -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.01)
    raise AssertionError(f"timed out waiting for {what}")


def _copy(tmp_path: Path, name: str) -> Path:
    target = tmp_path / name
    shutil.copytree(PROJECTS / name, target, ignore=shutil.ignore_patterns("*.bak"))
    return target


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Session, TestClient]]:
    """A process-mode session on a copy of trace_line behind the app (one child for the
    module's non-destructive tests)."""
    session = Session.open(_copy(tmp_path_factory.mktemp("loop"), "trace_line"), loop="process")
    with TestClient(create_app(session), base_url="http://127.0.0.1") as client:
        yield session, client


def _loop(session: Session) -> LoopProcess:
    runner = session.runner
    assert isinstance(runner, LoopProcess)
    return runner


def _steps(session: Session) -> int:
    return session.frame.snapshot.steps


def test_the_loop_runs_in_another_process(served: tuple[Session, TestClient]) -> None:
    session, client = served
    runner = session.runner
    assert isinstance(runner, LoopProcess) and runner.alive
    assert runner.pid is not None and runner.pid != os.getpid()
    assert runner.idle_wait(1.0) == 0.0
    assert client.get("/api/health").json()["state"] in {"idle", "paused"}


def test_run_control(served: tuple[Session, TestClient]) -> None:
    session, client = served
    client.post("/api/run/reset").raise_for_status()
    assert client.post("/api/run/step", json={"count": 5}).json()["steps"] == 5
    assert session.frame.state is RunState.PAUSED
    assert client.post("/api/run/start").json()["state"] == "running"
    wait_until(lambda: _steps(session) > 50, "ticks in the child")
    paused = client.post("/api/run/pause").json()
    assert paused["state"] == "paused"
    time.sleep(0.1)
    assert _steps(session) == paused["steps"]  # paused: no tick
    assert client.post("/api/run/stop").json()["state"] == "idle"
    status = client.post("/api/run/reset").json()
    assert status["steps"] == 0 and status["time"] == 0.0 and status["state"] == "idle"
    assert session.runner.stats.ticks == 0


def test_a_live_edit_is_seen_in_the_next_frames(served: tuple[Session, TestClient]) -> None:
    session, client = served
    client.post("/api/run/start").raise_for_status()
    try:
        answer = client.patch("/api/tasks/CC_TraceLine", json={"kp": 4.0})
        assert answer.status_code == 200, answer.text
        task = next(t for t in session.frame.snapshot.tasks if t.name == "CC_TraceLine")
        assert np.all(task.kp == 4.0)
        assert session.spec.constraint_controllers[0].kp == 4.0  # the spec came back
        seq = session.frame.seq
        frame = wait_until(lambda: session.frame if session.frame.seq > seq else None,
                           "a later frame")
        assert np.all(next(t for t in frame.snapshot.tasks if t.name == "CC_TraceLine").kp
                      == 4.0)
    finally:
        client.post("/api/run/stop")


EDITS: list[tuple[str, dict[str, Any]]] = [
    ("/api/scene/object-frames", {"name": "table_side", "body": "Table", "segment": "top"}),
    ("/api/vkcs", {"name": "VKC_Side", "o1": "endEffector_robot", "o2": "table_side"}),
    ("/api/tasks", {"name": "CC_Side", "vkc": "VKC_Side", "priority": 2, "outputs": ["z"],
                    "weights": 0.01}),
]


def _in_frame(session: Session, name: str) -> bool:
    snapshot = session.frame.snapshot
    return (name in snapshot.frame_poses or name in snapshot.features
            or any(t.name == name for t in snapshot.tasks))


def test_structural_edits_take_effect_within_two_ticks(
    served: tuple[Session, TestClient],
) -> None:
    session, client = served
    client.post("/api/run/reset").raise_for_status()
    client.post("/api/run/start").raise_for_status()
    try:
        wait_until(lambda: _steps(session) > 20, "a running session")
        for url, body in EDITS:
            time_before = session.frame.snapshot.time
            answer = client.post(url, json=body)
            assert answer.status_code == 201, answer.text
            at_answer = _steps(session)
            name = str(body["name"])

            def steps_with(element: str = name) -> int | None:
                return _steps(session) if _in_frame(session, element) else None

            first = wait_until(steps_with, f"{name} in a frame")
            assert first - at_answer <= 2
            assert session.frame.snapshot.time >= time_before  # no reset
            assert session.frame.state is RunState.RUNNING
        # the twin follows the structure (the web side reads names and shapes there)
        assert "CC_Side" in session.runner.app.ccs and "VKC_Side" in session.runner.app.vkcs
        before = _steps(session)
        renamed = client.post("/api/studio/rename",
                              json={"resource": "robots", "from": "Robot", "to": "Arm"})
        assert renamed.status_code == 200, renamed.text
        assert [r.name for r in session.spec.robots] == ["Arm"]
        assert "Arm" in session.runner.app.scene.robots
        wait_until(lambda: _steps(session) > before + 10, "ticks after the rename")
        assert session.frame.state is RunState.RUNNING
        assert any(name.startswith("Arm.") for name in
                   client.get("/api/studio/bodies").json()["Arm"]["joints"])
    finally:
        client.post("/api/run/stop")
        client.post("/api/run/reset")


def test_an_unpicklable_result_is_a_command_error(served: tuple[Session, TestClient]) -> None:
    session, _client = served
    with pytest.raises(CommandError, match="cannot be sent"):
        session.submit("lock", lambda r: threading.Lock()).result(30.0)
    with pytest.raises(CommandError, match="cannot be sent"):
        lock = threading.Lock()
        session.submit("lock", lambda r: lock).result(30.0)  # the action itself
    with pytest.raises(CommandError, match="nope"):
        session.submit("fail", _refuse).result(30.0)
    assert session.runner.alive
    assert session.submit("fine", lambda r: r.app.steps).result(30.0) >= 0


def _refuse(_runner: Runner) -> None:
    raise CommandError("nope", code="conflict", path="x")


def _cannot_load() -> None:
    raise RuntimeError("not here")


class Unloadable:
    """Pickles, but cannot be unpickled (on the web side)."""

    def __reduce__(self) -> tuple[Any, ...]:
        return _cannot_load, ()


class OddError(Exception):
    """An exception pickle cannot rebuild (two arguments, one in ``args``)."""

    def __init__(self, a: str, b: str) -> None:
        super().__init__(f"{a} and {b}")


def _odd(_runner: Runner) -> None:
    raise OddError("this", "that")


def test_what_cannot_cross_is_a_command_error(served: tuple[Session, TestClient]) -> None:
    session, _client = served
    with pytest.raises(CommandError, match="cannot be read"):
        session.submit("unloadable", lambda r: Unloadable()).result(30.0)
    with pytest.raises(CommandError, match="OddError: this and that"):
        session.submit("odd", _odd).result(30.0)
    assert session.runner.alive


def test_command_errors_keep_their_code(served: tuple[Session, TestClient]) -> None:
    _session, client = served
    answer = client.patch("/api/tasks/CC_Nope", json={"kp": 1.0})
    assert answer.status_code == 404
    assert "unknown task" in answer.json()["error"]["message"]


def _arm_fault(runner: Runner) -> None:
    cc = runner.app.ccs["CC_TraceLine"]
    original = cc.update

    def update(t: float, q: Any) -> None:
        if runner.app.steps >= 20:
            raise RuntimeError("injected fault")
        original(t, q)

    cc.update = update  # type: ignore[method-assign]


@pytest.fixture
def own(project_dir: Path) -> Iterator[tuple[Session, TestClient]]:
    """A process-mode session of its own (for tests that break it)."""
    session = Session.open(project_dir, loop="process")
    with TestClient(create_app(session), base_url="http://127.0.0.1") as client:
        yield session, client


def test_a_fault_in_a_tick_reaches_state_error(own: tuple[Session, TestClient]) -> None:
    session, client = own
    session.submit("arm", _arm_fault).result(30.0)
    client.post("/api/run/start").raise_for_status()
    wait_until(lambda: session.frame.state is RunState.ERROR, "state error")
    error = client.get("/api/run").json()["error"]
    assert error["message"] == "injected fault" and error["tick"] == 20
    assert client.post("/api/run/start").status_code == 409
    assert client.post("/api/run/reset").json()["state"] == "idle"
    assert client.post("/api/run/step", json={"count": 3}).json()["steps"] == 3


def test_a_killed_child_is_an_error_not_a_hang(own: tuple[Session, TestClient]) -> None:
    session, client = own
    client.post("/api/run/start").raise_for_status()
    pid = _loop(session).pid
    assert pid is not None
    os.kill(pid, signal.SIGKILL)
    wait_until(lambda: session.frame.state is RunState.ERROR, "state error after the kill")
    assert not session.runner.alive
    assert "control loop process ended" in client.get("/api/run").json()["error"]["message"]
    answer = client.post("/api/run/start")
    assert answer.status_code == 503
    assert client.get("/api/health").json()["state"] == "error"
    status = client.post("/api/run/reset").json()  # a new loop process
    assert status["state"] == "idle" and status["steps"] == 0
    assert session.runner.alive and _loop(session).pid != pid
    assert client.post("/api/run/step", json={"count": 2}).json()["steps"] == 2


def test_shutdown_leaves_no_child(project_dir: Path) -> None:
    session = Session.open(project_dir, loop="process")
    session.start()
    pid = _loop(session).pid
    assert pid is not None
    os.kill(pid, 0)  # alive
    session.close()
    assert not session.runner.alive
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    with pytest.raises(CommandError):
        session.submit("late", lambda r: None).result(5.0)


def test_events_reach_the_skills(tmp_path: Path) -> None:
    session = Session.open(_copy(tmp_path, "laser_tracing"), loop="process")
    with TestClient(create_app(session), base_url="http://127.0.0.1") as client:
        skills = client.get("/api/skills").json()
        assert skills["present"] and "e_next" in skills["events"]
        client.post("/api/run/step", json={"count": 5}).raise_for_status()
        def composite(states: tuple[str, ...]) -> set[str]:
            return {s.split(":")[-1] for s in states if "TraceFigure" in s}

        assert composite(session.frame.fsm_states) == {"TraceFigureOnTable"}
        assert client.post("/api/events", json={"name": "e_next"}).status_code == 202
        client.post("/api/run/step", json={"count": 3}).raise_for_status()
        assert composite(session.frame.fsm_states) == {"TraceFigureOnTableAndBarrel"}
        assert [e["name"] for e in client.get("/api/events").json()] == ["e_next"]
        client.post("/api/run/start").raise_for_status()
        wait_until(lambda: _steps(session) > 30, "a running laser_tracing")
        states = set(session.frame.fsm_states)
        time_before = session.frame.snapshot.time
        for url, body in [
            ("/api/scene/object-frames", {"name": "table_side", "body": "Table",
                                          "segment": "top"}),
            ("/api/vkcs", {"name": "VKC_Side", "o1": "laser_left", "o2": "table_side"}),
            ("/api/tasks", {"name": "CC_Side", "vkc": "VKC_Side", "priority": 3,
                            "outputs": ["z"], "weights": 0.01}),
        ]:
            assert client.post(url, json=body).status_code == 201
        assert set(session.frame.fsm_states) == states  # the skills went on unchanged
        assert session.frame.snapshot.time > time_before
        client.post("/api/run/stop")
