"""Thumbnails of robot models: the visual meshes at home, shaded, as a small PNG.

Rendered on the CPU with numpy so that it works on a headless server (no OpenGL context,
which trimesh's or pyrender's renderers need), and cached on disk, since loading the meshes
of a large robot (PR2) takes a second:

1. the robot's visual geometry (pinocchio's ``VISUAL`` model of the prepared URDF, meshes
   confined like every other load: :mod:`studio.robots.mesh_paths`) is placed at the
   home configuration; meshes are read with trimesh (or, for a format it cannot read,
   taken from coal's copy), boxes, cylinders, spheres and capsules are trimesh's
   primitives;
2. an orthographic camera looks at it from the front right, slightly above
   (direction :data:`VIEW`); every triangle is sampled with points (about two per pixel
   of its projected area, and its corners), each point keeps the triangle's shade
   ``0.35 + 0.65 |n · l|`` (``n`` its normal, ``l`` the view direction);
3. a z-buffer keeps the nearest point per pixel (``numpy.lexsort`` on pixel and depth);
   the image is RGBA with a transparent background, written as PNG with zlib.

An SVG of projected triangles would be simpler to write but weighs megabytes for a robot
with 10⁵ triangles; this PNG is a few kB.
"""

from __future__ import annotations

import hashlib
import os
import struct
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from studio.scene.models import resolve_robot_model
from studio.scene.robot import build_urdf_models
from studio.spatial import FloatArray

#: Side of the thumbnail [px].
SIZE = 128
#: Direction from the robot towards the camera (front right, above).
VIEW = np.array([1.0, -0.7, 0.55])
#: Most sample points of one thumbnail.
MAX_SAMPLES = 1_500_000
#: The colour of the robot (RGB, 0-255), shaded.
COLOUR = np.array([96.0, 132.0, 190.0])
_VERSION = "1"


def robot_triangles(name: str) -> tuple[FloatArray, np.ndarray]:
    """Vertices (n × 3, world, home configuration) and triangles (m × 3) of catalogue
    model ``name``'s visual geometry."""
    urdf, info = resolve_robot_model(name)
    models = build_urdf_models(urdf, info)
    visual = pin.buildGeomFromUrdfString(models.full, models.text, pin.VISUAL)
    home = models.reference.copy()
    if info.home:
        kept = [j for j in range(1, models.full.njoints) if j not in models.locked_ids]
        for joint_id, value in zip(kept, info.home, strict=False):
            home[models.full.idx_qs[joint_id]] = value
    data = models.full.createData()
    geometry_data = visual.createData()
    pin.updateGeometryPlacements(models.full, data, visual, geometry_data, home)
    vertices: list[FloatArray] = []
    faces: list[np.ndarray] = []
    count = 0
    for item, placement in zip(visual.geometryObjects, geometry_data.oMg, strict=True):
        shape = _shape_mesh(item)
        if shape is None:
            continue
        v, f = shape
        v = v * np.asarray(item.meshScale, dtype=float)
        vertices.append(v @ placement.rotation.T + placement.translation)
        faces.append(f + count)
        count += len(v)
    if not vertices:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return np.vstack(vertices), np.vstack(faces)


def _shape_mesh(item: Any) -> tuple[FloatArray, np.ndarray] | None:
    import coal
    import trimesh

    geometry = item.geometry
    path = Path(str(item.meshPath)) if item.meshPath else None
    if isinstance(geometry, coal.BVHModelBase) and path is not None and path.is_file():
        try:
            mesh: Any = trimesh.load(path, force="mesh")
            return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces)
        except Exception:  # trimesh raises many kinds for a file it cannot read
            pass  # coal's copy (read by pinocchio's loader) below
    if isinstance(geometry, coal.BVHModelBase):
        v = np.array(geometry.vertices(), dtype=float).reshape(-1, 3)
        f = np.array([[t[0], t[1], t[2]] for t in (geometry.tri_indices(i)
                      for i in range(geometry.num_tris))], dtype=np.int64).reshape(-1, 3)
        return v, f
    primitive: Any
    if isinstance(geometry, coal.Box):
        primitive = trimesh.creation.box(2.0 * np.asarray(geometry.halfSide))
    elif isinstance(geometry, coal.Cylinder):
        primitive = trimesh.creation.cylinder(geometry.radius, 2.0 * geometry.halfLength)
    elif isinstance(geometry, coal.Capsule):
        primitive = trimesh.creation.capsule(2.0 * geometry.halfLength, geometry.radius)
    elif isinstance(geometry, coal.Sphere):
        primitive = trimesh.creation.icosphere(2, geometry.radius)
    else:
        return None
    return np.asarray(primitive.vertices, dtype=float), np.asarray(primitive.faces)


