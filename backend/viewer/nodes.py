"""The 3D scene's nodes, kept in step with the project element by element.

:class:`SceneNodes` owns every viser node the mirror created, grouped by the element that
needs it (``robot:R``, ``object:O``, ``ghost:O``, ``frame:F``, ``vkc:V``, ``cc:C``). At each
update :meth:`SceneNodes.sync` compares each element's key (what its nodes are built from:
model, parameters, body, chain…) with the one drawn: a new element gets its nodes, a removed
one loses them, a changed one is rebuilt, and nothing else is touched. Adding a frame adds a
frame's nodes; a rename removes the old name's nodes and adds the new one's.
"""

from __future__ import annotations

import io
import logging
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import trimesh
import viser

from backend.viewer.drags import GizmoDrags
from backend.viewer.geometry import chain_label_groups, ghost_label, scene_tasks
from studio.project.schema import CCSpec, ProjectSpec, VKCSpec
from studio.scene.models import resolve_robot_model
from studio.scene.robot import prepared_urdf
from studio.snapshot import BEAM_LENGTH, LASER_CHAINS
from studio.spatial import FloatArray

logger = logging.getLogger(__name__)

OBJECT_COLOR = (176, 140, 96)
FRAME_AXES_M = 0.08
VKC_COLOR = (255, 200, 0)
LASER_COLOR = (255, 40, 40)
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
#: the desired pose of a CC: a small sphere at the desired point (and axes at o1's pose)
DESIRED_COLOR = (255, 150, 0)
DESIRED_RADIUS_M = 0.012

Key = tuple[Any, ...]


