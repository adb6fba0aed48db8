"""Shared fixtures of the back-end tests: a fresh trace_line session per test.

The session's control loop is a thread of the test process (fast); with
``ITASC_TEST_LOOP=process`` the ``session`` fixture runs it in a loop process instead, so
an API test file can be run against that mode as it is
(``ITASC_TEST_LOOP=process pytest tests/backend/test_app.py``).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.session import Session

PROJECTS = Path(__file__).resolve().parents[2] / "projects"
TRACE_LINE = PROJECTS / "trace_line"


#: Test clients talk to the app as a browser on this machine does: the guard's Host
#: allow-list (against DNS rebinding) refuses TestClient's default name "testserver".
LOOPBACK_BASE_URL = "http://127.0.0.1"


@pytest.fixture(autouse=True)
def _loopback_test_clients(monkeypatch: pytest.MonkeyPatch) -> None:
    original = TestClient.__init__

    def init(self: TestClient, app: Any, base_url: str = LOOPBACK_BASE_URL, **kw: Any) -> None:
        original(self, app, base_url=base_url, **kw)

    monkeypatch.setattr(TestClient, "__init__", init)
    connect = TestClient.websocket_connect

    def websocket_connect(self: TestClient, url: str, *args: Any, **kw: Any) -> Any:
        # starlette opens relative WebSocket URLs at ws://testserver whatever the base URL
        if url.startswith("/"):
            url = LOOPBACK_BASE_URL.replace("http", "ws", 1) + url
        return connect(self, url, *args, **kw)

    monkeypatch.setattr(TestClient, "websocket_connect", websocket_connect)


@pytest.fixture
def project_dir(tmp_path: Path) -> Path:
    """A private copy of projects/trace_line (tests may save into it)."""
    target = tmp_path / "trace_line"
    shutil.copytree(TRACE_LINE, target)
    return target


#: The control loop of the ``session`` fixture: ``thread`` (default) or ``process``.
TEST_LOOP = "process" if os.environ.get("ITASC_TEST_LOOP") == "process" else "thread"


@pytest.fixture
def session(project_dir: Path) -> Iterator[Session]:
    """A loaded (not yet started) session (closed after the test)."""
    opened = Session.open(project_dir, loop=TEST_LOOP)
    yield opened
    opened.close()


@pytest.fixture
def client(session: Session) -> Iterator[TestClient]:
    """A test client of the app; the runner thread runs while it is open."""
    with TestClient(create_app(session)) as test_client:
        yield test_client
