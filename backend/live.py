"""The live stream: WebSocket ``/api/live?rate=HZ`` (default 30 Hz, at most 120 Hz).

Each client gets its own coroutine that wakes at its rate and sends the *latest* published
frame if it is new: there is no per-client queue, so a slow client only skips frames and
never holds up the runner or other clients. A frame is encoded once (compact JSON) and
shared by every client that sends it (msgspec, viser's own encoder: 5 µs against 35 µs
for ``json.dumps`` on a laser_tracing frame; NaN and infinities become ``null``). Before it
encodes and sends a new frame, a client waits, when the control thread's next tick is
close, until that tick is done (:meth:`backend.runner.Runner.idle_wait`), so the stream's
Python work runs while the runner sleeps.

Messages (JSON text):

* ``{"type": "hello", "rate_hz", "joints": [...], "joint_units": ["rad" | "m", ...],
  "tasks": {CC: [outputs]}, "units": {CC: ["m" | "rad", ...]}, "vkcs": {VKC: [features]},
  "scene_version"}`` first, and again whenever the scene's structure changed (``units``:
  each output's unit, rad for angles — which the engine wraps — m for lengths; joint
  outputs have their joint's unit);
* ``{"type": "frame", "seq", "wall", "state", "error", "t", "steps", "q", "qdot",
  "tasks": {CC: {"y", "yd", "e", "w", "kp", "active"}}, "features": {VKC: [...]},
  "fsm": [...], "events": [{"seq", "name", "t", "tick", "source"}], "stats": {...}}``.

A client may send ``{"rate": HZ}`` to change its rate.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
from dataclasses import asdict
from typing import Any

import msgspec
from fastapi import WebSocket, WebSocketDisconnect

from backend.session import Session
from backend.state import LiveFrame
from studio.introspection import joint_units

DEFAULT_RATE_HZ = 30.0
MAX_RATE_HZ = 120.0
MIN_RATE_HZ = 0.1
#: Longest message a client may send (``{"rate": 30}``); longer ones are ignored unparsed, so
#: a 16 MB message does not hold the event loop in ``json.loads``.
MAX_CLIENT_MESSAGE = 1000
#: GIL time [s] that encoding and sending a frame may take: a client sends when the
#: control thread's next tick is at least this far away (or waits until it is done).
SEND_BUDGET_S = 0.0004


def frame_message(frame: LiveFrame) -> dict[str, Any]:
    """The JSON-ready ``frame`` message of a live frame."""
    snapshot = frame.snapshot
    stats = frame.stats
    return {
        "type": "frame",
        "seq": frame.seq,
        "wall": frame.wall_time,
        "state": frame.state.value,
        "error": asdict(frame.error) if frame.error is not None else None,
        "t": snapshot.time,
        "steps": snapshot.steps,
        "q": snapshot.q.tolist(),
        "qdot": snapshot.qdot.tolist(),
        "tasks": {
            task.name: {
                "y": task.y.tolist(),
                "yd": task.yd.tolist(),
                "e": task.error.tolist(),
                "w": task.weight.tolist(),
                "kp": task.kp.tolist(),
                "active": task.active,
            }
            for task in snapshot.tasks
        },
        "features": {name: values.tolist() for name, values in snapshot.features.items()},
        "fsm": list(frame.fsm_states),
        "events": [
            {"seq": e.seq, "name": e.name, "t": e.time, "tick": e.tick, "source": e.source}
            for e in frame.events
        ],
        "stats": {
            "ticks": stats.ticks,
            "late": stats.late_ticks,
            "late_fraction": stats.late_fraction,
            "missed_fraction": stats.missed_fraction,
            "worst_lateness_ms": stats.worst_lateness_s * 1e3,
            "skipped": stats.skipped_periods,
            "tick_mean_us": stats.tick_time_mean_s * 1e6,
            "tick_max_us": stats.tick_time_max_s * 1e6,
        },
    }


def hello_message(session: Session, frame: LiveFrame) -> dict[str, Any]:
    """The ``hello`` message: names that frames leave out."""
    app = session.runner.app
    tasks = {task.name: list(task.outputs) for task in frame.snapshot.tasks}
    return {
        "type": "hello",
        "project": session.spec.name,
        "rate_hz": frame.rate_hz,
        "joints": list(app.scene.joint_names()),
        "joint_units": joint_units(app),
        "tasks": tasks,
        "units": {name: app.ccs[name].output_units for name in tasks if name in app.ccs},
        "vkcs": {name: list(vkc.feature_names) for name, vkc in app.vkcs.items()},
        "scene_version": frame.scene_version,
    }


def _dumps(message: dict[str, Any]) -> str:
    return json.dumps(message, separators=(",", ":"), allow_nan=False, default=str)


class FrameEncoder:
    """Encodes each published frame once for all clients (used in the event loop only)."""

    def __init__(self) -> None:
        self._seq = -1
        self._text = ""
        self._encoder = msgspec.json.Encoder()

    def encode(self, frame: LiveFrame) -> str:
        """The compact JSON text of ``frame`` (non-finite numbers as ``null``)."""
        if frame.seq != self._seq:
            self._text = self._encoder.encode(frame_message(frame)).decode()
            self._seq = frame.seq
        return self._text


def parse_rate(text: str | None) -> float | None:
    """The stream rate asked for, or None when it is not a number in [0.1, 120] Hz."""
    if text is None:
        return DEFAULT_RATE_HZ
    try:
        rate = float(text)
    except ValueError:
        return None
    if not (math.isfinite(rate) and MIN_RATE_HZ <= rate <= MAX_RATE_HZ):
        return None
    return rate


async def serve_live(websocket: WebSocket, session: Session, encoder: FrameEncoder) -> None:
    """Stream frames to one client until it disconnects."""
    rate = parse_rate(websocket.query_params.get("rate"))
    if rate is None:
        await websocket.close(
            code=1008, reason=f"rate must be a number from {MIN_RATE_HZ} to {MAX_RATE_HZ} Hz"
        )
        return
    await websocket.accept()
    period = [1.0 / rate]
    closed = asyncio.Event()

    async def read_client() -> None:
        try:
            while True:
                text = await websocket.receive_text()
                if len(text) > MAX_CLIENT_MESSAGE:
                    continue
                with contextlib.suppress(ValueError, TypeError, AttributeError):
                    asked = json.loads(text).get("rate")
                    new_rate = parse_rate(str(asked))
                    if new_rate is not None:
                        period[0] = 1.0 / new_rate
        except Exception:  # disconnect, a binary message, a broken transport: stop reading
            pass
        finally:
            closed.set()

    reader = asyncio.create_task(read_client())
    loop = asyncio.get_running_loop()
    last_seq = -1
    scene_version = -1
    next_send = loop.time()
    try:
        while not closed.is_set():
            frame = session.frame
            if frame.scene_version != scene_version:
                scene_version = frame.scene_version
                await websocket.send_text(_dumps(hello_message(session, frame)))
            if frame.seq != last_seq:
                wait = session.runner.idle_wait(SEND_BUDGET_S)
                if wait > 0.0:  # the runner ticks soon: send right after that tick
                    await asyncio.sleep(wait)
                    newer = session.frame
                    if newer.scene_version == scene_version:  # else: hello first, next time
                        frame = newer
                last_seq = frame.seq
                await websocket.send_text(encoder.encode(frame))
            next_send += period[0]
            delay = next_send - loop.time()
            if delay < 0:  # this client is slow: skip, do not catch up
                next_send = loop.time()
                delay = 0.0
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(closed.wait(), timeout=delay)
    except Exception:  # the client went away mid-send (the exact type depends on the server)
        pass
    finally:
        reader.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await reader
        with contextlib.suppress(RuntimeError, OSError, WebSocketDisconnect):
            await websocket.close()
