"""Gizmo drags in the 3D view become edits in the session's command queue (the path REST
edits take). viser runs the callbacks in its thread pool; a drag sends at most one command
at a time and always the latest pose, and the mirror leaves a gizmo alone while it is being
dragged (:meth:`GizmoDrags.dragging`)."""

from __future__ import annotations

import logging
import threading
import time
from concurrent.futures import Future
from typing import Any

from backend.edits import set_body_pose, set_frame_world_pose
from backend.session import Session
from backend.viewer.geometry import pose_of_handle
from studio.project.schema import Pose
from studio.spatial import xyz_rpy_from_pose

logger = logging.getLogger(__name__)

#: how long [s] after a drag's last pose the mirror does not move the gizmo itself
DRAG_HOLD_S = 0.5


class LatestPoseSender:
    """Sends drag poses as commands, one in flight at a time, always the newest."""

    def __init__(self, session: Session) -> None:
        self._session = session
        self._lock = threading.Lock()
        self._pending: tuple[str, Any] | None = None
        self._in_flight: Future[Any] | None = None

    def send(self, name: str, action: Any) -> None:
        """Send ``action`` now, or after the command in flight (replacing a pending one)."""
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


class GizmoDrags:
    """The gizmos' callbacks: an object's drag moves its base, a frame's its offset."""

    def __init__(self, session: Session) -> None:
        self._sender = LatestPoseSender(session)
        self._until: dict[str, float] = {}

    def dragging(self, gizmo_name: str) -> bool:
        """Whether the gizmo was dragged within the last :data:`DRAG_HOLD_S`."""
        return self._until.get(gizmo_name, 0.0) > time.monotonic()

    def _note(self, gizmo_name: str) -> None:
        self._until[gizmo_name] = time.monotonic() + DRAG_HOLD_S

    def object_dragged(self, name: str, gizmo_name: str, event: Any) -> None:
        """viser's callback of an object's gizmo: move the object's base there."""
        self._note(gizmo_name)
        target = event.target
        xyz, rpy = xyz_rpy_from_pose(pose_of_handle(target.wxyz, target.position))
        self._sender.send(f"viewer: move {name}", set_body_pose(name, Pose(xyz=xyz, rpy=rpy)))

    def frame_dragged(self, name: str, gizmo_name: str, event: Any) -> None:
        """viser's callback of an object frame's gizmo: place the frame there."""
        self._note(gizmo_name)
        target = event.target
        T_world = pose_of_handle(target.wxyz, target.position)
        self._sender.send(f"viewer: move frame {name}", set_frame_world_pose(name, T_world))
