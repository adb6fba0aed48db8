"""A package with the role robot over the API: the library describes the role, the dry
run checks it against the project's robots, and the import expands the CC onto the bound
robot's joints (trace_line's robot is "Robot"; the package comes from laser_tracing's
LeftArm)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient

from studio.project.task_io import export_task

LASER = Path(__file__).parents[2] / "projects" / "laser_tracing"


def _form(client: TestClient, route: str, data: bytes, bind: list[str]) -> Any:
    return client.post(route, files={"file": ("posture.zip", data, "application/zip")},
                       data={"as_name": "Hold", "bind": bind})


def test_a_posture_package_binds_its_robot_over_the_api(client: TestClient,
                                                        tmp_path: Path) -> None:
    data = export_task(LASER, "CC_PostureLeft", tmp_path / "posture.zip").path.read_bytes()
    info = client.post("/api/packages/inspect",
                       files={"file": ("posture.zip", data, "application/zip")}).json()
    assert info["vkc"] is None and info["roles"]["robot"]["kind"] == "robot"
    wrong = _form(client, "/api/packages/check", data, ["robot=LeftArm"]).json()
    assert not wrong["valid"]
    assert [e["path"] for e in wrong["errors"]] == ["body.bind.robot"]
    assert "no robot of this project (robots: Robot)" in wrong["errors"][0]["message"]
    stray = _form(client, "/api/packages/check", data, ["robot=Robot", "o1=top_table"]).json()
    assert not stray["valid"] and "no role 'o1' (roles: robot)" in str(stray["errors"])
    ok = _form(client, "/api/packages/check", data, ["robot=Robot"]).json()
    assert ok["valid"], ok
    preview = ok["preview"]
    assert preview["vkc"] is None and preview["entry"]["bind"] == {"robot": "Robot"}
    (cc,) = preview["constraint_controllers"]
    assert cc["outputs"] == [f"Robot.panda_joint{i}" for i in range(1, 8)]
    answer = _form(client, "/api/packages/import", data, ["robot=Robot"])
    assert answer.status_code == 201, answer.text
    imported = answer.json()
    assert imported["vkc"] is None and [t["spec"]["name"] for t in imported["tasks"]] == [
        "CC_Hold"]
    names = {t["spec"]["name"] for t in client.get("/api/tasks").json()}
    assert "CC_Hold" in names
