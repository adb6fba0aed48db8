"""Joint weights ``Wq`` per robot and per joint, and joint locking.

Every priority solver minimises, among the joint velocities that serve the levels equally
well, the weighted norm ``q̇ᵀ Wq q̇`` with ``Wq = diag(wq)``: a joint with a larger weight is
*more expensive* and moves less (a cost weight, as in the manual's Robot → Scene ``Wq``). The
weights are per joint of the scene's stacked joint vector, set per robot (one value for all
its joints or one per joint by name) and may change live between two ticks.

A *locked* joint is the limit ``wq → ∞``: it does not move at all. How the solvers get it:

- a solver without joint-velocity bounds (WDLS) receives ``wq = inf`` for that joint, which
  it resolves exactly (the column drops out of every level, ``q̇ = 0``);
- a solver with bounds (the QP solvers) receives a finite weight (1) and the hard bound
  ``0 ≤ q̇ ≤ 0`` intersected into its joint-velocity bounds.

Either way the locked joint's velocity is 0 and the other joints take over its share.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from studio.solvers.levels import FloatArray

__all__ = ["JointWeights"]


class JointWeights:
    """The diagonal of ``Wq`` over the scene's stacked joints, and the locked joints.

    Args:
        robot_joints: per robot (in stacking order) the names of its joints.

    Attributes:
        values: (n,) the weights as set (finite, > 0; locked joints keep theirs).
        locked: (n,) which joints are locked.
    """

    def __init__(self, robot_joints: Mapping[str, Sequence[str]]) -> None:
        self._columns: dict[str, dict[str, int]] = {}
        column = 0
        for robot, joints in robot_joints.items():
            self._columns[robot] = {joint: column + k for k, joint in enumerate(joints)}
            column += len(joints)
        self.n = column
        self.values: FloatArray = np.ones(column)
        self.locked: NDArray[np.bool_] = np.zeros(column, dtype=bool)
        self._finite: FloatArray = np.ones(column)  # values with the locked joints at 1
        self._infinite: FloatArray = np.ones(column)  # values with the locked joints at inf
        self.any_locked = False

    # ----------------------------------------------------------------------------- edits
    def set_robot(
        self,
        robot: str,
        weights: float | Sequence[float] | Mapping[str, float] | None = None,
        locked: Sequence[str] | None = None,
    ) -> None:
        """Set one robot's weights and/or its locked joints (all checked before any change).

        Args:
            robot: the robot's name.
            weights: one weight for all its joints, one per joint in order, or
                ``{joint: weight}`` for some of them (the others keep theirs); each finite
                and > 0. None: unchanged.
            locked: the names of its joints to lock (all others are unlocked). None:
                unchanged.

        Raises:
            ValueError: an unknown robot or joint, a wrong count, or a weight that is not
                finite and > 0 (the message names it).
        """
        columns = self._columns.get(robot)
        if columns is None:
            known = ", ".join(self._columns) or "none"
            raise ValueError(f"unknown robot {robot!r} (robots: {known})")
        new_values = self.values.copy()
        if weights is not None:
            for joint, value in self._pairs(robot, columns, weights):
                if not (math.isfinite(value) and value > 0.0):
                    raise ValueError(
                        f"robot {robot!r}: joint weight of {joint!r} must be finite and > 0 "
                        f"(lock a joint instead of an infinite weight), got {value}"
                    )
                new_values[columns[joint]] = value
        new_locked = self.locked.copy()
        if locked is not None:
            unknown = [joint for joint in locked if joint not in columns]
            if unknown:
                raise ValueError(
                    f"robot {robot!r}: cannot lock unknown joint(s) {', '.join(unknown)} "
                    f"(joints: {', '.join(columns)})"
                )
            for joint, column in columns.items():
                new_locked[column] = joint in locked
        self.values = new_values
        self.locked = new_locked
        self._refresh()

    @staticmethod
    def _pairs(
        robot: str,
        columns: Mapping[str, int],
        weights: float | Sequence[float] | Mapping[str, float],
    ) -> list[tuple[str, float]]:
        names = list(columns)
        if isinstance(weights, Mapping):
            unknown = [joint for joint in weights if joint not in columns]
            if unknown:
                raise ValueError(
                    f"robot {robot!r}: joint weights for unknown joint(s) "
                    f"{', '.join(unknown)} (joints: {', '.join(names)})"
                )
            return [(joint, float(value)) for joint, value in weights.items()]
        if isinstance(weights, int | float):
            return [(joint, float(weights)) for joint in names]
        values = [float(v) for v in weights]
        if len(values) != len(names):
            raise ValueError(
                f"robot {robot!r}: joint weights need 1 or {len(names)} values "
                f"({', '.join(names)}), got {len(values)}"
            )
        return list(zip(names, values, strict=True))

    def _refresh(self) -> None:
        self._finite = np.where(self.locked, 1.0, self.values)
        self._infinite = np.where(self.locked, math.inf, self.values)
        self.any_locked = bool(self.locked.any())

    # ------------------------------------------------------------------------------ reads
    def robot_weights(self, robot: str) -> dict[str, float]:
        """``{joint: weight}`` of one robot (locked joints keep their finite weight)."""
        return {joint: float(self.values[c]) for joint, c in self._columns[robot].items()}

    def robot_locked(self, robot: str) -> list[str]:
        """The locked joints of one robot, in joint order."""
        return [joint for joint, c in self._columns[robot].items() if self.locked[c]]

    def for_solver(self, supports_bounds: bool) -> FloatArray:
        """The ``wq`` a solver receives: ``inf`` at locked joints for a solver without
        bounds (WDLS resolves it exactly), the finite weights for one with bounds (which
        gets the lock as a bound from :meth:`lock_bounds`). Read-only; do not modify."""
        return self._finite if supports_bounds else self._infinite

    def lock_bounds(self, lower: FloatArray, upper: FloatArray) -> None:
        """Intersect the hard bound ``0 ≤ q̇ ≤ 0`` of the locked joints into ``lower`` and
        ``upper`` [rad/s or m/s] in place (nothing to do without locked joints)."""
        if self.any_locked:
            lower[self.locked] = 0.0
            upper[self.locked] = 0.0
