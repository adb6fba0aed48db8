"""Reading a project folder and building its :class:`~studio.application.Application`."""

from __future__ import annotations

from pathlib import Path

import yaml
from pydantic import ValidationError

from studio.application import Application, ConfigurationError
from studio.project.schema import FORMAT_VERSION, ProjectSpec
from studio.spatial import pose_from_xyz_rpy
from studio.tasks.trajectories import trajectory_from_spec
from studio.tasks.vkc import LoopClosureError

PROJECT_FILE = "project.yaml"


class ProjectError(ValueError):
    """A project folder or file cannot be read or is invalid."""


def project_file(project_dir: Path) -> Path:
    """``PROJECT_DIR/project.yaml`` (a path to the file itself is accepted too)."""
    if project_dir.is_file():
        return project_dir
    return project_dir / PROJECT_FILE


def load_project(project_dir: Path) -> ProjectSpec:
    """Read and validate ``project.yaml``.

    Raises:
        ProjectError: the file is missing, not YAML, or does not match the schema.
    """
    path = project_file(project_dir)
    if not path.is_file():
        raise ProjectError(f"{path}: no project file (expected {PROJECT_FILE} in the folder)")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as error:
        raise ProjectError(f"{path}: not valid YAML: {error}") from error
    if not isinstance(data, dict):
        raise ProjectError(f"{path}: the file must hold a mapping (name:, robots:, ...)")
    version = data.get("format", FORMAT_VERSION)
    if version != FORMAT_VERSION:
        raise ProjectError(f"{path}: format {version} is not supported (expected {FORMAT_VERSION})")
    try:
        return ProjectSpec.model_validate(data)
    except ValidationError as error:
        lines = [
            f"{path}: {'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in error.errors()
        ]
        raise ProjectError("\n".join(lines)) from None


def build_application(
    spec: ProjectSpec, project_dir: Path | None = None, *, rate_hz: float | None = None
) -> Application:
    """Build (and configure) the application a project describes, in the manual's order."""
    app = Application(rate_hz=rate_hz or spec.rate_hz, project_dir=project_dir)
    try:
        for robot in spec.robots:
            app.add_robot(
                robot.name,
                robot.model,
                T_world_base=pose_from_xyz_rpy(robot.base.xyz, robot.base.rpy),
                q=robot.q,
            )
        for obj in spec.objects:
            app.add_object(
                obj.name,
                obj.model,
                T_world_base=pose_from_xyz_rpy(obj.base.xyz, obj.base.rpy),
                parameters=obj.parameters,
            )
        for frame in spec.object_frames:
            app.add_object_frame(
                frame.name,
                frame.segment,
                frame.body,
                pose_from_xyz_rpy(frame.offset.xyz, frame.offset.rpy),
            )
        for vkc in spec.virtual_kinematic_chains:
            app.add_virtual_kinematic_chain(
                vkc.name, vkc.o1, vkc.o2, vkc.chain, initial=vkc.initial, **vkc.parameters
            )
        for cc in spec.constraint_controllers:
            o1, o2 = cc.o1, cc.o2
            if cc.vkc is not None and cc.vkc in app.vkcs:
                chain = app.vkcs[cc.vkc]
                o1 = o1 or chain.o1.name
                o2 = o2 or chain.o2.name
            outputs = cc.outputs
            if outputs is None and cc.vkc in app.vkcs:
                outputs = app.vkcs[cc.vkc].feature_names
            trajectory = None
            if cc.trajectory is not None:
                dimension = len(outputs) if outputs is not None else 0
                try:
                    trajectory = trajectory_from_spec(cc.trajectory, dimension)
                except ValueError as error:
                    raise ConfigurationError(f"CC {cc.name!r}: trajectory: {error}") from error
            app.add_constraint_controller(
                cc.name,
                o1,
                o2,
                cc.vkc,
                cc.priority,
                outputs=outputs,
                kp=cc.kp,
                weights=cc.weights,
                active=cc.active,
                trajectory=trajectory,
                max_error=cc.max_error,
            )
        app.add_solver(spec.solver.name, spec.solver.type, **spec.solver.options)
        app.configure()
    except (ConfigurationError, LoopClosureError) as error:
        where = project_file(project_dir) if project_dir is not None else spec.name
        raise ProjectError(f"{where}: {error}") from error
    return app


def open_project(project_dir: Path, *, rate_hz: float | None = None) -> Application:
    """Load, validate and build the project in ``project_dir``."""
    return build_application(load_project(project_dir), project_dir, rate_hz=rate_hz)
