"""The browser studio's routes (``/api/studio/*``) and the serving of the built front end."""

from __future__ import annotations

import shutil
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.session import Session

PROJECTS = Path(__file__).resolve().parents[2] / "projects"


def test_catalog_lists_models_chains_and_trajectories(client: TestClient) -> None:
    catalog = client.get("/api/studio/catalog").json()
    assert "panda" in {m["name"] for m in catalog["robot_models"]}
    assert "table" in catalog["object_models"]
    assert "cartesian" in catalog["chains"]
    assert catalog["trajectories"]["line"]["start"] == "vector"


def test_bodies_have_segments_joints_and_limits(client: TestClient) -> None:
    bodies = client.get("/api/studio/bodies").json()
    robot = bodies["Robot"]
    assert robot["kind"] == "robot" and "panda_link8" in robot["segments"]
    assert robot["joints"][0] == "Robot.panda_joint1" and len(robot["joints"]) == 7
    assert len(robot["velocity_limits"]) == 7
    assert bodies["Table"] == {"kind": "object", "segments": ["base", "top"], "joints": [],
                               "velocity_limits": [], "lower": [], "upper": [], "home": []}
    # links only: a robot's joints are listed apart, never among the segments
    assert not [s for s in robot["segments"] if "joint" in s]
    assert len(robot["lower"]) == len(robot["upper"]) == len(robot["home"]) == 7
    assert robot["lower"][3] < robot["home"][3] < robot["upper"][3]


def test_save_writes_the_draft_not_the_session(client: TestClient, project_dir: Path) -> None:
    draft = client.get("/api/studio/saved").json()
    draft["object_frames"].append({"name": "mount", "body": "Robot", "segment": "panda_link8"})
    assert client.post("/api/studio/save", json={"project": draft}).json() == {
        "path": "project.yaml", "skill_files": []}
    text = (project_dir / "project.yaml").read_text()
    on_disk = yaml.safe_load(text)
    assert "mount" in {f["name"] for f in on_disk["object_frames"]}
    # the user's comments survive a save from the studio
    assert "# starts with the tool at the line's first end" in text
    assert "segment: panda_hand_tcp        # the manual's \"ee\"" in text
    assert (project_dir / "project.yaml.bak").read_text().startswith("# trace_line")
    assert "mount" not in {f["name"] for f in client.get("/api/project").json()["object_frames"]}
    assert "mount" in {f["name"] for f in client.get("/api/studio/saved").json()["object_frames"]}


def test_save_refuses_an_invalid_project(client: TestClient) -> None:
    response = client.post("/api/studio/save", json={"project": {"name": "x", "rate_hz": -1}})
    assert response.status_code == 422


def test_projects_lists_folders_beside(client: TestClient) -> None:
    projects = client.get("/api/studio/projects").json()
    assert {"name": "trace_line", "open": True} in [
        {"name": p["name"], "open": p["open"]} for p in projects]
    assert "Panda traces" in projects[0]["description"]


def test_built_front_end_is_served_at_root(session: Session, tmp_path: Path) -> None:
    dist = tmp_path / "dist"
    (dist / "assets").mkdir(parents=True)
    (dist / "index.html").write_text("<title>iTaSC Studio</title><div id=root></div>")
    (dist / "assets" / "app.js").write_text("console.log(1)")
    with TestClient(create_app(session, frontend_dir=dist)) as client:
        assert "id=root" in client.get("/").text
        assert client.get("/assets/app.js").text == "console.log(1)"
        assert client.get("/api/health").json()["status"] == "ok"


def test_root_explains_how_to_build_without_a_build(session: Session, tmp_path: Path) -> None:
    with TestClient(create_app(session, frontend_dir=tmp_path / "missing")) as client:
        page = client.get("/").text
        assert "npm run build" in page and 'href="/docs"' in page


# ------------------------------------------------------------------ other projects, diff
@pytest.fixture
def projects_root(tmp_path: Path) -> Path:
    """A projects root with trace_line and keep_distance."""
    root = tmp_path / "projects"
    for name in ("trace_line", "keep_distance"):
        shutil.copytree(PROJECTS / name, root / name)
    return root


