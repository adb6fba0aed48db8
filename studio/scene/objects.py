"""Objects: robots without joints (a table, a barrel, a sphere), with geometry.

An object has a pose in the world, named *segments* (frames fixed to it, such as a table's
``top``) and primitive or mesh geometry used for drawing, for ray casts and for distance
constraints (:mod:`studio.collision`). Besides the ready objects, a project's object may be
a mesh file in the project folder (STL, OBJ, GLB: :func:`mesh_object`) or a URDF whose
joints are all fixed (:func:`urdf_object`: its links become segments, its collision
geometry the shapes).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from studio.scene.meshes import is_mesh_path, load_mesh
from studio.spatial import pose_from_xyz_rpy

ShapeKind = Literal["box", "cylinder", "sphere", "mesh"]


@dataclass(frozen=True)
class Shape:
    """One piece of an object's geometry, placed relative to the object's base.

    Attributes:
        kind: ``box`` (``size`` = x, y, z extents [m]), ``cylinder`` (``radius``, ``length``
            [m], axis z, centred), ``sphere`` (``radius``) or ``mesh`` (``path``, ``scale``).
        T_base_shape: pose of the shape's centre in the object's base frame.
        segment: the segment (link of a URDF object) the shape belongs to.
    """

    kind: ShapeKind
    T_base_shape: pin.SE3 = field(default_factory=pin.SE3.Identity)
    size: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 0.0
    length: float = 0.0
    path: str = ""
    scale: float = 1.0
    segment: str = "base"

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
            mesh = load_mesh(self.path, self.scale)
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
    """An object whose geometry is a mesh file (STL, OBJ, GLB), its base the file's origin.

    Raises:
        ValueError: the file is missing, malformed or too large (:mod:`studio.scene.meshes`).
    """
    _check_positive(name, scale=scale)
    load_mesh(path, scale)  # refuse a bad file now, with its name, not at the first cast
    return SceneObject(
        name, segments={}, shapes=[Shape("mesh", path=str(path), scale=scale)],
        T_world_base=T_world_base, kind="mesh",
    )


def urdf_object(name: str, path: Path, *, T_world_base: pin.SE3 | None = None) -> SceneObject:
    """An object from a URDF whose joints are all fixed: its links (and other frames) are
    the segments, its collision geometry (boxes, cylinders, spheres, meshes) the shapes.

    Raises:
        ValueError: the URDF cannot be read, has a movable joint, or a mesh is unusable.
    """
    if not path.is_file():
        raise ValueError(f"object {name!r}: URDF file {path} does not exist")
    try:
        model = pin.buildModelFromUrdf(str(path))
        geometry = pin.buildGeomFromUrdf(
            model, str(path), pin.COLLISION, package_dirs=[str(path.parent)]
        )
    except (RuntimeError, ValueError) as error:
        raise ValueError(f"object {name!r}: cannot load URDF {path}: {error}") from error
    if model.nq != 0:
        raise ValueError(
            f"object {name!r}: URDF {path} has movable joints ({', '.join(model.names[1:])}); "
            "an object's joints must all be fixed (add it as a robot instead)"
        )
    segments = {
        str(frame.name): pin.SE3(frame.placement)
        for frame in model.frames
        if frame.name != "universe" and frame.parentJoint == 0
    }
    shapes = [
        replace(_shape_of(name, g), segment=str(model.frames[int(g.parentFrame)].name))
        for g in geometry.geometryObjects
    ]
    return SceneObject(
        name, segments=segments, shapes=shapes, T_world_base=T_world_base, kind="urdf"
    )


def _shape_of(name: str, geometry_object: Any) -> Shape:
    """A :class:`Shape` from a pinocchio geometry object of an all-fixed URDF."""
    import coal

    geometry = geometry_object.geometry
    placement = pin.SE3(geometry_object.placement)
    if isinstance(geometry, coal.Box):
        size = tuple(float(v) for v in 2.0 * np.asarray(geometry.halfSide))
        return Shape("box", T_base_shape=placement, size=(size[0], size[1], size[2]))
    if isinstance(geometry, coal.Cylinder):
        return Shape("cylinder", T_base_shape=placement, radius=float(geometry.radius),
                     length=2.0 * float(geometry.halfLength))
    if isinstance(geometry, coal.Sphere):
        return Shape("sphere", T_base_shape=placement, radius=float(geometry.radius))
    mesh_path = str(geometry_object.meshPath)
    if not mesh_path or not is_mesh_path(mesh_path):
        raise ValueError(
            f"object {name!r}: geometry {geometry_object.name!r} is a "
            f"{type(geometry).__name__}; objects support boxes, cylinders, spheres and "
            "STL/OBJ/GLB meshes"
        )
    scale = np.asarray(geometry_object.meshScale, dtype=float)
    if not np.allclose(scale, scale[0]):
        raise ValueError(
            f"object {name!r}: mesh {mesh_path} has a non-uniform scale {scale.tolist()}"
        )
    load_mesh(mesh_path, float(scale[0]))
    return Shape("mesh", T_base_shape=placement, path=mesh_path, scale=float(scale[0]))


def is_object_model(model: str) -> bool:
    """Whether ``model`` makes an object: a ready object's name, a mesh file or a URDF file
    (a URDF is an object when its joints are all fixed: :func:`make_object` decides)."""
    return model in READY_OBJECTS or is_mesh_path(model)


def make_object(
    model: str,
    name: str,
    *,
    T_world_base: pin.SE3 | None = None,
    parameters: Mapping[str, Any] | None = None,
    project_dir: Path | None = None,
) -> SceneObject:
    """An object from a ready object's name, a mesh file (parameter ``scale``) or an
    all-fixed URDF; file paths are relative to ``project_dir``."""
    if model in READY_OBJECTS:
        return make_ready_object(model, name, T_world_base=T_world_base, parameters=parameters)
    path = Path(model)
    if not path.is_absolute() and project_dir is not None:
        path = project_dir / path
    params = dict(parameters or {})
    if is_mesh_path(model):
        scale = float(params.pop("scale", 1.0))
        if params:
            raise ValueError(f"object {name!r}: a mesh object takes only 'scale', got {params}")
        return mesh_object(name, path, scale=scale, T_world_base=T_world_base)
    if model.lower().endswith(".urdf"):
        if params:
            raise ValueError(f"object {name!r}: a URDF object takes no parameters")
        return urdf_object(name, path, T_world_base=T_world_base)
    return make_ready_object(model, name, T_world_base=T_world_base, parameters=parameters)


def _check_positive(name: str, **values: float) -> None:
    for key, value in values.items():
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"object {name!r}: {key} must be a positive number, got {value}")
