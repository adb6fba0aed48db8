"""What the 3D view draws at each update, from one snapshot: the poses of the links,
objects, frames, ghosts and gizmos; the VKC lines and laser beams; the VKC chains; the
trails of each traced CC's point (y) with its desired path, and the desired pose.

Everything comes from the snapshot (:class:`studio.snapshot.EngineSnapshot`: the engine's
forward kinematics, beams and desired points); only values that changed are sent.
"""

from __future__ import annotations

import collections
import time
from typing import Any

import numpy as np

from backend.viewer.geometry import (
    TRACE_POINTS,
    chain_drawing,
    merged_labels,
    sigma_ellipsoid_scale,
    trace_segments,
    wxyz_position,
)
from backend.viewer.nodes import SIGMA_MIN_M, SceneNodes
from studio.project.schema import ProjectSpec
from studio.snapshot import EngineSnapshot
from studio.spatial import FloatArray, pose_from_xyz_rpy

TRACE_EVERY_S = 0.2
POSE_TOLERANCE = 1e-6
TRAIL_COLOR = (0, 190, 255)
DESIRED_PATH_COLOR = (255, 150, 0)
#: how often [s] the frames' labels are regrouped (frames that meet share a label)
LABELS_EVERY_S = 0.5

Placement = tuple[str, Any, bool]


