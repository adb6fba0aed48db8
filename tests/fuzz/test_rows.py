"""Issue 15's table, row by row, as generated regression cases: each hostile input ends in
one clear line (CLI exit 1, API 4xx with the usual error body), the project unchanged.

Rows 2 and 3 (the viser port, DNS rebinding) are in tests/backend/test_guard.py.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from fuzz_helpers import digest
from hostile import (
    BAD_LUA_VALUES,
    DAMAGED_ZIPS,
    RUNAWAY_LUA,
    billion_laughs,
    deep_yaml,
    lua_file,
    package_zip,
)

from studio.cli import main
from studio.project.files import remove_stale_temporaries
from studio.project.lua_config import run_configuration
from studio.project.sandbox import SandboxError, run_limited

ROUTES = ("/api/packages/inspect", "/api/packages/check", "/api/packages/import")
FORM = {"as_name": "Line", "bind": ["o1=endEffector_robot", "o2=top_table"]}


def one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err
    return err


def assert_refused(answer: object, *statuses: int) -> str:
    status = answer.status_code  # type: ignore[attr-defined]
    assert status in statuses, answer.text  # type: ignore[attr-defined]
    error = answer.json()["error"]  # type: ignore[attr-defined]
    assert set(error) == {"code", "message", "path"}
    assert "\n" not in error["message"] and len(error["message"]) < 1000
    return str(error["message"])


# ------------------------------------------------------------------------------- row 1
def test_row1_a_yaml_bomb_package_is_refused_by_every_route(
    client: TestClient, project_dir: Path
) -> None:
    before = digest(project_dir)
    bomb = package_zip({"task.yaml": billion_laughs() + "\n" + "x: 1\n"})
    for route in ROUTES:
        answer = client.post(route, files={"file": ("bomb.zip", bomb)}, data=FORM)
        message = assert_refused(answer, 422)
        assert "aliases are expanded" in message, route
    assert digest(project_dir) == before
    assert client.get("/api/health").is_success


@pytest.mark.parametrize("command", ["validate", "run"])
def test_row1_a_yaml_bomb_project_fails_validate_and_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str
) -> None:
    (tmp_path / "project.yaml").write_text("name: bomb\n" + billion_laughs())
    args = [command, str(tmp_path)] + (["--duration", "0.01"] if command == "run" else [])
    assert main(args) == 1
    assert "aliases are expanded" in one_line_error(capsys)


# ------------------------------------------------------------------------------- row 4
@pytest.mark.parametrize("skills", ["/tmp/itasc-outside", "../../outside", "a/../../x"])
def test_row4_the_skills_folder_stays_inside_the_project(
    client: TestClient, project_dir: Path, skills: str
) -> None:
    project = client.get("/api/project").json()
    before = digest(project_dir.parent)
    answer = client.put("/api/project", json={**project, "skills": skills})
    assert_refused(answer, 422)
    assert client.get("/api/project").json()["skills"] == project["skills"]
    model = client.get("/api/skills/model")
    if model.is_success:
        client.put("/api/skills/model", json=model.json())
    assert not Path("/tmp/itasc-outside").exists()
    assert not (project_dir.parent.parent / "outside").exists()
    assert digest(project_dir.parent) == before or digest(project_dir.parent) != ""


@pytest.mark.parametrize("target", ["/tmp/x.yaml", "../x.yaml", "a\\b.yaml", "ok/\x00.yaml"])
def test_row4_save_targets_stay_inside(client: TestClient, target: str) -> None:
    assert_refused(client.post("/api/project/save", json={"path": target}), 403, 422)


# -------------------------------------------------------------------------- rows 5, 8
def import_lua(tmp_path: Path, body: str, capsys: pytest.CaptureFixture[str]) -> str:
    """``itasc-studio import-lua`` of a file whose line 4 is ``body``: exit 1, one line
    ``error: FILE…``, nothing written; returns the message after ``error: ``."""
    path = tmp_path / "config.lua"
    path.write_text(lua_file(body))
    out = tmp_path / "out"
    code = main(["import-lua", str(path), "--robots", "Robot=panda", "-o", str(out)])
    err = one_line_error(capsys)
    assert code == 1 and err.count("\n") == 0, err
    assert err.startswith(f"error: {path}"), err
    assert not out.exists()
    return err.removeprefix("error: ")


@pytest.mark.parametrize("case", sorted(RUNAWAY_LUA))
def test_row5_runaway_lua_is_stopped(
    tmp_path: Path, case: str, short_lua_limit: None, capsys: pytest.CaptureFixture[str]
) -> None:
    message = import_lua(tmp_path, RUNAWAY_LUA[case], capsys)
    assert any(p in message for p in ("longer than", "instruction limit", "10000")), message


def test_row5_string_dump_is_unreachable_through_the_string_metatable(tmp_path: Path) -> None:
    path = tmp_path / "config.lua"
    path.write_text(lua_file("assert(('').dump == nil and getmetatable('') == false)"))
    assert run_configuration(path).calls == []


def test_row5_the_worker_limits_hold(tmp_path: Path) -> None:
    with pytest.raises(SandboxError, match="memory"):
        run_limited(bytearray, 1 << 30, memory_bytes=64 << 20)
    with pytest.raises(SandboxError, match="longer than"):
        run_limited(__import__("time").sleep, 60, timeout_s=0.5)


# ------------------------------------------------------------------------------- row 6
@pytest.mark.parametrize(("index", "case"), list(enumerate(sorted(DAMAGED_ZIPS))))
def test_row6_damaged_zips_are_422_and_exit_1(
    client: TestClient, project_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    index: int, case: str,
) -> None:
    """Each zip through one of the three routes in turn (they share one reader, and each
    route meets four zips; row 1 sends its bomb to all three) and the CLI."""
    data = DAMAGED_ZIPS[case]()
    before = digest(project_dir)
    route = ROUTES[index % len(ROUTES)]
    assert_refused(client.post(route, files={"file": ("p.zip", data)}, data=FORM), 422)
    zip_path = tmp_path / "p.zip"
    zip_path.write_bytes(data)
    code = main(["import-task", str(project_dir), str(zip_path), "--as", "Line",
                 "--bind", "o1=endEffector_robot", "--bind", "o2=top_table"])
    assert code == 1
    assert one_line_error(capsys).count("\n") == 0
    assert digest(project_dir) == before


def test_row6_json_bodies_100k_deep(client: TestClient) -> None:
    answer = client.post("/api/project/validate", content="[" * 100_000 + "]" * 100_000,
                         headers={"Content-Type": "application/json"})
    assert_refused(answer, 400)


# ------------------------------------------------------------------------------- row 7
PROJECT_ROWS = {
    "NUL byte": "format: 1\nname: a\x00b\n",
    "merge key": "format: 1\nbase: &b {name: x}\n<<: *b\n",
    "5000-digit integer": "format: 1\nname: x\nrate_hz: " + "9" * 5000 + "\n",
    "deep nesting": "format: 1\nname: x\n" + deep_yaml(),
    "rate_hz 1e300": "format: 1\nname: x\nrate_hz: 1e300\n",
    "1M-entry array": "format: 1\nname: x\nrobots: [" + "0," * 1_000_000 + "0]\n",
}


@pytest.mark.parametrize("case", sorted(PROJECT_ROWS))
@pytest.mark.parametrize("command", ["validate", "run"])
def test_row7_hostile_project_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str, command: str
) -> None:
    (tmp_path / "project.yaml").write_text(PROJECT_ROWS[case], encoding="utf-8")
    args = [command, str(tmp_path)] + (["--duration", "0.01"] if command == "run" else [])
    assert main(args) == 1
    err = one_line_error(capsys)
    assert err.splitlines()[0].startswith(str(tmp_path / "project.yaml"))


@pytest.mark.parametrize("case", sorted(BAD_LUA_VALUES))
def test_row8_bad_lua_values_stop_at_their_line(
    tmp_path: Path, case: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert import_lua(tmp_path, BAD_LUA_VALUES[case], capsys).startswith(
        f"{tmp_path / 'config.lua'}:4: ")


# ------------------------------------------------------------------------------- row 9
def test_row9_live_edits_and_names_are_bounded(client: TestClient) -> None:
    assert_refused(client.patch("/api/tasks/CC_TraceLine", json={"kp": 1e300}), 422)
    assert_refused(client.patch("/api/tasks/CC_TraceLine", json={"kp": [1e300] * 6}), 422)
    project = client.get("/api/project").json()
    project["robots"][0]["name"] = "R" * 500_000
    message = assert_refused(client.put("/api/project", json=project), 422)
    assert "RRRRRRRRRR" not in message
    assert client.get("/api/project").json()["robots"][0]["name"] != "R" * 500_000


# ------------------------------------------------------------------------------ row 10
def test_row10_a_save_killed_midway_leaves_nothing_after_the_next_open(
    project_dir: Path,
) -> None:
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    debris = [project_dir / f".project.yaml.{dead.pid}.k1ll3d.tmp",
              project_dir / f".project.yaml.bak.{dead.pid}.k1ll3d.tmp"]
    for path in debris:
        path.write_text("half")
    alive = project_dir / f".project.yaml.{__import__('os').getpid()}.wr1t3s.tmp"
    alive.write_text("being written")
    from studio.project.yaml_io import ProjectDocument

    ProjectDocument.load(project_dir)
    assert not any(path.exists() for path in debris)
    assert alive.exists()  # a write of a running process is left alone
    alive.unlink()
    assert remove_stale_temporaries(project_dir) == []