@pytest.fixture
def root_client(projects_root: Path) -> Iterator[TestClient]:
    with TestClient(create_app(Session.open(projects_root / "trace_line"))) as test_client:
        yield test_client


def test_open_switches_the_session_and_stops_the_old_run(root_client: TestClient) -> None:
    session: Session = root_client.app.state.session  # type: ignore[attr-defined]
    old_runner = session.runner
    root_client.post("/api/run/start")
    listed = root_client.get("/api/studio/projects").json()
    assert [p["name"] for p in listed] == ["keep_distance", "trace_line"]
    assert "sphere" in next(p for p in listed if p["name"] == "keep_distance")["description"]
    opened = root_client.post("/api/studio/open", json={"path": "keep_distance"})
    assert opened.status_code == 200 and opened.json()["project"]["name"] == "keep_distance"
    assert not old_runner.alive and session.runner is not old_runner
    assert root_client.get("/api/project").json()["name"] == "keep_distance"
    assert root_client.get("/api/run").json()["state"] == "idle"
    assert "Ball" in root_client.get("/api/studio/bodies").json()
    listed = root_client.get("/api/studio/projects").json()
    assert {"name": "keep_distance", "open": True} in [
        {"name": p["name"], "open": p["open"]} for p in listed]
    # the live stream follows: its hello names the new project
    with root_client.websocket_connect("/api/live?rate=30") as ws:
        hello = ws.receive_json()
        assert hello["type"] == "hello" and hello["project"] == "keep_distance"


def test_open_stays_in_the_projects_root(root_client: TestClient) -> None:
    for path in ("../trace_line", "/etc", "a/b"):
        response = root_client.post("/api/studio/open", json={"path": path})
        assert response.status_code == 422, path
        assert response.json()["error"]["path"] == "body.path"
    missing = root_client.post("/api/studio/open", json={"path": "nowhere"})
    assert missing.status_code == 404 and "nowhere" in missing.json()["error"]["message"]
    assert root_client.get("/api/project").json()["name"] == "trace_line"


def test_an_invalid_project_leaves_the_open_one(root_client: TestClient,
                                                projects_root: Path) -> None:
    broken = projects_root / "broken"
    broken.mkdir()
    (broken / "project.yaml").write_text("name: broken\nrobots: [{name: R, model: nosuch}]\n")
    response = root_client.post("/api/studio/open", json={"path": "broken"})
    assert response.status_code == 422 and "nosuch" in response.json()["error"]["message"]
    assert str(projects_root) not in response.json()["error"]["message"]
    assert root_client.get("/api/project").json()["name"] == "trace_line"
    assert root_client.post("/api/run/step", json={"count": 2}).status_code == 200


def test_new_project_from_empty_and_from_a_template(root_client: TestClient,
                                                    projects_root: Path) -> None:
    made = root_client.post("/api/studio/new", json={"name": "fresh", "template": "empty"})
    assert made.status_code == 201
    assert made.json()["project"]["robots"][0]["model"] == "panda"
    assert yaml.safe_load((projects_root / "fresh" / "project.yaml").read_text())["name"] == "fresh"
    assert root_client.get("/api/project").json()["name"] == "fresh"
    copy = root_client.post("/api/studio/new", json={"name": "line2", "template": "trace_line"})
    assert copy.status_code == 201
    text = (projects_root / "line2" / "project.yaml").read_text()
    assert "name: line2" in text and "# trace_line" in text          # comments kept
    again = root_client.post("/api/studio/new", json={"name": "line2"})
    assert again.status_code == 409
    unknown = root_client.post("/api/studio/new", json={"name": "x", "template": "nosuch"})
    assert unknown.status_code == 404 and not (projects_root / "x").exists()


