"""Helpers of the back-end tests."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from typing import Any

from fastapi.testclient import TestClient

#: A two-state composite task: e_next moves it from Tracing to Holding.
TWO_STEPS_COMPOSITE = """\
format: 1
kind: composite_task
name: two_steps
events:
  external: [e_next]
initial: Tracing
states:
  - name: Tracing
    transitions:
      - {event: e_next, target: Holding}
  - name: Holding
"""


def wait_for(condition: Callable[[], Any], timeout: float = 20.0, interval: float = 0.02) -> Any:
    """Poll ``condition`` until it returns something truthy (generous timeout)."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"condition not met within {timeout} s")
        time.sleep(interval)


def fsm_of_stream(client: TestClient) -> list[Any]:
    """The active FSM states of the first frame on the live stream."""
    with client.websocket_connect("/api/live") as ws:
        while True:
            message = json.loads(ws.receive_text())
            if message["type"] == "frame":
                return list(message["fsm"])
