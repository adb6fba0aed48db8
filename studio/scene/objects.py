"""Objects: robots without joints (a table, a barrel, a sphere), with geometry.

An object has a pose in the world, named *segments* (frames fixed to it, such as a table's
``top``) and primitive or mesh geometry used for drawing and for ray casts.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from studio.spatial import pose_from_xyz_rpy

ShapeKind = Literal["box", "cylinder", "sphere", "mesh"]


@dataclass(frozen=True)
class Shape:
    """One piece of an object's geometry, placed relative to the object's base.

    Attributes:
        kind: ``box`` (``size`` = x, y, z extents [m]), ``cylinder`` (``radius``, ``length``
            [m], axis z, centred), ``sphere`` (``radius``) or ``mesh`` (``path``, ``scale``).
        T_base_shape: pose of the shape's centre in the object's base frame.
    """

    kind: ShapeKind
    T_base_shape: pin.SE3 = field(default_factory=pin.SE3.Identity)
    size: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 0.0
    length: float = 0.0
    path: str = ""
    scale: float = 1.0

    def to_trimesh(self, sections: int = 64) -> Any:
        """The shape as a ``trimesh.Trimesh`` in the object's base frame (a cylinder with
        ``sections`` sides)."""
        import trimesh

        if self.kind == "box":
            mesh = trimesh.creation.box(extents=self.size)
        elif self.kind == "cylinder":
            mesh = trimesh.creation.cylinder(
                radius=self.radius, height=self.length, sections=sections
            )
        elif self.kind == "sphere":
            mesh = trimesh.creation.icosphere(subdivisions=3, radius=self.radius)
        else:
            mesh = trimesh.load(self.path, force="mesh")
            mesh.apply_scale(self.scale)  # type: ignore[no-untyped-call]
        mesh.apply_transform(self.T_base_shape.homogeneous)
        return mesh


class SceneObject:
    """An object of the scene: no controlled joints, fixed segments, geometry.

    Attributes:
        name: the object's name in the scene (``Table``).
        segments: ``T_base_segment`` of each named segment.
        shapes: the geometry, relative to the base.
        kind: the ready-object name it was made from (``table``), or ``custom``.
    """

    def __init__(
        self,
        name: str,
        *,
        segments: Mapping[str, pin.SE3],
        shapes: list[Shape],
        T_world_base: pin.SE3 | None = None,
        kind: str = "custom",
    ) -> None:
        self.name = name
        self.kind = kind
        self.segments: dict[str, pin.SE3] = {"base": pin.SE3.Identity(), **segments}
        self.shapes = shapes
        self.T_world_base = pin.SE3.Identity() if T_world_base is None else T_world_base.copy()
        self.n_joints = 0

    def has_segment(self, segment: str) -> bool:
        """Whether ``segment`` names a segment of the object."""
        return segment in self.segments

    def segment_names(self) -> list[str]:
        """Names of the segments an object frame can be attached to."""
        return list(self.segments)

    def segment_pose(self, segment: str) -> pin.SE3:
        """``T_world_segment``."""
        if segment not in self.segments:
            raise ValueError(
                f"object {self.name!r} has no segment {segment!r}; its segments are: "
                + ", ".join(self.segments)
            )
        return self.T_world_base * self.segments[segment]

    def trimesh(self) -> Any:
        """All shapes as one ``trimesh.Trimesh`` in world coordinates."""
        mesh = self.base_trimesh()
        mesh.apply_transform(self.T_world_base.homogeneous)
        return mesh

    def base_trimesh(self, sections: int = 64) -> Any:
        """All shapes as one ``trimesh.Trimesh`` in the object's base frame."""
        import trimesh

        return trimesh.util.concatenate([s.to_trimesh(sections) for s in self.shapes])


