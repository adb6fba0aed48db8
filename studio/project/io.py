"""Reading a project folder and building its :class:`~studio.application.Application`."""

from __future__ import annotations

import logging
from pathlib import Path

from studio.application import (
    SOLVERS,
    Application,
    ConfigurationError,
    JointLimitOverride,
    JointLimitSettings,
)
from studio.collision.project import add_collision_pairs
from studio.project.chains import custom_chain
from studio.project.errors import ProjectError, ProjectIssue, ProjectValidationError
from studio.project.schema import CUSTOM_CHAIN, JointLimitsSpec, ProjectSpec, UncertaintySpec
from studio.project.yaml_io import PROJECT_FILE, ProjectDocument, project_file
from studio.scene.motion import motion_from_spec
from studio.spatial import pose_from_xyz_rpy
from studio.tasks.control_laws import control_law_from_spec
from studio.tasks.trajectories import trajectory_from_spec
from studio.tasks.vkc import LoopClosureError

__all__ = [
    "PROJECT_FILE",
    "ProjectDocument",
    "ProjectError",
    "ProjectIssue",
    "ProjectValidationError",
    "build_application",
    "load_project",
    "open_project",
    "project_file",
]

logger = logging.getLogger("studio.project")


def load_project(project_dir: Path) -> ProjectSpec:
    """Read and validate ``project.yaml`` (schema and cross-references, all at once).

    A project of an older ``format`` is upgraded in memory (logged as a warning).

    Raises:
        ProjectError: the file is missing or unreadable.
        ProjectValidationError: every problem of the project, at ``file:line:column``.
    """
    from studio.project.validation import load_document

    doc, spec = load_document(Path(project_dir))
    for message in doc.migrations:
        logger.warning("%s: %s (saved on the next save)", doc.path, message)
    return spec


def joint_limit_settings(spec: JointLimitsSpec) -> JointLimitSettings:
    """The application's joint-limit settings from a project's ``solver.joint_limits``."""
    return JointLimitSettings(
        enabled=spec.enabled,
        margin=spec.margin,
        gain=spec.gain,
        overrides={
            joint: JointLimitOverride(**override.model_dump())
            for joint, override in spec.overrides.items()
        },
    )


