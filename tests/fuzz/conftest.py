"""Fixtures of the fuzz suite: a private trace_line project, a session, a test client that
talks as a browser on this machine does, and short limits for the runaway cases."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from fuzz_helpers import LOOPBACK, TRACE_LINE

from backend.app import create_app
from backend.session import Session
from studio.project import lua_sandbox


@pytest.fixture
def project_dir(tmp_path: Path) -> Path:
    target = tmp_path / "trace_line"
    shutil.copytree(TRACE_LINE, target)
    return target


@pytest.fixture
def session(project_dir: Path) -> Session:
    return Session.open(project_dir)


@pytest.fixture
def client(session: Session) -> Iterator[TestClient]:
    with TestClient(create_app(session), base_url=LOOPBACK) as test_client:
        yield test_client


@pytest.fixture
def short_lua_limit(monkeypatch: pytest.MonkeyPatch) -> None:
    """The Lua worker's wall-clock limit at 1.5 s (2 s in use), so runaway cases end fast."""
    monkeypatch.setattr(lua_sandbox, "TIMEOUT_S", 1.5)