class SceneNodes:
    """The viser nodes of one session's scene.

    Args:
        server: the viser server.
        drags: the gizmos' callbacks.
        meshes: load the robots' URDF meshes (False: link frames only).
        project_dir: where robot models and task packages are resolved.
    """

    def __init__(
        self, server: viser.ViserServer, drags: GizmoDrags, *, meshes: bool, project_dir: Path
    ) -> None:
        self.server = server
        self.drags = drags
        self.meshes = meshes
        self.project_dir = project_dir
        #: every node by its scene path
        self.handles: dict[str, Any] = {}
        #: the drawn elements' keys, and their nodes (scene paths, in creation order)
        self.keys: dict[str, Key] = {}
        self.nodes: dict[str, list[str]] = {}
        #: links drawn per robot (those carrying meshes; all links without meshes)
        self.drawn_links: dict[str, set[str]] = {}
        #: per uncertain body, the ellipsoid's centre in the body's base frame
        self.sigma_centres: dict[str, FloatArray] = {}
        #: per object, its mesh's bounds in its base frame (2 × 3) [m]
        self.object_bounds: dict[str, FloatArray] = {}
        #: the VKCs and CCs drawn (imported tasks' included)
        self.vkcs: list[VKCSpec] = []
        self.ccs: list[CCSpec] = []
        #: per drawn VKC chain, the feature names and label groups
        self.chain_labels: dict[str, list[tuple[int, str]]] = {}
        self.chain_names: dict[str, tuple[str, ...]] = {}
        self._current: str | None = None
        self.rebuilt_elements = 0
        server.scene.add_grid(
            "/grid", width=4.0, height=4.0, cell_size=0.1, section_size=0.5,
            cell_color=(86, 90, 100), section_color=(130, 136, 150), plane_color=(40, 43, 50),
            plane_opacity=0.6,
        )
        self.handles["/vkc_chains"] = server.scene.add_frame(
            "/vkc_chains", show_axes=False, visible=False
        )

    # ------------------------------------------------------------------------- sync
    def sync(self, spec: ProjectSpec, app: Any) -> bool:
        """Bring the nodes to ``spec`` (the engine ``app`` gives shapes, links and chains);
        only the elements whose keys changed are rebuilt. Whether anything changed."""
        self.vkcs, self.ccs = scene_tasks(spec, self.project_dir)
        wanted = self._wanted(spec, app)
        changed = False
        for element in [e for e in self.keys if wanted.get(e, (None, None))[0] != self.keys[e]]:
            self._remove(element)
            changed = True
        for element, (key, build) in wanted.items():
            if element not in self.keys:
                self._current = element
                self.nodes[element] = []
                try:
                    build()
                finally:
                    self._current = None
                self.keys[element] = key
                self.rebuilt_elements += 1
                changed = True
        return changed

    def _wanted(self, spec: ProjectSpec, app: Any) -> dict[str, tuple[Key, Callable[[], None]]]:
        """Every element's key and builder, in drawing order."""
        wanted: dict[str, tuple[Key, Callable[[], None]]] = {}
        robots = app.scene.robots
        objects = app.scene.objects
        for robot in spec.robots:
            engine = robots.get(robot.name)
            wanted[f"robot:{robot.name}"] = (
                (robot.model, engine is not None and engine.model.nframes),
                partial(self._add_robot, robot.name, robot.model, engine),
            )
            if robot.uncertainty is not None:
                wanted[f"ghost:{robot.name}"] = (
                    ("robot", repr(robot.uncertainty.coordinates)),
                    partial(self._add_robot_ghost, robot.name),
                )
        for obj in spec.objects:
            engine = objects.get(obj.name)
            shapes = None if engine is None else repr(engine.shapes)
            wanted[f"object:{obj.name}"] = (
                (obj.model, repr(obj.parameters), shapes),
                partial(self._add_object, obj.name, engine),
            )
            if obj.uncertainty is not None:
                wanted[f"ghost:{obj.name}"] = (
                    ("object", repr(obj.uncertainty.coordinates), shapes),
                    partial(self._add_object_ghost, obj.name, engine),
                )
        object_names = {o.name for o in spec.objects}
        for frame in spec.object_frames:
            on_object = frame.body in object_names
            wanted[f"frame:{frame.name}"] = (
                (frame.body, frame.segment, on_object),
                partial(self._add_frame, frame.name, on_object),
            )
        for vkc in self.vkcs:
            engine = app.vkcs.get(vkc.name)
            names = None if engine is None else tuple(engine.feature_names)
            wanted[f"vkc:{vkc.name}"] = (
                (vkc.o1, vkc.o2, vkc.chain, repr(vkc.parameters), names),
                partial(self._add_vkc, vkc, engine),
            )
        for cc in self.ccs:
            wanted[f"cc:{cc.name}"] = ((cc.vkc,), partial(self._add_cc, cc.name))
        return wanted

    def _remove(self, element: str) -> None:
        for path in reversed(self.nodes.pop(element, [])):
            handle = self.handles.pop(path, None)
            if handle is not None:
                handle.remove()
        del self.keys[element]
        kind, _, name = element.partition(":")
        if kind == "robot":
            self.drawn_links.pop(name, None)
        elif kind == "ghost":
            self.sigma_centres.pop(name, None)
        elif kind == "object":
            self.object_bounds.pop(name, None)
        elif kind == "vkc":
            self.chain_labels.pop(name, None)
            self.chain_names.pop(name, None)

    def _keep(self, path: str, handle: Any) -> Any:
        """Register a node of the element being built."""
        self.handles[path] = handle
        if self._current is not None:
            self.nodes[self._current].append(path)
        return handle

    # ----------------------------------------------------------------------- builders
    def _add_object(self, name: str, obj: Any) -> None:
        scene = self.server.scene
        path = f"/objects/{name}"
        self._keep(path, scene.add_frame(path, show_axes=False))
        if obj is not None and obj.shapes:
            mesh: Any = trimesh.util.concatenate([s.to_trimesh() for s in obj.shapes])
            mesh.visual.face_colors = (*OBJECT_COLOR, 255)
            self.object_bounds[name] = np.asarray(mesh.bounds, dtype=float)
            self._keep(f"{path}/mesh", scene.add_mesh_trimesh(f"{path}/mesh", mesh))
        gizmo_path = f"/gizmos/objects/{name}"
        gizmo = scene.add_transform_controls(
            gizmo_path, scale=0.25, depth_test=False, opacity=0.85, visible=False
        )
        gizmo.on_update(partial(self.drags.object_dragged, name, gizmo_path))
        self._keep(gizmo_path, gizmo)

    def _add_frame(self, name: str, on_object: bool) -> None:
        scene = self.server.scene
        path = f"/frames/{name}"
        self._keep(path, scene.add_frame(path, axes_length=FRAME_AXES_M, axes_radius=0.004))
        # a frame on an object is labelled below-left of its origin, one on a robot
        # above-right: a tool frame on its target keeps both labels readable
        self._keep(f"{path}/label", scene.add_label(
            f"{path}/label", name, anchor="top-right" if on_object else "bottom-left",
            font_screen_scale=0.8,
        ))
        if on_object:
            gizmo_path = f"/gizmos/frames/{name}"
            gizmo = scene.add_transform_controls(
                gizmo_path, scale=0.15, depth_test=False, opacity=0.85, visible=False
            )
            gizmo.on_update(partial(self.drags.frame_dragged, name, gizmo_path))
            self._keep(gizmo_path, gizmo)

    def _add_vkc(self, vkc: VKCSpec, engine: Any) -> None:
        """The VKC's line o1 → o2 (a laser's beam), and its chain's nodes (hidden group)."""
        laser = vkc.chain in LASER_CHAINS and engine is not None and (
            BEAM_LENGTH in engine.feature_names
        )
        path = f"/vkcs/{vkc.name}"
        self._keep(path, self.server.scene.add_line_segments(
            path, np.zeros((1, 2, 3), dtype=np.float32), LASER_COLOR if laser else VKC_COLOR,
            thickness=0.003,
        ))
        if engine is not None:
            self._add_chain(vkc.name, engine)

    def _add_chain(self, name: str, vkc: Any) -> None:
        scene = self.server.scene
        base = f"/vkc_chains/{name}"
        n = vkc.n_features
        self._keep(f"{base}/links", scene.add_line_segments(
            f"{base}/links", np.zeros((n + 1, 2, 3), dtype=np.float32), CHAIN_COLOR,
            thickness=0.004,
        ))
        identity = np.tile(np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32), (n, 1))
        self._keep(f"{base}/joints", scene.add_batched_axes(
            f"{base}/joints", identity, np.zeros((n, 3), dtype=np.float32),
            axes_length=0.035, axes_radius=0.0015,
        ))
        groups = chain_label_groups(vkc)
        self.chain_names[name] = tuple(vkc.feature_names)
        self.chain_labels[name] = [(index, vkc.feature_names[index]) for index, _ in groups]
        for index, text in groups:
            feature = vkc.feature_names[index]
            self._keep(f"{base}/labels/{feature}", scene.add_label(
                f"{base}/labels/{feature}", text, font_screen_scale=0.7
            ))

    def _add_cc(self, name: str) -> None:
        """A CC's desired pose: a sphere at its desired point and axes at o1's desired pose
        (placed, and shown, once the snapshot has them)."""
        scene = self.server.scene
        path = f"/desired/{name}"
        self._keep(path, scene.add_frame(
            path, axes_length=0.06, axes_radius=0.002, visible=False, origin_radius=0.0,
        ))
        self._keep(f"{path}/point", scene.add_icosphere(
            f"{path}/point", radius=DESIRED_RADIUS_M, color=DESIRED_COLOR, opacity=0.6,
            visible=False, cast_shadow=False, receive_shadow=False,
        ))
        # the traces are created at their first points (see Drawings); removed with the CC
        self.nodes[f"cc:{name}"].extend([f"/traces/{name}/trace", f"/traces/{name}/desired"])

    def _add_sigma(self, name: str, centre: FloatArray) -> None:
        """The ±1σ ellipsoid of a body's base translation, centred on ``centre`` (in the
        body's base frame) at the estimate; its scale is set at every update."""
        path = f"/uncertainty/{name}/sigma"
        self._keep(path, self.server.scene.add_icosphere(
            path, radius=1.0, color=SIGMA_COLOR, subdivisions=2, opacity=SIGMA_OPACITY,
            scale=SIGMA_MIN_M, cast_shadow=False, receive_shadow=False,
        ))
        self.sigma_centres[name] = np.asarray(centre, dtype=float)

    def _add_object_ghost(self, name: str, obj: Any) -> None:
        """An uncertain object's translucent ghost at its estimate, and its ±1σ ellipsoid
        and label on top of it (above the centre of its outline, so that it is seen)."""
        scene = self.server.scene
        path = f"/uncertainty/{name}/estimate"
        self._keep(path, scene.add_frame(path, show_axes=False))
        centre = np.zeros(3)
        if obj is not None and obj.shapes:
            mesh: Any = trimesh.util.concatenate([s.to_trimesh() for s in obj.shapes])
            low, high = np.asarray(mesh.bounds, dtype=float)
            centre = np.array([*(0.5 * (low[:2] + high[:2])), high[2] + SIGMA_LIFT_M])
            self._keep(f"{path}/mesh", scene.add_mesh_simple(
                f"{path}/mesh", np.asarray(mesh.vertices, dtype=np.float32),
                np.asarray(mesh.faces, dtype=np.uint32), color=GHOST_COLOR,
                opacity=GHOST_OPACITY, cast_shadow=False, receive_shadow=False,
            ))
        self._keep(f"{path}/label", scene.add_label(
            f"{path}/label", ghost_label(name), position=centre
        ))
        self._add_sigma(name, centre)

    def _add_robot_ghost(self, name: str) -> None:
        """An uncertain robot's base marker (axes, labelled) at the estimated base, and the
        ±1σ ellipsoid of its base translation there."""
        scene = self.server.scene
        path = f"/uncertainty/{name}/estimate"
        self._keep(path, scene.add_frame(path, axes_length=0.2, axes_radius=0.006))
        self._keep(f"{path}/label", scene.add_label(f"{path}/label", ghost_label(name)))
        self._add_sigma(name, np.zeros(3))

    def _add_robot(self, name: str, model: str, robot: Any) -> None:
        if robot is None:
            return
        scene = self.server.scene
        links = {str(f.name) for f in robot.model.frames if f.type == pin.FrameType.BODY}
        for link in sorted(links):
            self._keep(f"/robots/{name}/{link}", scene.add_frame(
                f"/robots/{name}/{link}", show_axes=False
            ))
        if not self.meshes:
            return
        try:
            import yourdfpy

            urdf_path, info = resolve_robot_model(model, self.project_dir)
            urdf = yourdfpy.URDF.load(  # mesh paths confined to the project (studio.robots)
                io.StringIO(prepared_urdf(urdf_path, info)), build_scene_graph=True,
                load_meshes=True,
                filename_handler=partial(yourdfpy.filename_handler_magic, dir=urdf_path.parent),
            )
        except Exception:
            logger.exception("cannot load the meshes of robot %r", name)
            return
        if urdf.scene is None:
            return
        # only the links that carry a mesh are seen: the others need no pose updates
        drawn = self.drawn_links.setdefault(name, set())
        for geometry_name, mesh in urdf.scene.geometry.items():
            link = urdf.scene.graph.transforms.parents[geometry_name]
            if link not in links:
                continue
            drawn.add(link)
            placed = mesh.copy()
            placed.apply_transform(urdf.get_transform(geometry_name, link))
            path = f"/robots/{name}/{link}/{geometry_name}"
            self._keep(path, scene.add_mesh_trimesh(path, placed))
