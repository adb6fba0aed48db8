"""The mesh files a URDF names, found inside one folder and nowhere else.

A URDF names its meshes in ``<mesh filename=...>`` as

* ``package://pkg/rest`` — ROS's package path: looked up as ``A/pkg/rest`` and, when ``A``
  itself is named ``pkg`` or is the root folder, ``A/rest``, for ``A`` the URDF's folder
  and each folder above it up to the root folder (the first that exists is taken);
* a relative path — relative to the URDF's folder;
* ``file://...`` or an absolute path — taken as it is.

Whatever the form, the resolved file (links followed) must lie inside the *root folder*:
the project folder for a project's URDF, the upload for an uploaded one, the
example-robot-data share folder for its models. A mesh that climbs out (``..``, an
absolute path, a link) is refused with a :class:`MeshPathError` that carries the
``<mesh>`` element (:mod:`studio.robots.urdf_text` turns it into ``file:line: why``).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path, PurePosixPath


class MeshPathError(ValueError):
    """A mesh path that cannot be used; ``element`` is its ``<mesh>`` in the original."""

    def __init__(self, element: ET.Element, message: str) -> None:
        super().__init__(message)
        self.element = element


def mesh_elements(root: ET.Element) -> list[ET.Element]:
    """The ``<mesh>`` elements of a URDF's visuals and collisions."""
    return [mesh for link in root.findall("link") for part in ("visual", "collision")
            for item in link.findall(part) for mesh in item.iter("mesh")]


def resolve_mesh(filename: str, urdf: Path, mesh_root: Path, *, must_exist: bool) -> Path:
    """The file of a mesh ``filename`` written in the URDF ``urdf``, inside ``mesh_root``.

    Raises:
        ValueError: the file lies outside ``mesh_root`` or (``must_exist``) does not exist.
    """
    root = mesh_root.resolve()
    folder = urdf.resolve().parent
    if filename.startswith("package://"):
        rest = PurePosixPath(filename[len("package://"):].lstrip("/"))
        if not rest.parts or ".." in rest.parts or rest.is_absolute():
            raise ValueError(f"mesh {filename!r} leaves its package ('..' is not allowed)")
        candidates = []
        for base in (folder, *folder.parents):
            candidates.append(base / rest)
            if (base.name == rest.parts[0] or base == root) and len(rest.parts) > 1:
                candidates.append(base.joinpath(*rest.parts[1:]))
            if base == root or not base.is_relative_to(root):
                break
        path = next((c for c in candidates if c.is_file()), candidates[0])
    else:
        text = filename[len("file://"):] if filename.startswith("file://") else filename
        path = folder / text  # an absolute path replaces the folder
    resolved = path.resolve()
    if not resolved.is_relative_to(root):
        raise ValueError(f"mesh {filename!r} lies outside {root} (a mesh must be inside "
                         "the folder of the robot)")
    if must_exist and not resolved.is_file():
        raise ValueError(f"mesh {filename!r} not found (looked for {resolved})")
    return resolved


def confine_meshes(root: ET.Element, original: ET.Element, urdf: Path, mesh_root: Path, *,
                   must_exist: bool = False) -> None:
    """Rewrite every ``<mesh filename>`` of ``root`` (a copy of the URDF ``original`` read
    from the file ``urdf``, same order of elements) to its resolved absolute path inside
    ``mesh_root``.

    Raises:
        MeshPathError: a mesh without a filename, outside ``mesh_root`` or missing
            (``must_exist``), with its element in ``original``.
    """
    for source, mesh in zip(mesh_elements(original), mesh_elements(root), strict=True):
        filename = mesh.get("filename")
        if not filename:
            raise MeshPathError(source, "<mesh> has no filename attribute")
        try:
            mesh.set("filename", str(resolve_mesh(filename, urdf, mesh_root,
                                                  must_exist=must_exist)))
        except ValueError as error:
            raise MeshPathError(source, str(error)) from None


__all__ = ["MeshPathError", "confine_meshes", "mesh_elements", "resolve_mesh"]
