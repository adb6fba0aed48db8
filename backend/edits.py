"""Edits of a running session: live ones (gains, weights, setpoints, trajectories, poses) run
as runner actions between two ticks; structural ones (adding, changing, removing or renaming
robots, objects, object frames, VKCs, CCs, the solver) are transformations of the project
spec, which the session turns into edits of the running application
(:func:`studio.project.live.plan_edit`).

Every edit keeps the session's :class:`~studio.project.schema.ProjectSpec` in step, so that
saving the project writes what is running.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from pydantic import BaseModel

from backend.commands import CommandError
from backend.runner import Runner
from studio.project.renames import RENAMABLE, RenameFinder, Renames, detect_renames
from studio.project.schema import CCSpec, Pose, ProjectSpec
from studio.spatial import pose_from_xyz_rpy, xyz_rpy_from_pose
from studio.tasks.constraint import ConstraintController, per_output
from studio.tasks.trajectories import Setpoint, TrajectoryGenerator, trajectory_from_spec
from studio.tasks.vkc import LoopClosureError

#: The lists of a project spec that hold named elements, by resource name.
ELEMENT_FIELDS = {
    "robots": "robots",
    "objects": "objects",
    "object_frames": "object_frames",
    "vkcs": "virtual_kinematic_chains",
    "tasks": "constraint_controllers",
}

SpecTransform = Callable[[ProjectSpec], ProjectSpec]

__all__ = ["ELEMENT_FIELDS", "RENAMABLE", "RenameFinder", "Renames", "SpecTransform",
           "add_element", "detect_renames", "find_element", "remove_element",
           "rename_element", "replace_element", "set_body_pose", "set_frame_offset",
           "set_frame_world_pose", "set_task_parameters", "tidy_pose"]


# ------------------------------------------------------------------------------ live edits
def _per_output(cc: ConstraintController, what: str, value: float | Sequence[float]) -> Any:
    """The CC's own rule (:func:`studio.tasks.constraint.per_output`) as a request error."""
    try:
        return per_output(cc.name, what, value, cc.output_names)
    except ValueError as error:
        raise CommandError(f"task {cc.name!r}: {error}", path=what) from error


def _task(runner: Runner, name: str) -> tuple[ConstraintController, int]:
    cc = runner.app.ccs.get(name)
    index = next(
        (i for i, c in enumerate(runner.spec.constraint_controllers) if c.name == name), -1
    )
    if cc is None or index < 0:
        known = ", ".join(runner.app.ccs) or "none"
        raise CommandError(f"unknown task {name!r} (tasks: {known})", code="not_found")
    return cc, index


def set_task_parameters(
    name: str,
    *,
    kp: float | list[float] | None = None,
    weights: float | list[float] | None = None,
    active: bool | None = None,
    global_weight: float | None = None,
    setpoint: list[float] | None = None,
    trajectory: dict[str, Any] | None = None,
) -> Callable[[Runner], CCSpec]:
    """A runner action changing a CC's gains, weights, activation or desired values.

    The change takes effect on the next tick. ``setpoint`` replaces the trajectory by a
    constant; ``trajectory`` is merged into the CC's trajectory spec (a different ``type``
    replaces it) and the generator restarts at the current time.
    """

    def action(runner: Runner) -> CCSpec:
        cc, index = _task(runner, name)
        spec = runner.spec.constraint_controllers[index]
        update: dict[str, Any] = {}
        new_kp = None if kp is None else _per_output(cc, "kp", kp)
        new_weights = None if weights is None else _per_output(cc, "weights", weights)
        generator: TrajectoryGenerator | None = None
        if setpoint is not None:
            try:
                generator = Setpoint(setpoint)
            except ValueError as error:
                raise CommandError(str(error), path="setpoint") from error
            if generator.dimension != cc.dimension:
                raise CommandError(
                    f"task {name!r}: setpoint needs {cc.dimension} values", path="setpoint"
                )
            update["trajectory"] = {"type": "setpoint", "value": list(map(float, setpoint))}
        elif trajectory is not None:
            merged = dict(spec.trajectory or {})
            if "type" in trajectory and trajectory["type"] != merged.get("type"):
                merged = {}
            merged.update(trajectory)
            try:
                generator = trajectory_from_spec(merged, cc.dimension)
            except (ValueError, TypeError) as error:
                raise CommandError(str(error), path="trajectory") from error
            update["trajectory"] = merged
        if global_weight is not None and not (np.isfinite(global_weight) and global_weight >= 0):
            raise CommandError("global_weight must be finite and ≥ 0", path="global_weight")
        # everything is valid: apply
        if new_kp is not None:
            cc.set_gains(new_kp)
            update["kp"] = kp
        if new_weights is not None:
            cc.set_weights(new_weights)
            update["weights"] = weights
        if active is not None:
            if active:
                cc.activate(1.0 if global_weight is None else global_weight)
            else:
                cc.deactivate()
            update["active"] = active
        elif global_weight is not None:
            cc.wy_global = float(global_weight)
            update["active"] = global_weight > 0
        if generator is not None:
            cc.start_trajectory(runner.app.time, generator)
        new_spec = spec.model_copy(update=update)
        ccs = list(runner.spec.constraint_controllers)
        ccs[index] = new_spec
        runner.spec = runner.spec.model_copy(update={"constraint_controllers": ccs})
        return new_spec

    return action


#: Decimals kept of poses placed in the 3D view [m, rad]: 1 nm, far below a gizmo's
#: resolution, and the project file reads 0.05 instead of 0.050000000000000044.
POSE_DECIMALS = 9


