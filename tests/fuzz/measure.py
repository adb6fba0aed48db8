"""Figures of issue 15's rows: each hostile input's answer, time and memory, with the
project's digest before and after and /api/health polled every 50 ms throughout.

    .venv/bin/python tests/fuzz/measure.py            # prints one line per case
    .venv/bin/python tests/fuzz/measure.py --api-only # without the CLI cases

Not a test (tests assert behaviour, not times): a real uvicorn on loopback serving a copy of
trace_line with the viser mirror, the CLI cases as subprocesses (their peak RSS from
``getrusage``; ``main: s`` is the time of the command itself, after the CLI's imports,
whose cost the first line, a valid project's ``validate``, shows).
"""

from __future__ import annotations

import os
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx
import websockets.exceptions
import websockets.sync.client
from fuzz_helpers import TRACE_LINE, digest
from hostile import (
    BAD_LUA_VALUES,
    DAMAGED_ZIPS,
    RUNAWAY_LUA,
    billion_laughs,
    lua_file,
    package_zip,
)
from test_rows import FORM, PROJECT_ROWS, ROUTES

from backend.app import create_app
from backend.server import ServerThread
from backend.session import Session
from backend.viewer import SceneMirror

CLI = [str(Path(sys.executable).absolute()), "-m", "studio.cli"]
#: The CLI with the time its ``main`` took (the input's cost, after the start's imports)
#: printed as the last line of stderr.
TIMED_CLI = [str(Path(sys.executable).absolute()), "-c",
             "import sys, time\nfrom studio.cli import main\nstart = time.perf_counter()\n"
             "code = main(sys.argv[1:])\n"
             "print(f'main: {time.perf_counter() - start:.2f} s', file=sys.stderr)\n"
             "sys.exit(code)"]


def rss_mb(pid: int | str = "self") -> float:
    with open(f"/proc/{pid}/status", encoding="ascii") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return 0.0


class HealthPoller(threading.Thread):
    """GET /api/health every 50 ms; the worst latency and the peak RSS of the server."""

    def __init__(self, url: str) -> None:
        super().__init__(daemon=True)
        self.url, self.worst_ms, self.peak_mb, self.failures = url, 0.0, rss_mb(), 0
        self.stop = threading.Event()

    def run(self) -> None:
        with httpx.Client(base_url=self.url, timeout=5) as http:
            while not self.stop.is_set():
                start = time.perf_counter()
                try:
                    ok = http.get("/api/health").is_success
                except httpx.HTTPError:
                    ok = False
                self.worst_ms = max(self.worst_ms, (time.perf_counter() - start) * 1000)
                self.failures += not ok
                self.peak_mb = max(self.peak_mb, rss_mb())
                time.sleep(0.05)

    def reset(self) -> None:
        self.worst_ms, self.peak_mb = 0.0, rss_mb()


def line(row: str, case: str, answer: str, seconds: float, extra_mb: float, health_ms: float,
         unchanged: bool) -> None:
    print(f"{row:>3} | {case:30.30} | {answer[:90]:90} | {seconds:5.2f} s | {extra_mb:6.1f} MB |"
          f" health ≤ {health_ms:5.1f} ms | project {'same' if unchanged else 'CHANGED'}",
          flush=True)


def cli(row: str, case: str, args: list[str], project: Path) -> None:
    if "--api-only" in sys.argv:  # the CLI cases cost a Python start each (seconds)
        return
    before = digest(project)
    start = time.perf_counter()
    done = subprocess.run(TIMED_CLI + args, capture_output=True, text=True, timeout=300)
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    err = done.stderr.strip().splitlines()
    timed = err.pop() if err and err[-1].startswith("main: ") else "main: ?"
    answer = f"exit {done.returncode} ({timed}): {err[0] if err else ''} ({len(err)} line(s))"
    line(row, case, answer, seconds, peak, 0.0, digest(project) == before)


