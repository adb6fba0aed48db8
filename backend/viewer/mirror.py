"""The 3D view's mirror thread: reads the session's latest live frame (or, while a recording
is replayed, the recorded frame at the timeline's cursor) at ``rate_hz`` and writes it into
a viser server bound to 127.0.0.1 only.

It never touches the control thread: every pose comes from the frame's snapshot, and the
scene's nodes follow the project element by element (:class:`SceneNodes`). Its Python work
competes with the control thread for the GIL; it is done in chunks, each started only when
the runner's next tick is far enough away (:meth:`backend.runner.Runner.wait_for_idle`).
"""

from __future__ import annotations

import collections
import logging
import threading
import time
from typing import Any

import numpy as np
import viser

from backend.recording import recorder_for
from backend.session import Session
from backend.state import LiveFrame
from backend.viewer.drags import GizmoDrags
from backend.viewer.drawings import Drawings
from backend.viewer.geometry import bounding_sphere, camera_for
from backend.viewer.nodes import SceneNodes
from backend.viewer.options import viewer_options
from backend.viewer.structure import element_points, structure_key
from backend.viewer_collisions import CollisionDrawing
from backend.viser_guard import guard_viser
from studio.snapshot import EngineSnapshot

logger = logging.getLogger(__name__)

#: Poses placed per chunk of the mirror's work (about 40 µs each in viser).
POSES_PER_CHUNK = 8
#: First guess [s] of a chunk's duration, before any was measured.
CHUNK_GUESS_S = 0.0004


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
        self.options = viewer_options(session)
        self.recorder = recorder_for(session)
        self.drags = GizmoDrags(session)
        self.nodes: SceneNodes | None = None
        self.collisions = CollisionDrawing()  # closest points of the collision pairs
        self.drawings: Drawings | None = None
        #: the structure drawn (:func:`structure_key`) and the application it came from
        self.structure: tuple[Any, ...] | None = None
        self.app: Any = None
        self.checkbox: Any = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._chunk_s = CHUNK_GUESS_S
        self._camera_seq = 0
        self._framed = False
        self._replay_at: float | None = None
        #: the last camera move sent (position, look-at) [m]
        self.last_camera: tuple[Any, Any] | None = None
        #: wall time [s] of the updates, waits for the runner's idle time included
        self.update_times_s: collections.deque[float] = collections.deque(maxlen=2000)
        #: CPU time [s] of the mirror's thread per update (its cost; not viser's thread)
        self.update_cpu_s: collections.deque[float] = collections.deque(maxlen=2000)

    @property
    def url(self) -> str:
        """Where a browser finds the view."""
        return f"http://{self.host}:{self.port}"

    @property
    def handles(self) -> dict[str, Any]:
        """Every viser node by its scene path (empty before the first update)."""
        return {} if self.nodes is None else self.nodes.handles

    @property
    def chain_drawings(self) -> dict[str, Any]:
        return {} if self.drawings is None else self.drawings.chain_drawings

    @property
    def chain_times_s(self) -> collections.deque[float]:
        return collections.deque() if self.drawings is None else self.drawings.chain_times_s

    @property
    def traces(self) -> dict[str, collections.deque[Any]]:
        return {} if self.drawings is None else self.drawings.traces

    @property
    def desired(self) -> dict[str, collections.deque[Any]]:
        return {} if self.drawings is None else self.drawings.desired

    # ---------------------------------------------------------------------- lifecycle
    def start(self) -> None:
        """Start viser and the mirror thread."""
        if self._thread is not None:
            return
        guard_viser()  # viser answers only the app's relay (backend.viser_guard)
        server = self.server = viser.ViserServer(host=self.host, port=self.port, verbose=False)
        self.port = server.get_port()
        # dark background: the robot's white and grey links stand out; the options float
        # in a small window at the bottom left (no vertical "Control panel" tab)
        server.gui.configure_theme(show_logo=False, show_share_button=False, dark_mode=True,
                                   control_width="small")
        server.gui.main_panel.float(x=8, y=-8, width=190)
        server.scene.set_up_direction("+z")
        server.initial_camera.position = (1.8, -1.4, 1.2)
        server.initial_camera.look_at = (0.3, 0.0, 0.3)
        self.checkbox = server.gui.add_checkbox(
            "VKC chains", self.options.show_vkc_chains,
            hint="Draw each VKC's virtual joints (feature coordinates) from o1 to o2",
        )
        self.checkbox.on_update(self.checkbox_changed)
        server.on_client_connect(self._client_connected)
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

    def checkbox_changed(self, _event: Any) -> None:
        """viser's checkbox (its callback pool): only the option changes; the mirror
        draws or hides the chains at its next update."""
        if self.checkbox is not None:
            self.options.show_vkc_chains = bool(self.checkbox.value)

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
                replayed = self.recorder.shown_frame()
                self.update(replayed if replayed is not None else self.session.frame)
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
        """Bring the viser scene to ``frame`` (the nodes of changed elements first)."""
        server = self.server
        if server is None:
            return
        spec = self.session.spec
        app = self.session.runner.app
        runner = self.session.runner
        if runner.draw_chains != self.options.show_vkc_chains:
            # the snapshots carry the chains from now on; an idle runner publishes anew
            runner.draw_chains = self.options.show_vkc_chains
            self.session.submit("viewer: chains", lambda r: r.publish())
        if self.nodes is None or self.drawings is None:
            self.nodes = SceneNodes(server, self.drags, meshes=self.meshes,
                                    project_dir=self.session.project_dir)
            self.drawings = Drawings(self.nodes, self.drags.dragging)
        key = structure_key(spec)
        if key != self.structure or app is not self.app:
            self._yield_to_control()
            if self.nodes.sync(spec, app):
                self.drawings.forget()
            self.structure, self.app = key, app
        snapshot = frame.snapshot
        drawings = self.drawings
        with server.atomic():
            poses = drawings.poses(spec, snapshot)
            for first in range(0, len(poses), POSES_PER_CHUNK):
                self._yield_to_control()
                started = time.perf_counter()
                for name, T, gizmo in poses[first:first + POSES_PER_CHUNK]:
                    drawings.place(name, T, gizmo)
                self._chunk_s += 0.1 * (time.perf_counter() - started - self._chunk_s)
            self._yield_to_control()
            replaying = self.recorder.replaying
            drawings.show_gizmo_of(None if replaying else self.options.selected)
            drawings.sigma_scales(snapshot)
            drawings.vkc_lines(snapshot)
            self._sync_checkbox()
            drawings.chains(snapshot, self.options.show_vkc_chains)
            drawings.desired_points(snapshot)
            self._yield_to_control()
            if replaying:
                self._replay_trails(snapshot.time)
            else:
                self._replay_at = None
                drawings.trails(snapshot)
            drawings.frame_labels(snapshot)
            self.collisions.update(server, snapshot.collisions)
            self._apply_camera(snapshot)
            # leaving atomic() wakes viser's loop, which then encodes and sends the
            # messages: let that, too, fall between two ticks
            self._yield_to_control()

    def _sync_checkbox(self) -> None:
        shown = self.options.show_vkc_chains
        if self.checkbox is not None and bool(self.checkbox.value) != shown:
            self.checkbox.value = shown  # a REST change: the checkbox follows

    def _replay_trails(self, t: float) -> None:
        """While replaying: the trails as recorded up to the cursor (redrawn on a jump)."""
        assert self.drawings is not None
        if self._replay_at == t:
            return
        self._replay_at = t
        self.drawings.clear_trails()
        for snapshot in self.recorder.trail_snapshots(t):
            for cc, point in snapshot.traced_points.items():
                wanted = snapshot.desired_points.get(cc)
                if wanted is not None:
                    self.drawings.add_trail_point(cc, point, wanted)
        for cc in list(self.drawings.traces):
            self.drawings.send_trail(cc)

    # -------------------------------------------------------------- sharing the GIL
    def _yield_to_control(self) -> None:
        """Wait (sleeping) until a chunk of work fits before the runner's next tick."""
        self.session.runner.wait_for_idle(1.5 * self._chunk_s)

    # ------------------------------------------------------------------------ camera
    def _client_connected(self, client: Any) -> None:
        """A new browser: its camera frames the scene."""
        snapshot = self.session.frame.snapshot
        position, look_at = self.camera_pose(snapshot, "fit", None)
        client.camera.look_at = look_at
        client.camera.position = position

    def camera_pose(
        self, snapshot: EngineSnapshot, preset: str, element: str | None
    ) -> tuple[Any, Any]:
        """Camera position and look-at point that frame ``element`` (None: the scene)."""
        nodes = self.nodes
        points = element_points(
            self.session.spec, snapshot, element,
            {} if nodes is None else nodes.object_bounds, self.traces,
        )
        centre, radius = bounding_sphere(points)
        return camera_for(centre, radius, preset)

    def _apply_camera(self, snapshot: EngineSnapshot) -> None:
        """On the first scene and on each new camera request: move the cameras."""
        server = self.server
        assert server is not None
        request = self.options.camera
        if self._framed and request.seq == self._camera_seq:
            return
        self._camera_seq = request.seq
        position, look_at = self.camera_pose(snapshot, request.preset, request.element)
        if not self._framed:
            server.initial_camera.look_at = np.asarray(look_at, dtype=float)
            server.initial_camera.position = np.asarray(position, dtype=float)
            self._framed = True
        for client in server.get_clients().values():
            client.camera.look_at = np.asarray(look_at)
            client.camera.position = np.asarray(position)
        self.last_camera = (np.asarray(position), np.asarray(look_at))
