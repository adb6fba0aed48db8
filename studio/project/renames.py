"""Renames of a project's elements: what a rename changes in a spec, and which elements of
two specs differ only by their names.

A rename changes no behaviour: the references follow (a frame's body, a VKC's frames, a
CC's VKC and frames, a robot's joints ``Robot.joint`` in CC outputs and joint-limit
overrides, sensors' frames, package tasks' role bindings), so a running application is
renamed in place instead of being rebuilt.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from studio.project.schema import (
    CCSpec,
    ObjectFrameSpec,
    ObjectSpec,
    ProjectSpec,
    RobotSpec,
    VKCSpec,
)

#: The resources whose elements can be renamed without changing what runs.
RENAMABLE = ("robots", "objects", "object_frames", "vkcs", "tasks")


@dataclass(frozen=True)
class Renames:
    """Elements that were only renamed (old name → new name), per resource list."""

    robots: dict[str, str] = field(default_factory=dict)
    objects: dict[str, str] = field(default_factory=dict)
    object_frames: dict[str, str] = field(default_factory=dict)
    vkcs: dict[str, str] = field(default_factory=dict)
    tasks: dict[str, str] = field(default_factory=dict)

    @classmethod
    def of(cls, resource: str, old: str, new: str) -> Renames:
        """One rename in ``resource`` (one of :data:`RENAMABLE`)."""
        return cls(**{resource: {old: new}}) if resource in RENAMABLE else cls()

    def __bool__(self) -> bool:
        return any((self.robots, self.objects, self.object_frames, self.vkcs, self.tasks))

    # ------------------------------------------------------------------- references
    def body(self, name: str) -> str:
        """The new name of a robot or object."""
        return self.robots.get(name, self.objects.get(name, name))

    def frame(self, name: str | None) -> str | None:
        return None if name is None else self.object_frames.get(name, name)

    def joint(self, name: str) -> str:
        """A qualified joint ``Robot.joint`` with its robot renamed."""
        robot, dot, joint = name.partition(".")
        return f"{self.robots[robot]}.{joint}" if dot and robot in self.robots else name

    def frame_renamed(self, frame: ObjectFrameSpec) -> ObjectFrameSpec:
        """``frame`` with its name and body as they are after the renames."""
        return frame.model_copy(update={"name": self.object_frames.get(frame.name, frame.name),
                                        "body": self.body(frame.body)})

    def vkc_renamed(self, vkc: VKCSpec) -> VKCSpec:
        """``vkc`` with its name and its object frames as they are after the renames."""
        return vkc.model_copy(update={
            "name": self.vkcs.get(vkc.name, vkc.name),
            "o1": self.frame(vkc.o1), "o2": self.frame(vkc.o2),
        })

    def cc_renamed(self, cc: CCSpec) -> CCSpec:
        """``cc`` with its name, VKC, object frames and joint outputs as they are after
        the renames."""
        update: dict[str, Any] = {
            "name": self.tasks.get(cc.name, cc.name),
            "vkc": None if cc.vkc is None else self.vkcs.get(cc.vkc, cc.vkc),
            "o1": self.frame(cc.o1), "o2": self.frame(cc.o2),
        }
        if self.robots and cc.outputs is not None:
            update["outputs"] = [self.joint(o) for o in cc.outputs]
            if cc.ranges is not None:
                update["ranges"] = {self.joint(o): r for o, r in cc.ranges.items()}
        return cc.model_copy(update=update)

    def body_renamed(self, body: RobotSpec | ObjectSpec) -> Any:
        """A robot or object with its name and its sensors' frames renamed."""
        update: dict[str, Any] = {"name": self.body(body.name)}
        if body.uncertainty is not None and self.object_frames:
            sensors = [s.model_copy(update={"frame": self.frame(s.frame)})
                       for s in body.uncertainty.sensors]
            update["uncertainty"] = body.uncertainty.model_copy(update={"sensors": sensors})
        return body.model_copy(update=update)

    def spec_renamed(self, spec: ProjectSpec) -> ProjectSpec:
        """``spec`` with every rename applied, references included."""
        if not self:
            return spec
        limits = spec.solver.joint_limits
        overrides = {self.joint(j): o for j, o in limits.overrides.items()}
        solver = spec.solver.model_copy(update={
            "joint_limits": limits.model_copy(update={"overrides": overrides})})
        packages = [
            t.model_copy(update={"bind": {role: self.frame(frame) or frame
                                          for role, frame in t.bind.items()}})
            for t in spec.tasks
        ]
        return spec.model_copy(update={
            "robots": [self.body_renamed(r) for r in spec.robots],
            "objects": [self.body_renamed(o) for o in spec.objects],
            "object_frames": [self.frame_renamed(f) for f in spec.object_frames],
            "virtual_kinematic_chains": [self.vkc_renamed(v)
                                         for v in spec.virtual_kinematic_chains],
            "constraint_controllers": [self.cc_renamed(c) for c in spec.constraint_controllers],
            "tasks": packages,
            "solver": solver,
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
    """Which robots, objects, object frames, VKCs and CCs of ``old`` reappear in ``new``
    under another name and are otherwise the same (their references renamed alike)."""
    def same_but_name(item: Any, name: str) -> Any:
        return item.model_copy(update={"name": name})

    robots = _match(old.robots, new.robots, same_but_name)
    objects = _match(old.objects, new.objects, same_but_name)
    step = Renames(robots=robots, objects=objects)
    frames = _match(old.object_frames, new.object_frames,
                    lambda item, name: step.frame_renamed(item).model_copy(update={"name": name}))
    step = Renames(robots=robots, objects=objects, object_frames=frames)
    vkcs = _match(old.virtual_kinematic_chains, new.virtual_kinematic_chains,
                  lambda item, name: step.vkc_renamed(item).model_copy(update={"name": name}))
    step = Renames(robots=robots, objects=objects, object_frames=frames, vkcs=vkcs)
    tasks = _match(old.constraint_controllers, new.constraint_controllers,
                   lambda item, name: step.cc_renamed(item).model_copy(update={"name": name}))
    return Renames(robots=robots, objects=objects, object_frames=frames, vkcs=vkcs,
                   tasks=tasks)