def test_preview_shows_the_diff_without_writing(client: TestClient, project_dir: Path) -> None:
    before = (project_dir / "project.yaml").read_text()
    draft = client.get("/api/studio/saved").json()
    draft["constraint_controllers"][0]["kp"] = 3.5
    preview = client.post("/api/studio/preview", json={"project": draft}).json()
    assert preview["before"] == before
    assert (project_dir / "project.yaml").read_text() == before
    removed = [line for line in preview["diff"].splitlines() if line.startswith("-kp") or
               line.startswith("-    kp")]
    added = [line for line in preview["diff"].splitlines() if line.startswith("+    kp")]
    assert removed and "10.0" in removed[0] and added and "3.5" in added[0]
    assert "# [1/s]" in added[0]                                   # the comment survives
    client.post("/api/studio/save", json={"project": draft})
    assert (project_dir / "project.yaml").read_text() == preview["after"]
    same = client.post("/api/studio/preview", json={"project": draft}).json()
    assert same["diff"] == ""


def test_rename_keeps_the_run_going(client: TestClient) -> None:
    session: Session = client.app.state.session  # type: ignore[attr-defined]
    client.post("/api/run/start")
    time.sleep(0.3)
    started = session.runner.app.ccs["CC_TraceLine"].trajectory_start_time
    t_before = client.get("/api/run").json()["time"]
    response = client.post("/api/studio/rename",
                           json={"resource": "tasks", "from": "CC_TraceLine", "to": "CC_Line"})
    assert response.status_code == 200
    assert [c["name"] for c in response.json()["constraint_controllers"]] == ["CC_Line"]
    status = client.get("/api/run").json()
    assert status["state"] == "running" and status["time"] >= t_before
    cc = session.runner.app.ccs["CC_Line"]
    assert cc.trajectory_start_time == started and cc.wy_global > 0
    # a frame rename: the VKC follows, the CC keeps its clock
    frame = client.post("/api/studio/rename", json={
        "resource": "object_frames", "from": "top_table", "to": "table_top"})
    assert frame.status_code == 200
    assert frame.json()["virtual_kinematic_chains"][0]["o2"] == "table_top"
    assert session.runner.app.ccs["CC_Line"].trajectory_start_time == started
    conflict = client.post("/api/studio/rename", json={
        "resource": "object_frames", "from": "table_top", "to": "endEffector_robot"})
    assert conflict.status_code == 409
    client.post("/api/run/stop")


def test_configure_with_renamed_ccs_keeps_their_clock(client: TestClient) -> None:
    session: Session = client.app.state.session  # type: ignore[attr-defined]
    client.post("/api/run/start")
    time.sleep(0.3)
    started = session.runner.app.ccs["CC_TraceLine"].trajectory_start_time
    project = client.get("/api/project").json()
    project["virtual_kinematic_chains"][0]["name"] = "VKC_Line"
    project["constraint_controllers"][0]["vkc"] = "VKC_Line"
    project["constraint_controllers"][0]["name"] = "CC_Line"
    assert client.put("/api/project", json=project).status_code == 200
    assert session.runner.app.ccs["CC_Line"].trajectory_start_time == started
    project["constraint_controllers"][0]["kp"] = 2.0        # a real change restarts it
    client.put("/api/project", json=project)
    assert session.runner.app.ccs["CC_Line"].trajectory_start_time > started
    client.post("/api/run/stop")


def test_a_rename_is_saved_in_place(client: TestClient, project_dir: Path) -> None:
    draft = client.get("/api/studio/saved").json()
    draft["constraint_controllers"][0]["name"] = "CC_Line"
    draft["virtual_kinematic_chains"][0]["name"] = "VKC_Line"
    draft["constraint_controllers"][0]["vkc"] = "VKC_Line"
    diff = client.post("/api/studio/preview", json={"project": draft}).json()["diff"]
    changed = [line for line in diff.splitlines()
               if line[:1] in "+-" and not line.startswith(("+++", "---"))]
    assert len(changed) == 6, changed           # three lines: two names and the reference
    assert any("CC_TraceLine" in line for line in changed if line.startswith("-"))
    client.post("/api/studio/save", json={"project": draft})
    text = (project_dir / "project.yaml").read_text()
    assert "name: CC_Line" in text and "kp: 10.0                       # [1/s]" in text
