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
(``tasks:``) are drawn too.
"""

from __future__ import annotations

import collections
import contextlib
import logging
import threading
import time
from concurrent.futures import Future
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
from studio.project.packages import PackageError, expand_task
from studio.project.schema import CCSpec, Pose, ProjectSpec, VKCSpec
from studio.scene.models import resolve_robot_model
from studio.snapshot import EngineSnapshot
from studio.spatial import FloatArray, pose_from_xyz_rpy, xyz_rpy_from_pose
from studio.tasks.library import make_chain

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


def _structure_key(spec: ProjectSpec) -> tuple[Any, ...]:
    """What, when it changes, needs the scene rebuilt (not mere pose changes)."""
    return (
        tuple((r.name, r.model) for r in spec.robots),
        tuple((o.name, o.model, repr(o.parameters)) for o in spec.objects),
        tuple((f.name, f.body, f.segment) for f in spec.object_frames),
        tuple((v.name, v.o1, v.o2) for v in spec.virtual_kinematic_chains),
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
        self._traces: dict[str, collections.deque[FloatArray]] = {}
        self._desired: dict[str, collections.deque[FloatArray]] = {}
        #: the VKCs and CCs drawn (imported tasks' included) and the VKCs' chain models
        self._vkcs: list[VKCSpec] = []
        self._ccs: list[CCSpec] = []
        self._chains: dict[str, ChainGeometry] = {}
        self._last_trace = 0.0
        self._dragging_until: dict[str, float] = {}
        self._sender = _LatestPoseSender(session)
        #: wall time [s] of the updates (for measuring the mirror's cost)
        self.update_times_s: collections.deque[float] = collections.deque(maxlen=2000)

    @property
    def url(self) -> str:
        """Where a browser finds the view."""
        return f"http://{self.host}:{self.port}"

    # ---------------------------------------------------------------------- lifecycle
    def start(self) -> None:
        """Start viser and the mirror thread."""
        if self._thread is not None:
            return
        self.server = viser.ViserServer(host=self.host, port=self.port, verbose=False)
        self.port = self.server.get_port()
        # the studio shows the view in a panel: viser's own controls start collapsed, and the
        # camera starts close to a robot's workspace (about 2 m around the world origin)
        self.server.gui.configure_theme(
            control_layout="collapsible", show_logo=False, show_share_button=False
        )
        self.server.initial_camera.position = (1.8, -1.4, 1.2)
        self.server.initial_camera.look_at = (0.3, 0.0, 0.3)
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
        published = self.session.runner.published
        while not self._stop.is_set():
            # start right after the runner's next publication (it follows a tick): the
            # update then runs while the control thread sleeps
            published.clear()
            published.wait(period)
            started = time.perf_counter()
            try:
                self.update(self.session.frame)
            except Exception:  # the view must never take the server down
                logger.exception("3D view update failed")
            self.update_times_s.append(time.perf_counter() - started)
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
        if key != self._structure:
            self._rebuild(server, spec)
            self._structure = key
        snapshot = frame.snapshot
        with server.atomic():
            for robot, links in snapshot.link_poses.items():
                for link, T in links.items():
                    self._place(f"/robots/{robot}/{link}", T)
            for name, T in snapshot.frame_poses.items():
                self._place(f"/frames/{name}", T)
            for obj in spec.objects:
                T = pose_from_xyz_rpy(obj.base.xyz, obj.base.rpy).homogeneous
                self._place(f"/objects/{obj.name}", T)
                self._place_gizmo(f"/gizmos/objects/{obj.name}", T)
            for frame_spec in spec.object_frames:
                if frame_spec.body in {o.name for o in spec.objects}:
                    T_frame = snapshot.frame_poses.get(frame_spec.name)
                    if T_frame is not None:
                        self._place_gizmo(f"/gizmos/frames/{frame_spec.name}", T_frame)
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
            self._update_traces(server, spec, frame)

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
        self._sent.clear()
        self._traces.clear()
        self._desired.clear()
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
        for geometry_name, mesh in scene.geometry.items():
            link = scene.graph.transforms.parents[geometry_name]
            if link not in links:
                continue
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
                array = np.asarray(points, dtype=np.float32)
                segments = np.stack([array[:-1], array[1:]], axis=1)
                server.scene.add_line_segments(
                    f"/traces/{cc.name}/{label}", segments, color,
                    thickness=0.002 if label == "trace" else 0.001,
                )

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
