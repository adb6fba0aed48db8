"""What the 3D view is built from, and where its elements are.

:func:`structure_key` changes whenever an element is added, removed, renamed or rebuilt
(not on mere pose changes): the mirror then lets :class:`backend.viewer.nodes.SceneNodes`
compare element by element. :func:`element_points` gives the points a camera frames.
"""

from __future__ import annotations

import collections.abc
from typing import Any

import numpy as np

from studio.project.schema import ProjectSpec
from studio.snapshot import EngineSnapshot
from studio.spatial import FloatArray, pose_from_xyz_rpy


def _uncertainty_key(spec: ProjectSpec) -> tuple[Any, ...]:
    """The uncertain bodies and their coordinates' axes (the ghosts drawn)."""
    bodies = [(r.name, r.uncertainty) for r in spec.robots]
    bodies += [(o.name, o.uncertainty) for o in spec.objects]
    return tuple(
        (name, tuple((c.name, c.axis) for c in uncertainty.coordinates))
        for name, uncertainty in bodies
        if uncertainty is not None
    )


def structure_key(spec: ProjectSpec) -> tuple[Any, ...]:
    """What, when it changes, needs the scene's nodes looked at (not mere pose changes)."""
    return (
        _uncertainty_key(spec),
        tuple((r.name, r.model) for r in spec.robots),
        tuple((o.name, o.model, repr(o.parameters)) for o in spec.objects),
        tuple((f.name, f.body, f.segment) for f in spec.object_frames),
        tuple((v.name, v.o1, v.o2, v.chain, repr(v.parameters))
              for v in spec.virtual_kinematic_chains),
        tuple((c.name, c.vkc) for c in spec.constraint_controllers),
        tuple((t.name, t.package, t.version, repr(t.bind), repr(t.set)) for t in spec.tasks),
    )


def _object_corners(spec: ProjectSpec, bounds: collections.abc.Mapping[str, FloatArray],
                    name: str) -> list[FloatArray]:
    """The 8 corners of an object's mesh box in the world (its base alone without a mesh)."""
    obj = next((o for o in spec.objects if o.name == name), None)
    if obj is None:
        return []
    T = pose_from_xyz_rpy(obj.base.xyz, obj.base.rpy).homogeneous
    box = bounds.get(name)
    if box is None:
        return [T[:3, 3]]
    low, high = box
    corners = np.array([[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1])
                        for z in (low[2], high[2])])
    return list(corners @ T[:3, :3].T + T[:3, 3])


def element_points(
    spec: ProjectSpec,
    snapshot: EngineSnapshot,
    element: str | None,
    object_bounds: collections.abc.Mapping[str, FloatArray],
    trails: collections.abc.Mapping[str, collections.abc.Iterable[FloatArray]],
) -> list[FloatArray]:
    """The points [m] to frame for ``element`` (``kind:name``; None: the whole scene: every
    robot link, object box and frame)."""
    frames = snapshot.frame_poses
    links = snapshot.link_poses
    kind, _, name = (element or "").partition(":")
    if kind == "frame" and name in frames:
        return [frames[name][:3, 3]]
    if kind == "object":
        return _object_corners(spec, object_bounds, name)
    if kind == "robot" and name in links:
        return [T[:3, 3] for T in links[name].values()]
    vkcs = {v.name: v for v in spec.virtual_kinematic_chains}
    ccs = {c.name: c for c in spec.constraint_controllers}
    if kind == "cc" and name in ccs:
        points = list(trails.get(name, ()))
        vkc_name = ccs[name].vkc
        if vkc_name in vkcs:
            vkc = vkcs[vkc_name]
            points += [frames[f][:3, 3] for f in (vkc.o1, vkc.o2) if f in frames]
        if points:
            return points
    if kind == "vkc" and name in vkcs:
        vkc = vkcs[name]
        points = [frames[f][:3, 3] for f in (vkc.o1, vkc.o2) if f in frames]
        if points:
            return points
    points = [T[:3, 3] for robot in links.values() for T in robot.values()]
    points += [T[:3, 3] for T in frames.values()]
    for obj in spec.objects:
        points += _object_corners(spec, object_bounds, obj.name)
    return points
