"""Record and replay (back end): every run is recorded; the recording scrubbed to t = 5 s
shows the robot pose, the CCs' values and the active states the live run had at 5 s, in the
3D view too; it exports and re-opens; breakpoints on FSM states pause the run, and the
skills' timers (simulated time) stand still while paused and stepping."""

from __future__ import annotations

import shutil
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from backend_helpers import wait_for
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.recording import RECORD_PERIOD_S, RECORDING_FRAMES
from backend.server import free_port
from backend.session import Session
from backend.state import LiveFrame
from backend.viewer import SceneMirror

LASER_TRACING = Path(__file__).resolve().parents[2] / "projects" / "laser_tracing"
AT_S = 5.0


@pytest.fixture
def laser(tmp_path: Path) -> Iterator[tuple[Session, TestClient]]:
    target = tmp_path / "laser_tracing"
    shutil.copytree(LASER_TRACING, target)
    session = Session.open(target)
    with TestClient(create_app(session)) as client:
        yield session, client
    session.close()


def _run_to(session: Session, t: float) -> LiveFrame:
    """Run in real time past ``t``; the first live frame published at or after ``t``, as
    the live stream and the 3D view were handed it."""
    seen: list[LiveFrame] = []

    def watch(frame: LiveFrame) -> None:
        if not seen and frame.snapshot.time >= t - 1e-9:
            seen.append(frame)

    session.runner.publish_listeners.append(watch)
    try:
        session.submit("start", lambda r: r.start()).result(30)
        wait_for(lambda: session.frame.snapshot.time >= t + 0.5, timeout=120)
        session.submit("pause", lambda r: r.pause()).result(30)
    finally:
        session.runner.publish_listeners.remove(watch)
    return seen[0]


def _same_frame(replayed: dict, live: LiveFrame) -> None:
    snapshot = live.snapshot
    assert replayed["t"] == pytest.approx(snapshot.time, abs=1e-12)
    assert replayed["fsm"] == list(live.fsm_states) and replayed["fsm"]
    assert np.allclose(replayed["q"], snapshot.q, rtol=0, atol=1e-12)
    tasks = {t["name"]: t for t in replayed["tasks"]}
    for task in snapshot.tasks:
        assert np.allclose(tasks[task.name]["y"], task.y, rtol=0, atol=1e-12)
        assert np.allclose(tasks[task.name]["yd"], task.yd, rtol=0, atol=1e-12)


def test_a_recorded_run_scrubbed_to_5_s_shows_the_live_run_at_5_s(
    laser: tuple[Session, TestClient]
) -> None:
    session, client = laser
    view = SceneMirror(session, port=free_port(), meshes=False)
    view.start()
    try:
        wait_for(lambda: len(view.update_times_s) > 1)
        live = _run_to(session, AT_S)
        assert AT_S <= live.snapshot.time < AT_S + 0.02
        summary = client.get("/api/replay").json()
        assert summary["frames"] > AT_S / RECORD_PERIOD_S and summary["cap"] == RECORDING_FRAMES
        assert summary["t_start"] == pytest.approx(0.0, abs=0.05)

        answer = client.put("/api/replay/cursor", json={"t": AT_S})
        assert answer.status_code == 200
        _same_frame(answer.json(), live)
        _same_frame(client.get("/api/replay/sample", params={"t": AT_S}).json(), live)
        # the plots' cursor: the recorded series holds the live values at 5 s
        series = client.get("/api/replay/series", params={"task": "CC_LaserOnTable"}).json()
        index = series["t"].index(pytest.approx(AT_S))
        table = next(t for t in live.snapshot.tasks if t.name == "CC_LaserOnTable")
        assert np.allclose(series["y"][index], table.y) and np.allclose(series["yd"][index],
                                                                        table.yd)
        # the 3D view shows the live pose of 5 s (the robot has moved on since)
        link = live.snapshot.link_poses["LeftArm"]["panda_link7"][:3, 3]
        now = session.frame.snapshot.link_poses["LeftArm"]["panda_link7"][:3, 3]
        assert not np.allclose(link, now, atol=1e-3)
        handle = view.handles["/robots/LeftArm/panda_link7"]
        wait_for(lambda: np.allclose(handle.position, link, atol=1e-9))
        # the trails are the recorded ones up to 5 s
        # (the mirror redraws them on its own thread: until it has, the live trail,
        # already longer than 10 points, is still shown)
        def replayed_trail() -> bool:
            trail = list(view.traces.get("CC_LaserOnTable", ()))
            return len(trail) >= 10 and bool(np.allclose(
                trail[-1], live.snapshot.traced_points["CC_LaserOnTable"], atol=0.01))

        wait_for(replayed_trail)

        assert client.delete("/api/replay/cursor").status_code == 200
        wait_for(lambda: np.allclose(handle.position, now, atol=1e-9))
    finally:
        view.close()


