"""The 3D scene mirror in viser: robots, objects, object frames, VKCs, traces, gizmos.

:class:`SceneMirror` runs its own thread that reads the session's latest live frame at
``rate_hz`` (30 Hz by default) and writes it into a viser server bound to 127.0.0.1 only.
It never touches the control thread: link poses come from the frame's snapshot (the
engine's own forward kinematics, no ``ViserUrdf.update_cfg``), and only poses that changed
are sent. Gizmo drags (viser runs callbacks in its thread pool) become commands in the
session's queue, the same path REST edits take; a drag sends at most one command at a time
and always the latest pose.

Drawn: each robot's URDF visual meshes (yourdfpy/trimesh) on frames placed at the engine's
link poses; objects from their primitive shapes; object frames as labelled axes; each VKC as
a line from o1 to o2, except a laser VKC (``laser_on_plane``, ``laser_on_cylinder``), drawn
as its beam from the laser (o2) to the spot; traces with, faintly, the desired path beside
them: for every CC on all feature coordinates of its VKC, of its o1 frame; for a laser CC
tracking the spot's coordinates, of the spot. The VKCs and CCs of imported task packages
(``tasks:``) are drawn too. On request (:class:`ViewerOptions`, from viser's GUI checkbox or
``PUT /api/studio/viewer``) each VKC's virtual joints are drawn as a chain from o1 to o2:
small axes at every joint frame of the VKC's model at the current feature coordinates,
joined by line segments and labelled with the feature coordinates' names.

Geometric uncertainty (docs/estimation.md): an uncertain object is drawn solid at its TRUE
pose (what a camera would see in simulation) and as a translucent ghost labelled
"<name> (estimate)" at its ESTIMATED pose, where the object frames on it sit, with an
ellipsoid of ±1σ of its base translation along the world axes (a flat disc along an axis
without a coordinate); an uncertain robot's links are drawn at its true base
(``T_true · T_nominal⁻¹ · T_world_link``: the engine's kinematics is at the nominal base)
with a ghost base marker (axes) at the estimate. All from the snapshot's
``uncertain_bodies``; certain objects and robots are drawn as before.

The mirror's Python work competes with the control thread for the GIL; it is done in
chunks, each started only when the runner's next tick is far enough away
(:meth:`backend.runner.Runner.wait_for_idle`).
"""

from __future__ import annotations

import collections
import collections.abc
import contextlib
import logging
import threading
import time
import weakref
from concurrent.futures import Future
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import trimesh
import viser

from backend.edits import set_body_pose, set_frame_world_pose
from backend.session import Session
from backend.state import LiveFrame
from backend.viewer_collisions import CollisionDrawing
from backend.viser_guard import guard_viser
from studio.project.packages import PackageError, expand_task
from studio.project.schema import CCSpec, Pose, ProjectSpec, VKCSpec
from studio.scene.models import resolve_robot_model
from studio.snapshot import EngineSnapshot
from studio.spatial import FloatArray, pose_from_xyz_rpy, xyz_rpy_from_pose
from studio.tasks.library import make_chain
from studio.tasks.vkc import VirtualKinematicChain

logger = logging.getLogger(__name__)

TRACE_POINTS = 600
TRACE_EVERY_S = 0.2
POSE_TOLERANCE = 1e-6
#: Laser chains: the feature coordinates that place the spot on the surface; every one
#: has the beam length ``d`` (from the laser o2 along its +z axis to the spot).
LASER_CHAINS: dict[str, tuple[str, str]] = {
    "laser_on_plane": ("x", "y"),
    "laser_on_cylinder": ("theta", "h"),
}
BEAM_LENGTH = "d"
#: Poses placed per chunk of the mirror's work (about 40 µs each in viser).
POSES_PER_CHUNK = 8
#: First guess [s] of a chunk's duration, before any was measured.
CHUNK_GUESS_S = 0.0004
CHAIN_COLOR = (170, 70, 230)
#: the ghost of an uncertain object at its estimated pose, and its ±1σ ellipsoid
GHOST_COLOR = (90, 160, 255)
GHOST_OPACITY = 0.35
SIGMA_COLOR = (255, 140, 0)
SIGMA_OPACITY = 0.7
#: the ellipsoid's smallest half axis [m] (an axis without a coordinate: a flat disc)
SIGMA_MIN_M = 0.001
#: the ellipsoid of an object sits this far above its top, at the centre of its outline [m]
SIGMA_LIFT_M = 0.003


@dataclass
class ViewerOptions:
    """What the 3D view shows besides the scene; one per session, changed from viser's GUI
    or over REST (``PUT /api/studio/viewer``), read by the mirror at every update.

    Attributes:
        show_vkc_chains: draw each VKC's virtual joints as a chain from o1 to o2.
    """

    show_vkc_chains: bool = False


_OPTIONS: weakref.WeakKeyDictionary[Session, ViewerOptions] = weakref.WeakKeyDictionary()
_OPTIONS_LOCK = threading.Lock()


