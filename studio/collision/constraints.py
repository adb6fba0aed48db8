"""Distance constraints: each collision pair as velocity-damper inequality rows of a level.

For a couple of convex pieces at distance ``d`` (closest points ``p1`` on piece 1, ``p2`` on
piece 2, unit normal ``n`` from piece 1 to piece 2, so ``p2 − p1 = d n`` when apart) the
distance changes at ``ḋ = nᵀ (v(p2) − v(p1))``. A point ``p`` of a link with the world
Jacobian ``J = [Jv; Jω]`` of its joint (pinocchio ``WORLD``: ``v`` the velocity of the body
point at the world origin) moves at ``v(p) = (Jv − [p]× Jω) q̇``, so

    ḋ = J_d q̇ + nᵀ v_o,    J_d = nᵀ Jv2 + (p2 × n)ᵀ Jω2 − nᵀ Jv1 − (p1 × n)ᵀ Jω1

(a side that is an object has no Jacobian; ``v_o`` is the known velocity of a moving
object's piece 2). The velocity damper asks

    J_d q̇ ≥ −ξ (d − d_s)/(d_i − d_s) − nᵀ v_o          while d < d_i

so the distance may shrink at ``ξ`` at the influence distance ``d_i`` and not at all at the
safety distance ``d_s`` (in discrete time, ``d − d_s`` shrinks at most by the factor
``1 − dt ξ/(d_i − d_s)`` per tick). Outside ``d_i`` the row is switched off (``wy = 0``).

The tick: the pieces in use get their world poses; a bounding-sphere bound
``‖c1 − c2‖ − r1 − r2`` (a lower bound of ``d``) culls every couple that cannot be inside
its ``d_i`` (a few NumPy calls for all couples); only the rest get an exact coal query
(one preallocated ``ComputeDistance`` functor, request and result per couple). Each
priority has a fixed number of rows (``max_rows``, at most the couples it has); when more
couples are inside ``d_i`` the closest ones get the rows and ``overflow_ticks`` counts it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from studio.collision.geometry import GeometryPiece, SceneGeometry
from studio.collision.pairs import CollisionPair, expand_pair
from studio.scene.motion import MovingObject
from studio.scene.scene import Scene
from studio.solvers.levels import PriorityLevel
from studio.spatial import FloatArray

#: Rows per priority level given to the couples inside their influence distance.
DEFAULT_MAX_ROWS = 8


@dataclass(frozen=True)
class ClosestPoints:
    """A couple inside its influence distance, for drawing: its pair, the closest points in
    the world [m], the distance [m] and the margin ``(d − d_s)/(d_i − d_s)`` (0 at the
    safety distance, 1 at the influence distance, < 0 closer than ``d_s``)."""

    pair: str
    p1: FloatArray
    p2: FloatArray
    distance: float
    margin: float


@dataclass(eq=False)
class PieceCouple:
    """One exact query: a couple of pieces of a declared pair, with its coal functor."""

    pair_index: int
    piece1: GeometryPiece
    piece2: GeometryPiece
    functor: Any
    request: Any
    result: Any


@dataclass(eq=False)
class _RowBlock:
    """The rows of one priority level given to collision couples (views into the level)."""

    priority: int
    couples: list[int]
    A: FloatArray
    wy: FloatArray
    ydot_min: FloatArray
    ydot_max: FloatArray
    #: couple index held by each row last tick (−1: free)
    holder: list[int]


class DistanceConstraints:
    """The collision pairs of an application as inequality rows (module docstring).

    Attributes:
        pairs: the declared pairs.
        max_rows: rows per priority level (at most that level's couples).
        couples: the exact queries after :meth:`configure`.
        pair_distance: per declared pair, its smallest distance this tick [m] (exact when
            ``pair_exact``, else the culling bound, which is larger than ``d_i``).
        closest: the couples inside their ``d_i`` this tick:
            ``(pair index, p1, p2, d)`` with the closest points in the world [m].
        overflow_ticks: ticks with more couples inside ``d_i`` than rows.
        queries: exact queries made so far.
        failed_queries: exact queries that returned NaN (the row stays off).
    """

    def __init__(self) -> None:
        self.pairs: list[CollisionPair] = []
        self.max_rows = DEFAULT_MAX_ROWS
        self.geometry: SceneGeometry | None = None
        self.couples: list[PieceCouple] = []
        self.pair_distance: FloatArray = np.zeros(0)
        self.pair_exact: list[bool] = []
        self.closest: list[tuple[int, FloatArray, FloatArray, float]] = []
        self.overflow_ticks = 0
        self.queries = 0
        #: exact queries that returned NaN (their rows stay off that tick)
        self.failed_queries = 0
        self._blocks: dict[int, _RowBlock] = {}
        self._moving: dict[str, MovingObject] = {}

    # ------------------------------------------------------------------------ configuration
    def add_pair(self, pair: CollisionPair) -> None:
        """Declare a pair (checked against the scene at :meth:`configure`)."""
        pair.check()
        if any(p.name == pair.name for p in self.pairs):
            raise ValueError(f"duplicate collision pair {pair.name!r}")
        self.pairs.append(pair)

    def configure(self, scene: Scene, project_dir: Path | None = None) -> None:
        """Load the geometry and expand the pairs into couples (ValueError when invalid)."""
        self._blocks = {}
        self.couples = []
        if not self.pairs:
            self.geometry = None
            return
        geometry = SceneGeometry(scene, project_dir)
        self.geometry = geometry
        for index, pair in enumerate(self.pairs):
            for piece1, piece2 in expand_pair(pair, geometry):
                request = coal.DistanceRequest()
                request.enable_signed_distance = True
                request.gjk_tolerance = 1e-10
                self.couples.append(
                    PieceCouple(
                        index, piece1, piece2, coal.ComputeDistance(piece1.shape, piece2.shape),
                        request, coal.DistanceResult(),
                    )
                )
        used: dict[int, GeometryPiece] = {}
        for couple in self.couples:
            used.setdefault(id(couple.piece1), couple.piece1)
            used.setdefault(id(couple.piece2), couple.piece2)
        self._used = list(used.values())
        position = {id(p): i for i, p in enumerate(self._used)}
        self._i1 = np.array([position[id(c.piece1)] for c in self.couples], dtype=np.intp)
        self._i2 = np.array([position[id(c.piece2)] for c in self.couples], dtype=np.intp)
        self._centers = np.zeros((len(self._used), 3))
        radii = np.array([p.radius for p in self._used])
        self._reach = radii[self._i1] + radii[self._i2]
        self._d_i = np.array([self.pairs[c.pair_index].d_i for c in self.couples])
        m = len(self.couples)
        self._c1 = np.zeros((m, 3))
        self._c2 = np.zeros((m, 3))
        self._bound = np.zeros(m)
        self.couple_distance = np.zeros(m)
        self.pair_distance = np.full(len(self.pairs), np.inf)
        self.pair_exact = [False] * len(self.pairs)
        # the couples are made pair by pair: each pair's couples are one contiguous run
        pair_of = [c.pair_index for c in self.couples]
        self._pair_starts = np.array([pair_of.index(i) for i in range(len(self.pairs))],
                                     dtype=np.intp)
        self._n = scene.n_joints
        self._scene = scene
        self._row = np.zeros(self._n)

    def priorities(self) -> set[int]:
        """The priorities of the declared pairs."""
        return {pair.priority for pair in self.pairs}

    def rows_at(self, priority: int) -> int:
        """Rows the couples of ``priority`` take in its level (0: none)."""
        count = sum(1 for c in self.couples if self.pairs[c.pair_index].priority == priority)
        return min(count, self.max_rows)

    def bind(self, priority: int, level: PriorityLevel, rows: slice) -> list[str]:
        """Take ``rows`` of ``level`` (inequality rows, off until a couple is inside its
        ``d_i``); returns their labels for the solver's slack reports."""
        assert level.inequality is not None
        assert level.ydot_min is not None and level.ydot_max is not None
        level.inequality[rows] = True
        level.wy[rows] = 0.0
        level.A[rows] = 0.0
        level.ydot_min[rows] = -np.inf
        level.ydot_max[rows] = np.inf
        count = rows.stop - rows.start
        self._blocks[priority] = _RowBlock(
            priority,
            [i for i, c in enumerate(self.couples)
             if self.pairs[c.pair_index].priority == priority],
            level.A[rows], level.wy[rows], level.ydot_min[rows], level.ydot_max[rows],
            [-1] * count,
        )
        return [f"collisions(priority {priority}).row{k}" for k in range(count)]

    def set_moving_objects(self, moving: list[MovingObject]) -> None:
        """The objects with a known motion (their velocity enters the bounds)."""
        self._moving = {m.obj.name: m for m in moving}

    def closest_points(self) -> list[ClosestPoints]:
        """Copies of this tick's couples inside their ``d_i`` (see :class:`ClosestPoints`)."""
        points = []
        for pair_index, p1, p2, d in self.closest:
            pair = self.pairs[pair_index]
            points.append(ClosestPoints(pair.name, p1.copy(), p2.copy(), d,
                                        (d - pair.d_s) / (pair.d_i - pair.d_s)))
        return points

    def distances(self) -> dict[str, float | None]:
        """Per declared pair its distance this tick [m]; None where only the culling bound
        is known (the pair is farther than its ``d_i``) or before the first tick."""
        return {
            pair.name: float(self.pair_distance[i])
            if i < len(self.pair_exact) and self.pair_exact[i] else None
            for i, pair in enumerate(self.pairs)
        }

    @property
    def active(self) -> bool:
        """Whether there are couples to check (after :meth:`configure`)."""
        return bool(self.couples)

    # --------------------------------------------------------------------------- control tick
    def update(self) -> None:
        """Distances of this tick and the rows of every bound level (after the scene's
        kinematics and the moves of the moving objects)."""
        geometry = self.geometry
        if geometry is None:
            return
        geometry.update(self._used)
        centers = self._centers
        for index, piece in enumerate(self._used):
            centers[index] = piece.T_world_piece.act(piece.center)
        # cheap bound: ‖c1 − c2‖ − r1 − r2 ≤ d
        np.take(centers, self._i1, axis=0, out=self._c1)
        np.take(centers, self._i2, axis=0, out=self._c2)
        np.subtract(self._c1, self._c2, out=self._c1)
        np.multiply(self._c1, self._c1, out=self._c1)
        np.sqrt(self._c1.sum(axis=1), out=self._bound)
        np.subtract(self._bound, self._reach, out=self._bound)
        distance = self.couple_distance
        distance[:] = self._bound
        exact = [False] * len(self.pairs)
        inside: list[int] = []
        couples = self.couples
        candidates: list[int] = np.flatnonzero(self._bound < self._d_i).tolist()
        self.queries += len(candidates)
        for index in candidates:
            couple = couples[index]
            couple.result.clear()  # (a result keeps the smallest distance it has seen)
            d = float(
                couple.functor(
                    couple.piece1.T_world_piece, couple.piece2.T_world_piece,
                    couple.request, couple.result,
                )
            )
            if d != d:  # NaN: a failed query (never seen) switches the row off
                self.failed_queries += 1
                distance[index] = np.inf
                continue
            distance[index] = d
            exact[couple.pair_index] = True
            if d < self._d_i[index]:
                inside.append(index)
        np.minimum.reduceat(distance, self._pair_starts, out=self.pair_distance)
        self.pair_exact = exact
        self.closest = []
        inside_set = set(inside)
        overflow = False
        for block in self._blocks.values():
            mine = [i for i in block.couples if i in inside_set]
            if len(mine) > len(block.holder):
                overflow = True
                mine = sorted(mine, key=lambda i: distance[i])[: len(block.holder)]
            self._fill_block(block, mine)
        self.overflow_ticks += overflow

    def _fill_block(self, block: _RowBlock, mine: list[int]) -> None:
        """Write the rows of one level: couples that held a row keep it (a stable active
        set for the solvers' shortcut), the others take free rows."""
        holder = block.holder
        kept = set(mine)
        for row, index in enumerate(holder):
            if index not in kept:
                holder[row] = -1
        placed = set(holder)
        for index in mine:
            if index not in placed:
                holder[holder.index(-1)] = index
        for row, index in enumerate(holder):
            if index >= 0:
                self._write_row(index, block, row)
            elif block.wy[row] != 0.0:  # (a row freed now; free rows stay cleared)
                block.wy[row] = 0.0
                block.A[row] = 0.0
                block.ydot_min[row] = -np.inf

    def _write_row(self, index: int, block: _RowBlock, row: int) -> None:
        couple = self.couples[index]
        pair = self.pairs[couple.pair_index]
        result = couple.result
        d = float(self.couple_distance[index])
        p1 = np.asarray(result.getNearestPoint1())
        p2 = np.asarray(result.getNearestPoint2())
        normal = np.asarray(result.normal)
        self.distance_jacobian(index, block.A[row])
        bound = -pair.xi * (d - pair.d_s) / (pair.d_i - pair.d_s)
        moving = self._moving.get(couple.piece2.body)
        if moving is not None:
            bound -= float(normal @ moving.velocity)
        block.ydot_min[row] = bound
        block.wy[row] = 1.0
        self.closest.append((couple.pair_index, p1, p2, d))

    def distance_jacobian(self, index: int, out: FloatArray) -> FloatArray:
        """``J_d`` (n,) of couple ``index`` from its last exact query, written into ``out``."""
        couple = self.couples[index]
        result = couple.result
        normal = np.asarray(result.normal)
        out[:] = 0.0
        self.add_point_jacobian(
            couple.piece2, np.asarray(result.getNearestPoint2()), normal, 1.0, out
        )
        self.add_point_jacobian(
            couple.piece1, np.asarray(result.getNearestPoint1()), normal, -1.0, out
        )
        return out

    def add_point_jacobian(
        self, piece: GeometryPiece, point: FloatArray, normal: FloatArray, sign: float,
        out: FloatArray,
    ) -> None:
        """``out += sign · nᵀ J(point)`` for a point of ``piece`` (nothing on an object or a
        robot's base): ``nᵀ Jv + (p × n)ᵀ Jω`` with the ``WORLD`` Jacobian of its joint."""
        if not piece.on_robot_joint:
            return
        robot = self._scene.robots[piece.body]
        J = pin.getJointJacobian(robot.model, robot.data, piece.joint, pin.WORLD)
        columns = self._scene.joint_columns(piece.body)
        contribution = normal.dot(J[:3]) + np.cross(point, normal).dot(J[3:])
        if sign > 0:
            out[columns] += contribution
        else:
            out[columns] -= contribution