def test_a_recording_exports_and_reopens(laser: tuple[Session, TestClient]) -> None:
    session, client = laser
    live = _run_to(session, AT_S)
    document = client.get("/api/replay/export")
    assert document.status_code == 200
    assert "attachment" in document.headers["content-disposition"]
    exported = document.json()
    assert exported["format"] == "itasc-recording" and exported["frames"]
    # a reset starts a new recording: the old one is gone from the live buffer
    saved = client.post("/api/replay/save", json={"name": "first-run"})
    assert saved.status_code == 200 and saved.json()["path"] == "recordings/first-run.json.gz"
    assert client.post("/api/run/reset").status_code == 200
    session.submit("step", lambda r: r.step(10)).result(30)
    assert client.get("/api/replay").json()["t_end"] < 1.0
    # saved in the project folder and opened from there (a long recording is over the
    # request body limit)
    assert client.post("/api/replay/save", json={"name": "../x"}).status_code == 422
    opened = client.post("/api/replay/open", json={"name": "first-run"})
    assert opened.status_code == 200 and opened.json()["imported"]
    _same_frame(client.put("/api/replay/cursor", json={"t": AT_S}).json(), live)
    assert client.post("/api/replay/open", json={"name": "nope"}).status_code == 404
    # a short recording goes up as the request body
    short = dict(exported, frames=exported["frames"][120:130])
    opened = client.post("/api/replay/import", json=short)
    assert opened.status_code == 200 and opened.json()["frames"] == 10
    assert client.post("/api/replay/import", json={"format": "x"}).status_code == 422
    assert client.delete("/api/replay/import").json()["imported"] is False


def test_a_breakpoint_on_a_state_pauses_and_timers_wait(laser: tuple[Session, TestClient]) -> None:
    session, client = laser
    answer = client.put("/api/replay/breakpoints",
                        json={"states": ["TraceFigureOnTableAndBarrel"]})
    assert answer.status_code == 200
    assert answer.json()["breakpoints"]["states"] == ["TraceFigureOnTableAndBarrel"]
    # faster than real time: the run ticks in steps, the breakpoint acts on a real run;
    # reach 5.9 s by steps, then run in real time into the state entered at 6 s
    while session.frame.snapshot.time < 5.9 - 1e-9:
        session.submit("step", lambda r: r.step(min(1000, round((5.9 - r.app.time) * 500))))\
            .result(120)
    assert client.post("/api/run/start").status_code == 200
    wait_for(lambda: session.frame.state == "paused", timeout=60)
    hit = client.get("/api/replay").json()["last_hit"]
    assert hit["kind"] == "state" and hit["name"] == "itasc:TraceFigureOnTableAndBarrel"
    paused = session.frame
    assert "itasc:TraceFigureOnTableAndBarrel" in paused.fsm_states
    assert 6.0 <= paused.snapshot.time < 6.5
    # while paused the skills' timers stand still (they count simulated time)
    time.sleep(1.0)
    assert session.frame.snapshot.time == paused.snapshot.time
    # stepping moves them on by the ticks stepped only: 10 s after entry, not before
    entered = hit["t"]
    while session.frame.snapshot.time < entered + 9.9 - 1e-9:
        session.submit(
            "step", lambda r: r.step(max(1, min(1000, round((entered + 9.9 - r.app.time) * 500))))
        ).result(120)
    assert "itasc:TraceFigureOnTableAndBarrel" in session.frame.fsm_states
    session.submit("step", lambda r: r.step(200)).result(60)
    assert "itasc:HoldStill" in session.frame.fsm_states
