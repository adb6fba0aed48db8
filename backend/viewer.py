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
a line from o1 to o2; for every CC on all feature coordinates of its VKC, the trace of its
o1 frame and, faintly, the desired path.
"""

from __future__ import annotations

import collections
import logging
import threading
import time
from concurrent.futures import Future
from functools import partial
from typing import Any

import numpy as np
import pinocchio as pin
import trimesh
import viser

from backend.edits import set_body_pose, set_frame_world_pose
from backend.session import Session
from backend.state import LiveFrame
from studio.project.schema import Pose, ProjectSpec
from studio.scene.models import resolve_robot_model
from studio.spatial import FloatArray, pose_from_xyz_rpy, xyz_rpy_from_pose

logger = logging.getLogger(__name__)

TRACE_POINTS = 600
TRACE_EVERY_S = 0.2
POSE_TOLERANCE = 1e-6


def wxyz_position(T: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Quaternion (w, x, y, z) and translation of a 4 × 4 pose."""
    quaternion = pin.Quaternion(np.asarray(T[:3, :3]))
    return np.array([quaternion.w, quaternion.x, quaternion.y, quaternion.z]), T[:3, 3].copy()


def pose_of_handle(wxyz: Any, position: Any) -> pin.SE3:
    """``SE3`` from a viser handle's ``wxyz`` and ``position``."""
    w, x, y, z = (float(v) for v in wxyz)
    rotation = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
    return pin.SE3(rotation, np.asarray(position, dtype=float))


def _structure_key(spec: ProjectSpec) -> tuple[Any, ...]:
    """What, when it changes, needs the scene rebuilt (not mere pose changes)."""
    return (
        tuple((r.name, r.model) for r in spec.robots),
        tuple((o.name, o.model, repr(o.parameters)) for o in spec.objects),
        tuple((f.name, f.body, f.segment) for f in spec.object_frames),
        tuple((v.name, v.o1, v.o2) for v in spec.virtual_kinematic_chains),
        tuple((c.name, c.vkc) for c in spec.constraint_controllers),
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
            if self._in_flight is None or self._in_flight.done():
                self._submit_locked()

    def _submit_locked(self) -> None:
        if self._pending is None:
            return
        name, action = self._pending
        self._pending = None
        future = self._session.submit(name, action)
        self._in_flight = future
        future.add_done_callback(self._done)

    def _done(self, future: Future[Any]) -> None:
        if future.exception() is not None:
            logger.info("3D view edit refused: %s", future.exception())
        with self._lock:
            self._submit_locked()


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
            for vkc in spec.virtual_kinematic_chains:
                T1 = snapshot.frame_poses.get(vkc.o1)
                T2 = snapshot.frame_poses.get(vkc.o2)
                handle = self._handles.get(f"/vkcs/{vkc.name}")
                if T1 is not None and T2 is not None and handle is not None:
                    points = np.array([[T1[:3, 3], T2[:3, 3]]], dtype=np.float32)
                    key_points = f"/vkcs/{vkc.name}"
                    if not self._same(key_points, points):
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
        for vkc in spec.virtual_kinematic_chains:
            name = f"/vkcs/{vkc.name}"
            self._handles[name] = server.scene.add_line_segments(
                name, np.zeros((1, 2, 3), dtype=np.float32), (255, 200, 0), thickness=0.003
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
        vkcs = {v.name: v for v in spec.virtual_kinematic_chains}
        for cc in spec.constraint_controllers:
            desired = snapshot.desired_o1_poses.get(cc.name)
            vkc = vkcs.get(cc.vkc or "")
            if desired is None or vkc is None or vkc.o1 not in snapshot.frame_poses:
                continue
            actual = snapshot.frame_poses[vkc.o1][:3, 3]
            trace = self._traces.setdefault(cc.name, collections.deque(maxlen=TRACE_POINTS))
            wanted = self._desired.setdefault(cc.name, collections.deque(maxlen=TRACE_POINTS))
            if not trace or not np.allclose(trace[-1], actual, atol=1e-5):
                trace.append(actual.copy())
                wanted.append(desired[:3, 3].copy())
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
