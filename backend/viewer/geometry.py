"""Pure geometry of the 3D view: pose conversions, polylines, chain drawings, label
placement and camera framing. No viser, no kinematics: every pose comes from the engine's
snapshot (:class:`studio.snapshot.EngineSnapshot`)."""

from __future__ import annotations

import collections.abc
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from studio.project.packages import PackageError, expand_task
from studio.project.schema import CCSpec, ProjectSpec, VKCSpec
from studio.spatial import FloatArray
from studio.tasks.vkc import VirtualKinematicChain

TRACE_POINTS = 600
#: Labels closer than this [m] share one label (their names joined).
LABEL_MERGE_M = 0.03
#: The camera's default viewing direction (from the target towards the camera) and the
#: presets' directions; the distance is chosen so the scene's bounding sphere fills the view.
VIEW_DIRECTIONS: dict[str, tuple[float, float, float]] = {
    "fit": (1.0, -0.8, 0.65),
    "iso": (1.0, -1.0, 0.8),
    "front": (1.0, 0.0, 0.15),
    "side": (0.0, -1.0, 0.15),
    "top": (0.001, 0.0, 1.0),
}
#: vertical field of view of viser's camera [rad] (its default, 50°)
CAMERA_FOV_RAD = np.deg2rad(50.0)
#: the smallest radius framed [m] (one frame alone is not zoomed in to a point)
MIN_FRAMED_RADIUS_M = 0.3


@dataclass(frozen=True)
class ChainDrawing:
    """A VKC's virtual joints in the world, at its current feature coordinates.

    Attributes:
        points: (n + 2) × 3 [m]: o1, the origin of each of the n joint frames, o2.
        joint_poses: n × 4 × 4 ``T_world_joint`` of the joint frames, in chain order.
        names: the n feature coordinates' names.
    """

    points: FloatArray
    joint_poses: FloatArray
    names: tuple[str, ...]


def chain_drawing(
    T_world_o1: FloatArray, world_poses: FloatArray, names: collections.abc.Sequence[str]
) -> ChainDrawing:
    """The drawing of a chain from the snapshot's ``chain_joint_poses`` (n joint frames,
    then o2: (n + 1) × 4 × 4) and o1's pose."""
    poses = np.asarray(world_poses, dtype=float)
    joints = poses[:-1].reshape(-1, 4, 4)
    points = np.vstack([np.asarray(T_world_o1)[:3, 3], joints[:, :3, 3], poses[-1][:3, 3]])
    return ChainDrawing(points, joints, tuple(names))


def chain_label_groups(vkc: VirtualKinematicChain) -> list[tuple[int, str]]:
    """Labels of a VKC's joints: (index of the joint, text). A rotation whose fixed offset
    does not translate turns about the previous frame's origin, so it always sits on the
    previous joint's point: it joins that joint's label (``beam_rx, beam_ry, beam_rz``)."""
    groups: list[tuple[int, str]] = []
    for index, joint in enumerate(vkc.chain.joints):
        on_previous = joint.kind == "rotation" and not np.any(joint.T_before.translation)
        if groups and on_previous:
            first, text = groups[-1]
            groups[-1] = (first, f"{text}, {joint.name}")
        else:
            groups.append((index, joint.name))
    return groups


