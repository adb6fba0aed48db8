"""Mesh files of objects (STL, OBJ, GLB), read with trimesh and checked before use.

A project may give an object the geometry of a mesh file in its folder. The file is read
once, and refused with a message that names it when it is not a mesh trimesh can read
(malformed, empty, non-finite vertices) or when it is too large for the control tick and
the ray casts (more than :data:`MAX_MESH_FACES` triangles or :data:`MAX_MESH_BYTES` bytes).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

#: File endings of the mesh files an object may use.
MESH_SUFFIXES = (".stl", ".obj", ".glb")
#: Largest mesh file accepted [bytes].
MAX_MESH_BYTES = 32 * 1024 * 1024
#: Largest number of triangles accepted in one mesh file.
MAX_MESH_FACES = 200_000


class MeshError(ValueError):
    """A mesh file that cannot be used (the message names the file and why)."""


def is_mesh_path(model: str) -> bool:
    """Whether ``model`` names a mesh file (by its ending)."""
    return model.lower().endswith(MESH_SUFFIXES)


def load_mesh(path: str | Path, scale: float = 1.0) -> Any:
    """The mesh of ``path`` as a ``trimesh.Trimesh`` scaled by ``scale`` (a fresh copy).

    Raises:
        MeshError: the file is missing, of an unknown type, too large, malformed or empty.
    """
    mesh = _read_mesh(str(Path(path).resolve()))
    copy = mesh.copy()
    if scale != 1.0:
        copy.apply_scale(scale)
    return copy


@lru_cache(maxsize=64)
def _read_mesh(path: str) -> Any:
    import trimesh

    file = Path(path)
    if file.suffix.lower() not in MESH_SUFFIXES:
        raise MeshError(
            f"mesh file {file}: unsupported type {file.suffix!r} (use {', '.join(MESH_SUFFIXES)})"
        )
    if not file.is_file():
        raise MeshError(f"mesh file {file} does not exist")
    size = file.stat().st_size
    if size > MAX_MESH_BYTES:
        raise MeshError(
            f"mesh file {file}: {size / 2**20:.1f} MiB is more than the limit of "
            f"{MAX_MESH_BYTES // 2**20} MiB (simplify the mesh)"
        )
    try:
        mesh = trimesh.load(file, force="mesh")
    except Exception as error:  # trimesh raises many kinds for a malformed file
        raise MeshError(f"mesh file {file}: cannot be read as a mesh ({error})") from error
    faces = getattr(mesh, "faces", None)
    vertices = getattr(mesh, "vertices", None)
    if faces is None or vertices is None or len(faces) == 0:
        raise MeshError(f"mesh file {file}: contains no triangles (malformed or empty)")
    if len(faces) > MAX_MESH_FACES:
        raise MeshError(
            f"mesh file {file}: {len(faces)} triangles is more than the limit of "
            f"{MAX_MESH_FACES} (simplify the mesh)"
        )
    if not np.all(np.isfinite(vertices)):
        raise MeshError(f"mesh file {file}: has non-finite vertex coordinates")
    return mesh