def build_application(
    spec: ProjectSpec,
    project_dir: Path | None = None,
    *,
    rate_hz: float | None = None,
    solver: str | None = None,
    check: bool = True,
) -> Application:
    """Build (and configure) the application a project describes, in the manual's order.

    ``solver`` overrides the project's ``solver.type`` (``itasc-studio run --solver``); the
    project's solver ``options`` are then dropped unless the type is the same (they belong
    to the other solver), its ``joint_limits`` are kept.

    Tasks from packages (``tasks:``) are expanded into their VKC and CCs, after the
    project's own. ``check`` runs the cross-reference checks first (every problem at once).

    Raises:
        ProjectValidationError: the cross-reference checks found problems (all of them).
        ProjectError: the project cannot be built (the message names the file and why).
    """
    from studio.project.packages import PackageError, expand_task
    from studio.project.validation import check_spec

    if check:
        issues = check_spec(spec, project_dir)
        if issues:
            raise ProjectValidationError(issues)
    where = project_file(project_dir) if project_dir is not None else spec.name
    vkc_specs = list(spec.virtual_kinematic_chains)
    cc_specs = list(spec.constraint_controllers)
    for task in spec.tasks:
        try:
            vkc_spec, task_ccs = expand_task(task, project_dir)
        except PackageError as error:
            raise ProjectError(f"{where}: task {task.name!r}: {error}") from error
        vkc_specs.append(vkc_spec)
        cc_specs.extend(task_ccs)
    solver_type: str = spec.solver.type
    solver_options = dict(spec.solver.options)
    if solver is not None:
        if solver not in SOLVERS:
            raise ProjectError(
                f"unknown solver {solver!r}; solvers: {', '.join(SOLVERS)}"
            )
        if solver != solver_type:
            solver_options = {}
        solver_type = solver
    app = Application(rate_hz=rate_hz or spec.rate_hz, project_dir=project_dir)
    try:
        for robot in spec.robots:
            app.add_robot(
                robot.name,
                robot.model,
                T_world_base=pose_from_xyz_rpy(robot.base.xyz, robot.base.rpy),
                q=robot.q,
            )
            if robot.joint_weights is not None or robot.locked_joints:
                app.set_joint_weights(robot.name, robot.joint_weights, robot.locked_joints)
            if robot.uncertainty is not None:
                _add_uncertainty(app, robot.name, robot.uncertainty)
        for obj in spec.objects:
            motion = None
            if obj.motion is not None:
                try:
                    motion = motion_from_spec(obj.motion)
                except ValueError as error:
                    raise ConfigurationError(f"object {obj.name!r}: motion: {error}") from error
            app.add_object(
                obj.name,
                obj.model,
                T_world_base=pose_from_xyz_rpy(obj.base.xyz, obj.base.rpy),
                parameters=obj.parameters,
                motion=motion,
            )
            if obj.uncertainty is not None:
                _add_uncertainty(app, obj.name, obj.uncertainty)
        for frame in spec.object_frames:
            app.add_object_frame(
                frame.name,
                frame.segment,
                frame.body,
                pose_from_xyz_rpy(frame.offset.xyz, frame.offset.rpy),
            )
        for vkc in vkc_specs:
            if vkc.chain == CUSTOM_CHAIN or vkc.joints is not None:
                try:
                    definition = custom_chain(vkc)
                except ValueError as error:
                    raise ConfigurationError(f"VKC {vkc.name!r}: {error}") from error
                app.add_virtual_kinematic_chain(
                    vkc.name, vkc.o1, vkc.o2, definition, initial=vkc.initial
                )
            else:
                app.add_virtual_kinematic_chain(
                    vkc.name, vkc.o1, vkc.o2, vkc.chain, initial=vkc.initial, **vkc.parameters
                )
        for cc in cc_specs:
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
                ranges=(
                    None
                    if cc.ranges is None
                    else {output: (low, high) for output, (low, high) in cc.ranges.items()}
                ),
            )
            if cc.control_law is not None:
                controller = app.ccs[cc.name]
                try:
                    law = control_law_from_spec(cc.control_law, controller.dimension)
                except ValueError as error:
                    raise ConfigurationError(f"CC {cc.name!r}: {error}") from error
                controller.control_law = law
        add_collision_pairs(app, spec.collisions)
        app.add_solver(
            spec.solver.name,
            solver_type,
            joint_limits=joint_limit_settings(spec.solver.joint_limits),
            **solver_options,
        )
        app.configure()
    except (ConfigurationError, LoopClosureError) as error:
        raise ProjectError(f"{where}: {error}") from error
    return app


def _add_uncertainty(app: Application, name: str, spec: UncertaintySpec) -> None:
    """A body's uncertainty coordinates and its sensors (``objects[].uncertainty``,
    ``robots[].uncertainty``)."""
    from studio.estimation.uncertainty import UncertaintyCoordinate

    try:
        coordinates = [
            UncertaintyCoordinate(
                c.name,
                c.axis,
                initial=c.initial,
                sigma=c.sigma,
                process=c.process,
                process_noise=c.process_noise,
                velocity=c.velocity,
                velocity_sigma=c.velocity_sigma,
                truth=spec.truth.get(c.name),
                truth_velocity=spec.truth_velocity.get(c.name, 0.0),
            )
            for c in spec.coordinates
        ]
    except ValueError as error:
        raise ConfigurationError(f"{name!r}: uncertainty: {error}") from error
    app.add_uncertainty(name, coordinates)
    for sensor in spec.sensors:
        app.add_laser_sensor(
            sensor.name,
            sensor.frame,
            sigma=sensor.sigma,
            rate_hz=sensor.rate_hz,
            dropout=sensor.dropout,
            max_range=sensor.max_range,
            seed=sensor.seed,
        )


def open_project(
    project_dir: Path, *, rate_hz: float | None = None, solver: str | None = None
) -> Application:
    """Load, validate and build the project in ``project_dir`` (optionally another solver)."""
    return build_application(
        load_project(project_dir), project_dir, rate_hz=rate_hz, solver=solver
    )
