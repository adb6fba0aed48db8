"""The cross-reference pass of a project's validation (:mod:`studio.project.validation`):
duplicate names, unknown bodies, segments that the URDF or object does not have, unknown
object frames, chains and VKCs, CC outputs that the VKC (or the robots) do not have, vector
lengths, trajectories, joint-limit overrides, missing URDF files, package tasks.

It runs on :class:`Parts`: the items that passed the schema (of a valid spec, or of a
document with schema errors, whose failed items are left out but whose names still count
as defined, so one typo gives one error and not a cascade).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

from pydantic import BaseModel

from studio.project.errors import DataPath, ProjectIssue, ProjectValidationError
from studio.project.parts import Parts
from studio.project.paths import PROJECT_FILE
from studio.project.schema import (
    CUSTOM_CHAIN,
    CCSpec,
    ObjectSpec,
    PackageTaskSpec,
    ProjectSpec,
    RobotSpec,
    VKCSpec,
)

#: Reports one problem: (data path, message, point at the key instead of the value).
Report = Callable[[DataPath, str, bool], None]

M = TypeVar("M", bound=BaseModel)

__all__ = ["BodyInfo", "Parts", "Report", "check_parts", "check_spec", "raise_for_spec",
           "robot_info"]


@dataclass(frozen=True)
class BodyInfo:
    """What validation needs of a robot or object: its segments and joints."""

    segments: tuple[str, ...]
    joints: tuple[str, ...] = ()


@functools.lru_cache(maxsize=64)
def _robot_info_cached(model: str, project_dir: str | None, stamp: float) -> BodyInfo:
    from studio.scene.robot import Robot

    robot = Robot.from_model_name(
        "R", model, project_dir=Path(project_dir) if project_dir else None
    )
    return BodyInfo(tuple(robot.segments()), tuple(robot.joint_names))


def robot_info(model: str, project_dir: Path | None) -> BodyInfo:
    """Segments and joints of a robot model (cached per URDF file and its mtime).

    Raises:
        ValueError: the model is neither a known short name nor an existing URDF file.
    """
    from studio.scene.models import ROBOT_MODELS

    stamp = 0.0
    if model not in ROBOT_MODELS:
        path = Path(model)
        if not path.is_absolute() and project_dir is not None:
            path = project_dir / path
        if path.suffix.lower() == ".urdf" and not path.is_file():
            raise ValueError(f"URDF file not found: {path}")
        if path.is_file():
            stamp = path.stat().st_mtime
    return _robot_info_cached(model, str(project_dir) if project_dir else None, stamp)


def _names(items: Iterable[str]) -> str:
    listed = list(items)
    return ", ".join(listed) if listed else "none"


# ========================================================================== cross-checks
class _Checker:
    """The cross-reference checks of :func:`check_spec`."""

    def __init__(self, parts: Parts, project_dir: Path | None, report: Report) -> None:
        self.parts = parts
        self.project_dir = project_dir
        self.report = report
        self.bodies: dict[str, BodyInfo | None] = {}  # None: unknown (model invalid)
        self.frames: set[str] = set()
        self.sensor_names: set[str] = set()
        self.sensor_frames: list[tuple[DataPath, str]] = []
        self.vkc_features: dict[str, list[str] | None] = {}
        self.vkc_frames: dict[str, tuple[str, str]] = {}
        self.joints: list[str] = []
        self.component_names: dict[str, DataPath] = {}
        for section in ("robots", "objects", "virtual_kinematic_chains", "constraint_controllers"):
            for name in parts.invalid_names.get(section, ()):
                self.component_names.setdefault(name, (section,))
        self.invalid_frames = parts.invalid_names.get("object_frames", set())
        self.invalid_vkcs = parts.invalid_names.get("virtual_kinematic_chains", set())

    def error(self, path: DataPath, message: str, key: bool = False) -> None:
        self.report(path, message, key)

    def unique(self, name: str, path: DataPath) -> None:
        """A robot, object, VKC or CC name must be unused (they share one namespace)."""
        if name in self.component_names:
            first = ".".join(str(p) for p in self.component_names[name])
            self.error((*path, "name"), f"duplicate name {name!r} (already used by {first})")
        else:
            self.component_names[name] = path

    # ---------------------------------------------------------------------- the scene
    def robots(self) -> None:
        for index, robot in self.parts.robots:
            path: DataPath = ("robots", index)
            self.unique(robot.name, path)
            try:
                info: BodyInfo | None = robot_info(robot.model, self.project_dir)
            except (ValueError, OSError) as error:
                self.error((*path, "model"), str(error))
                info = None
            if robot.name not in self.bodies:
                self.bodies[robot.name] = info
            if robot.uncertainty is not None:
                self.uncertainty(robot, path)
            if info is None:
                continue
            self.joints.extend(f"{robot.name}.{joint}" for joint in info.joints)
            if robot.q is not None:
                if len(robot.q) != len(info.joints):
                    self.error(
                        (*path, "q"),
                        f"needs {len(info.joints)} values ({', '.join(info.joints)}), "
                        f"got {len(robot.q)}",
                    )
                elif not all(math.isfinite(v) for v in robot.q):
                    self.error((*path, "q"), "must be finite numbers")

    def objects(self) -> None:
        from studio.scene.motion import motion_from_spec
        from studio.scene.objects import READY_OBJECTS, make_object

        for index, obj in self.parts.objects:
            path: DataPath = ("objects", index)
            self.unique(obj.name, path)
            info: BodyInfo | None = None
            is_file = obj.model.lower().endswith((".stl", ".obj", ".glb", ".urdf"))
            if obj.model not in READY_OBJECTS and not is_file:
                self.error(
                    (*path, "model"),
                    f"unknown object model {obj.model!r} (objects: {_names(READY_OBJECTS)}, "
                    "or a mesh file .stl/.obj/.glb, or a URDF with fixed joints)",
                )
            else:
                try:
                    made = make_object(obj.model, obj.name, parameters=obj.parameters,
                                       project_dir=self.project_dir)
                    info = BodyInfo(tuple(made.segment_names()))
                except (ValueError, TypeError) as error:
                    self.error((*path, "model" if is_file else "parameters"), str(error))
            if obj.name not in self.bodies:
                self.bodies[obj.name] = info
            if obj.motion is not None:
                try:
                    motion_from_spec(obj.motion)
                except ValueError as error:
                    self.error((*path, "motion"), f"object {obj.name!r}: motion: {error}")
            if obj.uncertainty is not None:
                self.uncertainty(obj, path)

    def uncertainty(self, body: ObjectSpec | RobotSpec, path: DataPath) -> None:
        """An object's or robot's uncertainty block: unique coordinates, at most one yaw,
        known truth keys, sensors."""
        spec = body.uncertainty
        assert spec is not None
        kind = "robot" if isinstance(body, RobotSpec) else "object"
        label = f"{kind} {body.name!r}"
        where: DataPath = (*path, "uncertainty")
        names = [c.name for c in spec.coordinates]
        for i, name in enumerate(names):
            if name in names[:i]:
                self.error((*where, "coordinates", i, "name"),
                           f"{label}: duplicate uncertainty coordinate {name!r}")
        yaws = [i for i, c in enumerate(spec.coordinates) if c.axis == "yaw"]
        for i in yaws[1:]:
            self.error((*where, "coordinates", i, "axis"),
                       f"{label}: at most one yaw uncertainty coordinate (the base turns about "
                       "one vertical axis)")
        for key in ("truth", "truth_velocity"):
            for name in getattr(spec, key):
                if name not in names:
                    self.error((*where, key, name),
                               f"{label}: {key} of unknown coordinate {name!r} "
                               f"(coordinates: {', '.join(names)})")
        if isinstance(body, ObjectSpec) and body.motion is not None:
            self.error(where, f"{label}: a known motion and uncertainty together "
                       "are not supported (use process: constant_velocity)")
        for i, sensor in enumerate(spec.sensors):
            name = sensor.name
            if name in self.sensor_names:
                self.error((*where, "sensors", i, "name"), f"duplicate sensor {name!r}")
            self.sensor_names.add(name)
            self.sensor_frames.append(((*where, "sensors", i, "frame"), sensor.frame))

    def sensor_frames_exist(self) -> None:
        """Every sensor's frame is an object frame of the project."""
        for path, frame in self.sensor_frames:
            if frame not in self.frames and frame not in self.invalid_frames:
                self.error(path, f"sensor frame {frame!r} is not an object frame")

    def body_names(self) -> list[str]:
        """Robots and objects, those that failed the schema included."""
        invalid = self.parts.invalid_names
        extra = sorted(
            (invalid.get("robots", set()) | invalid.get("objects", set())) - set(self.bodies)
        )
        return [*self.bodies, *extra]

    def object_frames(self) -> None:
        for index, frame in self.parts.object_frames:
            path: DataPath = ("object_frames", index)
            if frame.name in self.frames:
                self.error((*path, "name"), f"duplicate object frame {frame.name!r}")
            self.frames.add(frame.name)
            if frame.body not in self.bodies:
                if frame.body not in self.component_names:
                    self.error(
                        (*path, "body"),
                        f"unknown robot or object {frame.body!r} "
                        f"(robots and objects: {_names(self.body_names())})",
                    )
                continue
            info = self.bodies[frame.body]
            if info is not None and frame.segment not in info.segments:
                self.error(
                    (*path, "segment"),
                    f"{frame.body!r} has no segment {frame.segment!r}; its segments are: "
                    f"{', '.join(info.segments)}",
                )

    # ---------------------------------------------------------------------- the tasks
    def frame_known(self, name: str, path: DataPath) -> bool:
        if name in self.frames or name in self.invalid_frames:
            return True
        self.error(
            path, f"unknown object frame {name!r} (object frames: {_names(sorted(self.frames))})"
        )
        return False

    def custom_chain(
        self, vkc: VKCSpec, at: Callable[..., DataPath]
    ) -> list[str] | None:
        """Check a custom chain (``joints``); its feature coordinates if it is valid."""
        from studio.project.chains import custom_chain, structural_rank

        if vkc.chain != CUSTOM_CHAIN:
            self.error(
                at("chain"),
                f"a joint list defines a custom chain: chain must be {CUSTOM_CHAIN!r} (or "
                f"omitted), not the ready chain {vkc.chain!r}",
            )
            return None
        if vkc.joints is None:
            self.error(
                at("chain"),
                f"chain {CUSTOM_CHAIN!r} needs a joint list: at least 6 virtual joints, each "
                "{name, kind: translation|rotation, axis: x|y|z|-x|-y|-z}",
            )
            return None
        valid = True
        if vkc.parameters:
            self.error(
                at("parameters"),
                f"a custom chain takes no parameters (got {_names(vkc.parameters)})",
            )
        if len(vkc.joints) < 6:
            self.error(
                at("joints"),
                f"a VKC needs at least 6 virtual joints to reach every relative pose; "
                f"got {len(vkc.joints)}",
            )
            valid = False
        seen: dict[str, int] = {}
        for index, joint in enumerate(vkc.joints):
            if joint.name in seen:
                self.error(
                    at("joints", index, "name"),
                    f"joint {index + 1}: the name {joint.name!r} is already joint "
                    f"{seen[joint.name] + 1}'s (feature coordinates need unique names)",
                )
                valid = False
            seen.setdefault(joint.name, index)
        if not valid:
            return None
        chain = custom_chain(vkc)
        rank = structural_rank(chain)
        if rank < 6:
            self.error(
                at("joints"),
                f"the joints cannot move o2 in every direction: Jf has rank {rank} < 6 "
                "(e.g. rotations only, or translations only, or repeated axes)",
            )
            return None
        return chain.feature_names

    def vkc(self, vkc: VKCSpec, path: DataPath, where: DataPath | None = None) -> None:
        """Check one VKC (``where``: report there instead, e.g. a package task)."""
        from studio.tasks.library import CHAINS, make_chain

        def at(*sub: str | int) -> DataPath:
            return where if where is not None else (*path, *sub)

        self.unique(vkc.name, where or path)
        self.frame_known(vkc.o1, at("o1"))
        self.frame_known(vkc.o2, at("o2"))
        self.vkc_frames[vkc.name] = (vkc.o1, vkc.o2)
        if vkc.o1 == vkc.o2:
            self.error(at("o2"), f"o1 and o2 are the same object frame {vkc.o1!r}")
        features: list[str] | None = None
        if vkc.chain == CUSTOM_CHAIN or vkc.joints is not None:
            features = self.custom_chain(vkc, at)
        elif vkc.tip is not None:
            self.error(at("tip"), f"a tip offset belongs to a custom chain (chain {vkc.chain!r})")
        elif vkc.chain not in CHAINS:
            self.error(
                at("chain"),
                f"unknown chain {vkc.chain!r} (ready chains: {_names(CHAINS)}; or "
                f"{CUSTOM_CHAIN!r} with a joint list)",
            )
        else:
            try:
                features = make_chain(vkc.chain, **vkc.parameters).feature_names
            except ValueError as error:
                self.error(at("parameters"), str(error))
        self.vkc_features[vkc.name] = features
        if features is not None and vkc.initial is not None and len(vkc.initial) != len(features):
            self.error(
                at("initial"),
                f"needs {len(features)} values ({', '.join(features)}), got {len(vkc.initial)}",
            )

    def cc(self, cc: CCSpec, path: DataPath, where: DataPath | None = None) -> None:
        """Check one constraint-controller."""
        from studio.tasks.trajectories import trajectory_from_spec

        def at(*sub: str | int) -> DataPath:
            return where if where is not None else (*path, *sub)

        self.unique(cc.name, where or path)
        features: list[str] | None = []
        if cc.vkc is not None:
            if cc.vkc in self.invalid_vkcs:
                return
            if cc.vkc not in self.vkc_features:
                self.error(at("vkc"), f"unknown VKC {cc.vkc!r} (VKCs: {_names(self.vkc_features)})")
                return
            features = self.vkc_features[cc.vkc]
            o1, o2 = self.vkc_frames[cc.vkc]
            if cc.o1 is not None and cc.o1 != o1:
                self.error(at("o1"), f"o1 {cc.o1!r} is not the VKC's o1 {o1!r}")
            if cc.o2 is not None and cc.o2 != o2:
                self.error(at("o2"), f"o2 {cc.o2!r} is not the VKC's o2 {o2!r}")
        elif cc.outputs is None:
            self.error(at("outputs"), "a CC without a VKC must name its joint outputs")
            return
        if features is None:
            return  # the VKC is invalid: reported there
        outputs = cc.outputs if cc.outputs is not None else features
        valid = True
        for k, output in enumerate(outputs):
            if output in features or output in self.joints:
                continue
            valid = False
            known = f"feature coordinates of {cc.vkc}: {_names(features)}; " if cc.vkc else ""
            self.error(
                at("outputs", k),
                f"unknown output {output!r} ({known}or a joint such as "
                f"{self.joints[0] if self.joints else 'Robot.joint'})",
            )
        duplicates = sorted({o for o in outputs if outputs.count(o) > 1})
        if duplicates:
            self.error(at("outputs"), f"duplicate outputs {', '.join(duplicates)}")
        m = len(outputs)
        for name in ("kp", "weights", "max_error"):
            value = getattr(cc, name)
            if isinstance(value, list) and len(value) != m:
                self.error(at(name), f"needs one value or {m} (one per output), got {len(value)}")
        if cc.ranges:
            for output in cc.ranges:
                if output not in outputs:
                    self.error(
                        at("ranges", output),
                        f"range for unknown output {output!r} (outputs: {_names(outputs)})",
                        where is None,
                    )
        if cc.trajectory is not None and valid and m > 0:
            try:
                trajectory_from_spec(cc.trajectory, m)
            except ValueError as error:
                self.error(at("trajectory"), f"trajectory: {error}")

    def tasks(self) -> None:
        from studio.project.packages import PackageError, expand_task

        vkcs = list(self.parts.virtual_kinematic_chains)
        for index, vkc in vkcs:
            self.vkc(vkc, ("virtual_kinematic_chains", index))
        expanded: list[tuple[int, PackageTaskSpec, list[CCSpec]]] = []
        robots = ({r.name for _, r in self.parts.robots}
                  | self.parts.invalid_names.get("robots", set()))
        for index, task in self.parts.tasks:
            path: DataPath = ("tasks", index)
            try:
                vkc_spec, cc_specs = expand_task(
                    task, self.project_dir, self.frames | self.invalid_frames, robots
                )
            except PackageError as error:
                self.error((*path, *error.path), str(error))
                continue
            if vkc_spec is not None:
                self.vkc(vkc_spec, (), where=path)
            expanded.append((index, task, cc_specs))
        for index, cc in self.parts.constraint_controllers:
            self.cc(cc, ("constraint_controllers", index))
        for index, _task, cc_specs in expanded:
            for cc in cc_specs:
                self.cc(cc, (), where=("tasks", index))

    def solver(self) -> None:
        from studio.scene.scene import joint_column

        solver = self.parts.solver
        if solver is None or not self.joints or any(v is None for v in self.bodies.values()):
            return
        for joint in solver.joint_limits.overrides:
            if joint_column(joint, self.joints) is None:
                self.error(
                    ("solver", "joint_limits", "overrides", joint),
                    f"unknown joint {joint!r} (joints: {', '.join(self.joints)})",
                    True,
                )

    def run(self) -> None:
        self.robots()
        self.objects()
        self.object_frames()
        self.sensor_frames_exist()
        self.tasks()
        self.solver()


def check_parts(parts: Parts, project_dir: Path | None, report: Report) -> None:
    """Run the cross-reference checks on ``parts``, reporting each problem."""
    _Checker(parts, project_dir, report).run()


def check_spec(spec: ProjectSpec, project_dir: Path | None = None) -> list[ProjectIssue]:
    """Cross-reference problems of a valid spec (no positions: the spec has no file)."""
    file = str(project_dir / PROJECT_FILE) if project_dir is not None else spec.name
    issues: list[ProjectIssue] = []

    def report(path: DataPath, message: str, key: bool = False) -> None:
        issues.append(ProjectIssue(file, message, path))

    check_parts(Parts.of_spec(spec), project_dir, report)
    return issues


def raise_for_spec(spec: ProjectSpec, project_dir: Path | None = None) -> None:
    """Raise :class:`ProjectValidationError` with every cross-reference problem of ``spec``
    (nothing when there is none)."""
    issues = check_spec(spec, project_dir)
    if issues:
        raise ProjectValidationError(issues)
