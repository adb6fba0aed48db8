"""The app under a real uvicorn on a loopback port: REST, WebSocket, clean shutdown."""

from __future__ import annotations

import asyncio
import dataclasses
import json
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
import websockets
from backend_helpers import wait_for

from backend.app import create_app
from backend.live import FrameEncoder, frame_message
from backend.server import ServerThread
from backend.session import Session


@pytest.fixture
def server(session: Session) -> Iterator[ServerThread]:
    thread = ServerThread(create_app(session))
    thread.start()
    yield thread
    thread.stop()
    assert not session.runner.alive


async def _frames(url: str, count: int) -> list[dict[str, Any]]:
    frames: list[dict[str, Any]] = []
    async with websockets.connect(url) as socket:
        while len(frames) < count:
            message = json.loads(await asyncio.wait_for(socket.recv(), timeout=20))
            if message["type"] == "frame":
                frames.append(message)
    return frames


def test_rest_and_live_stream_over_a_real_server(server: ServerThread) -> None:
    with httpx.Client(base_url=server.url, timeout=20) as http:
        assert http.get("/api/health").json()["status"] == "ok"
        assert http.post("/api/run/start").json()["state"] == "running"
        frames = asyncio.run(_frames(f"ws://{server.host}:{server.port}/api/live?rate=50", 5))
        assert [f["seq"] for f in frames] == sorted({f["seq"] for f in frames})
        assert frames[-1]["steps"] > frames[0]["steps"]
        http.post("/api/events", json={"name": "e_real"})
        wait_for(lambda: http.get("/api/events").json())
        assert http.post("/api/run/stop").json()["state"] == "idle"
        assert http.get("/openapi.json").json()["info"]["title"] == "iTaSC Studio"


def test_a_slow_client_does_not_slow_the_runner(server: ServerThread) -> None:
    """A client that never reads: the runner keeps ticking, other clients keep receiving."""

    async def scenario() -> tuple[int, int]:
        url = f"ws://{server.host}:{server.port}/api/live?rate=120"
        async with websockets.connect(url, max_queue=1, close_timeout=0.5) as _stalled:
            frames = await _frames(url, 20)
        return frames[0]["steps"], frames[-1]["steps"]

    with httpx.Client(base_url=server.url, timeout=20) as http:
        http.post("/api/run/start")
        first, last = asyncio.run(scenario())
        assert last > first
        status = http.post("/api/run/stop").json()
        assert status["stats"]["ticks"] > 0


def test_frames_are_encoded_once_as_json_with_null_for_non_finite(session: Session) -> None:
    frame = session.frame
    q = frame.snapshot.q.copy()
    q[0], q[1] = float("nan"), float("inf")
    broken = dataclasses.replace(
        frame, seq=frame.seq + 1, snapshot=dataclasses.replace(frame.snapshot, q=q)
    )
    encoder = FrameEncoder()
    text = encoder.encode(broken)
    message = json.loads(text)
    assert message["type"] == "frame" and message["seq"] == broken.seq
    assert message["q"][:2] == [None, None]
    assert message["q"][2:] == pytest.approx(q[2:].tolist())
    assert message == json.loads(json.dumps(frame_message(broken), default=str)
                                 .replace("NaN", "null").replace("Infinity", "null"))
    assert encoder.encode(broken) is text  # the same frame: encoded once
