"""A project spec as the application's configuration calls, one element at a time.

:func:`build_application` builds a whole project; :mod:`studio.project.live` turns the
difference of two specs into edits of a running application with the same functions, so
an element is configured the same way in both.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from studio.application import (
    SOLVERS,
    Application,
    ConfigurationError,
    JointLimitOverride,
    JointLimitSettings,
)
from studio.collision.project import add_collision_pairs
from studio.estimation.uncertainty import UncertaintyCoordinate
from studio.project.chains import custom_chain
from studio.project.cross_checks import raise_for_spec
from studio.project.driver_spec import driver_value
from studio.project.errors import ProjectError
from studio.project.schema import (
    CUSTOM_CHAIN,
    CCSpec,
    JointLimitsSpec,
    ObjectFrameSpec,
    ObjectSpec,
    ProjectSpec,
    RobotSpec,
    SolverSpec,
    UncertaintySpec,
    VKCSpec,
)
from studio.project.yaml_io import project_file
from studio.scene.motion import motion_from_spec
from studio.scene.objects import SceneObject, make_object
from studio.scene.robot import Robot
from studio.spatial import pose_from_xyz_rpy
from studio.tasks.control_laws import control_law_from_spec
from studio.tasks.trajectories import trajectory_from_spec
from studio.tasks.vkc import ChainDefinition, LoopClosureError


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


def expanded_tasks(spec: ProjectSpec, project_dir: Path | None) -> tuple[list[VKCSpec],
                                                                          list[CCSpec]]:
    """The project's VKCs and CCs with its task packages (``tasks:``) expanded after them."""
    from studio.project.packages import PackageError, expand_task

    vkc_specs = list(spec.virtual_kinematic_chains)
    cc_specs = list(spec.constraint_controllers)
    for task in spec.tasks:
        try:
            vkc_spec, task_ccs = expand_task(task, project_dir)
        except PackageError as error:
            where = project_file(project_dir) if project_dir is not None else spec.name
            raise ProjectError(f"{where}: task {task.name!r}: {error}") from error
        if vkc_spec is not None:
            vkc_specs.append(vkc_spec)
        cc_specs.extend(task_ccs)
    return vkc_specs, cc_specs


def load_body(spec: RobotSpec | ObjectSpec, project_dir: Path | None) -> Robot | SceneObject:
    """The robot (its model loaded) or object of ``spec`` at its base pose (the slow part
    of adding it: done before the application is touched)."""
    T = pose_from_xyz_rpy(spec.base.xyz, spec.base.rpy)
    try:
        if isinstance(spec, ObjectSpec):
            return make_object(spec.model, spec.name, T_world_base=T,
                               parameters=spec.parameters, project_dir=project_dir)
        return Robot.from_model_name(spec.name, spec.model, T_world_base=T,
                                     project_dir=project_dir)
    except ValueError as error:
        raise ConfigurationError(str(error)) from error


def add_body(app: Application, spec: RobotSpec | ObjectSpec,
             body: Robot | SceneObject | None = None) -> None:
    """``add_robot`` / ``add_object`` of ``spec`` (``body``: loaded already)."""
    T = pose_from_xyz_rpy(spec.base.xyz, spec.base.rpy)
    if isinstance(spec, RobotSpec):
        app.add_robot(spec.name, body or spec.model, T_world_base=T, q=spec.q,
                      driver=driver_value(spec.driver))
        if spec.joint_weights is not None or spec.locked_joints:
            app.set_joint_weights(spec.name, spec.joint_weights, spec.locked_joints)
        return
    app.add_object(spec.name, body if isinstance(body, SceneObject) else spec.model,
                   T_world_base=T, parameters=spec.parameters, motion=motion_of(spec))


def motion_of(spec: ObjectSpec) -> Any:
    """The known motion of an object (None: it stands still)."""
    if spec.motion is None:
        return None
    try:
        return motion_from_spec(spec.motion)
    except ValueError as error:
        raise ConfigurationError(f"object {spec.name!r}: motion: {error}") from error


def frame_args(spec: ObjectFrameSpec) -> tuple[str, str, str, Any]:
    """``(name, segment, body, T_segment_frame)`` of ``add_object_frame``."""
    return spec.name, spec.segment, spec.body, pose_from_xyz_rpy(spec.offset.xyz,
                                                                 spec.offset.rpy)


@dataclass(frozen=True)
class VKCArgs:
    """The arguments of ``add_virtual_kinematic_chain`` for one VKC spec."""

    name: str
    o1: str
    o2: str
    chain: str | ChainDefinition
    initial: list[float] | None
    parameters: dict[str, float]


def vkc_args(spec: VKCSpec) -> VKCArgs:
    """The VKC call of ``spec`` (a custom chain's joints made into its definition)."""
    if spec.chain == CUSTOM_CHAIN or spec.joints is not None:
        try:
            definition = custom_chain(spec)
        except ValueError as error:
            raise ConfigurationError(f"VKC {spec.name!r}: {error}") from error
        return VKCArgs(spec.name, spec.o1, spec.o2, definition, spec.initial, {})
    return VKCArgs(spec.name, spec.o1, spec.o2, spec.chain, spec.initial, dict(spec.parameters))


