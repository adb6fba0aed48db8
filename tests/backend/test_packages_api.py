"""Task packages over the API: export as a zip download, import by upload into the session."""

from __future__ import annotations

import hashlib
import io
import json
import stat
import zipfile
from pathlib import Path
from typing import Any

import pytest
import yaml
from backend_helpers import wait_for
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.commands import CommandError
from backend.routes import packages as packages_routes
from backend.security import LARGE_BODY_PATHS
from backend.session import Session

BIND = ["o1=endEffector_robot", "o2=top_table"]


def error_of(response: Any) -> dict[str, Any]:
    body = response.json()
    assert set(body) == {"error"}, body
    assert {"code", "message", "path"} <= set(body["error"])
    return dict(body["error"])


def folder_state(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` with a hash of its bytes."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def export(client: TestClient, name: str = "CC_TraceLine", **params: str) -> bytes:
    response = client.get(f"/api/tasks/{name}/package", params=params)
    assert response.status_code == 200, response.text
    return response.content


def upload(
    client: TestClient, data: bytes, as_name: str = "Line", bind: list[str] | None = None,
    **fields: Any,
) -> Any:
    form: dict[str, Any] = {"as_name": as_name, **fields}
    if bind is not None:
        form["bind"] = bind
    return client.post(
        "/api/packages/import",
        files={"file": ("task.zip", data, "application/zip")},
        data=form,
    )


def next_frame(ws: Any) -> dict[str, Any]:
    while True:
        message = json.loads(ws.receive_text())
        if message["type"] == "frame":
            return dict(message)


def zip_of(entries: dict[str, bytes], links: tuple[str, ...] = ()) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for name, data in entries.items():
            info = zipfile.ZipInfo(name)
            mode = stat.S_IFLNK | 0o777 if name in links else 0o644
            info.external_attr = mode << 16
            archive.writestr(info, data)
    return buffer.getvalue()


# --------------------------------------------------------------------------------- export
def test_export_is_a_zip_download_with_the_manifest(client: TestClient, project_dir: Path) -> None:
    before = folder_state(project_dir)
    response = client.get("/api/tasks/CC_TraceLine/package", params={"version": "2.1"})
    assert response.status_code == 200
    assert response.headers["content-type"] == "application/zip"
    assert response.headers["content-disposition"] == 'attachment; filename="TraceLine-2.1.zip"'
    with zipfile.ZipFile(io.BytesIO(response.content)) as archive:
        names = set(archive.namelist())
        manifest = yaml.safe_load(archive.read("task.yaml"))
    assert {"task.yaml", "params/defaults.yaml", "params/schema.json", "README.md"} <= names
    assert manifest["kind"] == "task_package" and manifest["version"] == "2.1"
    assert manifest["vkc"]["name"] == "VKC_{task}"
    assert [cc["name"] for cc in manifest["constraint_controllers"]] == ["CC_{task}"]
    # addressed by the VKC, the same task gives the same bytes; nothing is left behind
    assert export(client, "VKC_TraceLine", version="2.1") == response.content
    assert folder_state(project_dir) == before


def test_export_takes_the_running_project_with_its_live_edits(
    client: TestClient, project_dir: Path
) -> None:
    before = folder_state(project_dir)
    assert client.patch("/api/tasks/CC_TraceLine", json={"kp": 7.5}).is_success
    data = export(client, description="edited live")
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        manifest = yaml.safe_load(archive.read("task.yaml"))
        defaults = yaml.safe_load(archive.read("params/defaults.yaml"))
    assert manifest["constraint_controllers"][0]["kp"] == 7.5 and defaults["kp"] == 7.5
    assert manifest["description"] == "edited live"
    assert folder_state(project_dir) == before  # the temporary copy is gone


def test_export_errors(client: TestClient) -> None:
    unknown = client.get("/api/tasks/CC_Nope/package")
    assert unknown.status_code == 404 and error_of(unknown)["code"] == "not_found"
    bad_version = client.get("/api/tasks/CC_TraceLine/package", params={"version": "one"})
    assert bad_version.status_code == 422 and error_of(bad_version)["path"] == "query.version"
    on_joints = {"name": "CC_Joints", "priority": 2, "outputs": ["Robot.panda_joint1"]}
    assert client.post("/api/tasks", json=on_joints).status_code == 201
    # a CC on joints exports: its robot is the role robot (test_packages_robot_role_api.py)
    with zipfile.ZipFile(io.BytesIO(export(client, "CC_Joints"))) as archive:
        manifest = yaml.safe_load(archive.read("task.yaml"))
    assert set(manifest["roles"]) == {"robot"}
    assert manifest["constraint_controllers"][0]["outputs"] == ["robot.panda_joint1"]


# --------------------------------------------------------------------------------- import
def test_import_back_under_another_name_runs_in_the_session(
    client: TestClient, project_dir: Path
) -> None:
    data = export(client)
    response = upload(client, data, "Line", BIND, set=["trajectory.speed=0.05", "kp=8"])
    assert response.status_code == 201, response.text
    body = response.json()
    assert body["entry"] == {
        "name": "Line", "package": "packages/Line", "version": "1.0.0",
        "bind": {"o1": "endEffector_robot", "o2": "top_table"},
        "set": {"trajectory.speed": 0.05, "kp": 8},
    }
    assert body["vkc"]["name"] == "VKC_Line" and body["vkc"]["o2"] == "top_table"
    assert [t["spec"]["name"] for t in body["tasks"]] == ["CC_Line"]
    assert body["tasks"][0]["spec"]["trajectory"]["speed"] == 0.05
    # written into the project folder as the CLI does, and part of the running project
    assert (project_dir / "packages" / "Line" / "task.yaml").is_file()
    saved = yaml.safe_load((project_dir / "project.yaml").read_text())
    assert saved["tasks"][0]["name"] == "Line"
    assert client.get("/api/project").json()["tasks"][0]["bind"]["o1"] == "endEffector_robot"
    # it runs: streamed with the session's other task, its y moves
    client.post("/api/run/start")
    with client.websocket_connect("/api/live?rate=60") as ws:
        hello = json.loads(ws.receive_text())
        assert set(hello["tasks"]) == {"CC_TraceLine", "CC_Line"}
        first = next_frame(ws)["tasks"]["CC_Line"]

        def moved() -> bool:
            now = next_frame(ws)["tasks"]["CC_Line"]
            return any(abs(a - b) > 1e-3 for a, b in zip(now["y"], first["y"], strict=True))

        wait_for(moved, timeout=15.0)
        assert len(next_frame(ws)["tasks"]["CC_Line"]["e"]) == 6
    client.post("/api/run/stop")
    assert client.get("/api/run").json()["state"] == "idle"


def test_an_imported_task_is_listed_by_get_tasks(client: TestClient) -> None:
    assert upload(client, export(client), "Line", BIND).status_code == 201
    names = [t["spec"]["name"] for t in client.get("/api/tasks").json()]
    assert "CC_Line" in names


def test_reimport_needs_update(client: TestClient) -> None:
    data = export(client)
    assert upload(client, data, "Line", BIND).status_code == 201
    again = upload(client, data, "Line", BIND)
    assert again.status_code == 409 and error_of(again)["path"] == "body.as_name"
    updated = upload(client, export(client, version="1.1.0"), "Line", [], update="true",
                     set=["kp=3"])
    assert updated.status_code == 201, updated.text
    body = updated.json()
    assert body["updated_from"] == "1.0.0" and body["entry"]["version"] == "1.1.0"
    assert body["entry"]["bind"] == {"o1": "endEffector_robot", "o2": "top_table"}  # kept
    assert body["tasks"][0]["spec"]["kp"] == 3
    assert [t["name"] for t in client.get("/api/project").json()["tasks"]] == ["Line"]


@pytest.mark.parametrize(
    ("bind", "path"),
    [(None, "body.bind"), (["o1=endEffector_robot"], "body.bind"),
     (["o1=endEffector_robot", "o2=nowhere"], "body.bind"), (["o1"], "body.bind")],
)
def test_missing_or_bad_bindings_are_422(
    client: TestClient, project_dir: Path, bind: list[str] | None, path: str
) -> None:
    data = export(client)
    before = folder_state(project_dir)
    response = upload(client, data, "Line", bind)
    assert response.status_code == 422
    assert error_of(response)["path"] == path
    assert folder_state(project_dir) == before
    assert client.get("/api/project").json()["tasks"] == []


def test_bad_parameters_and_names_are_422(client: TestClient, project_dir: Path) -> None:
    data = export(client)
    before = folder_state(project_dir)
    unknown = upload(client, data, "Line", BIND, set=["nope=1"])
    assert unknown.status_code == 422 and error_of(unknown)["path"] == "body.set"
    out_of_bounds = upload(client, data, "Line", BIND, set=["kp=-1"])
    assert out_of_bounds.status_code == 422 and ">= 0" in error_of(out_of_bounds)["message"]
    bad_name = upload(client, data, "../Line", BIND)
    assert bad_name.status_code == 422 and error_of(bad_name)["path"] == "body.as_name"
    clash = upload(client, data, "TraceLine", BIND)  # would create VKC_TraceLine again
    assert clash.status_code == 409 and "VKC_TraceLine" in error_of(clash)["message"]
    assert folder_state(project_dir) == before


MANIFEST = b"format: 1\nkind: task_package\nname: X\nversion: 1.0.0\n"


@pytest.mark.parametrize(
    ("entries", "links", "rule"),
    [
        ({"task.yaml": MANIFEST, "../evil.yaml": b"x: 1\n"}, (), "path traversal"),
        ({"task.yaml": MANIFEST, "params/../../evil.yaml": b"x: 1\n"}, (), "path traversal"),
        ({"task.yaml": MANIFEST, "/etc/evil.yaml": b"x: 1\n"}, (), "absolute paths"),
        ({"task.yaml": MANIFEST, "fsm/link.yaml": b"/etc/passwd"}, ("fsm/link.yaml",), "links"),
        ({"task.yaml": MANIFEST, "fsm/hook.py": b"import os\n"}, (), "not part of a task"),
    ],
)
def test_malicious_zips_are_refused_and_change_nothing(
    client: TestClient, project_dir: Path, entries: dict[str, bytes], links: tuple[str, ...],
    rule: str,
) -> None:
    project_bytes = (project_dir / "project.yaml").read_bytes()
    before = folder_state(project_dir.parent)
    response = upload(client, zip_of(entries, links), "Evil", BIND)
    assert response.status_code == 422
    error = error_of(response)
    assert rule in error["message"] and error["path"] == "body.file"
    assert str(project_dir) not in error["message"]
    assert (project_dir / "project.yaml").read_bytes() == project_bytes
    assert folder_state(project_dir.parent) == before
    assert not (project_dir / "packages").exists()


def test_not_a_zip_is_422(client: TestClient) -> None:
    response = upload(client, b"hello, not a zip", "Line", BIND)
    assert response.status_code == 422
    assert "not a readable zip file" in error_of(response)["message"]


def test_uploads_above_the_limits_are_413(
    client: TestClient, project_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    before = folder_state(project_dir)
    # uploads may be larger than other request bodies (1 MiB), up to the package limit
    past_default = upload(client, b"\0" * (2 << 20), "Line", BIND)
    assert past_default.status_code == 422  # read by the route: not a zip
    assert "not a readable zip file" in error_of(past_default)["message"]
    other = client.put("/api/project", content=b"{" + b" " * (1 << 20) + b"}",
                       headers={"content-type": "application/json"})
    assert other.status_code == 413 and error_of(other)["code"] == "too_large"
    huge = upload(client, b"\0" * (LARGE_BODY_PATHS["/api/packages/import"] + 1), "Line", BIND)
    assert huge.status_code == 413 and error_of(huge)["code"] == "too_large"
    monkeypatch.setattr(packages_routes, "MAX_UPLOAD_BYTES", 100)  # the route's own limit
    big = upload(client, export(client), "Line", BIND)
    assert big.status_code == 413 and error_of(big)["path"] == "body.file"
    assert folder_state(project_dir) == before


def test_a_refusal_by_the_session_restores_the_project_folder(
    session: Session, project_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    with TestClient(create_app(session)) as client:
        data = export(client)
        before = folder_state(project_dir)

        async def refuse(_transform: Any) -> Any:
            raise CommandError("refused by the session", code="invalid_project")

        monkeypatch.setattr(session, "restructure", refuse)
        response = upload(client, data, "Line", BIND)
        assert response.status_code == 422 and "refused" in error_of(response)["message"]
        assert folder_state(project_dir) == before
        assert not (project_dir / "packages").exists()


def test_openapi_documents_the_package_routes(client: TestClient) -> None:
    paths = client.get("/openapi.json").json()["paths"]
    export_op = paths["/api/tasks/{name}/package"]["get"]
    assert "application/zip" in export_op["responses"]["200"]["content"]
    assert export_op["summary"] and "404" in export_op["responses"]
    import_op = paths["/api/packages/import"]["post"]
    body = import_op["requestBody"]["content"]
    assert "multipart/form-data" in body
    assert import_op["summary"] and {"409", "413", "422"} <= set(import_op["responses"])


def test_the_3d_view_draws_imported_tasks(client: TestClient, session: Session) -> None:
    from backend.viewer import scene_tasks

    assert upload(client, export(client), "Line", BIND).status_code == 201
    vkcs, ccs = scene_tasks(session.spec, session.project_dir)
    assert [v.name for v in vkcs] == ["VKC_TraceLine", "VKC_Line"]
    assert [c.name for c in ccs] == ["CC_TraceLine", "CC_Line"]


# -------------------------------------------------------------------------------- library
def check(client: TestClient, data: bytes, as_name: str = "Line",
          bind: list[str] | None = None, **fields: Any) -> dict[str, Any]:
    """The dry run of an import (must answer 200)."""
    form: dict[str, Any] = {"as_name": as_name, **fields}
    if bind is not None:
        form["bind"] = bind
    response = client.post("/api/packages/check",
                           files={"file": ("task.zip", data, "application/zip")}, data=form)
    assert response.status_code == 200, response.text
    return dict(response.json())


def test_the_library_lists_packages_on_disk_without_importing_them(
    client: TestClient, project_dir: Path
) -> None:
    assert client.get("/api/packages").json() == {"packages": [], "problems": []}
    data = export(client)
    assert upload(client, data, "Line", BIND).status_code == 201
    (project_dir / "packages" / "shared.zip").write_bytes(export(client, version="2.0"))
    (project_dir / "packages" / "broken.zip").write_bytes(b"not a zip")
    before = folder_state(project_dir)
    listing = client.get("/api/packages").json()
    assert [(p["id"], p["version"]) for p in listing["packages"]] == [
        ("packages/Line", "1.0.0"), ("packages/shared.zip", "2.0")]
    line = listing["packages"][0]
    assert line["source"] == "project" and line["imported_as"] == ["Line"]
    assert line["name"] == "TraceLine" and set(line["roles"]) == {"o1", "o2"}
    assert line["roles"]["o1"]["kind"] == "object_frame"
    assert line["roles"]["o1"]["end"].startswith("start of VKC_{task}")
    assert line["parameters"]["properties"]["kp"]["x-unit"] == "1/s"
    assert line["defaults"]["kp"] == 10.0
    assert line["constraint_controllers"][0]["name"] == "CC_{task}"
    assert "# Task package `TraceLine`" in line["readme"]
    assert listing["packages"][1]["imported_as"] == []
    assert [p["id"] for p in listing["problems"]] == ["packages/broken.zip"]
    assert "not a readable zip file" in listing["problems"][0]["message"]
    assert str(project_dir) not in listing["problems"][0]["message"]
    # one package, and its zip: the folder zipped gives back the exported bytes
    assert client.get("/api/packages/shared.zip").json()["version"] == "2.0"
    download = client.get("/api/packages/Line/download")
    assert download.status_code == 200
    assert download.headers["content-disposition"] == 'attachment; filename="TraceLine-1.0.0.zip"'
    assert download.content == data
    missing = client.get("/api/packages/Nope")
    assert missing.status_code == 404 and "Line" in error_of(missing)["message"]
    assert client.get("/api/packages/..%2Fproject.yaml").status_code in (404, 422)
    unreadable = client.get("/api/packages/broken.zip")
    assert unreadable.status_code == 422 and error_of(unreadable)["path"] == "path.name"
    assert folder_state(project_dir) == before  # reading writes nothing
    assert [t["name"] for t in client.get("/api/project").json()["tasks"]] == ["Line"]


def test_inspect_reads_an_upload_and_writes_nothing(client: TestClient, project_dir: Path) -> None:
    data = export(client)
    before = folder_state(project_dir)
    response = client.post("/api/packages/inspect",
                           files={"file": ("task.zip", data, "application/zip")})
    assert response.status_code == 200, response.text
    info = response.json()
    assert info["source"] == "upload" and info["name"] == "TraceLine"
    assert info["parameters"]["properties"]["trajectory.speed"]["default"] == 0.1
    evil = client.post("/api/packages/inspect", files={"file": ("evil.zip", zip_of(
        {"task.yaml": MANIFEST, "../evil.yaml": b"x: 1\n"}), "application/zip")})
    assert evil.status_code == 422 and "path traversal" in error_of(evil)["message"]
    assert error_of(evil)["path"] == "body.file"
    assert folder_state(project_dir) == before
    assert client.get("/api/project").json()["tasks"] == []


def test_the_dry_run_reports_every_problem_at_its_field(
    client: TestClient, project_dir: Path
) -> None:
    data = export(client)
    before = folder_state(project_dir)
    result = check(client, data, "Line", ["o2=nowhere"],
                   set=["kp=-1", "nope=3", "trajectory.speed=fast"])
    assert result["valid"] is False and result["preview"] is None
    errors = {e["path"]: e["message"] for e in result["errors"]}
    assert set(errors) == {"body.bind.o1", "body.bind.o2", "body.set.kp", "body.set.nope",
                           "body.set.trajectory.speed"}
    assert "choose the object frame for role o1" in errors["body.bind.o1"]
    assert "'nowhere' is no object frame" in errors["body.bind.o2"]
    assert "endEffector_robot" in errors["body.bind.o2"]  # the frames one may choose
    assert ">= 0" in errors["body.set.kp"]
    assert "no parameter 'nope'" in errors["body.set.nope"]
    assert "must be number" in errors["body.set.trajectory.speed"]
    bad_name = check(client, data, "1Line", BIND)
    assert [e["path"] for e in bad_name["errors"]] == ["body.as_name"]
    clash = check(client, data, "TraceLine", BIND)  # VKC_TraceLine exists
    assert clash["valid"] is False and "VKC_TraceLine" in clash["errors"][0]["message"]
    assert clash["errors"][0]["path"] == "body.as_name"
    assert folder_state(project_dir) == before
    assert client.get("/api/project").json()["tasks"] == []


def test_the_dry_run_previews_what_the_import_adds(client: TestClient, project_dir: Path) -> None:
    data = export(client)
    before = folder_state(project_dir)
    result = check(client, data, "Line", BIND, set=["trajectory.speed=0.05"])
    assert result["valid"] is True and result["errors"] == []
    preview = result["preview"]
    assert preview["entry"] == {
        "name": "Line", "package": "packages/Line", "version": "1.0.0",
        "bind": {"o1": "endEffector_robot", "o2": "top_table"},
        "set": {"trajectory.speed": 0.05},
    }
    assert preview["vkc"]["name"] == "VKC_Line" and preview["vkc"]["o1"] == "endEffector_robot"
    assert [c["name"] for c in preview["constraint_controllers"]] == ["CC_Line"]
    assert preview["constraint_controllers"][0]["trajectory"]["speed"] == 0.05
    assert "packages/Line/task.yaml" in preview["files"]
    assert preview["fsm"] is None and preview["updated_from"] is None
    assert folder_state(project_dir) == before  # nothing written, the session unchanged
    assert client.get("/api/project").json()["tasks"] == []
    # the preview is what the import then does
    imported = upload(client, data, "Line", BIND, set=["trajectory.speed=0.05"]).json()
    assert imported["entry"] == preview["entry"]
    assert imported["vkc"] == preview["vkc"]
    # now the name is taken; with update the old bindings are kept
    again = check(client, data, "Line", BIND)
    assert again["valid"] is False and "already imported" in again["errors"][0]["message"]
    update = check(client, export(client, version="1.1"), "Line", [], update="true")
    assert update["valid"] is True
    assert update["preview"]["updated_from"] == "1.0.0"
    assert update["preview"]["entry"]["bind"]["o2"] == "top_table"


def test_the_dry_run_refuses_to_replace_another_tasks_fsm_file(
    client: TestClient, project_dir: Path
) -> None:
    with zipfile.ZipFile(io.BytesIO(export(client))) as archive:
        files = {n: archive.read(n) for n in archive.namelist()}
    manifest = yaml.safe_load(files["task.yaml"])
    fsm_folder = project_dir / "skills" / "tasks"
    fsm_folder.mkdir(parents=True)
    (fsm_folder / "Trace.yaml").write_text("# a file of the project\n")
    manifest["fsm"] = "fsm/trace.yaml"
    files["task.yaml"] = yaml.safe_dump(manifest).encode()
    files["fsm/trace.yaml"] = b"name: '{task}_Trace'\ntask: CC_{task}\n"
    result = check(client, zip_of(files), "Trace", BIND)
    assert result["valid"] is False
    assert result["errors"][0]["path"] == "body.as_name"
    assert "exists and was not installed by task 'Trace'" in result["errors"][0]["message"]
    other = check(client, zip_of(files), "Line", BIND)
    assert other["valid"] is True and other["preview"]["fsm"] == "skills/tasks/Line.yaml"
    assert "skills/tasks/Line.yaml" in other["preview"]["files"]


def test_openapi_documents_the_library_routes(client: TestClient) -> None:
    paths = client.get("/openapi.json").json()["paths"]
    assert paths["/api/packages"]["get"]["summary"]
    assert "404" in paths["/api/packages/{name}"]["get"]["responses"]
    download = paths["/api/packages/{name}/download"]["get"]
    assert "application/zip" in download["responses"]["200"]["content"]
    for route in ("/api/packages/inspect", "/api/packages/check"):
        operation = paths[route]["post"]
        assert "multipart/form-data" in operation["requestBody"]["content"]
        assert "422" in operation["responses"]
