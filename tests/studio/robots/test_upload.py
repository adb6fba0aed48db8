"""Uploading a robot as a zip: installed into the project, or refused and nothing changed."""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import pytest
import trimesh

from studio.robots import upload
from studio.robots.upload import UploadError, install_robot_zip
from studio.scene.robot import Robot

ARM = """<?xml version="1.0"?>
<robot name="arm">
  <link name="base">
    <visual><geometry><mesh filename="{mesh}"/></geometry></visual>
  </link>
  <link name="tool"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="tool"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="10" velocity="1.5"/>
  </joint>
</robot>
"""


def stl() -> bytes:
    return bytes(trimesh.creation.box((0.1, 0.1, 0.1)).export(file_type="stl"))


def zip_of(files: dict[str, bytes | str]) -> bytes:
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as archive:
        for name, data in files.items():
            archive.writestr(name, data)
    return out.getvalue()


def snapshot(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.fixture
def project(tmp_path: Path) -> Path:
    folder = tmp_path / "project"
    folder.mkdir()
    (folder / "project.yaml").write_text("format: 1\nname: p\n")
    return folder


def test_a_zip_with_package_meshes_is_installed_and_loads(project: Path) -> None:
    data = zip_of({"arm/urdf/arm.urdf": ARM.format(mesh="package://arm/meshes/base.stl"),
                   "arm/meshes/base.stl": stl()})
    installed = install_robot_zip(project, data, "my_arm")
    assert installed.model == "robots/my_arm/arm/urdf/arm.urdf"
    assert installed.dof == 1 and installed.joints == ("j1",)
    assert (project / "robots/my_arm/arm/meshes/base.stl").is_file()
    robot = Robot.from_model_name("A", installed.model, project_dir=project)
    assert robot.joint_names == ["j1"]
    assert robot.velocity_limit[0] == pytest.approx(1.5)


def test_a_relative_mesh_path_resolves_in_the_upload(project: Path) -> None:
    data = zip_of({"arm.urdf": ARM.format(mesh="meshes/base.stl"), "meshes/base.stl": stl()})
    assert install_robot_zip(project, data, "flat").model == "robots/flat/arm.urdf"


@pytest.mark.parametrize(("files", "message"), [
    ({"arm.urdf": "<robot name='arm'><link name='a'></robot>"},
     r"robots/bad/arm\.urdf:1:\d+: not well-formed XML"),
    ({"arm.urdf": ARM.replace('<child link="tool"/>', '<child link="nope"/>')
      .format(mesh="m.stl"), "m.stl": stl()},
     r"robots/bad/arm\.urdf:8: joint 'j1': child link 'nope' does not exist"),
    ({"arm.urdf": ARM.replace(' effort="10"', "").format(mesh="m.stl"), "m.stl": stl()},
     r"arm\.urdf:10: revolute joint 'j1': <limit> has no effort"),
    ({"arm/arm.urdf": ARM.format(mesh="../../outside.stl"), "arm/m.stl": stl()},
     r"arm\.urdf:4: mesh '\.\./\.\./outside\.stl' lies outside"),
    ({"arm.urdf": ARM.format(mesh="package://arm/../../../x.stl")},
     r"arm\.urdf:4: mesh 'package://arm/\.\./\.\./\.\./x\.stl' leaves its package"),
    ({"arm.urdf": ARM.format(mesh="/etc/hostname.stl")}, r"arm\.urdf:4: .* lies outside"),
    ({"arm.urdf": ARM.format(mesh="missing.stl")}, r"arm\.urdf:4: mesh 'missing\.stl' not found"),
    ({"arm.urdf": ARM.format(mesh="m.stl"), "m.stl": b"solid nothing\nendsolid\n"},
     r"mesh file .*m\.stl: "),
    ({"../evil.urdf": ARM.format(mesh="m.stl")}, r"zip entry '\.\./evil\.urdf': .*leaves"),
    ({"a.urdf": ARM.format(mesh="m.stl"), "b.urdf": ARM.format(mesh="m.stl")},
     r"exactly one \.urdf file"),
])
def test_a_bad_upload_is_refused_and_changes_nothing(
    project: Path, files: dict[str, bytes | str], message: str
) -> None:
    before = snapshot(project)
    with pytest.raises(UploadError, match=message):
        install_robot_zip(project, zip_of(files), "bad")
    assert snapshot(project) == before


def test_an_oversized_upload_or_file_is_refused(project: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    before = snapshot(project)
    data = zip_of({"arm.urdf": ARM.format(mesh="m.stl"), "m.stl": stl()})
    monkeypatch.setattr(upload, "MAX_UPLOAD_BYTES", len(data) - 1)
    with pytest.raises(UploadError, match="more than the limit"):
        install_robot_zip(project, data, "big")
    monkeypatch.setattr(upload, "MAX_UPLOAD_BYTES", 1 << 30)
    monkeypatch.setattr(upload, "MAX_MESH_BYTES", 100)
    with pytest.raises(UploadError, match=r"zip entry 'm\.stl': .*limit .* for one file"):
        install_robot_zip(project, data, "big")
    assert snapshot(project) == before


def test_not_a_zip_and_a_taken_name_are_refused(project: Path) -> None:
    with pytest.raises(UploadError, match="not a zip file"):
        install_robot_zip(project, b"hello", "x")
    data = zip_of({"arm.urdf": ARM.format(mesh="m.stl"), "m.stl": stl()})
    install_robot_zip(project, data, "x")
    with pytest.raises(UploadError, match="exists already"):
        install_robot_zip(project, data, "x")


def test_a_project_urdf_whose_mesh_leaves_the_project_is_refused(project: Path) -> None:
    (project / "robots").mkdir()
    (project.parent / "secret.stl").write_bytes(stl())
    (project / "robots" / "arm.urdf").write_text(ARM.format(mesh="../../secret.stl"))
    with pytest.raises(ValueError, match=r"arm\.urdf:4: mesh '\.\./\.\./secret\.stl' lies "
                       "outside"):
        Robot.from_model_name("A", "robots/arm.urdf", project_dir=project)
    (project / "robots" / "arm.urdf").write_text(ARM.format(mesh=project.parent / "secret.stl"))
    with pytest.raises(ValueError, match="lies outside"):
        Robot.from_model_name("A", "robots/arm.urdf", project_dir=project)
    (project / "robots" / "link.stl").symlink_to(project.parent / "secret.stl")
    (project / "robots" / "arm.urdf").write_text(ARM.format(mesh="link.stl"))
    with pytest.raises(ValueError, match=r"'link\.stl' lies outside"):
        Robot.from_model_name("A", "robots/arm.urdf", project_dir=project)
    (project / "robots" / "arm.urdf").write_text(ARM.format(mesh="../inside.stl"))
    assert Robot.from_model_name("A", "robots/arm.urdf", project_dir=project).n_joints == 1