def tidy_pose(pose: Pose) -> Pose:
    """``pose`` rounded to :data:`POSE_DECIMALS` (``-0.0`` written as ``0.0``)."""
    return Pose(xyz=[round(v, POSE_DECIMALS) + 0.0 for v in pose.xyz],
                rpy=[round(v, POSE_DECIMALS) + 0.0 for v in pose.rpy])


def set_body_pose(name: str, pose: Pose) -> Callable[[Runner], Pose]:
    """A runner action moving a robot's base or an object (the loops are closed again);
    the pose is kept to :data:`POSE_DECIMALS`."""
    pose = tidy_pose(pose)

    def action(runner: Runner) -> Pose:
        scene = runner.app.scene
        if name in scene.robots:
            field = "robots"
        elif name in scene.objects:
            field = "objects"
        else:
            raise CommandError(f"unknown robot or object {name!r}", code="not_found")
        try:
            runner.app.set_body_pose(name, pose_from_xyz_rpy(pose.xyz, pose.rpy))
        except LoopClosureError as error:
            raise CommandError(f"the loops do not close at that pose: {error}") from error
        items = [
            item.model_copy(update={"base": pose}) if item.name == name else item
            for item in getattr(runner.spec, field)
        ]
        runner.spec = runner.spec.model_copy(update={field: items})
        runner.scene_version += 1
        return pose

    return action


def set_frame_offset(name: str, offset: Pose) -> Callable[[Runner], Pose]:
    """A runner action changing an object frame's offset on its segment."""

    def action(runner: Runner) -> Pose:
        if name not in runner.app.scene.object_frames:
            raise CommandError(f"unknown object frame {name!r}", code="not_found")
        try:
            runner.app.set_frame_offset(name, pose_from_xyz_rpy(offset.xyz, offset.rpy))
        except LoopClosureError as error:
            raise CommandError(f"the loops do not close with that offset: {error}") from error
        frames = [
            f.model_copy(update={"offset": offset}) if f.name == name else f
            for f in runner.spec.object_frames
        ]
        runner.spec = runner.spec.model_copy(update={"object_frames": frames})
        runner.scene_version += 1
        return offset

    return action


# ------------------------------------------------------------------------ structural edits
def find_element(spec: ProjectSpec, resource: str, name: str) -> BaseModel:
    """The element ``name`` of a resource list (``object_frames``, ``vkcs``, ``tasks``)."""
    for item in getattr(spec, ELEMENT_FIELDS[resource]):
        if item.name == name:
            return item  # type: ignore[no-any-return]
    raise CommandError(f"unknown {resource[:-1].replace('_', ' ')} {name!r}", code="not_found")


def add_element(resource: str, item: BaseModel) -> SpecTransform:
    """A spec transformation appending ``item`` (its name must be new)."""
    field = ELEMENT_FIELDS[resource]

    def transform(spec: ProjectSpec) -> ProjectSpec:
        items = list(getattr(spec, field))
        name = getattr(item, "name", "")
        if any(existing.name == name for existing in items):
            raise CommandError(f"{name!r} exists already", code="conflict", path="name")
        return spec.model_copy(update={field: [*items, item]})

    return transform


def replace_element(resource: str, name: str, item: BaseModel) -> SpecTransform:
    """A spec transformation replacing element ``name`` by ``item`` (same position)."""
    field = ELEMENT_FIELDS[resource]

    def transform(spec: ProjectSpec) -> ProjectSpec:
        find_element(spec, resource, name)
        items = [item if existing.name == name else existing for existing in getattr(spec, field)]
        return spec.model_copy(update={field: items})

    return transform


def remove_element(resource: str, name: str) -> SpecTransform:
    """A spec transformation removing element ``name``."""
    field = ELEMENT_FIELDS[resource]

    def transform(spec: ProjectSpec) -> ProjectSpec:
        find_element(spec, resource, name)
        items = [existing for existing in getattr(spec, field) if existing.name != name]
        return spec.model_copy(update={field: items})

    return transform


def set_frame_world_pose(name: str, T_world_frame: Any) -> Callable[[Runner], Pose]:
    """A runner action placing an object frame at ``T_world_frame`` (an ``SE3``) by
    changing its offset on its segment (what a gizmo drag in the 3D view does); the offset
    is kept to :data:`POSE_DECIMALS`."""

    def action(runner: Runner) -> Pose:
        frame = runner.app.scene.object_frames.get(name)
        if frame is None:
            raise CommandError(f"unknown object frame {name!r}", code="not_found")
        T_world_segment = frame.T_world_frame * frame.T_segment_frame.inverse()
        xyz, rpy = xyz_rpy_from_pose(T_world_segment.inverse() * T_world_frame)
        return set_frame_offset(name, tidy_pose(Pose(xyz=xyz, rpy=rpy)))(runner)

    return action


# --------------------------------------------------------------------------------- renames
def rename_element(resource: str, old: str, new: str) -> SpecTransform:
    """A spec transformation renaming a robot, object, object frame, VKC or CC; references
    follow (:meth:`studio.project.renames.Renames.spec_renamed`)."""
    if resource not in RENAMABLE:
        raise CommandError(f"cannot rename {resource}", path="resource")

    def transform(spec: ProjectSpec) -> ProjectSpec:
        find_element(spec, resource, old)
        if new == old:
            return spec
        if any(item.name == new for item in getattr(spec, ELEMENT_FIELDS[resource])):
            raise CommandError(f"{new!r} exists already", code="conflict", path="to")
        bodies = [b.name for b in spec.robots] + [b.name for b in spec.objects]
        if resource in ("robots", "objects") and new in bodies:
            raise CommandError(f"{new!r} exists already", code="conflict", path="to")
        return Renames.of(resource, old, new).spec_renamed(spec)

    return transform
