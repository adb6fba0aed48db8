"""The browser studio's routes (``/api/studio/*``) and the serving of the built front end."""

from __future__ import annotations

from pathlib import Path

import yaml
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.session import Session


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
                               "velocity_limits": []}


def test_save_writes_the_draft_not_the_session(client: TestClient, project_dir: Path) -> None:
    draft = client.get("/api/studio/saved").json()
    draft["object_frames"].append({"name": "mount", "body": "Robot", "segment": "panda_link8"})
    assert client.post("/api/studio/save", json={"project": draft}).json() == {
        "path": "project.yaml"}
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
    assert {"name": "trace_line", "open": True} in projects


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
