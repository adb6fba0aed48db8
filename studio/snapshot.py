"""A copy of an application's state at one instant, safe to hand to another thread.

The control thread takes a snapshot between ticks (a few microseconds: small array copies);
readers in other threads (a live stream, a 3D view, a notebook's plot) use it without
touching the engine. Nothing here imports a web framework.

Poses are 4 × 4 homogeneous matrices in the world frame [m]. With geometric uncertainty
(docs/estimation.md) each uncertain body (object or robot base) is copied with its three
poses side by side: nominal (the project's), estimated (``χ̂u``: where the object frames on
it sit) and true (simulation only), and the 1σ of each of its coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from studio.application import Application
from studio.collision.constraints import ClosestPoints
from studio.estimation.robot_base import UncertainRobot
from studio.spatial import FloatArray


@dataclass(frozen=True, slots=True)
class TaskSnapshot:
    """One constraint-controller's outputs: ``y``, ``yd``, error ``yd − y`` and ``Wy``."""

    name: str
    priority: int
    outputs: tuple[str, ...]
    y: FloatArray
    yd: FloatArray
    error: FloatArray
    weight: FloatArray
    kp: FloatArray
    active: bool


@dataclass(frozen=True, slots=True)
class UncertainBodySnapshot:
    """One uncertain body's poses and uncertainty at the snapshot's instant.

    Attributes:
        name: the object's or robot's name.
        kind: ``object`` or ``robot`` (its base).
        coordinates: its coordinates' names (``x``, ``y``, ``yaw``), in ``χu`` order.
        axes: each coordinate's axis (``x``, ``y``, ``z``: world translations [m]; ``yaw``).
        T_world_nominal: the project's base pose (never changes).
        T_world_estimate: the base at ``χ̂u`` (what the controller uses).
        T_world_true: the base at the simulation's truth.
        estimate: ``χ̂u`` of its coordinates [m, rad].
        sigma: 1σ of each coordinate, ``sqrt(P_kk)`` [m, rad].
    """

    name: str
    kind: str
    coordinates: tuple[str, ...]
    axes: tuple[str, ...]
    T_world_nominal: FloatArray
    T_world_estimate: FloatArray
    T_world_true: FloatArray
    estimate: FloatArray
    sigma: FloatArray

    @property
    def true_from_nominal(self) -> FloatArray:
        """``T_true · T_nominal⁻¹`` (4 × 4): moves a pose computed at the nominal base (a
        robot's link from its pinocchio model) to the true base."""
        result: FloatArray = self.T_world_true @ np.linalg.inv(self.T_world_nominal)
        return result

    def translation_sigma(self) -> FloatArray:
        """1σ [m] of the base's translation along the world x, y, z axes (0 along an axis
        without a coordinate; coordinates on the same axis add in quadrature)."""
        variance = np.zeros(3)
        for axis, sigma in zip(self.axes, self.sigma, strict=True):
            if axis in _AXIS_INDEX:
                variance[_AXIS_INDEX[axis]] += float(sigma) ** 2
        result: FloatArray = np.sqrt(variance)
        return result


_AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True, slots=True)
class EngineSnapshot:
    """The state of an application after its tick number ``steps``.

    Attributes:
        time: simulated time [s].
        steps: ticks done.
        q, qdot: stacked joint positions [rad, m] and applied velocities [rad/s, m/s].
        tasks: every CC, in the order they were added.
        features: feature coordinates χf of every VKC.
        frame_poses: ``T_world_frame`` of every object frame.
        link_poses: ``T_world_link`` of every link of every robot (empty unless asked).
        desired_o1_poses: for CCs on all the feature coordinates of their VKC, in order,
            the pose ``T_world_o1`` that would make ``y = yd`` (for drawing the desired path).
        uncertain_bodies: per uncertain object or robot (by name): its nominal, estimated
            and true poses and 1σ (empty when the application has no estimator).
        collisions: the closest points of the collision couples inside their ``d_i``.
    """

    time: float
    steps: int
    q: FloatArray
    qdot: FloatArray
    tasks: tuple[TaskSnapshot, ...]
    features: dict[str, FloatArray]
    frame_poses: dict[str, FloatArray]
    link_poses: dict[str, dict[str, FloatArray]]
    desired_o1_poses: dict[str, FloatArray]
    uncertain_bodies: dict[str, UncertainBodySnapshot] = field(default_factory=dict)
    #: the collision couples inside their influence distance (docs/collisions.md)
    collisions: tuple[ClosestPoints, ...] = ()
    #: per collision pair its distance this tick [m] (None: never close enough to measure)
    collision_distances: dict[str, float | None] = field(default_factory=dict)


