"""The scene's collision geometry on coal: robot links and objects as convex pieces.

Every piece (:class:`GeometryPiece`) is one coal shape with its pose in the world, kept up
to date by :meth:`SceneGeometry.update`:

* a **robot link** keeps its URDF collision geometry, loaded as pinocchio's collision
  model (``buildGeomFromUrdf``, the same joints locked as the robot's model, so the
  pieces hang off the robot model's joints); a mesh becomes its convex hull (coal's
  ``Convex``, a conservative bound: the hull contains the mesh) and boxes, cylinders,
  spheres stay coal primitives;
* an **object**'s shapes (:class:`~studio.scene.objects.Shape`) become coal primitives, a
  mesh its convex hull, at ``T_world_base · T_base_shape``.

Each piece also has a bounding sphere (centre in the piece's frame, radius) for the cheap
culling of :mod:`studio.collision.constraints`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from studio.scene.models import resolve_robot_model
from studio.scene.objects import SceneObject, Shape
from studio.scene.robot import Robot, build_urdf_models
from studio.scene.scene import Scene
from studio.spatial import FloatArray


@dataclass(eq=False)
class GeometryPiece:
    """One convex collision shape of a robot link or an object.

    Attributes:
        name: ``Body/link`` plus an index (``Robot/panda_hand/0``).
        body: the robot or object it belongs to.
        link: the robot link (pinocchio frame) or the object's ``base``.
        shape: the coal geometry.
        joint: the robot joint it moves with (0: fixed to the robot's base or an object).
        center: centre of the bounding sphere in the piece's frame [m].
        radius: radius of the bounding sphere [m].
        T_world_piece: pose in the world after :meth:`SceneGeometry.update`.
    """

    name: str
    body: str
    link: str
    shape: Any
    joint: int
    center: FloatArray
    radius: float
    T_world_piece: pin.SE3 = field(default_factory=pin.SE3.Identity)
    #: object pieces: the fixed ``T_base_shape``; robot pieces on joint 0: ``T_base_piece``
    T_parent_piece: pin.SE3 = field(default_factory=pin.SE3.Identity)
    #: index of the robot piece in its robot's pinocchio geometry model (−1: object piece)
    geometry_index: int = -1

    @property
    def on_robot_joint(self) -> bool:
        """Whether the piece moves with a robot joint (its Jacobian is not zero)."""
        return self.joint > 0


def convex_of(shape: Any) -> Any:
    """A coal shape usable by the distance queries: a BVH mesh becomes its convex hull."""
    if isinstance(shape, coal.BVHModelBase):
        shape.buildConvexRepresentation(False)
        return shape.convex
    return shape


def bounding_sphere(shape: Any) -> tuple[FloatArray, float]:
    """Centre (in the shape's frame) and radius [m] of a sphere around a coal shape."""
    shape.computeLocalAABB()
    return np.array(shape.aabb_center, dtype=float), float(shape.aabb_radius)


def coal_shape(shape: Shape) -> Any:
    """The coal geometry of an object's :class:`Shape` (in the shape's own frame)."""
    if shape.kind == "box":
        return coal.Box(*shape.size)
    if shape.kind == "cylinder":
        return coal.Cylinder(shape.radius, shape.length)
    if shape.kind == "sphere":
        return coal.Sphere(shape.radius)
    mesh = shape.to_trimesh()  # (in the base frame: undo the shape's placement)
    mesh.apply_transform(shape.T_base_shape.inverse().homogeneous)
    hull = mesh.convex_hull
    vertices = np.asarray(hull.vertices, dtype=float)
    faces = np.asarray(hull.faces, dtype=np.int64)
    model = coal.BVHModelOBBRSS()
    model.beginModel(len(faces), len(vertices))
    model.addVertices(vertices)
    model.addTriangles(faces)
    model.endModel()
    return convex_of(model)


class SceneGeometry:
    """The collision pieces of the scene's robots and objects, by body and link.

    Args:
        scene: the scene (robots loaded by short name or URDF path have geometry).
        project_dir: where relative URDF paths of robots are resolved.
    """

    def __init__(self, scene: Scene, project_dir: Path | None = None) -> None:
        self.scene = scene
        self.pieces: list[GeometryPiece] = []
        self._robot_models: dict[str, tuple[Any, Any]] = {}
        for robot in scene.robots.values():
            self._add_robot(robot, project_dir)
        for obj in scene.objects.values():
            self._add_object(obj)

    # ----------------------------------------------------------------------------- building
    def _add_robot(self, robot: Robot, project_dir: Path | None) -> None:
        if not robot.source:
            return  # a robot built from a bare pinocchio model has no collision geometry
        urdf, info = resolve_robot_model(robot.source, project_dir)
        models = build_urdf_models(urdf, info)  # mesh paths confined (studio.robots)
        geometry = pin.buildGeomFromUrdfString(models.full, models.text, pin.COLLISION)
        if models.locked_ids:
            _, (geometry,) = pin.buildReducedModel(
                models.full, [geometry], list(models.locked_ids), models.reference)
        for index, item in enumerate(geometry.geometryObjects):
            item.geometry = convex_of(item.geometry)
            link = str(robot.model.frames[int(item.parentFrame)].name)  # (same reduction)
            center, radius = bounding_sphere(item.geometry)
            self.pieces.append(
                GeometryPiece(
                    f"{robot.name}/{link}/{index}", robot.name, link, item.geometry,
                    int(item.parentJoint), center, radius,
                    T_parent_piece=pin.SE3(item.placement), geometry_index=index,
                )
            )
        self._robot_models[robot.name] = (geometry, geometry.createData())

    def _add_object(self, obj: SceneObject) -> None:
        for index, shape in enumerate(obj.shapes):
            coal_geometry = coal_shape(shape)
            center, radius = bounding_sphere(coal_geometry)
            self.pieces.append(
                GeometryPiece(
                    f"{obj.name}/{shape.segment}/{index}", obj.name, shape.segment, coal_geometry,
                    0, center,
                    radius, T_parent_piece=shape.T_base_shape.copy(),
                )
            )

    # ------------------------------------------------------------------------------ queries
    def links(self, body: str) -> list[str]:
        """The links of ``body`` that have collision geometry, in model order."""
        seen: dict[str, None] = {}
        for piece in self.pieces:
            if piece.body == body:
                seen[piece.link] = None
        return list(seen)

    def pieces_of(self, body: str, link: str | None = None) -> list[GeometryPiece]:
        """The pieces of a body (``link`` None: all of them) or of one of its links."""
        return [p for p in self.pieces if p.body == body and (link is None or p.link == link)]

    def has_body(self, body: str) -> bool:
        """Whether ``body`` is a robot or object of the scene."""
        return body in self.scene.robots or body in self.scene.objects

    # --------------------------------------------------------------------------- control tick
    def update(self, pieces: list[GeometryPiece]) -> None:
        """World poses of ``pieces`` after the scene's kinematics of this tick."""
        scene = self.scene
        for piece in pieces:
            body = piece.body
            if piece.geometry_index >= 0:
                robot = scene.robots[body]
                if piece.joint > 0:
                    piece.T_world_piece = robot.data.oMi[piece.joint] * piece.T_parent_piece
                else:  # fixed to the universe: the base pose is not baked into this placement
                    piece.T_world_piece = robot.T_world_base * piece.T_parent_piece
            else:
                piece.T_world_piece = scene.objects[body].T_world_base * piece.T_parent_piece

