"""Edits of a running session: live ones (gains, weights, setpoints, trajectories, poses) run
as runner actions between two ticks; structural ones (adding, changing or removing object
frames, VKCs, CCs, the solver) are transformations of the project spec, after which the
session rebuilds the application.

Every edit keeps the session's :class:`~studio.project.schema.ProjectSpec` in step, so that
saving the project writes what is running.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydantic import BaseModel

from backend.commands import CommandError
from backend.runner import Runner
from studio.project.schema import CCSpec, ObjectFrameSpec, Pose, ProjectSpec, VKCSpec
from studio.spatial import pose_from_xyz_rpy, xyz_rpy_from_pose
from studio.tasks.constraint import ConstraintController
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


# ------------------------------------------------------------------------------ live edits
def _per_output(cc: ConstraintController, what: str, value: float | Sequence[float]) -> Any:
    array = np.atleast_1d(np.asarray(value, dtype=float))
    if array.shape == (1,):
        array = np.full(cc.dimension, float(array[0]))
    if array.shape != (cc.dimension,):
        raise CommandError(
            f"task {cc.name!r}: {what} needs 1 or {cc.dimension} values "
            f"({', '.join(cc.output_names)}), got {array.shape[0]}",
            path=what,
        )
    if not np.all(np.isfinite(array)) or np.any(array < 0):
        raise CommandError(f"task {cc.name!r}: {what} must be finite and ≥ 0", path=what)
    return array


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
            cc.kp = new_kp
            update["kp"] = kp
        if new_weights is not None:
            cc.wy_local = new_weights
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


def _reclose_loops(runner: Runner, frames: set[str]) -> None:
    """Recompute the scene at the current ``q`` and close the loops of VKCs on ``frames``."""
    app = runner.app
    assert app.robots is not None
    app.scene.update(app.robots.q)
    for vkc in app.vkcs.values():
        if vkc.o1.name in frames or vkc.o2.name in frames:
            vkc.initialize()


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
        app = runner.app
        scene = app.scene
        T_new = pose_from_xyz_rpy(pose.xyz, pose.rpy)
        frames = {f.name for f in scene.object_frames.values() if f.body == name}
        if name in scene.robots:
            robot = scene.robots[name]
            T_old = robot.T_world_base

            def place(T: Any) -> None:
                robot.set_base_pose(T)

            field = "robots"
        elif name in scene.objects:
            obj = scene.objects[name]
            T_old = obj.T_world_base

            def place(T: Any) -> None:
                obj.T_world_base = T
                for frame in frames:
                    scene.refresh_object_frame(frame)

            field = "objects"
        else:
            raise CommandError(f"unknown robot or object {name!r}", code="not_found")
        place(T_new)
        try:
            _reclose_loops(runner, frames)
        except LoopClosureError as error:
            place(T_old)
            _reclose_loops(runner, frames)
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
        scene = runner.app.scene
        frame = scene.object_frames.get(name)
        if frame is None:
            raise CommandError(f"unknown object frame {name!r}", code="not_found")
        T_old = frame.T_segment_frame
        frame.T_segment_frame = pose_from_xyz_rpy(offset.xyz, offset.rpy)
        scene.refresh_object_frame(name)
        try:
            _reclose_loops(runner, {name})
        except LoopClosureError as error:
            frame.T_segment_frame = T_old
            scene.refresh_object_frame(name)
            _reclose_loops(runner, {name})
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
#: The resources whose elements can be renamed without changing what runs.
RENAMABLE = ("object_frames", "vkcs", "tasks")


@dataclass(frozen=True)
class Renames:
    """Elements that were only renamed (old name → new name), per resource list."""

    object_frames: dict[str, str] = field(default_factory=dict)
    vkcs: dict[str, str] = field(default_factory=dict)
    tasks: dict[str, str] = field(default_factory=dict)

    @classmethod
    def of(cls, resource: str, old: str, new: str) -> Renames:
        """One rename in ``resource`` (``object_frames``, ``vkcs`` or ``tasks``)."""
        return cls(**{resource: {old: new}}) if resource in RENAMABLE else cls()

    def _frame(self, name: str | None) -> str | None:
        return None if name is None else self.object_frames.get(name, name)

    def vkc_renamed(self, vkc: VKCSpec) -> VKCSpec:
        """``vkc`` with its name and its object frames as they are after the renames."""
        return vkc.model_copy(update={
            "name": self.vkcs.get(vkc.name, vkc.name),
            "o1": self._frame(vkc.o1), "o2": self._frame(vkc.o2),
        })

    def cc_renamed(self, cc: CCSpec) -> CCSpec:
        """``cc`` with its name, VKC and object frames as they are after the renames."""
        return cc.model_copy(update={
            "name": self.tasks.get(cc.name, cc.name),
            "vkc": None if cc.vkc is None else self.vkcs.get(cc.vkc, cc.vkc),
            "o1": self._frame(cc.o1), "o2": self._frame(cc.o2),
        })


RenameFinder = Callable[[ProjectSpec, ProjectSpec], Renames]


def _match(old: Sequence[Any], new: Sequence[Any], renamed: Callable[[Any, str], Any]) -> dict[
        str, str]:
    """Pairs (old name → new name) of elements that left and came, equal but for the name
    (``renamed(old_item, new_name)`` is the old item as the new one would be); only
    one-to-one matches count."""
    old_names = {item.name for item in old}
    new_names = {item.name for item in new}
    gone = [item for item in old if item.name not in new_names]
    came = [item for item in new if item.name not in old_names]
    pairs: dict[str, str] = {}
    for item in gone:
        matches = [other for other in came if renamed(item, other.name) == other]
        if len(matches) == 1 and matches[0].name not in pairs.values():
            pairs[item.name] = matches[0].name
    return pairs


def detect_renames(old: ProjectSpec, new: ProjectSpec) -> Renames:
    """Which object frames, VKCs and CCs of ``old`` reappear in ``new`` under another name
    and are otherwise the same (their references renamed alike)."""
    frames = _match(old.object_frames, new.object_frames,
                    lambda item, name: item.model_copy(update={"name": name}))
    step = Renames(object_frames=frames)
    vkcs = _match(old.virtual_kinematic_chains, new.virtual_kinematic_chains,
                  lambda item, name: step.vkc_renamed(item).model_copy(update={"name": name}))
    step = Renames(object_frames=frames, vkcs=vkcs)
    tasks = _match(old.constraint_controllers, new.constraint_controllers,
                   lambda item, name: step.cc_renamed(item).model_copy(update={"name": name}))
    return Renames(object_frames=frames, vkcs=vkcs, tasks=tasks)


def rename_element(resource: str, old: str, new: str) -> SpecTransform:
    """A spec transformation renaming an object frame, VKC or CC; references follow (VKCs'
    and CCs' object frames, CCs' VKC, sensors' frames)."""
    if resource not in RENAMABLE:
        raise CommandError(f"cannot rename {resource}", path="resource")

    def transform(spec: ProjectSpec) -> ProjectSpec:
        find_element(spec, resource, old)
        if new == old:
            return spec
        if any(item.name == new for item in getattr(spec, ELEMENT_FIELDS[resource])):
            raise CommandError(f"{new!r} exists already", code="conflict", path="to")
        renames = Renames.of(resource, old, new)
        frames: list[ObjectFrameSpec] = [
            f.model_copy(update={"name": renames.object_frames.get(f.name, f.name)})
            for f in spec.object_frames
        ]
        objects = spec.objects
        if resource == "object_frames":
            objects = []
            for obj in spec.objects:
                if obj.uncertainty is not None and any(
                        sensor.frame == old for sensor in obj.uncertainty.sensors):
                    sensors = [sensor.model_copy(update={"frame": new}) if sensor.frame == old
                               else sensor for sensor in obj.uncertainty.sensors]
                    obj = obj.model_copy(update={
                        "uncertainty": obj.uncertainty.model_copy(update={"sensors": sensors})})
                objects.append(obj)
        packages = [
            t.model_copy(update={"bind": {role: renames.object_frames.get(frame, frame)
                                          for role, frame in t.bind.items()}})
            for t in spec.tasks
        ]
        return spec.model_copy(update={
            "objects": objects,
            "tasks": packages,
            "object_frames": frames,
            "virtual_kinematic_chains": [renames.vkc_renamed(v)
                                         for v in spec.virtual_kinematic_chains],
            "constraint_controllers": [renames.cc_renamed(c)
                                       for c in spec.constraint_controllers],
        })

    return transform
