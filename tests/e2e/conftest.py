"""Browser tests of the studio: a real uvicorn on a loopback port serving a private copy of
projects/trace_line (with the 3D view), driven by Playwright through Debian's chromium.

The front end must be built (``frontend/dist``; ``scripts/test`` builds it). Without the
build, or without chromium, the tests fail with a message saying what to install, unless
``ITASC_SKIP_E2E=1`` is set.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest

from backend.app import FRONTEND_DIST, create_app
from backend.server import ServerThread, free_port
from backend.session import Session
from backend.viewer import SceneMirror

ROOT = Path(__file__).resolve().parents[2]
TRACE_LINE = ROOT / "projects" / "trace_line"
ARTIFACTS = ROOT / "test-artifacts"
CHROMIUM = os.environ.get("ITASC_CHROMIUM", "/usr/bin/chromium")
#: Where the studio's control loop runs (``serve``'s default: a process of its own).
E2E_LOOP = "thread" if os.environ.get("ITASC_E2E_LOOP") == "thread" else "process"
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run",
]


def _require() -> None:
    if os.environ.get("ITASC_SKIP_E2E") == "1":
        pytest.skip("ITASC_SKIP_E2E=1")
    if not (FRONTEND_DIST / "index.html").is_file():
        pytest.fail("the front end is not built: cd frontend && npm ci && npm run build "
                    "(scripts/test does it)")
    if not Path(CHROMIUM).is_file():
        pytest.fail(f"no chromium at {CHROMIUM}: apt-get install -y chromium "
                    "(scripts/test does it)")


class Studio:
    """A running studio server on a copy of trace_line, its control loop in a process of
    its own as ``itasc-studio serve`` runs it (``ITASC_E2E_LOOP=thread``: in a thread)."""

    def __init__(self, project_dir: Path) -> None:
        self.project_dir = project_dir
        self.session = Session.open(project_dir, loop=E2E_LOOP)
        self.mirror = SceneMirror(self.session, port=free_port())
        self.mirror.start()
        mirror = self.mirror
        self.server = ServerThread(create_app(
            self.session,
            viewer_port=lambda: mirror.port if mirror.server is not None else None,
        ))
        self.server.start()

    @property
    def url(self) -> str:
        return self.server.url

    def close(self) -> None:
        self.server.stop()
        self.mirror.close()
        self.session.close()  # the loop process too, if the lifespan did not


@pytest.fixture(scope="module")
def studio(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Studio]:
    """The studio server, one per test module."""
    _require()
    target = tmp_path_factory.mktemp("e2e") / "trace_line"
    shutil.copytree(TRACE_LINE, target)
    server = Studio(target)
    try:
        yield server
    finally:
        server.close()


@pytest.fixture(scope="module")
def studio_root(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Studio]:
    """The studio server on trace_line in a projects root that also holds keep_distance
    (for opening and creating projects), one per test module."""
    _require()
    root = tmp_path_factory.mktemp("e2e-root")
    for name in ("trace_line", "keep_distance"):
        shutil.copytree(ROOT / "projects" / name, root / name)
    server = Studio(root / "trace_line")
    try:
        yield server
    finally:
        server.close()


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    """Debian's chromium under Playwright (no browser download)."""
    _require()
    os.environ.setdefault("PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD", "1")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            yield chromium
        finally:
            chromium.close()


@pytest.fixture
def artifacts() -> Path:
    """Where screenshots go (gitignored)."""
    ARTIFACTS.mkdir(exist_ok=True)
    return ARTIFACTS


KEEP_DISTANCE = ROOT / "projects" / "keep_distance"


@pytest.fixture(scope="module")
def keep_distance_studio(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Studio]:
    """A second studio server, on a private copy of projects/keep_distance (for tests that
    carry something from one project to another, e.g. a task package)."""
    _require()
    target = tmp_path_factory.mktemp("e2e-keep") / "keep_distance"
    shutil.copytree(KEEP_DISTANCE, target)
    server = Studio(target)
    try:
        yield server
    finally:
        server.close()


LASER_TRACING = ROOT / "projects" / "laser_tracing"
EMPTY_COMPOSITE = """\
# the composite task of the skill editor's browser test: built in the editor
format: 1
kind: composite_task
name: laser_tracing
states: []
"""


@pytest.fixture(scope="module")
def laser_studio_empty_skill(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Studio]:
    """A studio on a private copy of projects/laser_tracing whose composite_task.yaml has no
    states (the task FSMs are the project's). The session is opened on the project's own
    skills first — a session cannot be built from skills that do not check (an empty FSM) —
    and the file is emptied right after, so the editor starts from an empty composite task
    and its save is what the session then runs."""
    _require()
    target = tmp_path_factory.mktemp("e2e-laser") / "laser_tracing"
    shutil.copytree(LASER_TRACING, target)
    server = Studio(target)
    (target / "skills" / "composite_task.yaml").write_text(EMPTY_COMPOSITE)
    try:
        yield server
    finally:
        server.close()


@pytest.fixture(scope="module")
def teaching_studio(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Studio]:
    """A studio on a private projects folder holding copies of trace_line and
    laser_tracing, opened on trace_line (the laser_tracing tutorial switches projects)."""
    _require()
    root = tmp_path_factory.mktemp("e2e-teaching")
    shutil.copytree(TRACE_LINE, root / "trace_line")
    shutil.copytree(ROOT / "projects" / "laser_tracing", root / "laser_tracing")
    server = Studio(root / "trace_line")
    try:
        yield server
    finally:
        server.close()
