"""The robot routes: the catalogue, a thumbnail, uploads into the project."""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import pytest
import trimesh
from fastapi.testclient import TestClient

from backend.routes import robots as robot_routes
from studio.robots import entries
from studio.robots.catalogue import catalogue_sources

ARM = """<robot name="arm">
  <link name="base"><visual><geometry><mesh filename="package://arm/meshes/b.stl"/>
  </geometry></visual></link>
  <link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="tool"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
</robot>"""


def zip_of(files: dict[str, bytes | str]) -> bytes:
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as archive:
        for name, data in files.items():
            archive.writestr(name, data)
    return out.getvalue()


def files_of(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def test_the_catalogue_lists_models_with_dof_and_thumbnail(
    client: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    subset = {n: s for n, s in catalogue_sources().items() if n in ("xarm7", "pr2", "ur_ur3")}
    monkeypatch.setattr(entries, "catalogue_sources", lambda: subset)
    entries.catalogue.cache_clear()
    try:
        response = client.get("/api/robots")
    finally:
        entries.catalogue.cache_clear()
    assert response.status_code == 200
    robots = {r["name"]: r for r in response.json()["robots"]}
    assert robots["xarm7"]["dof"] == 7 and robots["xarm7"]["end_effectors"][0] == "link_eef"
    assert robots["xarm7"]["thumbnail"] == "/api/robots/xarm7/thumbnail.png"
    assert robots["pr2"]["mobile_base"] and robots["pr2"]["joints"][:3] == [
        "base_x", "base_y", "base_yaw"]
    assert "ur3.urdf:6: <robot> has no name" in robots["ur_ur3"]["error"]


def test_a_thumbnail_is_a_png(client: TestClient, tmp_path: Path,
                              monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ITASC_CACHE_DIR", str(tmp_path))
    response = client.get("/api/robots/so101/thumbnail.png")
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == "image/png"
    assert response.content.startswith(b"\x89PNG\r\n\x1a\n")
    assert client.get("/api/robots/nothing/thumbnail.png").status_code == 404


def test_an_upload_lands_in_the_project(client: TestClient, project_dir: Path) -> None:
    stl = bytes(trimesh.creation.box((0.1, 0.1, 0.1)).export(file_type="stl"))
    data = zip_of({"arm/urdf/arm.urdf": ARM, "arm/meshes/b.stl": stl})
    response = client.post("/api/robots/upload", data={"name": "arm"},
                           files={"file": ("arm.zip", data, "application/zip")})
    assert response.status_code == 201, response.text
    assert response.json() == {"folder": "robots/arm", "model": "robots/arm/arm/urdf/arm.urdf",
                               "dof": 1, "joints": ["j1"]}
    assert (project_dir / "robots/arm/arm/meshes/b.stl").is_file()


def test_a_refused_upload_changes_nothing(client: TestClient, project_dir: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    before = files_of(project_dir)
    bad = zip_of({"arm.urdf": ARM.replace("package://arm/meshes/b.stl", "../../../x.stl")})
    response = client.post("/api/robots/upload", data={"name": "arm"},
                           files={"file": ("arm.zip", bad, "application/zip")})
    assert response.status_code == 422
    assert "arm.urdf:2: mesh '../../../x.stl' lies outside" in response.json()["error"]["message"]
    monkeypatch.setattr(robot_routes, "MAX_UPLOAD_BYTES", 10)
    response = client.post("/api/robots/upload", data={"name": "arm"},
                           files={"file": ("arm.zip", bad, "application/zip")})
    assert response.status_code == 413
    assert files_of(project_dir) == before
