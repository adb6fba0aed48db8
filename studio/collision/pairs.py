"""Collision pairs: which pieces of geometry keep a distance, and how.

A project declares :class:`CollisionPair` s: a robot link (or the whole robot) against an
object (or one of its links), another robot (or a link of it), or the robot itself. Each
pair has a safety distance ``d_s`` it must keep, an influence distance ``d_i > d_s`` inside
which its constraint is switched on, the approach speed ``xi`` [m/s] allowed at ``d_i``,
and a priority (its rows go into that priority level of the solver).

:func:`expand_pair` turns a declared pair into the pairs of convex pieces that are actually
queried: every piece of side 1 against every piece of side 2; for a self pair each
unordered couple of links once, without a link against itself, without *adjacent* links
(one's joint the other's or its parent's: they touch at their joint by design) and without
the couples of the pair's allow-list.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pinocchio as pin

from studio.collision.geometry import GeometryPiece, SceneGeometry


@dataclass
class CollisionPair:
    """A declared collision pair (see the module docstring).

    Attributes:
        name: the pair's name in reports (``hand_box``).
        body1: a robot; ``link1`` one of its links, None: all of them.
        body2: an object, another robot or ``body1`` again (self-collision); ``link2`` one
            of its links (an object's is ``base``), None: all.
        d_s: safety distance [m] (≥ 0).
        d_i: influence distance [m] (> d_s).
        priority: the priority level of the pair's rows (1 = highest).
        xi: approach speed allowed at ``d_i`` [m/s] (> 0).
        allow: self pairs: link couples that may come closer (not constrained).
    """

    name: str
    body1: str
    body2: str
    link1: str | None = None
    link2: str | None = None
    d_s: float = 0.03
    d_i: float = 0.10
    priority: int = 1
    xi: float = 0.5
    allow: list[tuple[str, str]] = field(default_factory=list)

    @property
    def is_self(self) -> bool:
        """Whether the pair is a robot against itself."""
        return self.body1 == self.body2

    def check(self) -> None:
        """Raise ValueError on distances or gains out of range."""
        if not (math.isfinite(self.d_s) and self.d_s >= 0.0):
            raise ValueError(f"collision pair {self.name!r}: d_s must be ≥ 0, got {self.d_s}")
        if not (math.isfinite(self.d_i) and self.d_i > self.d_s):
            raise ValueError(
                f"collision pair {self.name!r}: d_i must be greater than d_s = {self.d_s}, "
                f"got {self.d_i}"
            )
        if not (math.isfinite(self.xi) and self.xi > 0.0):
            raise ValueError(f"collision pair {self.name!r}: xi must be > 0, got {self.xi}")
        if self.priority < 1:
            raise ValueError(
                f"collision pair {self.name!r}: priority must be ≥ 1, got {self.priority}"
            )


def expand_pair(
    pair: CollisionPair, geometry: SceneGeometry
) -> list[tuple[GeometryPiece, GeometryPiece]]:
    """The couples of pieces a declared pair queries (see the module docstring).

    Raises:
        ValueError: an unknown body or link, a first body that is not a robot, a link
            without collision geometry, or a pair that leaves nothing to query.
    """
    pair.check()
    scene = geometry.scene
    if pair.body1 not in scene.robots:
        known = ", ".join(scene.robots) or "none"
        raise ValueError(
            f"collision pair {pair.name!r}: body1 {pair.body1!r} must be a robot (robots: "
            f"{known})"
        )
    if not geometry.has_body(pair.body2):
        known = ", ".join([*scene.robots, *scene.objects])
        raise ValueError(
            f"collision pair {pair.name!r}: unknown body2 {pair.body2!r} (robots and objects: "
            f"{known})"
        )
    side1 = _side(pair, geometry, pair.body1, pair.link1)
    side2 = _side(pair, geometry, pair.body2, pair.link2)
    allowed = {frozenset(couple) for couple in pair.allow}
    couples: list[tuple[GeometryPiece, GeometryPiece]] = []
    seen: set[frozenset[int]] = set()
    model = scene.robots[pair.body1].model if pair.is_self else None
    for piece1 in side1:
        for piece2 in side2:
            if model is not None:
                key = frozenset((id(piece1), id(piece2)))
                if (
                    piece1.link == piece2.link
                    or key in seen
                    or frozenset((piece1.link, piece2.link)) in allowed
                    or adjacent(model, piece1.joint, piece2.joint)
                ):
                    continue
                seen.add(key)
            couples.append((piece1, piece2))
    if not couples:
        raise ValueError(
            f"collision pair {pair.name!r}: nothing to check (every couple of links is "
            "adjacent or allowed)"
        )
    return couples


def adjacent(model: pin.Model, joint1: int, joint2: int) -> bool:
    """Whether two links of one robot are adjacent: on the same joint, or one's joint is
    the parent of the other's."""
    if joint1 == joint2:
        return True
    return bool(model.parents[joint1] == joint2 or model.parents[joint2] == joint1)


def _side(
    pair: CollisionPair, geometry: SceneGeometry, body: str, link: str | None
) -> list[GeometryPiece]:
    pieces = geometry.pieces_of(body, link)
    if not pieces:
        links = ", ".join(geometry.links(body)) or "none"
        what = f"link {link!r} of {body!r}" if link is not None else f"{body!r}"
        raise ValueError(
            f"collision pair {pair.name!r}: {what} has no collision geometry (links with "
            f"geometry: {links})"
        )
    return pieces
