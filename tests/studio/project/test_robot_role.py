"""Task packages with the role ``robot``: a CC on a robot's joints (a posture task, or a
VKC task with joint outputs) exports with its robot as a role, written ``robot.JOINT``, and
imports into a project whose robot has another name."""

from __future__ import annotations

import shutil
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from project_helpers import PACKAGE_TARGET, TRACE_LINE, snapshot, write_project

from studio.cli import main
from studio.project.errors import ProjectValidationError
from studio.project.io import load_project, open_project
from studio.project.packages import PackageError, read_package_zip
from studio.project.task_io import export_task, import_task
from studio.run import run_application

PROJECTS = Path(__file__).parents[3] / "projects"
LASER = PROJECTS / "laser_tracing"
PANDA_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]


@pytest.fixture
def posture(tmp_path: Path) -> Path:
    out = tmp_path / "posture.zip"
    result = export_task(LASER, "CC_PostureLeft", out)
    assert result.name == "PostureLeft" and result.ccs == ["CC_{task}"]
    return out


def test_a_joint_only_cc_exports_with_the_role_robot(posture: Path) -> None:
    manifest = yaml.safe_load(zipfile.ZipFile(posture).read("task.yaml"))
    assert set(manifest["roles"]) == {"robot"}
    assert "panda" in manifest["roles"]["robot"]["description"]
    assert "vkc" not in manifest
    (cc,) = manifest["constraint_controllers"]
    assert cc["outputs"] == [f"robot.{j}" for j in PANDA_JOINTS]
    assert "vkc" not in cc
    assert b"LeftArm" not in zipfile.ZipFile(posture).read("task.yaml")
    assert read_package_zip(posture).roles == ("robot",)
    readme = zipfile.ZipFile(posture).read("README.md").decode()
    assert "--bind robot=ROBOT" in readme and "--bind o1" not in readme


def test_the_robot_role_binds_to_a_robot_of_another_name(
    posture: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fresh = write_project(tmp_path / "fresh", PACKAGE_TARGET.format(name="fresh"))
    before = snapshot(fresh)
    with pytest.raises(PackageError, match=r"bind must give the roles robot \(missing robot\)"):
        import_task(fresh, posture, "Hold", {"o1": "tool"})
    with pytest.raises(PackageError, match="role robot is bound to unknown robot 'LeftArm' "
                       r"\(robots: Arm\)"):
        import_task(fresh, posture, "Hold", {"robot": "LeftArm"})
    assert snapshot(fresh) == before
    code = main(["import-task", str(fresh), str(posture), "--as", "Hold", "--bind", "robot=Arm",
                 "--set", "kp=2.0"])
    assert code == 0, capsys.readouterr().err
    (task,) = load_project(fresh).tasks
    assert task.bind == {"robot": "Arm"} and task.set == {"kp": 2.0}
    app = open_project(fresh)
    cc = app.ccs["CC_Hold"]
    assert cc.output_names == [f"Arm.{j}" for j in PANDA_JOINTS]
    assert cc.output_units == ["rad"] * 7
    # alone in the project, the posture holds the joints where they start (its default
    # trajectory holds the outputs' first values); its errors are reported in radians
    q0 = app.robots.q.copy()
    result = run_application(app, 0.5)
    assert result.report["tasks"]["CC_Hold"]["outputs"]["Arm.panda_joint1"]["unit"] == "rad"
    np.testing.assert_allclose(app.robots.q, q0, atol=1e-9)


def test_a_robot_without_those_joints_is_refused_and_nothing_changes(
    posture: Path, tmp_path: Path
) -> None:
    ur5 = tmp_path / "keep_distance"
    shutil.copytree(PROJECTS / "keep_distance", ur5)
    before = snapshot(ur5)
    with pytest.raises(ProjectValidationError, match="panda_joint1"):
        import_task(ur5, posture, "Hold", {"robot": "Robot"})
    assert snapshot(ur5) == before


def test_a_vkc_task_with_joint_outputs_gets_the_robot_role(tmp_path: Path) -> None:
    project = write_project(tmp_path / "trace", (TRACE_LINE / "project.yaml").read_text()
                            .replace("    outputs: [x, y, z, rx, ry, rz]",
                                     "    outputs: [x, y, z, rx, ry, Robot.panda_joint7]"))
    out = tmp_path / "line.zip"
    export_task(project, "CC_TraceLine", out)
    manifest = yaml.safe_load(zipfile.ZipFile(out).read("task.yaml"))
    assert list(manifest["roles"]) == ["o1", "o2", "robot"]
    assert manifest["constraint_controllers"][0]["outputs"][-1] == "robot.panda_joint7"
    fresh = write_project(tmp_path / "fresh", PACKAGE_TARGET.format(name="fresh"))
    import_task(fresh, out, "Line", {"o1": "tool", "o2": "desk_top", "robot": "Arm"})
    app = open_project(fresh)
    assert app.ccs["CC_Line"].output_names[-1] == "Arm.panda_joint7"


def test_export_refuses_joints_of_two_robots_and_unknown_joints(tmp_path: Path) -> None:
    text = (LASER / "project.yaml").read_text()
    two = text.replace("              LeftArm.panda_joint7]",
                       "              LeftArm.panda_joint7, RightArm.panda_joint1]")
    project = write_project(tmp_path / "two", two)
    (project / "skills").mkdir(exist_ok=True)
    with pytest.raises(PackageError, match="joints of LeftArm and RightArm; a task package "
                       "binds one robot"):
        export_task(project, "CC_PostureLeft", tmp_path / "x.zip")
    assert not (tmp_path / "x.zip").exists()


@pytest.mark.slow
def test_every_cc_of_every_example_project_exports() -> None:
    for folder in sorted(p for p in PROJECTS.iterdir() if (p / "project.yaml").is_file()):
        for cc in load_project(folder).constraint_controllers:
            with tempfile.TemporaryDirectory() as temporary:
                result = export_task(folder, cc.name, Path(temporary) / "task.zip")
                assert read_package_zip(result.path).manifest.constraint_controllers