def viewer_options(session: Session) -> ViewerOptions:
    """The view options of ``session`` (created with the defaults on first use)."""
    with _OPTIONS_LOCK:
        options = _OPTIONS.get(session)
        if options is None:
            options = _OPTIONS[session] = ViewerOptions()
        return options


@dataclass(frozen=True)
class ChainDrawing:
    """A VKC's virtual joints in the world, at its current feature coordinates.

    Attributes:
        points: (n + 2) × 3 [m]: o1, the origin of each of the n joint frames, o2.
        joint_poses: n × 4 × 4 ``T_world_joint`` of the joint frames, in chain order.
        names: the n feature coordinates' names.
    """

    points: FloatArray
    joint_poses: FloatArray
    names: tuple[str, ...]


def chain_label_groups(vkc: VirtualKinematicChain) -> list[tuple[int, str]]:
    """Labels of a VKC's joints: (index of the joint, text). A rotation whose fixed offset
    does not translate turns about the previous frame's origin, so it always sits on the
    previous joint's point: it joins that joint's label (``beam_rx, beam_ry, beam_rz``)."""
    groups: list[tuple[int, str]] = []
    for index, joint in enumerate(vkc.chain.joints):
        on_previous = joint.kind == "rotation" and not np.any(joint.T_before.translation)
        if groups and on_previous:
            first, text = groups[-1]
            groups[-1] = (first, f"{text}, {joint.name}")
        else:
            groups.append((index, joint.name))
    return groups


def vkc_chain_drawing(
    vkc: VirtualKinematicChain, T_world_o1: FloatArray, chi: FloatArray
) -> ChainDrawing:
    """Where a VKC's joint frames are: ``T_world_o1 · T_o1_joint(χf)`` for each joint (the
    engine's chain model, :meth:`VirtualKinematicChain.joint_poses`), and o2 at the end
    (``T_world_o1 · T_o1_o2(χf)`` = ``T_world_o2`` when the loop is closed)."""
    T1 = np.asarray(T_world_o1, dtype=float)
    poses = [T1 @ T.homogeneous for T in vkc.joint_poses(chi)]
    joints = np.array(poses[:-1]).reshape(-1, 4, 4)
    points = np.vstack([T1[:3, 3], joints[:, :3, 3], poses[-1][:3, 3]])
    return ChainDrawing(points, joints, tuple(vkc.feature_names))