class SnapshotTaker:
    """Takes :class:`EngineSnapshot` s of one configured application.

    Args:
        app: a configured application (the taker keeps references to its parts: make a
            new taker when the application is rebuilt).
    """

    def __init__(self, app: Application) -> None:
        if not app.configured:
            raise ValueError("the application must be configured before taking snapshots")
        self.app = app
        self.joint_names = app.scene.joint_names()
        self._links: dict[str, list[tuple[str, int]]] = {}
        for name, robot in app.scene.robots.items():
            model = robot.model
            self._links[name] = [
                (str(frame.name), index)
                for index, frame in enumerate(model.frames)
                if frame.type == pin.FrameType.BODY
            ]
        self._full_chain_ccs = [
            cc
            for cc in app.ccs.values()
            if cc.vkc is not None and cc.output_names == cc.vkc.feature_names
        ]

    def take(self, *, links: bool = False) -> EngineSnapshot:
        """Copy the application's state (call it from the thread that ticks it)."""
        app = self.app
        robots = app.robots
        assert robots is not None
        tasks = tuple(
            TaskSnapshot(
                cc.name,
                cc.priority,
                tuple(cc.output_names),
                cc.y.copy(),
                cc.yd.copy(),
                cc.error.copy(),
                cc.wy_global * cc.wy_local,
                cc.kp.copy(),
                cc.active,
            )
            for cc in app.ccs.values()
        )
        features = {name: vkc.feature_coordinates.copy() for name, vkc in app.vkcs.items()}
        frame_poses = {
            name: np.array(frame.T_world_frame.homogeneous)
            for name, frame in app.scene.object_frames.items()
        }
        link_poses: dict[str, dict[str, FloatArray]] = {}
        desired: dict[str, FloatArray] = {}
        if links:
            for robot_name, entries in self._links.items():
                oMf = app.scene.robots[robot_name].data.oMf
                link_poses[robot_name] = {
                    link: np.array(oMf[index].homogeneous) for link, index in entries
                }
            for cc in self._full_chain_ccs:
                vkc = cc.vkc
                assert vkc is not None
                T_o1_o2 = vkc.pose(cc.yd)
                desired[cc.name] = np.array(
                    (vkc.o2.T_world_frame * T_o1_o2.inverse()).homogeneous
                )
        return EngineSnapshot(
            collisions=tuple(app.collisions.closest_points()),
            collision_distances=app.collisions.distances(),
            uncertain_bodies=self._uncertain_bodies(),
            time=app.time,
            steps=app.steps,
            q=robots.q.copy(),
            qdot=robots.qdot.copy(),
            tasks=tasks,
            features=features,
            frame_poses=frame_poses,
            link_poses=link_poses,
            desired_o1_poses=desired,
        )

    def _uncertain_bodies(self) -> dict[str, UncertainBodySnapshot]:
        """Copies of every uncertain body's poses and 1σ (empty without an estimator: one
        ``None`` check)."""
        estimator = self.app.estimator
        if estimator is None:
            return {}
        estimate = estimator.estimate
        sigma = estimator.ekf.sigma()
        bodies: dict[str, UncertainBodySnapshot] = {}
        for body in estimator.bodies:
            coordinates = body.coordinates
            bodies[body.name] = UncertainBodySnapshot(
                name=body.name,
                kind="robot" if isinstance(body, UncertainRobot) else "object",
                coordinates=tuple(c.name for c in coordinates),
                axes=tuple(c.axis for c in coordinates),
                T_world_nominal=np.array(body.T_world_nominal.homogeneous),
                T_world_estimate=np.array(body.T_world_estimate.homogeneous),
                T_world_true=np.array(body.T_world_true.homogeneous),
                estimate=estimate[body.columns].copy(),
                sigma=sigma[body.columns].copy(),
            )
        return bodies
