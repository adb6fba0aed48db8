"""A robot uploaded as a zip (its URDF and meshes), installed into the project folder.

The zip is checked completely before anything lands in the project, and unpacked into a
temporary folder first; only when every check passed is that folder moved to
``robots/NAME/`` of the project (so the project stays self-contained: ``robots[].model:
robots/NAME/…/arm.urdf``). A refusal (:class:`UploadError`, a clear one-line message)
leaves the project folder as it was. The checks:

* the upload is at most :data:`MAX_UPLOAD_BYTES`, a zip with at most :data:`MAX_FILES`
  entries and :data:`MAX_UNPACKED_BYTES` unpacked; every entry at most
  :data:`~studio.scene.meshes.MAX_MESH_BYTES` (a URDF at most
  :data:`~studio.robots.urdf_text.MAX_URDF_BYTES`);
* every entry's name is a relative path inside the upload (no ``..``, no absolute path,
  no backslash: :func:`studio.project.paths.path_problem`), no links, no duplicates;
* exactly one ``.urdf`` file (or the one named), which reads as a URDF (the checks of
  :mod:`studio.robots.urdf_text`, ``file:line:`` messages) and pinocchio builds;
* every mesh it names exists inside the upload (``package://`` resolved inside it:
  :mod:`studio.robots.mesh_paths`) and, for STL/OBJ/GLB, is a mesh trimesh reads within
  the limits of :mod:`studio.scene.meshes`.
"""

from __future__ import annotations

import io
import re
import shutil
import stat
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import IO

from studio.project.errors import ProjectError
from studio.project.paths import inside_project, path_problem
from studio.robots.mesh_paths import mesh_elements
from studio.robots.urdf_text import MAX_URDF_BYTES, UrdfError, prepared_urdf_text, read_urdf
from studio.scene.meshes import MAX_MESH_BYTES, MeshError, is_mesh_path, load_mesh
from studio.scene.models import RobotModelInfo
from studio.scene.robot import Robot, build_urdf_models

#: Largest upload [bytes].
MAX_UPLOAD_BYTES = 64 << 20
#: Largest total of the unpacked files [bytes].
MAX_UNPACKED_BYTES = 256 << 20
#: Most entries of one zip.
MAX_FILES = 2000
#: The project folder uploaded robots go to.
ROBOTS_FOLDER = "robots"
NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_-]{0,63}$")


class UploadError(ProjectError):
    """An upload that is refused (nothing was written into the project)."""


@dataclass(frozen=True)
class InstalledRobot:
    """A robot installed into a project.

    Attributes:
        folder: its folder relative to the project (``robots/NAME``).
        model: what ``robots[].model`` names (the URDF relative to the project).
        dof: its controlled joints.
        joints: their names.
    """

    folder: str
    model: str
    dof: int
    joints: tuple[str, ...]


def install_robot_zip(project_dir: Path, data: bytes, name: str,
                      urdf: str | None = None) -> InstalledRobot:
    """Check the zip ``data`` and install it as ``robots/<name>/`` of ``project_dir``.

    Args:
        project_dir: the project folder.
        data: the zip file's bytes.
        name: the folder name (letters, digits, ``_``, ``-``).
        urdf: the URDF inside the zip when it holds several (its path in the zip).

    Raises:
        UploadError: refused (see the module's docstring); nothing changed in the project.
    """
    if not NAME.match(name):
        raise UploadError(f"robot name {name!r}: use letters, digits, _ and - (at most 64, "
                          "not starting with a digit)")
    if len(data) > MAX_UPLOAD_BYTES:
        raise UploadError(f"the upload is {len(data) >> 20} MB, more than the limit of "
                          f"{MAX_UPLOAD_BYTES >> 20} MB")
    target = inside_project(project_dir, f"{ROBOTS_FOLDER}/{name}", "robot folder")
    if target.exists():
        raise UploadError(f"{ROBOTS_FOLDER}/{name} exists already in the project: choose "
                          "another name")
    entries = _checked_entries(data)
    urdf_entry = _the_urdf(entries, urdf)
    with tempfile.TemporaryDirectory(prefix="itasc-robot-") as scratch:
        staging = Path(scratch) / name
        _unpack(data, entries, staging)
        installed = _check_unpacked(staging, urdf_entry, name)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(str(staging), str(target))
    return installed


