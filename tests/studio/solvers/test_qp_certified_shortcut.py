"""The certified shortcut of the QP solvers: the previous tick's active set, verified.

When the KKT solution on the previous solution's active set is a KKT point of the new QP it
is the optimum, and the solvers return it without running ADMM (``report.certified``).
Both paths must give the answer of a fresh solver (which runs ADMM and polishes) to 1e-8.
"""

from __future__ import annotations

import numpy as np
import pytest
from qp_helpers import random_level

from studio.solvers.base import PrioritySolver
from studio.solvers.benchmarking import PandaFrameProblem
from studio.solvers.cascade_qp import CascadeQPSolver
from studio.solvers.levels import PriorityLevel
from studio.solvers.weighted_qp import WeightedQPSolver

N = 7


def _make(kind: str, **kwargs: float | bool) -> PrioritySolver:
    return WeightedQPSolver(**kwargs) if kind == "weighted" else CascadeQPSolver(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("kind", ["weighted", "cascade"])
def test_panda_tracking_certified_and_fresh_solves_agree(kind: str) -> None:
    """Smooth tracking: nearly every tick certified, each equal to a fresh solve (1e-8)."""
    problem = PandaFrameProblem(split=kind == "cascade")
    solver = _make(kind)
    certified = 0
    for tick in range(400):
        problem.update_levels()
        lower, upper = problem.bounds()
        lower = lower.copy()
        upper = upper.copy()
        if 150 <= tick < 200:  # tight bounds for a while: the active set changes
            lower = np.maximum(lower, -0.05)
            upper = np.minimum(upper, 0.05)
        qdot = solver.solve(problem.levels, lower=lower, upper=upper).copy()
        report = solver.last_report
        fresh = _make(kind).solve(problem.levels, lower=lower, upper=upper)
        np.testing.assert_allclose(qdot, fresh, rtol=0, atol=1e-8)
        assert np.all(qdot >= lower) and np.all(qdot <= upper)
        assert report.solved
        assert len(report.certified) == len(report.statuses)
        if all(report.certified):
            certified += 1
            assert report.iterations == [0] * len(report.iterations)
        problem.advance(qdot)
    assert certified > 300  # the shortcut is the usual path
    assert certified < 400  # and the first tick (at least) ran ADMM


@pytest.mark.parametrize("kind", ["weighted", "cascade"])
def test_random_ticks_take_both_paths_with_the_fresh_answer(kind: str) -> None:
    """Random values and bounds: the previous active set often fails its check."""
    rng = np.random.default_rng(11)
    levels = [random_level(rng, 3, N), random_level(rng, 3, N), random_level(rng, 7, N)]
    if kind == "weighted":
        levels[2].wy[:] = 1e-2
    solver = _make(kind)
    flags: set[bool] = set()
    for _ in range(120):
        for level in levels:
            level.A += 0.01 * rng.standard_normal(level.A.shape)
            level.ydot[:] += 0.3 * rng.standard_normal(level.ydot.shape)
        lower = -rng.uniform(0.2, 1.0, N)
        upper = rng.uniform(0.2, 1.0, N)
        qdot = solver.solve(levels, lower=lower, upper=upper).copy()
        flags.update(solver.last_report.certified)
        fresh = _make(kind).solve(levels, lower=lower, upper=upper)
        np.testing.assert_allclose(qdot, fresh, rtol=0, atol=1e-8)
    assert flags == {True, False}


def test_inequality_rows_with_slacks_take_the_shortcut_exactly() -> None:
    rng = np.random.default_rng(12)
    task = random_level(rng, 3, N)
    a = rng.standard_normal((2, N))
    ineq = PriorityLevel(
        a,
        np.zeros(2),
        np.ones(2),
        np.array([True, True]),
        np.array([0.4, -1.0]),
        np.array([1.0, 0.1]),
    )
    for kind in ("weighted", "cascade"):
        solver = _make(kind)
        seen: set[bool] = set()
        for _ in range(60):
            task.ydot[:] += 0.05 * rng.standard_normal(3)
            lower = -np.full(N, 0.8)
            upper = np.full(N, 0.8)
            qdot = solver.solve([ineq, task], lower=lower, upper=upper).copy()
            seen.update(solver.last_report.certified)
            fresh = _make(kind).solve([ineq, task], lower=lower, upper=upper)
            np.testing.assert_allclose(qdot, fresh, rtol=0, atol=1e-8)
            assert (a @ qdot)[0] >= 0.4 - 1e-6 and (a @ qdot)[1] <= 0.1 + 1e-6
        assert True in seen


@pytest.mark.parametrize("kind", ["weighted", "cascade"])
def test_without_polishing_there_is_no_shortcut(kind: str) -> None:
    problem = PandaFrameProblem(split=kind == "cascade")
    solver = _make(kind, polishing=False)
    for _ in range(20):
        problem.update_levels()
        lower, upper = problem.bounds()
        qdot = solver.solve(problem.levels, lower=lower, upper=upper)
        assert not any(solver.last_report.certified)
        problem.advance(qdot)
