"""Shared fixtures of the back-end tests: a fresh trace_line session per test."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.session import Session

PROJECTS = Path(__file__).resolve().parents[2] / "projects"
TRACE_LINE = PROJECTS / "trace_line"


@pytest.fixture
def project_dir(tmp_path: Path) -> Path:
    """A private copy of projects/trace_line (tests may save into it)."""
    target = tmp_path / "trace_line"
    shutil.copytree(TRACE_LINE, target)
    return target


@pytest.fixture
def session(project_dir: Path) -> Session:
    """A loaded (not yet started) session."""
    return Session.open(project_dir)


@pytest.fixture
def client(session: Session) -> Iterator[TestClient]:
    """A test client of the app; the runner thread runs while it is open."""
    with TestClient(create_app(session)) as test_client:
        yield test_client
