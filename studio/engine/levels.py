"""The priority levels of an application: CCs of the same priority stacked in the order
they were added, each CC's rows written straight into its level's buffers.

The buffers are allocated when the levels are laid out (at ``configure()`` and after an
edit that changes the CCs), never in the tick: a :class:`LevelSlot` holds the views of one
CC's rows. A re-layout keeps the :class:`~studio.solvers.levels.PriorityLevel` objects of
the levels whose CCs did not change (same CC objects, same order), so a solver's structure
for them stays valid.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from studio.collision.constraints import DistanceConstraints
from studio.solvers.levels import PriorityLevel
from studio.spatial import FloatArray
from studio.tasks.constraint import ConstraintController


@dataclass(slots=True)
class LevelSlot:
    """Where one CC's rows live in its priority level's buffers (views, made once)."""

    cc: ConstraintController
    level: int
    rows: slice
    A: FloatArray
    ydot: FloatArray
    wy: FloatArray
    #: views of the level's inequality bounds (None: the CC has no range outputs)
    ydot_min: FloatArray | None = None
    ydot_max: FloatArray | None = None
    #: ``B = Cf Hu`` needs refreshing each tick (the CC's VKC touches uncertain objects)
    uncertain: bool = False


@dataclass
class LevelLayout:
    """The levels (highest priority first), their priorities, slots and row labels."""

    levels: list[PriorityLevel] = field(default_factory=list)
    priorities: list[int] = field(default_factory=list)
    slots: list[LevelSlot] = field(default_factory=list)
    #: per level, per row: ``CC.output`` (to name what gave way in slack reports)
    row_labels: list[list[str]] = field(default_factory=list)
    #: per level, the CCs stacked in it (to reuse unchanged levels)
    members: list[tuple[ConstraintController, ...]] = field(default_factory=list)


def _new_level(members: tuple[ConstraintController, ...], n: int, extra: int) -> PriorityLevel:
    m = sum(cc.dimension for cc in members) + extra
    level = PriorityLevel(np.zeros((m, n)), np.zeros(m), np.zeros(m))
    if any(cc.has_ranges for cc in members) or extra:
        # only levels with range outputs carry inequality rows (WDLS fast path)
        level.inequality = np.zeros(m, dtype=bool)
        level.ydot_min = np.full(m, -np.inf)
        level.ydot_max = np.full(m, np.inf)
    return level


def _slots(level: PriorityLevel, index: int,
           members: tuple[ConstraintController, ...]) -> list[LevelSlot]:
    slots: list[LevelSlot] = []
    row = 0
    for cc in members:
        rows = slice(row, row + cc.dimension)
        slot = LevelSlot(cc, index, rows, level.A[rows], level.ydot[rows], level.wy[rows])
        if cc.has_ranges:
            assert level.inequality is not None
            assert level.ydot_min is not None and level.ydot_max is not None
            level.inequality[rows] = cc.is_range
            slot.ydot_min = level.ydot_min[rows]
            slot.ydot_max = level.ydot_max[rows]
        slots.append(slot)
        row += cc.dimension
    return slots


def layout_levels(
    ccs: Iterable[ConstraintController], n: int, previous: LevelLayout | None = None,
    collisions: DistanceConstraints | None = None,
) -> LevelLayout:
    """Lay out the priority levels of ``ccs`` for ``n`` stacked joints, each level's
    collision rows (``collisions``) after its CCs' rows; levels of ``previous`` with the
    same CCs (and ``n``, and no collision rows) are kept as they are."""
    ccs = list(ccs)
    reuse: dict[tuple[int, ...], PriorityLevel] = {}
    if previous is not None:
        for members, level in zip(previous.members, previous.levels, strict=True):
            if level.A.shape[1] == n and level.dimension == sum(c.dimension for c in members):
                reuse[tuple(id(cc) for cc in members)] = level
    priorities = {cc.priority for cc in ccs}
    if collisions is not None:
        priorities |= collisions.priorities()
    layout = LevelLayout()
    for index, priority in enumerate(sorted(priorities)):
        members = tuple(cc for cc in ccs if cc.priority == priority)
        extra = collisions.rows_at(priority) if collisions is not None else 0
        level = (None if extra else reuse.get(tuple(id(cc) for cc in members))) or (
            _new_level(members, n, extra))
        layout.levels.append(level)
        layout.priorities.append(priority)
        layout.members.append(members)
        layout.slots.extend(_slots(level, index, members))
        labels = [f"{cc.name}.{output}" for cc in members for output in cc.output_names]
        if extra and collisions is not None:
            m_ccs = level.dimension - extra
            labels += collisions.bind(priority, level, slice(m_ccs, level.dimension))
        layout.row_labels.append(labels)
    return layout
