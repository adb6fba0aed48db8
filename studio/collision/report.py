"""The run report's ``collisions`` section and the per-pair columns of the time series.

:class:`CollisionStatistics` is fed once per tick by :mod:`studio.run` (outside the timed
tick) with what the tick's :class:`~studio.collision.constraints.DistanceConstraints`
measured. The section::

    {"pairs": {name: {"min_distance", "final_distance", "d_s", "d_i", "violations",
                      "inside_s"}},
     "min_distance", "min_pair", "violations", "queries_per_tick", "overflow_ticks",
     "failed_queries",
     "gave_way": {CC name: {"inside_s", "by_unit": {unit: {"max_error",
                                                           "rms_error_inside",
                                                           "rms_error_outside"}}}}}

``violations`` counts ticks where a pair was closer than its ``d_s`` by more than
:data:`VIOLATION_TOLERANCE`; ``inside_s`` is the time it spent inside ``d_i``. ``gave_way``
tells how far each active CC was from its setpoint while some pair was inside its ``d_i``
(when the distance constraints may have pushed it away) and how well it was followed the
rest of the time, per unit kind (``m``, ``rad``) as in the run report's tasks: with the
outputs ``O_u`` of unit ``u``, ``‖e_u‖ = √(Σ_{i∈O_u} e_i²)``, its maximum and its rms over
the ticks inside (outside); metres and radians are never summed. A CC whose outputs share
one unit also has the three figures at the top of its entry. A distance is exact while a
pair is within its ``d_i`` (plus the culling bound's slack); a pair that was never that
close reports the culling bound, a lower bound.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from studio.collision.constraints import DistanceConstraints
from studio.run_statistics import unit_kinds
from studio.spatial import FloatArray
from studio.tasks.constraint import ConstraintController

#: How far below ``d_s`` [m] a distance must be to count as a violation.
VIOLATION_TOLERANCE = 1e-3


class _ErrorSums:
    """One CC's squared error norms per unit kind, summed inside and outside ``d_i``."""

    def __init__(self, units: list[str]) -> None:
        self.kinds, self.matrix = unit_kinds(units)
        k = len(self.kinds)
        self.inside_sq: FloatArray = np.zeros(k)
        self.outside_sq: FloatArray = np.zeros(k)
        self.inside_max: FloatArray = np.zeros(k)
        self.inside_ticks = 0
        self.outside_ticks = 0

    def add(self, error: FloatArray, near: bool) -> None:
        squared = (error * error) @ self.matrix
        if near:
            self.inside_sq += squared
            np.maximum(self.inside_max, np.sqrt(squared), out=self.inside_max)
            self.inside_ticks += 1
        else:
            self.outside_sq += squared
            self.outside_ticks += 1

    def report(self, dt: float) -> dict[str, Any]:
        by_unit = {
            kind: {
                "max_error": float(self.inside_max[k]),
                "rms_error_inside": _rms(float(self.inside_sq[k]), self.inside_ticks),
                "rms_error_outside": _rms(float(self.outside_sq[k]), self.outside_ticks),
            }
            for k, kind in enumerate(self.kinds)
        }
        entry: dict[str, Any] = {"inside_s": self.inside_ticks * dt}
        if len(by_unit) == 1:
            (single,) = by_unit.values()
            entry.update(single)
        entry["by_unit"] = by_unit
        return entry


class CollisionStatistics:
    """Per-pair minimum, final distance and violations of a run (module docstring)."""

    def __init__(self, constraints: DistanceConstraints, ccs: list[ConstraintController],
                 dt: float) -> None:
        self.constraints = constraints
        self.ccs = ccs
        self.dt = dt
        count = len(constraints.pairs)
        self.minimum = np.full(count, np.inf)
        self.violations = np.zeros(count, dtype=np.int64)
        self.inside_ticks = np.zeros(count, dtype=np.int64)
        self.any_violation_ticks = 0
        self.ticks = 0
        self.errors = {cc.name: _ErrorSums(cc.output_units) for cc in ccs}
        self._d_s = np.array([p.d_s for p in constraints.pairs])
        self._d_i = np.array([p.d_i for p in constraints.pairs])

    def record(self) -> None:
        """Take the distances of the tick that just ran."""
        distance = self.constraints.pair_distance
        np.minimum(self.minimum, distance, out=self.minimum)
        below = distance < self._d_s - VIOLATION_TOLERANCE
        self.violations += below
        self.any_violation_ticks += bool(below.any())
        inside = distance < self._d_i
        self.inside_ticks += inside
        near = bool(inside.any())
        self.ticks += 1
        for cc in self.ccs:
            if cc.wy_global <= 0.0:
                continue
            self.errors[cc.name].add(cc.error, near)

    def series_header(self) -> list[str]:
        """Time-series columns: ``collision:<pair>:distance`` per pair."""
        return [f"collision:{p.name}:distance" for p in self.constraints.pairs]

    def series_row(self) -> list[float]:
        """This tick's distance per pair [m]."""
        return [float(d) for d in self.constraints.pair_distance]

    def report(self) -> dict[str, Any]:
        """The ``collisions`` section of the run report."""
        constraints = self.constraints
        pairs: dict[str, Any] = {}
        for index, pair in enumerate(constraints.pairs):
            pairs[pair.name] = {
                "min_distance": _number(self.minimum[index]),
                "final_distance": _number(constraints.pair_distance[index]),
                "d_s": pair.d_s,
                "d_i": pair.d_i,
                "priority": pair.priority,
                "violations": int(self.violations[index]),
                "inside_s": float(self.inside_ticks[index]) * self.dt,
            }
        if self.minimum.size:
            best = int(np.argmin(self.minimum))
            min_distance, min_pair = _number(self.minimum[best]), constraints.pairs[best].name
        else:
            min_distance, min_pair = None, None
        gave_way = {name: sums.report(self.dt) for name, sums in self.errors.items()}
        return {
            "pairs": pairs,
            "min_distance": min_distance,
            "min_pair": min_pair,
            "violations": self.any_violation_ticks,
            "queries_per_tick": constraints.queries / self.ticks if self.ticks else 0.0,
            "overflow_ticks": constraints.overflow_ticks,
            "failed_queries": constraints.failed_queries,
            "gave_way": gave_way,
        }


def _number(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _rms(sum_squared: float, ticks: int) -> float | None:
    return math.sqrt(sum_squared / ticks) if ticks else None