class Drawings:
    """The per-update drawing of a :class:`SceneNodes` scene.

    Args:
        nodes: the scene's nodes (their handles are written here).
        is_dragging: whether a gizmo is being dragged (it is then left alone).
    """

    def __init__(self, nodes: SceneNodes, is_dragging: Any) -> None:
        self.nodes = nodes
        self.is_dragging = is_dragging
        #: what was last sent per node (to send only changes)
        self.sent: dict[str, FloatArray] = {}
        #: per traced CC: its point's trail and the desired points (oldest first)
        self.traces: dict[str, collections.deque[FloatArray]] = {}
        self.desired: dict[str, collections.deque[FloatArray]] = {}
        #: the last chain drawings (float64), per VKC, while the chains are shown
        self.chain_drawings: dict[str, Any] = {}
        self.chain_times_s: collections.deque[float] = collections.deque(maxlen=2000)
        self._chains_shown: bool | None = None
        self._last_trace = 0.0
        self._last_labels = 0.0
        self._label_texts: dict[str, tuple[bool, str]] = {}

    @property
    def handles(self) -> dict[str, Any]:
        return self.nodes.handles

    def forget(self) -> None:
        """Forget what was sent (after nodes were rebuilt: send everything again)."""
        self.sent.clear()
        self._label_texts.clear()
        for cc in list(self.traces):
            if f"cc:{cc}" not in self.nodes.keys:
                self.traces.pop(cc, None)
                self.desired.pop(cc, None)

    def clear_trails(self) -> None:
        """Start the trails anew (a replay jumped, or the run was reset)."""
        self.traces.clear()
        self.desired.clear()

    # --------------------------------------------------------------------- poses
    def same(self, name: str, value: Any) -> bool:
        """Whether ``value`` equals what was last sent for ``name`` (else remember it)."""
        previous = self.sent.get(name)
        if (
            previous is not None
            and previous.shape == np.shape(value)
            and float(np.abs(previous - value).max()) <= POSE_TOLERANCE
        ):
            return True
        self.sent[name] = np.array(value)
        return False

    def place(self, name: str, T: FloatArray, gizmo: bool) -> None:
        """Move node ``name`` to ``T`` (a gizmo being dragged stays where the user has it)."""
        if gizmo and self.is_dragging(name):
            return
        handle = self.handles.get(name)
        if handle is None or self.same(name, T):
            return
        handle.wxyz, handle.position = wxyz_position(T)

    def poses(self, spec: ProjectSpec, snapshot: EngineSnapshot) -> list[Placement]:
        """Every pose to place: (node name, ``T_world_node``, whether it is a gizmo)."""
        poses: list[Placement] = []
        uncertain = snapshot.uncertain_bodies
        for robot, links in snapshot.link_poses.items():
            drawn = self.nodes.drawn_links.get(robot)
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
            centre = self.nodes.sigma_centres.get(name)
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
        for name, T in snapshot.desired_o1_poses.items():
            poses.append((f"/desired/{name}", T, False))
        return poses

    def show_gizmo_of(self, selected: str | None) -> None:
        """Only the selected object's or frame's gizmo is shown (none: no gizmo)."""
        for path, handle in self.handles.items():
            if not path.startswith("/gizmos/"):
                continue
            kind, name = path.split("/")[2:4]
            wanted = selected == f"{'object' if kind == 'objects' else 'frame'}:{name}"
            if bool(handle.visible) != wanted:
                handle.visible = wanted

    # ------------------------------------------------------------------ drawings
    def sigma_scales(self, snapshot: EngineSnapshot) -> None:
        """Each ghost's ellipsoid to the current ±1σ (sent only when it changed)."""
        for name, body in snapshot.uncertain_bodies.items():
            node = f"/uncertainty/{name}/sigma"
            handle = self.handles.get(node)
            if handle is None:
                continue
            scale = sigma_ellipsoid_scale(body.translation_sigma(), SIGMA_MIN_M)
            if not self.same(f"{node}:scale", scale):
                handle.scale = tuple(float(v) for v in scale)

    def vkc_lines(self, snapshot: EngineSnapshot) -> None:
        """Each VKC's line o1 → o2 (a laser's beam up to the spot, from the snapshot)."""
        for vkc in self.nodes.vkcs:
            handle = self.handles.get(f"/vkcs/{vkc.name}")
            if handle is None:
                continue
            beam = snapshot.laser_beams.get(vkc.name)
            if beam is not None:
                start, end = beam
            else:
                T1 = snapshot.frame_poses.get(vkc.o1)
                T2 = snapshot.frame_poses.get(vkc.o2)
                if T1 is None or T2 is None:
                    continue
                start, end = T1[:3, 3], T2[:3, 3]
            points = np.array([[start, end]], dtype=np.float32)
            if not self.same(f"/vkcs/{vkc.name}", points):
                handle.points = points

    def chains(self, snapshot: EngineSnapshot, shown: bool) -> None:
        """Show, hide and move the VKC chains (joint frames from the snapshot)."""
        group = self.handles.get("/vkc_chains")
        if group is not None and shown != self._chains_shown:
            group.visible = shown
            self._chains_shown = shown
        if not shown:
            return
        started = time.thread_time()
        for vkc in self.nodes.vkcs:
            poses = snapshot.chain_joint_poses.get(vkc.name)
            T1 = snapshot.frame_poses.get(vkc.o1)
            labels = self.nodes.chain_labels.get(vkc.name)
            if poses is None or T1 is None or labels is None:
                continue
            drawing = chain_drawing(T1, poses, self.nodes.chain_names[vkc.name])
            self.chain_drawings[vkc.name] = drawing
            self._draw_chain(vkc.name, drawing, labels)
        self.chain_times_s.append(time.thread_time() - started)

    def _draw_chain(self, name: str, drawing: Any, labels: list[tuple[int, str]]) -> None:
        base = f"/vkc_chains/{name}"
        links = self.handles.get(f"{base}/links")
        if links is None:
            return
        points = drawing.points.astype(np.float32)
        if self.same(f"{base}/links", points):
            return  # nothing moved
        links.points = np.stack([points[:-1], points[1:]], axis=1)
        axes = self.handles[f"{base}/joints"]
        quaternions = np.array([wxyz_position(T)[0] for T in drawing.joint_poses])
        axes.batched_wxyzs = quaternions.astype(np.float32)
        axes.batched_positions = points[1:-1]
        for index, feature in labels:
            label = self.handles.get(f"{base}/labels/{feature}")
            if label is not None:
                label.position = points[1 + index]

    def desired_points(self, snapshot: EngineSnapshot) -> None:
        """Each traced CC's desired point (a sphere) and o1's desired pose (axes)."""
        for cc in self.nodes.ccs:
            point = snapshot.desired_points.get(cc.name)
            sphere = self.handles.get(f"/desired/{cc.name}/point")
            frame = self.handles.get(f"/desired/{cc.name}")
            if sphere is None or frame is None:
                continue
            if point is not None and not self.same(f"/desired/{cc.name}/point", point):
                if cc.name in snapshot.desired_o1_poses:
                    sphere.position = (0.0, 0.0, 0.0)  # on the frame, at o1's desired pose
                else:
                    sphere.position = tuple(float(v) for v in point)
            visible = point is not None
            if bool(sphere.visible) != visible:
                sphere.visible = visible
            if bool(frame.visible) != (cc.name in snapshot.desired_o1_poses):
                frame.visible = cc.name in snapshot.desired_o1_poses

    def trails(self, snapshot: EngineSnapshot, force: bool = False) -> None:
        """Every TRACE_EVERY_S: the traced points' trails and desired paths."""
        now = time.monotonic()
        if not force and now - self._last_trace < TRACE_EVERY_S:
            return
        self._last_trace = now
        for cc in self.nodes.ccs:
            actual = snapshot.traced_points.get(cc.name)
            wanted = snapshot.desired_points.get(cc.name)
            if actual is None or wanted is None or f"cc:{cc.name}" not in self.nodes.keys:
                continue
            self.add_trail_point(cc.name, actual, wanted)
            self.send_trail(cc.name)

    def add_trail_point(self, cc: str, actual: FloatArray, wanted: FloatArray) -> None:
        """Append a point to a CC's trail (when it moved) and to its desired path."""
        trace = self.traces.setdefault(cc, collections.deque(maxlen=TRACE_POINTS))
        desired = self.desired.setdefault(cc, collections.deque(maxlen=TRACE_POINTS))
        if not trace or not np.allclose(trace[-1], actual, atol=1e-5):
            trace.append(np.array(actual, dtype=float))
            desired.append(np.array(wanted, dtype=float))

    def send_trail(self, cc: str) -> None:
        """Send a CC's trail and desired path (created at their first two points)."""
        for label, points, color, thickness in (
            ("trace", self.traces.get(cc), TRAIL_COLOR, 0.003),
            ("desired", self.desired.get(cc), DESIRED_PATH_COLOR, 0.002),
        ):
            if points is None or len(points) < 2:
                continue
            segments = trace_segments(points)
            path = f"/traces/{cc}/{label}"
            handle = self.handles.get(path)
            if handle is None:  # created once; later only its points change
                self.handles[path] = self.nodes.server.scene.add_line_segments(
                    path, segments, color, thickness=thickness
                )
            else:
                handle.points = segments

    def frame_labels(self, snapshot: EngineSnapshot) -> None:
        """Frames that meet share one label ("tool, laser"), the others are hidden."""
        now = time.monotonic()
        if now - self._last_labels < LABELS_EVERY_S:
            return
        self._last_labels = now
        positions = {n: T[:3, 3] for n, T in snapshot.frame_poses.items()
                     if f"/frames/{n}/label" in self.handles}
        groups = merged_labels(positions)
        for name in positions:
            names = groups.get(name)
            state = (names is not None, ", ".join(names) if names else "")
            if self._label_texts.get(name) == state:
                continue
            self._label_texts[name] = state
            label = self.handles[f"/frames/{name}/label"]
            label.visible = state[0]
            if state[0]:
                label.text = state[1]