def render_png(vertices: FloatArray, faces: np.ndarray, size: int = SIZE) -> bytes:
    """A shaded orthographic view of a triangle mesh as PNG bytes (see the module)."""
    image = np.zeros((size, size, 4), dtype=np.uint8)
    if len(faces):
        toward = VIEW / np.linalg.norm(VIEW)
        right = np.cross(np.array([0.0, 0.0, 1.0]), toward)
        right /= np.linalg.norm(right)
        up = np.cross(toward, right)
        screen = np.stack([vertices @ right, vertices @ up, -(vertices @ toward)], axis=1)
        low, high = screen[:, :2].min(axis=0), screen[:, :2].max(axis=0)
        scale = 0.9 * size / max(float((high - low).max()), 1e-9)
        centre = 0.5 * (low + high)
        pixels = (screen[:, :2] - centre) * scale + 0.5 * size
        corners = pixels[faces]  # m × 3 × 2
        normal = np.cross(screen[faces[:, 1]] - screen[faces[:, 0]],
                          screen[faces[:, 2]] - screen[faces[:, 0]])
        length = np.linalg.norm(normal, axis=1)
        shade = 0.35 + 0.65 * np.abs(normal[:, 2]) / np.where(length > 0, length, 1.0)
        _splat(image, corners, screen[faces][:, :, 2], shade)
    return _png(image[::-1])


def _splat(image: np.ndarray, corners: FloatArray, depth: FloatArray, shade: FloatArray) -> None:
    size = image.shape[0]
    edge1, edge2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    area = 0.5 * np.abs(edge1[:, 0] * edge2[:, 1] - edge1[:, 1] * edge2[:, 0])
    counts = np.ceil(2.0 * area).astype(np.int64) + 1
    if counts.sum() > MAX_SAMPLES:
        counts = np.maximum(1, (counts * (MAX_SAMPLES / counts.sum())).astype(np.int64))
    owner = np.repeat(np.arange(len(corners)), counts)
    rng = np.random.default_rng(0)
    r1, r2 = np.sqrt(rng.random(len(owner))), rng.random(len(owner))
    weights = np.stack([1.0 - r1, r1 * (1.0 - r2), r1 * r2], axis=1)
    points = np.einsum("nk,nkd->nd", weights, corners[owner])
    z = np.einsum("nk,nk->n", weights, depth[owner])
    points = np.vstack([points, corners.reshape(-1, 2)])
    z = np.concatenate([z, depth.reshape(-1)])
    owner = np.concatenate([owner, np.repeat(np.arange(len(corners)), 3)])
    column = np.clip(points[:, 0].astype(np.int64), 0, size - 1)
    row = np.clip(points[:, 1].astype(np.int64), 0, size - 1)
    pixel = row * size + column
    order = np.lexsort((z, pixel))
    first = order[np.concatenate([[True], pixel[order][1:] != pixel[order][:-1]])]
    flat = image.reshape(-1, 4)
    flat[pixel[first], :3] = (COLOUR * shade[owner[first], None]).clip(0, 255).astype(np.uint8)
    flat[pixel[first], 3] = 255


def _png(image: np.ndarray) -> bytes:
    height, width = image.shape[:2]

    def chunk(kind: bytes, payload: bytes) -> bytes:
        return (struct.pack(">I", len(payload)) + kind + payload
                + struct.pack(">I", zlib.crc32(kind + payload) & 0xFFFFFFFF))

    rows = b"".join(b"\x00" + image[r].tobytes() for r in range(height))
    header = struct.pack(">IIBBBBB", width, height, 8, 6, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header)
            + chunk(b"IDAT", zlib.compress(rows, 9)) + chunk(b"IEND", b""))


def cache_dir() -> Path:
    """Where thumbnails are cached (``$ITASC_CACHE_DIR`` or ``~/.cache/itasc-studio``)."""
    base = os.environ.get("ITASC_CACHE_DIR") or Path.home() / ".cache" / "itasc-studio"
    return Path(base) / "thumbnails"


def thumbnail_png(name: str) -> bytes:
    """The PNG thumbnail of catalogue model ``name`` (rendered once, then from the cache,
    keyed by the URDF's size and time stamp)."""
    urdf, _info = resolve_robot_model(name)
    stat = urdf.stat()
    key = hashlib.sha256(f"{_VERSION}:{name}:{urdf}:{stat.st_size}:{stat.st_mtime_ns}:{SIZE}"
                         .encode()).hexdigest()[:16]
    path = cache_dir() / f"{name}-{key}.png"
    if path.is_file():
        return path.read_bytes()
    png = render_png(*robot_triangles(name))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        temporary = path.with_suffix(f".{os.getpid()}.tmp")
        temporary.write_bytes(png)
        temporary.replace(path)
    except OSError:
        pass  # a read-only cache only costs the rendering again
    return png


__all__ = ["SIZE", "cache_dir", "render_png", "robot_triangles", "thumbnail_png"]
