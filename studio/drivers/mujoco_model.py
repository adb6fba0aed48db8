"""A robot's URDF as a MuJoCo model for the ``mujoco`` driver.

MuJoCo compiles URDF itself; before that the URDF is prepared:

* visual geometry is dropped (the studio draws the robot itself);
* collision meshes are kept when MuJoCo can read their format (STL, OBJ, MSH) and their
  ``package://`` or relative path resolves to a file, else dropped (listed in
  :attr:`PreparedURDF.dropped`); with ``contacts`` off all collision geometry goes;
* every joint that is not one of the controlled joints (the Panda's fingers) is made
  fixed, so MuJoCo's joints are exactly the engine's;
* the joints' ``effort`` limits are read as the torque limits [N m or N].

The robot then stands on its base pose in the world; the scene's objects are static geoms
(boxes, cylinders, spheres; mesh shapes are left out). Contacts are between the robot and
the objects only (robot geoms: ``contype`` 1, ``conaffinity`` 0; objects the reverse).
"""

from __future__ import annotations

import contextlib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from studio.scene.models import example_robot_data_dir, resolve_robot_model
from studio.spatial import FloatArray

#: mesh formats MuJoCo reads
READABLE_MESHES = (".stl", ".obj", ".msh")


@dataclass
class PreparedURDF:
    """A URDF ready for MuJoCo: its text, the torque limits and what was dropped."""

    xml: str
    effort: dict[str, float]
    dropped: list[str] = field(default_factory=list)


def resolve_mesh(filename: str, urdf: Path) -> Path | None:
    """The file a URDF mesh name means: ``package://PKG/rest`` in an installed share
    folder or an ancestor folder named ``PKG``, else a path relative to the URDF."""
    if filename.startswith("package://"):
        package, _, rest = filename.removeprefix("package://").partition("/")
        candidates = [folder / rest for folder in urdf.resolve().parents if folder.name == package]
        with contextlib.suppress(FileNotFoundError):
            candidates.append(example_robot_data_dir().parent.parent / package / rest)
    elif filename.startswith("file://"):
        candidates = [Path(filename.removeprefix("file://"))]
    else:
        candidates = [urdf.parent / filename]
    return next((c for c in candidates if c.is_file()), None)


def prepare_urdf(urdf: Path, joint_names: list[str], *, contacts: bool) -> PreparedURDF:
    """The URDF text for MuJoCo (see the module docstring).

    Raises:
        ValueError: the URDF cannot be parsed.
    """
    try:
        root = ET.parse(urdf).getroot()
    except (ET.ParseError, OSError) as error:
        raise ValueError(f"cannot read URDF {urdf}: {error}") from error
    dropped: list[str] = []
    for link in root.iter("link"):
        for visual in link.findall("visual"):
            link.remove(visual)
        for collision in link.findall("collision"):
            mesh = collision.find("geometry/mesh")
            if mesh is None:
                if not contacts:
                    link.remove(collision)
                continue
            name = mesh.get("filename", "")
            path = resolve_mesh(name, urdf) if contacts else None
            if path is None or path.suffix.lower() not in READABLE_MESHES:
                link.remove(collision)
                if contacts:
                    dropped.append(f"{link.get('name')}: {name}")
                continue
            mesh.set("filename", str(path))
    controlled = set(joint_names)
    effort: dict[str, float] = {}
    for joint in root.iter("joint"):
        name = joint.get("name", "")
        if name not in controlled:
            joint.set("type", "fixed")
            continue
        limit = joint.find("limit")
        value = float(limit.get("effort", "0")) if limit is not None else 0.0
        effort[name] = value if value > 0 else np.inf
    for extension in root.findall("mujoco"):
        root.remove(extension)
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(extension, "compiler", {"discardvisual": "true", "fusestatic": "false",
                                           "strippath": "false", "balanceinertia": "true"})
    return PreparedURDF(ET.tostring(root, encoding="unicode"), effort, dropped)


def _mujoco_pose(T: pin.SE3) -> tuple[list[float], list[float]]:
    """``(pos, quat)`` of a pose, MuJoCo's quaternion order ``w, x, y, z``."""
    quaternion = pin.Quaternion(T.rotation)
    return (list(map(float, T.translation)),
            [float(quaternion.w), float(quaternion.x), float(quaternion.y), float(quaternion.z)])


def _add_objects(spec: Any, objects: list[Any]) -> None:
    """The scene's objects as static world geoms (mesh shapes left out)."""
    import mujoco

    kinds = {"box": mujoco.mjtGeom.mjGEOM_BOX, "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
             "sphere": mujoco.mjtGeom.mjGEOM_SPHERE}
    for body in objects:
        for index, shape in enumerate(getattr(body, "shapes", [])):
            if shape.kind not in kinds:
                continue
            pos, quat = _mujoco_pose(body.T_world_base * shape.T_base_shape)
            size = {"box": [0.5 * s for s in shape.size],
                    "cylinder": [shape.radius, 0.5 * shape.length, 0.0],
                    "sphere": [shape.radius, 0.0, 0.0]}[shape.kind]
            spec.worldbody.add_geom(name=f"{body.name}/{index}", type=kinds[shape.kind],
                                    size=size + [0.0] * (3 - len(size)), pos=pos, quat=quat,
                                    contype=0, conaffinity=1)


@dataclass
class CompiledRobot:
    """A compiled MuJoCo model of one robot and where its joints are in it."""

    model: Any
    qpos_index: np.ndarray[Any, np.dtype[np.intp]]
    dof_index: np.ndarray[Any, np.dtype[np.intp]]
    torque_limit: FloatArray
    dropped: list[str]


def compile_robot(model: str, project_dir: Path | None, joint_names: list[str],
                  T_world_base: pin.SE3, objects: list[Any], *, contacts: bool,
                  timestep: float, gravity: bool) -> CompiledRobot:
    """The MuJoCo model of a robot (its URDF prepared, on its base, with the objects).

    Raises:
        ValueError: the URDF cannot be read or compiled, or lacks a controlled joint.
    """
    import mujoco

    urdf, _ = resolve_robot_model(model, project_dir)
    prepared = prepare_urdf(urdf, joint_names, contacts=contacts)
    try:
        spec = mujoco.MjSpec.from_string(prepared.xml)
    except Exception as error:  # MuJoCo's own message names the problem
        raise ValueError(f"MuJoCo cannot load {urdf}: {error}") from error
    for geom in spec.geoms:
        geom.contype, geom.conaffinity = 1, 0
    for child in spec.worldbody.bodies:
        T_base_child = pin.XYZQUATToSE3(np.array([*child.pos, *child.quat[1:], child.quat[0]]))
        child.pos, child.quat = _mujoco_pose(T_world_base * T_base_child)
    _add_objects(spec, objects if contacts else [])
    try:
        compiled = spec.compile()
    except Exception as error:
        raise ValueError(f"MuJoCo cannot compile {urdf}: {error}") from error
    compiled.opt.timestep = timestep
    if not gravity:
        compiled.opt.gravity[:] = 0.0
    ids = []
    for name in joint_names:
        joint_id = mujoco.mj_name2id(compiled, mujoco.mjtObj.mjOBJ_JOINT, name)
        if joint_id < 0:
            raise ValueError(f"MuJoCo's model of {urdf} has no joint {name!r}")
        ids.append(joint_id)
    return CompiledRobot(
        compiled,
        np.asarray(compiled.jnt_qposadr[ids], dtype=np.intp),
        np.asarray(compiled.jnt_dofadr[ids], dtype=np.intp),
        np.array([prepared.effort.get(name, np.inf) for name in joint_names]),
        prepared.dropped,
    )
