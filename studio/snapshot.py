"""A copy of an application's state at one instant, safe to hand to another thread.

The control thread takes a snapshot between ticks (a few microseconds: small array copies);
readers in other threads (a live stream, a 3D view, a notebook's plot) use it without
touching the engine. Nothing here imports a web framework.

Poses are 4 × 4 homogeneous matrices in the world frame [m]. With geometric uncertainty
(docs/estimation.md) each uncertain body (object or robot base) is copied with its three
poses side by side: nominal (the project's), estimated (``χ̂u``: where the object frames on
it sit) and true (simulation only), and the 1σ of each of its coordinates.

For drawing (the 3D view runs no kinematics of its own) a snapshot taken with
``links=True`` also carries each laser VKC's beam, each traced CC's point now and where it
should be, and (``chains=True``) every VKC's virtual joint frames.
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
    #: the SI unit of each output (``m`` or ``rad``; empty: not known, e.g. an old recording)
    units: tuple[str, ...] = ()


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

#: Laser chains: the feature coordinates that place the spot on the surface; every one
#: has the beam length :data:`BEAM_LENGTH` (from the laser o2 along its +z axis to the spot).
LASER_CHAINS: dict[str, tuple[str, str]] = {
    "laser_on_plane": ("x", "y"),
    "laser_on_cylinder": ("theta", "h"),
}
BEAM_LENGTH = "d"


def beam_endpoints(T_world_laser: FloatArray, d: float) -> tuple[FloatArray, FloatArray]:
    """The laser beam of a laser VKC: from the laser's origin to the spot, ``d`` along the
    laser's +z axis (``T_world_laser`` = the pose of its o2 frame)."""
    origin = np.array(T_world_laser[:3, 3], dtype=float)
    return origin, origin + float(d) * np.asarray(T_world_laser[:3, 2], dtype=float)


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
        laser_beams: per laser VKC: (laser origin, spot) [m] (with ``links``).
        traced_points: per traced CC, the point it moves now [m]: o1's origin for a CC on
            all the features of its VKC, the spot for a laser CC tracking both its
            coordinates (with ``links``).
        desired_points: per traced CC, where that point would be at ``y = yd`` [m].
        chain_joint_poses: per VKC, ``T_world_joint`` (n × 4 × 4) of its virtual joint
            frames at χf, then ``T_world_o1 · T_o1_o2(χf)`` last ((n + 1) × 4 × 4; with
            ``chains``).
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
    laser_beams: dict[str, tuple[FloatArray, FloatArray]] = field(default_factory=dict)
    traced_points: dict[str, FloatArray] = field(default_factory=dict)
    desired_points: dict[str, FloatArray] = field(default_factory=dict)
    chain_joint_poses: dict[str, FloatArray] = field(default_factory=dict)


@dataclass(slots=True)
class _Drawing:
    """The drawing geometry of one snapshot, filled in by :class:`SnapshotTaker`."""

    beams: dict[str, tuple[FloatArray, FloatArray]] = field(default_factory=dict)
    traced: dict[str, FloatArray] = field(default_factory=dict)
    desired: dict[str, FloatArray] = field(default_factory=dict)
    chains: dict[str, FloatArray] = field(default_factory=dict)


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
        #: laser VKCs: (name, VKC, index of d); laser CCs tracking the spot: (CC, indices of
        #: the tracked features in χf, of the same in the CC's outputs)
        self._lasers = [
            (name, vkc, vkc.feature_names.index(BEAM_LENGTH))
            for name, vkc in app.vkcs.items()
            if vkc.chain.name in LASER_CHAINS and BEAM_LENGTH in vkc.feature_names
        ]
        self._spot_ccs = [
            (cc,
             np.array([cc.vkc.feature_names.index(n) for n in cc.output_names
                       if n in cc.vkc.feature_names], dtype=int),
             np.array([i for i, n in enumerate(cc.output_names)
                       if n in cc.vkc.feature_names], dtype=int))
            for cc in app.ccs.values()
            if cc.vkc is not None
            and cc.vkc.chain.name in LASER_CHAINS
            and BEAM_LENGTH in cc.vkc.feature_names
            and all(c in cc.output_names for c in LASER_CHAINS[cc.vkc.chain.name])
            and cc not in self._full_chain_ccs
        ]

    def take(self, *, links: bool = False, chains: bool = False) -> EngineSnapshot:
        """Copy the application's state (call it from the thread that ticks it).

        Args:
            links: also the robots' link poses and the drawing geometry (beams, traced
                and desired points).
            chains: also every VKC's joint frames (:attr:`EngineSnapshot.chain_joint_poses`).
        """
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
                tuple(cc.output_units),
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
        drawing = _Drawing()
        if links:
            drawing = self._drawing(features, frame_poses)
        if chains:
            drawing.chains = self._chain_joint_poses(features, frame_poses)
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
                drawing.traced[cc.name] = frame_poses[vkc.o1.name][:3, 3].copy()
                drawing.desired[cc.name] = desired[cc.name][:3, 3].copy()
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
            laser_beams=drawing.beams,
            traced_points=drawing.traced,
            desired_points=drawing.desired,
            chain_joint_poses=drawing.chains,
        )

    def _drawing(
        self, features: dict[str, FloatArray], frame_poses: dict[str, FloatArray]
    ) -> _Drawing:
        """The laser beams and the laser CCs' spots now and desired: the chain's pose at
        the current χf with the desired values ``yd`` in place of the tracked ones, then
        the beam ``d`` along the laser's +z (one forward kinematics per laser CC)."""
        drawing = _Drawing()
        for name, vkc, d_index in self._lasers:
            drawing.beams[name] = beam_endpoints(
                frame_poses[vkc.o2.name], features[name][d_index]
            )
        for cc, feature_index, output_index in self._spot_ccs:
            spot_vkc = cc.vkc
            assert spot_vkc is not None
            chi = features[spot_vkc.name].copy()
            chi[feature_index] = cc.yd[output_index]
            T_world_o2 = frame_poses[spot_vkc.o1.name] @ spot_vkc.pose(chi).homogeneous
            d_index = spot_vkc.feature_names.index(BEAM_LENGTH)
            drawing.traced[cc.name] = drawing.beams[spot_vkc.name][1]
            drawing.desired[cc.name] = beam_endpoints(T_world_o2, chi[d_index])[1]
        return drawing

    def _chain_joint_poses(
        self, features: dict[str, FloatArray], frame_poses: dict[str, FloatArray]
    ) -> dict[str, FloatArray]:
        """Every VKC's joint frames in the world: ``T_world_o1 · T_o1_joint(χf)``, and
        ``T_world_o1 · T_o1_o2(χf)`` last (= ``T_world_o2`` when the loop is closed)."""
        poses: dict[str, FloatArray] = {}
        for name, vkc in self.app.vkcs.items():
            T1 = frame_poses[vkc.o1.name]
            poses[name] = np.array([T1 @ T.homogeneous for T in vkc.joint_poses(features[name])])
        return poses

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
