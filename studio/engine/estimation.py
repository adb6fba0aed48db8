"""The estimation of an application: its uncertain bodies, sensors and EKF, and which VKCs
see uncertainty coordinates (docs/estimation.md)."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from studio.engine.config import ConfigurationError
from studio.estimation.estimator import Estimator
from studio.estimation.robot_base import UncertainRobot
from studio.estimation.uncertainty import UncertainBody, UncertainObject, UncertaintyCoordinate
from studio.scene.scene import Scene
from studio.sim.sensors import LaserDistanceSensor
from studio.tasks.vkc import VirtualKinematicChain


@dataclass
class EstimationSetup:
    """The estimator (None: no uncertainty coordinates), the scene hooks of uncertain
    robots and the VKCs whose loops include an uncertain body."""

    estimator: Estimator | None = None
    hooks: list[Callable[[], None]] = field(default_factory=list)
    uncertain_vkcs: list[VirtualKinematicChain] = field(default_factory=list)


def link_uncertain_vkcs(
    vkcs: Iterable[VirtualKinematicChain], bodies: Sequence[UncertainBody]
) -> list[VirtualKinematicChain]:
    """Give every VKC that touches an uncertain body its ``Ju`` (the bodies' buffers, so a
    yaw's column moves with the estimate); returns those VKCs."""
    by_body = {body.name: body for body in bodies}
    linked: list[VirtualKinematicChain] = []
    for vkc in vkcs:
        u1 = by_body.get(vkc.o1.body)
        u2 = by_body.get(vkc.o2.body)
        if u1 is None and u2 is None:
            continue
        vkc.share_uncertainty(
            None if u1 is None else u1.Ju_world, None if u2 is None else u2.Ju_world
        )
        linked.append(vkc)
    return linked


def make_estimation(
    scene: Scene,
    uncertainty: Mapping[str, list[UncertaintyCoordinate]],
    sensor_options: Sequence[tuple[str, str, dict[str, Any]]],
    vkcs: Iterable[VirtualKinematicChain],
    previous_hooks: Sequence[Callable[[], None]] = (),
) -> EstimationSetup:
    """The uncertain bodies, sensors and EKF of ``uncertainty`` (hooks of a previous setup
    are taken off the scene first)."""
    scene.after_update[:] = [h for h in scene.after_update if h not in previous_hooks]
    if not uncertainty:
        if sensor_options:
            raise ConfigurationError(
                "sensors need uncertainty coordinates to correct (no object has any)"
            )
        return EstimationSetup()
    setup = EstimationSetup()
    n_uncertain = sum(len(c) for c in uncertainty.values())
    bodies: list[UncertainBody] = []
    column = 0
    for name, coordinates in uncertainty.items():
        frames = [f for f in scene.object_frames.values() if f.body == name]
        columns = slice(column, column + len(coordinates))
        column += len(coordinates)
        if name in scene.robots:
            robot = UncertainRobot(scene.robots[name], coordinates, frames, columns, n_uncertain)
            scene.after_update.append(robot.after_kinematics)
            setup.hooks.append(robot.after_kinematics)
            bodies.append(robot)
        else:
            bodies.append(
                UncertainObject(scene.objects[name], coordinates, frames, columns, n_uncertain)
            )
    sensors: list[LaserDistanceSensor] = []
    for name, frame, options in sensor_options:
        try:
            sensors.append(LaserDistanceSensor(name, scene.frame(frame), **options))
        except (TypeError, ValueError) as error:
            raise ConfigurationError(f"sensor {name!r}: {error}") from error
    setup.estimator = Estimator(bodies, sensors, scene.objects)
    setup.uncertain_vkcs = link_uncertain_vkcs(vkcs, bodies)
    return setup