def _checked_entries(data: bytes) -> list[zipfile.ZipInfo]:
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
    except (zipfile.BadZipFile, ValueError) as error:
        raise UploadError(f"the upload is not a zip file ({error})") from None
    with archive:
        infos = [i for i in archive.infolist() if not i.is_dir()]
    if len(infos) > MAX_FILES:
        raise UploadError(f"the zip has {len(infos)} files, more than the limit of {MAX_FILES}")
    total = 0
    seen: set[str] = set()
    for info in infos:
        problem = path_problem(info.filename)
        if problem is not None:
            raise UploadError(f"zip entry {info.filename!r}: {problem}")
        if stat.S_ISLNK(info.external_attr >> 16):
            raise UploadError(f"zip entry {info.filename!r} is a link (not allowed)")
        key = PurePosixPath(info.filename).as_posix().lower()
        if key in seen:
            raise UploadError(f"zip entry {info.filename!r} appears twice")
        seen.add(key)
        limit = MAX_URDF_BYTES if info.filename.lower().endswith(".urdf") else MAX_MESH_BYTES
        if info.file_size > limit:
            raise UploadError(f"zip entry {info.filename!r}: {info.file_size >> 20} MB is more "
                              f"than the limit of {limit >> 20} MB for one file")
        total += info.file_size
    if total > MAX_UNPACKED_BYTES:
        raise UploadError(f"the zip unpacks to {total >> 20} MB, more than the limit of "
                          f"{MAX_UNPACKED_BYTES >> 20} MB")
    return infos


def _the_urdf(entries: list[zipfile.ZipInfo], chosen: str | None) -> str:
    urdfs = [i.filename for i in entries if i.filename.lower().endswith(".urdf")]
    if chosen is not None:
        if chosen not in urdfs:
            raise UploadError(f"the zip has no URDF {chosen!r} (it has: "
                              f"{', '.join(urdfs) or 'none'})")
        return chosen
    if len(urdfs) != 1:
        raise UploadError("the zip must hold exactly one .urdf file (or name the one to use); "
                          f"it has {len(urdfs)}" + (f": {', '.join(urdfs[:5])}" if urdfs else ""))
    return urdfs[0]


def _unpack(data: bytes, entries: list[zipfile.ZipInfo], staging: Path) -> None:
    staging.mkdir(parents=True)
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        for info in entries:
            path = inside_project(staging, info.filename, "zip entry")
            path.parent.mkdir(parents=True, exist_ok=True)
            with archive.open(info) as source, path.open("wb") as out:
                _copy_limited(source, out, info)


def _copy_limited(source: IO[bytes], out: IO[bytes], info: zipfile.ZipInfo) -> None:
    """Copy at most the declared size (a zip that lies about its sizes is refused)."""
    written = 0
    while chunk := source.read(1 << 16):
        written += len(chunk)
        if written > info.file_size:
            raise UploadError(f"zip entry {info.filename!r} is larger than it declares")
        out.write(chunk)


def _check_unpacked(staging: Path, urdf_entry: str, name: str) -> InstalledRobot:
    urdf_path = staging / urdf_entry
    relative = f"{ROBOTS_FOLDER}/{name}/{urdf_entry}"
    shown = f"{ROBOTS_FOLDER}/{name}"
    try:
        text = prepared_urdf_text(read_urdf(urdf_path), None, staging, meshes_must_exist=True)
        for mesh in mesh_elements(ET.fromstring(text)):
            filename = str(mesh.get("filename"))
            if is_mesh_path(filename):
                load_mesh(filename)
        info = RobotModelInfo(short_name=name, urdf=relative, mesh_root=staging)
        robot = Robot(name, build_urdf_models(urdf_path, info).model)
    except (UrdfError, MeshError, ValueError) as error:
        raise UploadError(str(error).replace(str(staging.resolve()), shown)
                          .replace(str(staging), shown)) from None
    return InstalledRobot(f"{ROBOTS_FOLDER}/{name}", relative, robot.n_joints,
                          tuple(robot.joint_names))


__all__ = ["MAX_FILES", "MAX_UNPACKED_BYTES", "MAX_UPLOAD_BYTES", "ROBOTS_FOLDER",
           "InstalledRobot", "UploadError", "install_robot_zip"]
