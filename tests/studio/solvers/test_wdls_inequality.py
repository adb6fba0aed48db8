"""Tests of how the WDLS solver approximates inequality rows, and of its empty report."""

from __future__ import annotations

import numpy as np
from qp_helpers import random_level

from studio.solvers.levels import PriorityLevel
from studio.solvers.wdls import WDLSPrioritySolver

N = 7


def with_range(level: PriorityLevel, row: int, low: float, high: float) -> PriorityLevel:
    flags = np.zeros(level.dimension, dtype=bool)
    flags[row] = True
    ydot_min = np.zeros(level.dimension)
    ydot_max = np.zeros(level.dimension)
    ydot_min[row] = low
    ydot_max[row] = high
    return PriorityLevel(level.A, level.ydot, level.wy, flags, ydot_min, ydot_max)


def without_row(level: PriorityLevel, row: int, ydot: float | None) -> PriorityLevel:
    """The equality level WDLS should solve: the row off (None) or an equality to ``ydot``."""
    target = level.ydot.copy()
    wy = level.wy.copy()
    if ydot is None:
        wy[row] = 0.0
    else:
        target[row] = ydot
    return PriorityLevel(level.A, target, wy)


def test_an_output_inside_its_range_is_switched_off() -> None:
    rng = np.random.default_rng(0)
    level = random_level(rng, 3, N)
    lower = random_level(rng, 4, N)
    solver = WDLSPrioritySolver(damping=0.0)
    got = solver.solve([with_range(level, 1, -0.5, 0.5), lower])
    expected = solver.solve([without_row(level, 1, None), lower])
    np.testing.assert_allclose(got, expected, atol=1e-12)


def test_an_output_outside_its_range_is_brought_back_toward_the_nearest_bound() -> None:
    rng = np.random.default_rng(1)
    level = random_level(rng, 3, N)
    solver = WDLSPrioritySolver(damping=0.0)
    # below the range: ẏmin > 0, the row must increase at least by ẏmin → equality to ẏmin
    got = solver.solve([with_range(level, 2, 0.3, 0.8)])
    np.testing.assert_allclose(got, solver.solve([without_row(level, 2, 0.3)]), atol=1e-12)
    assert (level.A[2] @ got) == np.float64(0.3) or abs(level.A[2] @ got - 0.3) < 1e-9
    # above it (one-sided): ẏmax < 0 → equality to ẏmax
    got = solver.solve([with_range(level, 0, -np.inf, -0.2)])
    np.testing.assert_allclose(got, solver.solve([without_row(level, 0, -0.2)]), atol=1e-12)


def test_levels_without_inequalities_are_unchanged_and_the_report_is_empty() -> None:
    rng = np.random.default_rng(2)
    level = random_level(rng, 4, N)
    flagged = PriorityLevel(
        level.A, level.ydot, level.wy, np.zeros(4, dtype=bool), np.zeros(4), np.zeros(4)
    )
    solver = WDLSPrioritySolver()
    np.testing.assert_array_equal(solver.solve([flagged]), solver.solve([level]))
    assert solver.last_report.slacks == [] and solver.last_report.statuses == []
    assert solver.last_report.solver == "wdls"