def wxyz_position(T: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Quaternion (w, x, y, z) and translation of a 4 × 4 pose."""
    quaternion = pin.Quaternion(np.asarray(T[:3, :3]))
    return np.array([quaternion.w, quaternion.x, quaternion.y, quaternion.z]), T[:3, 3].copy()


def pose_of_handle(wxyz: collections.abc.Sequence[float], position: object) -> pin.SE3:
    """``SE3`` from a viser handle's ``wxyz`` and ``position``."""
    w, x, y, z = (float(v) for v in wxyz)
    rotation = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
    return pin.SE3(rotation, np.asarray(position, dtype=float))


def trace_segments(points: collections.abc.Sequence[FloatArray]) -> FloatArray:
    """A polyline of ≥ 2 points as ``TRACE_POINTS − 1`` line segments (float32, shape
    (TRACE_POINTS − 1, 2, 3)): the unused ones are zero-length at the last point, so a
    trace keeps its shape and only its points are sent again."""
    array = np.asarray(points, dtype=np.float32)[-TRACE_POINTS:]
    padded = np.empty((TRACE_POINTS, 3), dtype=np.float32)
    padded[: len(array)] = array
    padded[len(array):] = array[-1]
    return np.stack([padded[:-1], padded[1:]], axis=1)


def scene_tasks(spec: ProjectSpec, project_dir: Path) -> tuple[list[VKCSpec], list[CCSpec]]:
    """The project's VKCs and CCs, with those of its imported task packages (a package that
    cannot be read is left out: the session could not build it either)."""
    vkcs = list(spec.virtual_kinematic_chains)
    ccs = list(spec.constraint_controllers)
    for task in spec.tasks:
        try:
            vkc, task_ccs = expand_task(task, project_dir)
        except PackageError:
            continue
        if vkc is not None:
            vkcs.append(vkc)
        ccs.extend(task_ccs)
    return vkcs, ccs


def sigma_ellipsoid_scale(sigma_xyz: FloatArray, minimum: float) -> FloatArray:
    """Half axes [m] of the ±1σ ellipsoid of a base translation: the 1σ along the world
    x, y, z axes, at least ``minimum`` so that a certain axis is a thin disc."""
    result: FloatArray = np.maximum(np.asarray(sigma_xyz, dtype=float), minimum)
    return result


def ghost_label(name: str) -> str:
    """The label of an uncertain body's ghost at its estimated pose."""
    return f"{name} (estimate)"


def merged_labels(
    positions: collections.abc.Mapping[str, FloatArray], merge_m: float = LABEL_MERGE_M
) -> dict[str, tuple[str, ...]]:
    """Labels that do not sit on each other: names whose points lie within ``merge_m`` of
    the group's first point share one label, owned by that first name (in the mapping's
    order). Returns ``{owner: (owner, the names joined to it…)}``; a name joined to another
    has no entry."""
    groups: dict[str, list[str]] = {}
    anchors: list[tuple[str, FloatArray]] = []
    for name, point in positions.items():
        p = np.asarray(point, dtype=float)
        owner = next((o for o, a in anchors if float(np.linalg.norm(a - p)) < merge_m), None)
        if owner is None:
            anchors.append((name, p))
            groups[name] = [name]
        else:
            groups[owner].append(name)
    return {owner: tuple(names) for owner, names in groups.items()}


def bounding_sphere(points: collections.abc.Iterable[FloatArray]) -> tuple[FloatArray, float]:
    """Centre and radius [m] of the axis-aligned box around ``points`` (its half diagonal),
    the radius at least :data:`MIN_FRAMED_RADIUS_M`."""
    array = np.array([np.asarray(p, dtype=float)[:3] for p in points]).reshape(-1, 3)
    if not len(array):
        return np.zeros(3), MIN_FRAMED_RADIUS_M
    low, high = array.min(axis=0), array.max(axis=0)
    return 0.5 * (low + high), max(0.5 * float(np.linalg.norm(high - low)), MIN_FRAMED_RADIUS_M)


def camera_for(
    centre: FloatArray, radius: float, preset: str, fov_rad: float = CAMERA_FOV_RAD
) -> tuple[FloatArray, FloatArray]:
    """Camera position and look-at point that show a sphere (``centre``, ``radius``) whole:
    at distance ``radius / sin(fov / 2)`` along the preset's direction (the sphere then
    touches the vertical field of view; every point inside it is seen)."""
    direction = np.asarray(VIEW_DIRECTIONS[preset], dtype=float)
    direction /= np.linalg.norm(direction)
    distance = radius / np.sin(0.5 * fov_rad)
    return np.asarray(centre, dtype=float) + distance * direction, np.asarray(centre, dtype=float)