def main() -> None:
    folder = Path(tempfile.mkdtemp(prefix="itasc-measure-"))
    project = folder / "trace_line"
    shutil.copytree(TRACE_LINE, project)
    session = Session.open(project)
    mirror = SceneMirror(session, meshes=False)
    server = ServerThread(create_app(session, viewer_port=lambda: mirror.port,
                                     services=[mirror]))
    server.start()
    poller = HealthPoller(server.url)
    poller.start()
    time.sleep(2)
    print(f"load: {os.getloadavg()}; server RSS {rss_mb():.0f} MB; columns: row | case | "
          "answer | time | extra memory (server RSS above its start; CLI: peak RSS) | worst "
          "/api/health | project")
    http = httpx.Client(base_url=server.url, timeout=60)

    def api(row: str, case: str, method: str, path: str, **kw: object) -> None:
        before, base = digest(project), rss_mb()
        poller.reset()
        start = time.perf_counter()
        answer = http.request(method, path, **kw)  # type: ignore[arg-type]
        seconds = time.perf_counter() - start
        time.sleep(0.2)
        try:
            message = answer.json()["error"]["message"]
        except (ValueError, KeyError, TypeError):
            message = answer.text[:60]
        line(row, case, f"{answer.status_code} {message}", seconds,
             poller.peak_mb - base, poller.worst_ms, digest(project) == before)

    cli("-", "baseline: validate trace_line", ["validate", str(project)], project)
    bomb = package_zip({"task.yaml": billion_laughs()})
    for route in ROUTES:
        api("1", f"bomb zip {route.rsplit('/', 1)[1]}", "POST", route,
            files={"file": ("bomb.zip", bomb)}, data=FORM)
    bomb_dir = folder / "bomb"
    bomb_dir.mkdir()
    (bomb_dir / "project.yaml").write_text("name: bomb\n" + billion_laughs())
    cli("1", "bomb project.yaml validate", ["validate", str(bomb_dir)], bomb_dir)
    cli("1", "bomb project.yaml run", ["run", str(bomb_dir), "--duration", "0.1"], bomb_dir)

    poller.reset()
    start = time.perf_counter()
    for headers in ({"Origin": "http://evil.example"}, {}):
        try:
            websockets.sync.client.connect(f"ws://127.0.0.1:{mirror.port}",
                                           additional_headers=headers, open_timeout=10)
            answer = "ACCEPTED"
        except websockets.exceptions.InvalidStatus as error:
            answer = f"{error.response.status_code} refused"
        line("2", f"viser port {'cross-origin' if headers else 'local'} WS", answer,
             time.perf_counter() - start, 0.0, poller.worst_ms, True)
    rebound = {"Host": "evil.example:8000", "Origin": "http://evil.example:8000"}
    api("3", "rebinding GET /api/project", "GET", "/api/project", headers=rebound)
    api("3", "rebinding POST /api/run/pause", "POST", "/api/run/pause", headers=rebound)
    spec = http.get("/api/project").json()
    api("4", "PUT project skills=/abs", "PUT", "/api/project", json={**spec, "skills": "/tmp/x"})
    api("4", "PUT project skills=../../x", "PUT", "/api/project",
        json={**spec, "skills": "../../x"})
    api("4", "save to ../x.yaml", "POST", "/api/project/save", json={"path": "../x.yaml"})

    lua_dir = folder / "lua"
    lua_dir.mkdir()
    for row, cases in (("5", RUNAWAY_LUA), ("8", BAD_LUA_VALUES)):
        for case, body in cases.items():
            path = lua_dir / "config.lua"
            path.write_text(lua_file(body))
            cli(row, f"lua {case}", ["import-lua", str(path), "--robots", "Robot=panda",
                                     "-o", str(lua_dir / "out")], lua_dir)

    zips = folder / "zips"
    zips.mkdir()
    for case, make in DAMAGED_ZIPS.items():
        data = make()
        for route in ROUTES:
            api("6", f"{case} {route.rsplit('/', 1)[1]}", "POST", route,
                files={"file": ("p.zip", data)}, data=FORM)
        (zips / "p.zip").write_bytes(data)
        cli("6", f"{case} import-task", ["import-task", str(project), str(zips / "p.zip"),
                                         "--as", "Line", "--bind", "o1=endEffector_robot",
                                         "--bind", "o2=top_table"], project)
    api("6", "JSON 100k deep body", "POST", "/api/project/validate",
        content="[" * 100_000 + "]" * 100_000, headers={"Content-Type": "application/json"})

    for case, text in PROJECT_ROWS.items():
        case_dir = folder / f"p{abs(hash(case))}"
        case_dir.mkdir()
        (case_dir / "project.yaml").write_text(text, encoding="utf-8")
        cli("7", f"{case} validate", ["validate", str(case_dir)], case_dir)
        cli("7", f"{case} run", ["run", str(case_dir), "--duration", "0.1"], case_dir)

    api("9", "PATCH kp 1e300", "PATCH", "/api/tasks/CC_TraceLine", json={"kp": 1e300})
    spec["robots"][0]["name"] = "R" * 1_000_000
    api("9", "1 MB robot name", "PUT", "/api/project", json=spec)

    saver = folder / "saver.py"
    saver.write_text(
        "import sys\nfrom studio.project.yaml_io import ProjectDocument\n"
        "d = ProjectDocument.load(sys.argv[1])\n"
        "while True:\n    d.set(('description',), d.get(('description',)) + 'x'); d.save()\n"
    )
    kill_dir = folder / "kill"
    shutil.copytree(TRACE_LINE, kill_dir)
    left = 0
    for _ in range(12):
        child = subprocess.Popen([sys.executable, str(saver), str(kill_dir)])
        time.sleep(1.5)
        os.kill(child.pid, signal.SIGKILL)
        child.wait()
        left += len(list(kill_dir.glob(".*.tmp")))
        subprocess.run([*CLI, "validate", str(kill_dir)], capture_output=True, timeout=120)
    after = len(list(kill_dir.glob(".*.tmp")))
    line("10", "kill -9 during save x12", f"temporary files seen after kills: {left}, after "
         f"the next open: {after}", 0.0, 0.0, 0.0, (kill_dir / "project.yaml").is_file())

    poller.stop.set()
    print(f"health failures: {poller.failures}; load: {os.getloadavg()}")
    server.stop()
    shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
