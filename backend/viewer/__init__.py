"""The 3D view: the session's scene mirrored in viser (robots, objects, object frames,
VKCs, trails, desired poses, gizmos).

Modules, one job each:

* :mod:`~backend.viewer.mirror` — :class:`SceneMirror`: the mirror thread (live frames or
  a replayed recording), its share of the GIL, the camera;
* :mod:`~backend.viewer.nodes` — :class:`SceneNodes`: the viser nodes of every element,
  added and removed element by element;
* :mod:`~backend.viewer.drawings` — :class:`Drawings`: what each update sends from one
  snapshot (poses, beams, chains, trails, desired poses, labels);
* :mod:`~backend.viewer.drags` — gizmo drags into the session's command queue;
* :mod:`~backend.viewer.geometry`, :mod:`~backend.viewer.structure` — pure geometry and the
  scene's structure keys; :mod:`~backend.viewer.options` — the per-session view options.

The viewer runs no kinematics: link poses, beams, chain joints and desired points all come
from the engine's snapshot (:class:`studio.snapshot.EngineSnapshot`).
"""

from backend.viewer.drags import GizmoDrags, LatestPoseSender
from backend.viewer.geometry import (
    TRACE_POINTS,
    ChainDrawing,
    bounding_sphere,
    camera_for,
    chain_drawing,
    chain_label_groups,
    ghost_label,
    merged_labels,
    pose_of_handle,
    scene_tasks,
    trace_segments,
    wxyz_position,
)
from backend.viewer.mirror import SceneMirror
from backend.viewer.nodes import SIGMA_LIFT_M, SIGMA_MIN_M, SceneNodes
from backend.viewer.options import CAMERA_PRESETS, ViewerOptions, viewer_options
from backend.viewer.structure import structure_key
from studio.snapshot import beam_endpoints

__all__ = [
    "CAMERA_PRESETS", "SIGMA_LIFT_M", "SIGMA_MIN_M", "TRACE_POINTS", "ChainDrawing",
    "GizmoDrags", "LatestPoseSender", "SceneMirror", "SceneNodes", "ViewerOptions",
    "beam_endpoints", "bounding_sphere", "camera_for", "chain_drawing", "chain_label_groups",
    "ghost_label", "merged_labels", "pose_of_handle", "scene_tasks", "structure_key",
    "trace_segments", "viewer_options", "wxyz_position",
]
