"""The cascade's compiled one-QP tick against its NumPy path, bit for bit."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from qp_helpers import drifting_levels

from studio.solvers.benchmarking import PandaFrameProblem
from studio.solvers.cascade_qp import CascadeQPSolver
from studio.solvers.levels import FloatArray, PriorityLevel


def _drifting(
    rng: np.random.Generator, rows: list[int], n: int
) -> Callable[[int], list[PriorityLevel]]:
    """Levels drifting slowly; the upper ones reachable within the bounds of the tests."""
    return drifting_levels(rng, rows, n, target_scale=0.3)


def _compare(
    levels_at: Callable[[int], list[PriorityLevel]],
    bounds: tuple[FloatArray, FloatArray] | None,
    ticks: int = 120,
) -> int:
    fast = CascadeQPSolver()
    reference = CascadeQPSolver(compiled=False)
    for tick in range(ticks):
        levels = levels_at(tick)
        lower, upper = (None, None) if bounds is None else bounds
        np.testing.assert_array_equal(
            fast.solve(levels, lower=lower, upper=upper),
            reference.solve(levels, lower=lower, upper=upper),
        )
        assert fast.last_report.slacks == reference.last_report.slacks
        assert fast.last_report.statuses == reference.last_report.statuses
        assert fast.last_report.certified == reference.last_report.certified
    assert reference.compiled_solves == 0
    return fast.compiled_solves


@pytest.mark.parametrize("seed", [1, 3, 5])  # seeds whose upper levels are met with joints held
def test_held_joints(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 7
    bounds = (-rng.uniform(0.15, 0.9, n), rng.uniform(0.15, 0.9, n))
    assert 0 < _compare(_drifting(rng, [2, 2, n], n), bounds) < 120


def test_upper_levels_out_of_reach_go_level_by_level() -> None:
    rng = np.random.default_rng(0)  # this seed's upper levels cannot be met in the box
    bounds = (-rng.uniform(0.15, 0.9, 7), rng.uniform(0.15, 0.9, 7))
    assert _compare(_drifting(rng, [2, 2, 7], 7), bounds) == 0


def test_without_bounds_and_one_level() -> None:
    rng = np.random.default_rng(2)
    assert _compare(_drifting(rng, [3, 7], 7), None) > 100
    assert _compare(_drifting(rng, [7], 7), None) > 100  # no rows above: no Schur step


def test_a_joint_held_at_equal_bounds() -> None:
    rng = np.random.default_rng(3)
    lower, upper = -np.full(7, 0.5), np.full(7, 0.5)
    lower[2] = upper[2] = 0.1  # this joint is held at both bounds (either sign)
    assert _compare(_drifting(rng, [3, 7], 7), (lower, upper)) > 50


def test_conflicting_upper_levels_fall_back() -> None:
    rng = np.random.default_rng(4)
    at = _drifting(rng, [4, 4, 7], 7)

    def conflicting(tick: int) -> list[PriorityLevel]:
        levels = at(tick)
        levels[1].A[:] = levels[0].A  # the same rows asking for other values
        return levels

    _compare(conflicting, (-np.full(7, 0.5), np.full(7, 0.5)))


def test_the_split_panda_benchmark_is_bit_for_bit_the_same() -> None:
    problems = (PandaFrameProblem(split=True), PandaFrameProblem(split=True))
    solvers = (CascadeQPSolver(), CascadeQPSolver(compiled=False))
    for _ in range(300):
        answers = []
        for problem, solver in zip(problems, solvers, strict=True):
            problem.update_levels()
            lower, upper = problem.bounds()
            answers.append(solver.solve(problem.levels, lower=lower.copy(), upper=upper.copy()))
            problem.advance(answers[-1])
        np.testing.assert_array_equal(*answers)
    assert solvers[0].compiled_solves > 250