# ---------------------------------------------------------------------------- ready objects
def make_table(
    name: str,
    *,
    size: tuple[float, float] = (0.8, 1.2),
    height: float = 0.2,
    thickness: float = 0.04,
    T_world_base: pin.SE3 | None = None,
) -> SceneObject:
    """A table: a box top of ``size`` (x, y) [m] whose upper surface is at ``height``.

    Segments: ``base`` (on the floor below the centre), ``top`` (centre of the upper
    surface, z up).
    """
    _check_positive(name, size=size[0], size_y=size[1], height=height, thickness=thickness)
    top = pin.SE3(np.eye(3), np.array([0.0, 0.0, height]))
    slab = Shape(
        "box",
        T_base_shape=pin.SE3(np.eye(3), np.array([0.0, 0.0, height - thickness / 2])),
        size=(size[0], size[1], thickness),
    )
    leg_height = height - thickness
    legs = [
        Shape(
            "box",
            T_base_shape=pin.SE3(
                np.eye(3),
                np.array([sx * (size[0] / 2 - 0.04), sy * (size[1] / 2 - 0.04), leg_height / 2]),
            ),
            size=(0.04, 0.04, leg_height),
        )
        for sx in (-1, 1)
        for sy in (-1, 1)
    ]
    return SceneObject(
        name, segments={"top": top}, shapes=[slab, *legs], T_world_base=T_world_base, kind="table"
    )


def make_barrel(
    name: str,
    *,
    radius: float = 0.15,
    height: float = 0.6,
    T_world_base: pin.SE3 | None = None,
) -> SceneObject:
    """A barrel: a cylinder of ``radius`` and ``height`` [m] standing on its base.

    Segments: ``base`` (centre of the bottom face; z is the cylinder's axis), ``top``.
    """
    _check_positive(name, radius=radius, height=height)
    shape = Shape(
        "cylinder",
        T_base_shape=pin.SE3(np.eye(3), np.array([0.0, 0.0, height / 2])),
        radius=radius,
        length=height,
    )
    top = pin.SE3(np.eye(3), np.array([0.0, 0.0, height]))
    return SceneObject(
        name, segments={"top": top}, shapes=[shape], T_world_base=T_world_base, kind="barrel"
    )


def make_sphere(
    name: str, *, radius: float = 0.05, T_world_base: pin.SE3 | None = None
) -> SceneObject:
    """A sphere of ``radius`` [m]; its base segment is the centre (alias ``center``)."""
    _check_positive(name, radius=radius)
    return SceneObject(
        name,
        segments={"center": pin.SE3.Identity()},
        shapes=[Shape("sphere", radius=radius)],
        T_world_base=T_world_base,
        kind="sphere",
    )


def make_box(
    name: str,
    *,
    size: tuple[float, float, float] = (0.2, 0.2, 0.2),
    T_world_base: pin.SE3 | None = None,
) -> SceneObject:
    """A box of ``size`` [m] whose base is the centre of its bottom face; segment ``top``."""
    _check_positive(name, size_x=size[0], size_y=size[1], size_z=size[2])
    shape = Shape("box", T_base_shape=pose_from_xyz_rpy((0, 0, size[2] / 2)), size=size)
    return SceneObject(
        name,
        segments={"top": pose_from_xyz_rpy((0, 0, size[2]))},
        shapes=[shape],
        T_world_base=T_world_base,
        kind="box",
    )


READY_OBJECTS = {
    "table": make_table,
    "barrel": make_barrel,
    "sphere": make_sphere,
    "box": make_box,
}


def make_ready_object(
    kind: str,
    name: str,
    *,
    T_world_base: pin.SE3 | None = None,
    parameters: Mapping[str, Any] | None = None,
) -> SceneObject:
    """Create a ready object (``table``, ``barrel``, ``sphere``, ``box``) by name."""
    if kind not in READY_OBJECTS:
        raise ValueError(
            f"unknown object model {kind!r}: use one of {', '.join(READY_OBJECTS)} or give geometry"
        )
    factory: Any = READY_OBJECTS[kind]
    params = dict(parameters or {})
    for key in ("size",):
        if key in params:
            params[key] = tuple(float(v) for v in params[key])
    try:
        obj: SceneObject = factory(name, T_world_base=T_world_base, **params)
    except TypeError as error:
        raise ValueError(f"object {name!r} ({kind}): {error}") from error
    return obj


def mesh_object(
    name: str, path: Path, *, scale: float = 1.0, T_world_base: pin.SE3 | None = None
) -> SceneObject:
    """An object whose geometry is a mesh file (anything trimesh reads)."""
    if not path.is_file():
        raise ValueError(f"object {name!r}: mesh file {path} does not exist")
    return SceneObject(
        name, segments={}, shapes=[Shape("mesh", path=str(path), scale=scale)],
        T_world_base=T_world_base,
    )


def _check_positive(name: str, **values: float) -> None:
    for key, value in values.items():
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"object {name!r}: {key} must be a positive number, got {value}")