def wxyz_position(T: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Quaternion (w, x, y, z) and translation of a 4 × 4 pose."""
    quaternion = pin.Quaternion(np.asarray(T[:3, :3]))
    return np.array([quaternion.w, quaternion.x, quaternion.y, quaternion.z]), T[:3, 3].copy()


def pose_of_handle(wxyz: Any, position: Any) -> pin.SE3:
    """``SE3`` from a viser handle's ``wxyz`` and ``position``."""
    w, x, y, z = (float(v) for v in wxyz)
    rotation = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
    return pin.SE3(rotation, np.asarray(position, dtype=float))


def beam_endpoints(T_world_laser: FloatArray, d: float) -> tuple[FloatArray, FloatArray]:
    """The laser beam of a laser VKC: from the laser's origin to the spot, ``d`` along the
    laser's +z axis (``T_world_laser`` = the pose of its o2 frame)."""
    origin = np.array(T_world_laser[:3, 3], dtype=float)
    return origin, origin + float(d) * np.asarray(T_world_laser[:3, 2], dtype=float)


class ChainGeometry:
    """A private copy of a VKC's chain model, to evaluate its pose outside the control
    thread (the engine's chain keeps its working data for the runner).

    Args:
        vkc: the VKC's spec (its ``chain`` and ``parameters``).

    Raises:
        ValueError: not a ready chain.
    """

    def __init__(self, vkc: VKCSpec) -> None:
        definition = make_chain(vkc.chain, **vkc.parameters)
        self.name = vkc.name
        self.feature_names = list(definition.feature_names)
        self.index = {name: i for i, name in enumerate(self.feature_names)}
        self.laser = vkc.chain in LASER_CHAINS and BEAM_LENGTH in self.index
        self.spot_coordinates = LASER_CHAINS.get(vkc.chain, ())
        self._model, self._tip = definition.build_model()
        self._data = self._model.createData()

    def pose(self, chi: FloatArray) -> FloatArray:
        """``T_o1_o2`` (4 × 4) at the feature coordinates ``chi``."""
        pin.forwardKinematics(self._model, self._data, np.asarray(chi, dtype=float))
        return np.array(pin.updateFramePlacement(self._model, self._data, self._tip).homogeneous)

    def tracks_spot(self, outputs: tuple[str, ...] | list[str]) -> bool:
        """Whether a CC with these outputs tracks the laser spot (both its coordinates)."""
        return self.laser and all(c in outputs for c in self.spot_coordinates)

    def desired_spot(
        self,
        T_world_o1: FloatArray,
        features: FloatArray,
        outputs: tuple[str, ...] | list[str],
        yd: FloatArray,
    ) -> FloatArray:
        """Where the spot would be with the desired values ``yd`` of ``outputs`` in place of
        the current ``features`` (the others kept): the chain's pose, then the beam."""
        chi = np.array(features, dtype=float)
        for name, value in zip(outputs, yd, strict=False):
            index = self.index.get(name)
            if index is not None:
                chi[index] = value
        T_world_o2 = np.asarray(T_world_o1) @ self.pose(chi)
        return beam_endpoints(T_world_o2, chi[self.index[BEAM_LENGTH]])[1]


def trace_segments(points: collections.abc.Sequence[FloatArray]) -> FloatArray:
    """A polyline of ≥ 2 points as ``TRACE_POINTS − 1`` line segments (float32, shape
    (TRACE_POINTS − 1, 2, 3)): the unused ones are zero-length at the last point, so a
    trace keeps its shape and only its points are sent again."""
    array = np.asarray(points, dtype=np.float32)[-TRACE_POINTS:]
    padded = np.empty((TRACE_POINTS, 3), dtype=np.float32)
    padded[: len(array)] = array
    padded[len(array):] = array[-1]
    return np.stack([padded[:-1], padded[1:]], axis=1)


def scene_tasks(spec: ProjectSpec, project_dir: Path) -> tuple[list[VKCSpec], list[CCSpec]]:
    """The project's VKCs and CCs, with those of its imported task packages (a package that
    cannot be read is left out: the session could not build it either)."""
    vkcs = list(spec.virtual_kinematic_chains)
    ccs = list(spec.constraint_controllers)
    for task in spec.tasks:
        try:
            vkc, task_ccs = expand_task(task, project_dir)
        except PackageError:
            continue
        vkcs.append(vkc)
        ccs.extend(task_ccs)
    return vkcs, ccs


def laser_spots(
    snapshot: EngineSnapshot, vkcs: list[VKCSpec], chains: dict[str, ChainGeometry]
) -> dict[str, tuple[FloatArray, FloatArray]]:
    """The beam (laser origin, spot) of every laser VKC in ``snapshot``."""
    beams: dict[str, tuple[FloatArray, FloatArray]] = {}
    for vkc in vkcs:
        chain = chains.get(vkc.name)
        T2 = snapshot.frame_poses.get(vkc.o2)
        features = snapshot.features.get(vkc.name)
        if chain is None or not chain.laser or T2 is None or features is None:
            continue
        beams[vkc.name] = beam_endpoints(T2, features[chain.index[BEAM_LENGTH]])
    return beams


def sigma_ellipsoid_scale(sigma_xyz: FloatArray) -> FloatArray:
    """Half axes [m] of the ±1σ ellipsoid of a base translation: the 1σ along the world
    x, y, z axes, at least :data:`SIGMA_MIN_M` so that a certain axis is a thin disc."""
    result: FloatArray = np.maximum(np.asarray(sigma_xyz, dtype=float), SIGMA_MIN_M)
    return result


def ghost_label(name: str) -> str:
    """The label of an uncertain body's ghost at its estimated pose."""
    return f"{name} (estimate)"


def _uncertainty_key(spec: ProjectSpec) -> tuple[Any, ...]:
    """The uncertain bodies and their coordinates' axes (the ghosts drawn)."""
    bodies = [(r.name, r.uncertainty) for r in spec.robots]
    bodies += [(o.name, o.uncertainty) for o in spec.objects]
    return tuple(
        (name, tuple((c.name, c.axis) for c in uncertainty.coordinates))
        for name, uncertainty in bodies
        if uncertainty is not None
    )


def _structure_key(spec: ProjectSpec) -> tuple[Any, ...]:
    """What, when it changes, needs the scene rebuilt (not mere pose changes)."""
    return (
        _uncertainty_key(spec),
        tuple((r.name, r.model) for r in spec.robots),
        tuple((o.name, o.model, repr(o.parameters)) for o in spec.objects),
        tuple((f.name, f.body, f.segment) for f in spec.object_frames),
        tuple((v.name, v.o1, v.o2, v.chain, repr(v.parameters))
              for v in spec.virtual_kinematic_chains),
        tuple((c.name, c.vkc) for c in spec.constraint_controllers),
        tuple((t.name, t.package, t.version, repr(t.bind), repr(t.set)) for t in spec.tasks),
    )


class _LatestPoseSender:
    """Sends drag poses as commands, one in flight at a time, always the newest."""

    def __init__(self, session: Session) -> None:
        self._session = session
        self._lock = threading.Lock()
        self._pending: tuple[str, Any] | None = None
        self._in_flight: Future[Any] | None = None

    def send(self, name: str, action: Any) -> None:
        with self._lock:
            self._pending = (name, action)
            idle = self._in_flight is None or self._in_flight.done()
            future = self._take_locked() if idle else None
        # outside the lock: a future that is done already runs the callback right here
        if future is not None:
            future.add_done_callback(self._done)

    def _take_locked(self) -> Future[Any] | None:
        """Submit the pending pose (the caller holds the lock); the future, or None."""
        if self._pending is None:
            return None
        name, action = self._pending
        self._pending = None
        future = self._session.submit(name, action)
        self._in_flight = future
        return future

    def _done(self, future: Future[Any]) -> None:
        if future.exception() is not None:
            logger.info("3D view edit refused: %s", future.exception())
        with self._lock:
            following = self._take_locked()
        if following is not None:
            following.add_done_callback(self._done)


class SceneMirror:
    """Mirrors a session's scene in a viser server on ``127.0.0.1:port``.

    Args:
        session: the session to show.
        port: viser's port.
        rate_hz: update rate.
        meshes: load the robots' URDF meshes (False: link frames only; faster).
    """

    host = "127.0.0.1"

    def __init__(
        self, session: Session, port: int = 8080, *, rate_hz: float = 30.0, meshes: bool = True
    ) -> None:
        self.session = session
        self.port = port
        self.rate_hz = rate_hz
        self.meshes = meshes
        self.server: viser.ViserServer | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._structure: tuple[Any, ...] | None = None
        self._sent: dict[str, FloatArray] = {}
        self._handles: dict[str, Any] = {}
        self.collisions = CollisionDrawing()  # closest points of the collision pairs
        self._traces: dict[str, collections.deque[FloatArray]] = {}
        self._desired: dict[str, collections.deque[FloatArray]] = {}
        #: the VKCs and CCs drawn (imported tasks' included) and the VKCs' chain models
        self._vkcs: list[VKCSpec] = []
        self._ccs: list[CCSpec] = []
        self._chains: dict[str, ChainGeometry] = {}
        self._last_trace = 0.0
        self._dragging_until: dict[str, float] = {}
        self._sender = _LatestPoseSender(session)
        self.options = viewer_options(session)
        #: the ghosts' ±1σ ellipsoids: per uncertain body, the ellipsoid's centre in the
        #: body's base frame (an object's mesh centre; a robot's base origin)
        self._sigma_centres: dict[str, FloatArray] = {}
        #: links drawn per robot (those carrying meshes; all links without meshes)
        self._drawn_links: dict[str, set[str]] = {}
        #: the engine's VKCs whose chains can be drawn, and their last drawing (float64)
        self._engine_vkcs: dict[str, VirtualKinematicChain] = {}
        self.chain_drawings: dict[str, ChainDrawing] = {}
        self._chains_shown: bool | None = None
        self._checkbox: Any = None
        #: the application the scene was built from (its VKCs are drawn as chains)
        self._app: Any = None
        self._chunk_s = CHUNK_GUESS_S
        #: CPU time [s] of drawing the VKC chains within each update (when shown)
        self.chain_times_s: collections.deque[float] = collections.deque(maxlen=2000)
        #: wall time [s] of the updates, waits for the runner's idle time included
        self.update_times_s: collections.deque[float] = collections.deque(maxlen=2000)
        #: CPU time [s] of the mirror's thread per update (its cost; not viser's thread)
        self.update_cpu_s: collections.deque[float] = collections.deque(maxlen=2000)

    @property
    def url(self) -> str:
        """Where a browser finds the view."""
        return f"http://{self.host}:{self.port}"

    # ---------------------------------------------------------------------- lifecycle
    def start(self) -> None:
        """Start viser and the mirror thread."""
        if self._thread is not None:
            return
        guard_viser()  # viser answers only the app's relay (backend.viser_guard)
        self.server = viser.ViserServer(host=self.host, port=self.port, verbose=False)
        self.port = self.server.get_port()
        # the studio shows the view in a panel: viser's own controls start collapsed, and the
        # camera starts close to a robot's workspace (about 2 m around the world origin)
        self.server.gui.configure_theme(show_logo=False, show_share_button=False)
        self.server.gui.main_panel.dock_right()
        self.server.gui.main_panel.minimize()
        self.server.initial_camera.position = (1.8, -1.4, 1.2)
        self.server.initial_camera.look_at = (0.3, 0.0, 0.3)
        self._checkbox = self.server.gui.add_checkbox(
            "VKC chains", self.options.show_vkc_chains,
            hint="Draw each VKC's virtual joints (feature coordinates) from o1 to o2",
        )
        self._checkbox.on_update(self._checkbox_changed)
        self._thread = threading.Thread(target=self._loop, name="itasc-viewer", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop the thread and viser."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)
            self._thread = None
        if self.server is not None:
            self.server.stop()
            self.server = None

    # --------------------------------------------------------------------------- loop
    def _loop(self) -> None:
        period = 1.0 / self.rate_hz
        next_update = time.perf_counter()
        while not self._stop.is_set():
            # start right after the runner's next publication (it follows a tick): the
            # update then runs while the control thread sleeps
            published = self.session.runner.published
            published.clear()
            published.wait(period)
            started = time.perf_counter()
            cpu = time.thread_time()
            try:
                self.update(self.session.frame)
            except Exception:  # the view must never take the server down
                logger.exception("3D view update failed")
            self.update_times_s.append(time.perf_counter() - started)
            self.update_cpu_s.append(time.thread_time() - cpu)
            next_update += period
            delay = next_update - time.perf_counter()
            if delay < 0:
                next_update = time.perf_counter()
                delay = 0.0
            self._stop.wait(delay)

    def update(self, frame: LiveFrame) -> None:
        """Bring the viser scene to ``frame`` (rebuilding it when the structure changed)."""
        server = self.server
        if server is None:
            return
        spec = self.session.spec
        key = _structure_key(spec)
        app = self.session.runner.app
        if key == self._structure and app is not self._app:
            self._follow_application(app)  # a reset or an edit rebuilt the engine
        if key != self._structure:
            self._rebuild(server, spec)
            self._structure = key
            self._app = app
        snapshot = frame.snapshot
        with server.atomic():
            poses = self._poses(spec, snapshot)
            for first in range(0, len(poses), POSES_PER_CHUNK):
                self._yield_to_control()
                started = time.perf_counter()
                for name, T, gizmo in poses[first:first + POSES_PER_CHUNK]:
                    if gizmo:
                        self._place_gizmo(name, T)
                    else:
                        self._place(name, T)
                self._chunk_done(time.perf_counter() - started)
            self._yield_to_control()
            self._update_sigma_scales(snapshot)
            self._update_vkc_lines(snapshot)
            self._update_chains(server, snapshot)
            self._update_traces(server, spec, frame)
            self.collisions.update(server, snapshot.collisions)
            # leaving atomic() wakes viser's loop, which then encodes and sends the
            # messages: let that, too, fall between two ticks
            self._yield_to_control()

    # -------------------------------------------------------------- sharing the GIL
    def _yield_to_control(self) -> None:
        """Wait (sleeping) until a chunk of work fits before the runner's next tick."""
        self.session.runner.wait_for_idle(1.5 * self._chunk_s)

    def _chunk_done(self, seconds: float) -> None:
        """Track a chunk's duration (a running mean, so one slow chunk does not stall)."""
        self._chunk_s += 0.1 * (seconds - self._chunk_s)

    def _poses(self, spec: ProjectSpec, snapshot: EngineSnapshot) -> list[tuple[str, Any, bool]]:
        """Every pose to place: (node name, ``T_world_node``, whether it is a gizmo)."""
        poses: list[tuple[str, Any, bool]] = []
        uncertain = snapshot.uncertain_bodies
        for robot, links in snapshot.link_poses.items():
            drawn = self._drawn_links.get(robot)
            body = uncertain.get(robot)
            # an uncertain base: the engine's links are at the nominal base, the robot is
            # really at the true one
            correction = None if body is None else body.true_from_nominal
            for link, T in links.items():
                if drawn is None or link in drawn:
                    T_drawn = T if correction is None else correction @ T
                    poses.append((f"/robots/{robot}/{link}", T_drawn, False))
        for name, T in snapshot.frame_poses.items():
            poses.append((f"/frames/{name}", T, False))
        object_names = {o.name for o in spec.objects}
        for obj in spec.objects:
            T = pose_from_xyz_rpy(obj.base.xyz, obj.base.rpy).homogeneous
            body = uncertain.get(obj.name)
            poses.append((f"/objects/{obj.name}", T if body is None else body.T_world_true,
                          False))
            poses.append((f"/gizmos/objects/{obj.name}", T, True))  # edits the nominal pose
        for name, body in uncertain.items():
            centre = self._sigma_centres.get(name)
            if centre is None:
                continue
            T_sigma = np.eye(4)  # the translations are along the world axes
            T_sigma[:3, 3] = body.T_world_estimate[:3, :3] @ centre + body.T_world_estimate[:3, 3]
            poses.append((f"/uncertainty/{name}/estimate", body.T_world_estimate, False))
            poses.append((f"/uncertainty/{name}/sigma", T_sigma, False))
        for frame_spec in spec.object_frames:
            if frame_spec.body in object_names:
                T_frame = snapshot.frame_poses.get(frame_spec.name)
                if T_frame is not None:
                    poses.append((f"/gizmos/frames/{frame_spec.name}", T_frame, True))
        return poses

    def _update_sigma_scales(self, snapshot: EngineSnapshot) -> None:
        """Each ghost's ellipsoid to the current ±1σ (sent only when it changed)."""
        for name, body in snapshot.uncertain_bodies.items():
            node = f"/uncertainty/{name}/sigma"
            handle = self._handles.get(node)
            if handle is None:
                continue
            scale = sigma_ellipsoid_scale(body.translation_sigma())
            if not self._same(f"{node}:scale", scale):
                handle.scale = tuple(float(v) for v in scale)

    def _update_vkc_lines(self, snapshot: EngineSnapshot) -> None:
        """Each VKC's line o1 → o2 (a laser's beam up to the spot)."""
        beams = laser_spots(snapshot, self._vkcs, self._chains)
        for vkc in self._vkcs:
            handle = self._handles.get(f"/vkcs/{vkc.name}")
            if handle is None:
                continue
            if vkc.name in beams:
                start, end = beams[vkc.name]
            else:
                T1 = snapshot.frame_poses.get(vkc.o1)
                T2 = snapshot.frame_poses.get(vkc.o2)
                if T1 is None or T2 is None:
                    continue
                start, end = T1[:3, 3], T2[:3, 3]
            points = np.array([[start, end]], dtype=np.float32)
            if not self._same(f"/vkcs/{vkc.name}", points):
                handle.points = points

    # ------------------------------------------------------------------ VKC chains
    def _checkbox_changed(self, _event: Any) -> None:
        """viser's checkbox (its callback pool): only the option changes; the mirror
        draws or hides the chains at its next update."""
        if self._checkbox is not None:
            self.options.show_vkc_chains = bool(self._checkbox.value)

    def _update_chains(self, server: viser.ViserServer, snapshot: EngineSnapshot) -> None:
        """Show, hide and move the VKC chains as :attr:`options` asks."""
        shown = self.options.show_vkc_chains
        if self._checkbox is not None and bool(self._checkbox.value) != shown:
            self._checkbox.value = shown  # a REST change: the checkbox follows
        group = self._handles.get("/vkc_chains")
        if group is not None and shown != self._chains_shown:
            group.visible = shown
            self._chains_shown = shown
        if not shown:
            return
        started = time.thread_time()
        for name, vkc in self._engine_vkcs.items():
            T1 = snapshot.frame_poses.get(vkc.o1.name)
            chi = snapshot.features.get(name)
            if T1 is None or chi is None:
                continue
            self._yield_to_control()
            drawing = vkc_chain_drawing(vkc, T1, chi)
            self.chain_drawings[name] = drawing
            self._draw_chain(name, drawing)
        self.chain_times_s.append(time.thread_time() - started)

    def _follow_application(self, app: Any) -> None:
        """Take the VKCs of a rebuilt application; a changed chain rebuilds the scene."""
        self._app = app
        for name, old in list(self._engine_vkcs.items()):
            new = app.vkcs.get(name)
            if new is None or new.feature_names != old.feature_names:
                self._structure = None
                return
            self._engine_vkcs[name] = new

    def _draw_chain(self, name: str, drawing: ChainDrawing) -> None:
        base = f"/vkc_chains/{name}"
        links = self._handles.get(f"{base}/links")
        if links is None:
            return
        points = drawing.points.astype(np.float32)
        if self._same(f"{base}/links", points):
            return  # nothing moved
        links.points = np.stack([points[:-1], points[1:]], axis=1)
        axes = self._handles[f"{base}/joints"]
        quaternions = np.array([wxyz_position(T)[0] for T in drawing.joint_poses])
        axes.batched_wxyzs = quaternions.astype(np.float32)
        axes.batched_positions = points[1:-1]
        for index, feature in enumerate(drawing.names):
            label = self._handles.get(f"{base}/labels/{feature}")
            if label is not None:
                label.position = points[1 + index]

    def _add_chains(self, server: viser.ViserServer) -> None:
        """The chain nodes of every VKC the engine has (hidden until asked for)."""
        self._engine_vkcs = {}
        self.chain_drawings = {}
        self._chains_shown = None
        group = server.scene.add_frame("/vkc_chains", show_axes=False, visible=False)
        self._handles["/vkc_chains"] = group
        engine = self.session.runner.app.vkcs
        for vkc_spec in self._vkcs:
            vkc = engine.get(vkc_spec.name)
            if vkc is None:
                continue
            self._engine_vkcs[vkc_spec.name] = vkc
            base = f"/vkc_chains/{vkc_spec.name}"
            n = vkc.n_features
            self._handles[f"{base}/links"] = server.scene.add_line_segments(
                f"{base}/links", np.zeros((n + 1, 2, 3), dtype=np.float32), CHAIN_COLOR,
                thickness=0.004,
            )
            identity = np.tile(np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32), (n, 1))
            self._handles[f"{base}/joints"] = server.scene.add_batched_axes(
                f"{base}/joints", identity, np.zeros((n, 3), dtype=np.float32),
                axes_length=0.035, axes_radius=0.0015,
            )
            for index, text in chain_label_groups(vkc):
                feature = vkc.feature_names[index]
                self._handles[f"{base}/labels/{feature}"] = server.scene.add_label(
                    f"{base}/labels/{feature}", text
                )

    # -------------------------------------------------------------------------- parts
    def _same(self, name: str, value: Any) -> bool:
        """Whether ``value`` equals what was last sent for ``name`` (else remember it)."""
        previous = self._sent.get(name)
        if (
            previous is not None
            and previous.shape == value.shape
            and float(np.abs(previous - value).max()) <= POSE_TOLERANCE
        ):
            return True
        self._sent[name] = np.array(value)
        return False

    def _place(self, name: str, T: FloatArray) -> None:
        handle = self._handles.get(name)
        if handle is None or self._same(name, T):
            return
        handle.wxyz, handle.position = wxyz_position(T)

    def _place_gizmo(self, name: str, T: FloatArray) -> None:
        if self._dragging_until.get(name, 0.0) > time.monotonic():
            return
        self._place(name, T)

    def _rebuild(self, server: viser.ViserServer, spec: ProjectSpec) -> None:
        server.scene.reset()
        self._handles.clear()
        self.collisions.reset()
        self._drawn_links.clear()
        self._sent.clear()
        self._traces.clear()
        self._desired.clear()
        self._sigma_centres.clear()
        server.scene.add_grid("/grid", width=4.0, height=4.0, cell_size=0.1)
        app = self.session.runner.app
        for robot in spec.robots:
            self._add_robot(server, robot.name, robot.model)
        for obj_spec in spec.objects:
            name = f"/objects/{obj_spec.name}"
            self._handles[name] = server.scene.add_frame(name, show_axes=False)
            obj = app.scene.objects.get(obj_spec.name)
            if obj is not None and obj.shapes:
                mesh: Any = trimesh.util.concatenate([s.to_trimesh() for s in obj.shapes])
                mesh.visual.face_colors = (180, 160, 130, 255)
                server.scene.add_mesh_trimesh(f"{name}/mesh", mesh)
            gizmo_name = f"/gizmos/objects/{obj_spec.name}"
            gizmo = server.scene.add_transform_controls(gizmo_name, scale=0.25)
            gizmo.on_update(partial(self._object_dragged, obj_spec.name, gizmo_name))
            self._handles[gizmo_name] = gizmo
            if obj_spec.uncertainty is not None:
                self._add_object_ghost(server, obj_spec.name, obj)
        for robot_spec in spec.robots:
            if robot_spec.uncertainty is not None:
                self._add_robot_ghost(server, robot_spec.name)
        object_names = {o.name for o in spec.objects}
        for frame_spec in spec.object_frames:
            name = f"/frames/{frame_spec.name}"
            self._handles[name] = server.scene.add_frame(
                name, axes_length=0.08, axes_radius=0.004
            )
            server.scene.add_label(f"{name}/label", frame_spec.name)
            if frame_spec.body in object_names:
                gizmo_name = f"/gizmos/frames/{frame_spec.name}"
                gizmo = server.scene.add_transform_controls(gizmo_name, scale=0.15)
                gizmo.on_update(partial(self._frame_dragged, frame_spec.name, gizmo_name))
                self._handles[gizmo_name] = gizmo
        self._vkcs, self._ccs = scene_tasks(spec, self.session.project_dir)
        self._add_chains(server)
        self._chains.clear()
        for vkc in self._vkcs:
            with contextlib.suppress(ValueError):  # not a ready chain: a line o1 -> o2
                self._chains[vkc.name] = ChainGeometry(vkc)
            laser = vkc.name in self._chains and self._chains[vkc.name].laser
            name = f"/vkcs/{vkc.name}"
            self._handles[name] = server.scene.add_line_segments(
                name, np.zeros((1, 2, 3), dtype=np.float32),
                (255, 40, 40) if laser else (255, 200, 0), thickness=0.003,
            )

    def _add_sigma(self, server: viser.ViserServer, name: str, centre: FloatArray) -> None:
        """The ±1σ ellipsoid of a body's base translation, centred on ``centre`` (in the
        body's base frame) at the estimate; its scale is set at every update."""
        node = f"/uncertainty/{name}/sigma"
        self._handles[node] = server.scene.add_icosphere(
            node, radius=1.0, color=SIGMA_COLOR, subdivisions=2, opacity=SIGMA_OPACITY,
            scale=SIGMA_MIN_M, cast_shadow=False, receive_shadow=False,
        )
        self._sigma_centres[name] = np.asarray(centre, dtype=float)

    def _add_object_ghost(self, server: viser.ViserServer, name: str, obj: Any) -> None:
        """An uncertain object's translucent ghost at its estimate, and its ±1σ ellipsoid
        and label on top of it (above the centre of its outline, so that it is seen)."""
        node = f"/uncertainty/{name}/estimate"
        self._handles[node] = server.scene.add_frame(node, show_axes=False)
        centre = np.zeros(3)
        if obj is not None and obj.shapes:
            mesh: Any = trimesh.util.concatenate([s.to_trimesh() for s in obj.shapes])
            low, high = np.asarray(mesh.bounds, dtype=float)
            centre = np.array([*(0.5 * (low[:2] + high[:2])), high[2] + SIGMA_LIFT_M])
            server.scene.add_mesh_simple(
                f"{node}/mesh", np.asarray(mesh.vertices, dtype=np.float32),
                np.asarray(mesh.faces, dtype=np.uint32), color=GHOST_COLOR,
                opacity=GHOST_OPACITY, cast_shadow=False, receive_shadow=False,
            )
        server.scene.add_label(f"{node}/label", ghost_label(name), position=centre)
        self._add_sigma(server, name, centre)

    def _add_robot_ghost(self, server: viser.ViserServer, name: str) -> None:
        """An uncertain robot's base marker (axes, labelled) at the estimated base, and the
        ±1σ ellipsoid of its base translation there."""
        node = f"/uncertainty/{name}/estimate"
        self._handles[node] = server.scene.add_frame(
            node, axes_length=0.2, axes_radius=0.006
        )
        server.scene.add_label(f"{node}/label", ghost_label(name))
        self._add_sigma(server, name, np.zeros(3))

    def _add_robot(self, server: viser.ViserServer, name: str, model: str) -> None:
        app = self.session.runner.app
        robot = app.scene.robots.get(name)
        if robot is None:
            return
        links = {str(f.name) for f in robot.model.frames if f.type == pin.FrameType.BODY}
        for link in links:
            self._handles[f"/robots/{name}/{link}"] = server.scene.add_frame(
                f"/robots/{name}/{link}", show_axes=False
            )
        if not self.meshes:
            return
        try:
            import yourdfpy

            urdf_path, _info = resolve_robot_model(model, self.session.project_dir)
            urdf = yourdfpy.URDF.load(
                urdf_path,
                build_scene_graph=True,
                load_meshes=True,
                filename_handler=partial(yourdfpy.filename_handler_magic, dir=urdf_path.parent),
            )
        except Exception:
            logger.exception("cannot load the meshes of robot %r", name)
            return
        scene = urdf.scene
        if scene is None:
            return
        # only the links that carry a mesh are seen: the others need no pose updates
        drawn = self._drawn_links.setdefault(name, set())
        for geometry_name, mesh in scene.geometry.items():
            link = scene.graph.transforms.parents[geometry_name]
            if link not in links:
                continue
            drawn.add(link)
            T_link_geometry = urdf.get_transform(geometry_name, link)
            placed = mesh.copy()
            placed.apply_transform(T_link_geometry)
            server.scene.add_mesh_trimesh(f"/robots/{name}/{link}/{geometry_name}", placed)

    def _update_traces(self, server: viser.ViserServer, spec: ProjectSpec,
                       frame: LiveFrame) -> None:
        now = time.monotonic()
        if now - self._last_trace < TRACE_EVERY_S:
            return
        self._last_trace = now
        snapshot = frame.snapshot
        vkcs = {v.name: v for v in self._vkcs}
        live = {t.name: t for t in snapshot.tasks}
        beams = laser_spots(snapshot, self._vkcs, self._chains)
        for cc in self._ccs:
            vkc = vkcs.get(cc.vkc or "")
            if vkc is None or vkc.o1 not in snapshot.frame_poses:
                continue
            points_now = self._trace_points(snapshot, vkc, live.get(cc.name), beams)
            if points_now is None:
                continue
            actual, desired_point = points_now
            trace = self._traces.setdefault(cc.name, collections.deque(maxlen=TRACE_POINTS))
            wanted = self._desired.setdefault(cc.name, collections.deque(maxlen=TRACE_POINTS))
            if not trace or not np.allclose(trace[-1], actual, atol=1e-5):
                trace.append(actual.copy())
                wanted.append(desired_point.copy())
            for label, points, color in (
                ("trace", trace, (20, 120, 255)),
                ("desired", wanted, (200, 200, 200)),
            ):
                if len(points) < 2:
                    continue
                self._yield_to_control()
                segments = trace_segments(points)
                name = f"/traces/{cc.name}/{label}"
                handle = self._handles.get(name)
                if handle is None:  # created once; later only its points change
                    self._handles[name] = server.scene.add_line_segments(
                        name, segments, color,
                        thickness=0.002 if label == "trace" else 0.001,
                    )
                else:
                    handle.points = segments

    def _trace_points(
        self,
        snapshot: EngineSnapshot,
        vkc: VKCSpec,
        task: Any,
        beams: dict[str, tuple[FloatArray, FloatArray]],
    ) -> tuple[FloatArray, FloatArray] | None:
        """The traced point now and where it should be, for a CC (None: not traced).

        A CC on all the feature coordinates of its VKC traces its o1 frame (the desired
        pose comes with the snapshot); a laser CC tracking the spot traces the spot, its
        desired position from the chain evaluated here at the desired values (cheap: one
        forward kinematics of a 6-joint chain per CC, every TRACE_EVERY_S).
        """
        if task is None:
            return None
        desired = snapshot.desired_o1_poses.get(task.name)
        if desired is not None:
            return snapshot.frame_poses[vkc.o1][:3, 3], desired[:3, 3]
        chain = self._chains.get(vkc.name)
        features = snapshot.features.get(vkc.name)
        if (
            chain is None
            or vkc.name not in beams
            or features is None
            or not chain.tracks_spot(task.outputs)
        ):
            return None
        wanted = chain.desired_spot(
            snapshot.frame_poses[vkc.o1], features, task.outputs, task.yd
        )
        return beams[vkc.name][1], wanted

    # ------------------------------------------------------------------- gizmo drags
    def _note_drag(self, gizmo_name: str) -> None:
        self._dragging_until[gizmo_name] = time.monotonic() + 0.5

    def _object_dragged(self, name: str, gizmo_name: str, event: Any) -> None:
        self._note_drag(gizmo_name)
        target = event.target
        xyz, rpy = xyz_rpy_from_pose(pose_of_handle(target.wxyz, target.position))
        self._sender.send(f"viewer: move {name}", set_body_pose(name, Pose(xyz=xyz, rpy=rpy)))

    def _frame_dragged(self, name: str, gizmo_name: str, event: Any) -> None:
        self._note_drag(gizmo_name)
        target = event.target
        T_world = pose_of_handle(target.wxyz, target.position)
        self._sender.send(f"viewer: move frame {name}", set_frame_world_pose(name, T_world))
