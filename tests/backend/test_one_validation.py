"""One validation path: ``itasc-studio validate``, ``POST /api/project/validate`` and the
package import's dry run (``POST /api/packages/check``) find the same problems of the same
broken project, because all three call :func:`studio.project.validation.validate_document`
(the dry run with the task's VKC and CCs added)."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest
import yaml
from fastapi.testclient import TestClient

from backend.package_check import dry_run_import
from backend.session import Session
from studio.cli import main
from studio.project.packages import read_package_isolated
from studio.project.schema import ProjectSpec

BIND = ["o1=endEffector_robot", "o2=top_table"]
PREFIX = "the project would not validate with the task: "


def broken_data(project_dir: Path) -> dict[str, object]:
    """trace_line with three problems the schema lets through (found by the cross-reference
    checks): a start pose of the wrong length, a frame on a segment the robot does not have,
    a CC gain vector of the wrong length."""
    data = yaml.safe_load((project_dir / "project.yaml").read_text(encoding="utf-8"))
    data["robots"][0]["q"] = [0.0, 0.0]
    data["object_frames"].append({"name": "nowhere", "body": "Robot", "segment": "no_link"})
    data["constraint_controllers"][0]["kp"] = [1.0, 2.0]
    return dict(data)


def cli_problems(folder: Path, capsys: pytest.CaptureFixture[str]) -> list[str]:
    """``path: message`` of each problem ``itasc-studio validate`` prints."""
    assert main(["validate", str(folder)]) == 1
    lines = capsys.readouterr().err.splitlines()
    pattern = re.compile(rf"^{re.escape(str(folder / 'project.yaml'))}:\d+:\d+: (.*)$")
    found = [m.group(1) for line in lines if (m := pattern.match(line))]
    assert len(found) == len(lines) - 1, lines  # and the count line
    return found


def test_cli_route_and_package_check_report_the_same_problems(
    client: TestClient, session: Session, project_dir: Path, tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    data = broken_data(project_dir)
    folder = tmp_path / "broken"  # the same folder's files (URDFs, skills), a broken project
    shutil.copytree(project_dir, folder)
    (folder / "project.yaml").write_text(yaml.safe_dump(data, sort_keys=False),
                                         encoding="utf-8")
    from_cli = cli_problems(folder, capsys)
    assert len(from_cli) == 3, from_cli
    assert any(p.startswith("robots.0.q: ") for p in from_cli), from_cli
    assert any(p.startswith("object_frames.2.segment: ") for p in from_cli), from_cli
    assert any(p.startswith("constraint_controllers.0.kp: ") for p in from_cli), from_cli

    verdict = client.post("/api/project/validate", json=data).json()
    assert verdict["valid"] is False
    assert sorted(verdict["errors"]) == sorted(from_cli)

    package_zip = client.get("/api/tasks/CC_TraceLine/package").content
    package = read_package_isolated(package_zip, "task.zip")
    check = dry_run_import(ProjectSpec.model_validate(data), folder, package, "Line", BIND,
                           [], False)
    assert check.valid is False
    messages = [problem.message for problem in check.errors]
    assert all(m.startswith(PREFIX) for m in messages), messages
    assert sorted(m.removeprefix(PREFIX) for m in messages) == sorted(from_cli)


def test_a_valid_project_is_valid_on_every_path(
    client: TestClient, project_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["validate", str(project_dir)]) == 0
    capsys.readouterr()
    project = client.get("/api/project").json()
    assert client.post("/api/project/validate", json=project).json() == {
        "valid": True, "errors": []}
    package = read_package_isolated(client.get("/api/tasks/CC_TraceLine/package").content,
                                    "task.zip")
    spec = ProjectSpec.model_validate(project)
    check = dry_run_import(spec, project_dir, package, "Line", BIND, [], False)
    assert check.valid, check.errors
