"""The collision pairs of the running project: ``GET /api/collisions``.

The studio's collisions workspace reads from here which links of every robot and object
have collision geometry (to pick the two sides of a new pair) and, polled while the
project runs, the current distance of every pair (for its plot).
"""

from __future__ import annotations

import threading
from typing import Any

from fastapi import APIRouter
from pydantic import BaseModel

from backend.errors import ERROR_RESPONSES
from backend.routes import SessionDep
from studio.collision.geometry import SceneGeometry

router = APIRouter(prefix="/api", responses=ERROR_RESPONSES)


class PairDistance(BaseModel):
    """One pair: its distances [m] and the current distance (None: beyond ``d_i``)."""

    name: str
    d_s: float
    d_i: float
    priority: int
    distance: float | None


class CollisionsState(BaseModel):
    """The pairs of the running application and the links with collision geometry."""

    time: float
    pairs: list[PairDistance]
    links: dict[str, list[str]]


_links_lock = threading.Lock()
_links_cache: dict[int, tuple[Any, dict[str, list[str]]]] = {}


def _links(app: Any) -> dict[str, list[str]]:
    """Links with geometry per body of ``app`` (built once per application)."""
    with _links_lock:
        cached = _links_cache.get(id(app))
        if cached is not None and cached[0] is app:
            return cached[1]
        geometry = app.collisions.geometry or SceneGeometry(app.scene, app.project_dir)
        bodies = [*app.scene.robots, *app.scene.objects]
        links = {body: geometry.links(body) for body in bodies}
        _links_cache.clear()
        _links_cache[id(app)] = (app, links)
        return links


@router.get("/collisions", tags=["collisions"], summary="Collision pairs and distances")
async def collisions(session: SessionDep) -> CollisionsState:
    """The running project's collision pairs with their current distances, and the links
    that have collision geometry (docs/collisions.md)."""
    app = session.runner.app
    snapshot = session.frame.snapshot
    pairs = [
        PairDistance(name=p.name, d_s=p.d_s, d_i=p.d_i, priority=p.priority,
                     distance=snapshot.collision_distances.get(p.name))
        for p in app.collisions.pairs
    ]
    return CollisionsState(time=snapshot.time, pairs=pairs, links=_links(app))