def cc_args(app: Application, spec: CCSpec) -> dict[str, Any]:
    """The keyword arguments of ``add_constraint_controller`` for ``spec`` on ``app`` (its
    frames and outputs default to its VKC's; the trajectory generator made)."""
    o1, o2 = spec.o1, spec.o2
    chain = app.vkcs.get(spec.vkc) if spec.vkc is not None else None
    if chain is not None:
        o1 = o1 or chain.o1.name
        o2 = o2 or chain.o2.name
    outputs = spec.outputs
    if outputs is None and chain is not None:
        outputs = chain.feature_names
    trajectory = None
    if spec.trajectory is not None:
        try:
            trajectory = trajectory_from_spec(spec.trajectory, len(outputs or ()))
        except ValueError as error:
            raise ConfigurationError(f"CC {spec.name!r}: trajectory: {error}") from error
    ranges = None if spec.ranges is None else {
        output: (low, high) for output, (low, high) in spec.ranges.items()}
    return {"name": spec.name, "o1": o1, "o2": o2, "vkc": spec.vkc, "priority": spec.priority,
            "outputs": outputs, "kp": spec.kp, "weights": spec.weights, "active": spec.active,
            "trajectory": trajectory, "max_error": spec.max_error, "ranges": ranges}


def set_control_law(app: Application, spec: CCSpec) -> None:
    """Give the CC of ``spec`` (added already) the project's ``control_law``, if any (else it
    keeps the P law with feed-forward)."""
    if spec.control_law is None:
        return
    controller = app.ccs[spec.name]
    try:
        controller.control_law = control_law_from_spec(spec.control_law, controller.dimension)
    except ValueError as error:
        raise ConfigurationError(f"CC {spec.name!r}: {error}") from error


def solver_args(spec: SolverSpec, solver: str | None = None) -> dict[str, Any]:
    """The keyword arguments of ``add_solver`` / ``replace_solver``; ``solver`` overrides
    the type (its options are then dropped unless the type is the same)."""
    kind: str = spec.type
    options = dict(spec.options)
    if solver is not None:
        if solver not in SOLVERS:
            raise ProjectError(f"unknown solver {solver!r}; solvers: {', '.join(SOLVERS)}")
        if solver != kind:
            options = {}
        kind = solver
    return {"name": spec.name, "kind": kind,
            "joint_limits": joint_limit_settings(spec.joint_limits), **options}


def uncertainty_of(name: str, spec: UncertaintySpec) -> tuple[
        list[UncertaintyCoordinate], list[tuple[str, str, dict[str, Any]]]]:
    """A body's uncertainty coordinates and its sensors ``(name, frame, options)``."""
    try:
        coordinates = [
            UncertaintyCoordinate(
                c.name, c.axis, initial=c.initial, sigma=c.sigma, process=c.process,
                process_noise=c.process_noise, velocity=c.velocity,
                velocity_sigma=c.velocity_sigma, truth=spec.truth.get(c.name),
                truth_velocity=spec.truth_velocity.get(c.name, 0.0),
            )
            for c in spec.coordinates
        ]
    except ValueError as error:
        raise ConfigurationError(f"{name!r}: uncertainty: {error}") from error
    sensors = [
        (s.name, s.frame, {"sigma": s.sigma, "rate_hz": s.rate_hz, "dropout": s.dropout,
                           "max_range": s.max_range, "seed": s.seed})
        for s in spec.sensors
    ]
    return coordinates, sensors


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
    if check:
        raise_for_spec(spec, project_dir)
    where = project_file(project_dir) if project_dir is not None else spec.name
    vkc_specs, cc_specs = expanded_tasks(spec, project_dir)
    arguments = solver_args(spec.solver, solver)
    app = Application(rate_hz=rate_hz or spec.rate_hz, project_dir=project_dir)
    try:
        bodies: list[RobotSpec | ObjectSpec] = [*spec.robots, *spec.objects]
        for body in bodies:
            add_body(app, body)
            if body.uncertainty is not None:
                coordinates, sensors = uncertainty_of(body.name, body.uncertainty)
                app.add_uncertainty(body.name, coordinates)
                for sensor, on_frame, options in sensors:
                    app.add_laser_sensor(sensor, on_frame, **options)
        for frame_spec in spec.object_frames:
            app.add_object_frame(*frame_args(frame_spec))
        for vkc in vkc_specs:
            a = vkc_args(vkc)
            app.add_virtual_kinematic_chain(a.name, a.o1, a.o2, a.chain, initial=a.initial,
                                            **a.parameters)
        for cc in cc_specs:
            app.add_constraint_controller(**cc_args(app, cc))
            set_control_law(app, cc)
        add_collision_pairs(app, spec.collisions)
        app.add_solver(**arguments)
        app.configure()
    except (ConfigurationError, LoopClosureError) as error:
        raise ProjectError(f"{where}: {error}") from error
    return app
