"""The 3D view's drawing of the collision pairs: the closest points of every couple inside
its influence distance as a segment, coloured by its margin.

The margin ``(d − d_s)/(d_i − d_s)`` (from the engine's snapshot,
:class:`~studio.collision.constraints.ClosestPoints`) runs from 1 at the influence distance
(green) through yellow to 0 at the safety distance (red); closer than ``d_s`` stays red.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import viser

from studio.collision.constraints import ClosestPoints

#: The scene node of the segments.
NODE = "/collisions"


def margin_colour(margin: float) -> tuple[int, int, int]:
    """RGB of a margin: red at 0 (or below), yellow at 0.5, green at 1 (or above)."""
    m = min(max(margin, 0.0), 1.0)
    if m < 0.5:
        return 255, round(510 * m), 0
    return round(510 * (1.0 - m)), 255, 0


def segment_arrays(points: Sequence[ClosestPoints]) -> tuple[Any, Any]:
    """``(N, 2, 3)`` segment end points and ``(N, 2, 3)`` uint8 colours of the couples."""
    segments = np.zeros((len(points), 2, 3), dtype=np.float32)
    colours = np.zeros((len(points), 2, 3), dtype=np.uint8)
    for k, item in enumerate(points):
        segments[k, 0] = item.p1
        segments[k, 1] = item.p2
        colours[k, :] = margin_colour(item.margin)
    return segments, colours


class CollisionDrawing:
    """The segments node of one viser scene, redrawn from each snapshot."""

    def __init__(self) -> None:
        self._handle: Any = None
        self._count = -1

    def update(self, server: viser.ViserServer, points: Sequence[ClosestPoints]) -> None:
        """Draw ``points`` (hide the node when there are none)."""
        if not points:
            if self._handle is not None and self._count != 0:
                self._handle.visible = False
                self._count = 0
            return
        segments, colours = segment_arrays(points)
        if self._handle is None or self._count != len(points):
            self._handle = server.scene.add_line_segments(
                NODE, segments, colours, thickness=0.004
            )
        else:
            self._handle.points = segments
            self._handle.colors = colours
            self._handle.visible = True
        self._count = len(points)

    @property
    def count(self) -> int:
        """Segments drawn now (0: none, −1: nothing drawn yet)."""
        return self._count

    @property
    def handle(self) -> Any:
        """The viser handle of the segments (None before the first couple came close)."""
        return self._handle

    def reset(self) -> None:
        """Forget the node (the scene was rebuilt)."""
        self._handle = None
        self._count = -1
