"""Tests of the cascade (hierarchical) QP priority solver."""

from __future__ import annotations

import numpy as np
import pytest
from qp_helpers import FloatArray, PandaTracker, random_level

from studio.solvers.cascade_qp import CascadeQPSolver
from studio.solvers.levels import PriorityLevel
from studio.solvers.wdls import WDLSPrioritySolver

N = 7
ROWS = [(3, 3, 7), (2, 2), (3, 2, 1), (4, 4), (6, 3), (2, 1, 1, 1, 1), (5,)]


def objective(level: PriorityLevel, qdot: FloatArray, slack_weight: float) -> float:
    """The level's own weighted residual, as the cascade minimises it."""
    v = level.A @ qdot
    if level.inequality is None:
        return float(np.sum(level.wy * (v - level.ydot) ** 2))
    assert level.ydot_min is not None and level.ydot_max is not None
    eq = ~level.inequality
    outside = np.maximum(np.maximum(level.ydot_min - v, v - level.ydot_max), 0.0)
    return float(
        np.sum(level.wy[eq] * (v[eq] - level.ydot[eq]) ** 2)
        + slack_weight * np.sum(level.wy[~eq] * outside[~eq] ** 2)
    )


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("rows", ROWS)
def test_without_active_bounds_it_equals_the_undamped_wdls_solution(
    seed: int, rows: tuple[int, ...]
) -> None:
    """Lexicographic optimum, and the Wq-minimum-norm one where the levels leave freedom.

    The regularisation ε Wq of the last level selects the minimum-norm solution up to a bias
    of order ε/σ²: 1e-8 keeps it below 1e-6 (tolerance 1e-6); with the default ε = 1e-6 the
    bias grows to ~1e-5 (1e-4 on the worst-conditioned of these problems).
    """
    rng = np.random.default_rng(seed)
    levels = [random_level(rng, m, N) for m in rows]
    wq = rng.uniform(0.5, 2.0, N)
    expected = WDLSPrioritySolver(damping=0.0).solve(levels, wq=wq)
    wide = np.full(N, 1e3)
    qdot = CascadeQPSolver(regularization=1e-8).solve(levels, wq=wq, lower=-wide, upper=wide)
    np.testing.assert_allclose(qdot, expected, rtol=0, atol=1e-6)
    qdot = CascadeQPSolver().solve(levels, wq=wq)
    np.testing.assert_allclose(qdot, expected, rtol=0, atol=1e-4)


def random_mixed_levels(rng: np.random.Generator) -> list[PriorityLevel]:
    """Levels with conflicts, inequality rows and rows that are off."""
    levels: list[PriorityLevel] = []
    for _ in range(rng.integers(2, 5)):
        m = int(rng.integers(1, 5))
        level = random_level(rng, m, N)
        level.ydot[:] *= 3.0
        if rng.random() < 0.5:  # some inequality rows
            flags = rng.random(m) < 0.5
            centre = rng.standard_normal(m)
            level = PriorityLevel(
                level.A,
                level.ydot,
                level.wy,
                flags,
                np.where(rng.random(m) < 0.2, -np.inf, centre - 0.3),
                np.where(rng.random(m) < 0.2, np.inf, centre + 0.3),
            )
        if rng.random() < 0.2:
            level.wy[0] = 0.0
        levels.append(level)
    if rng.random() < 0.5 and levels[0].inequality is None:  # contradict level 1 outright
        levels.append(PriorityLevel(levels[0].A.copy(), -levels[0].ydot - 1.0, levels[0].wy.copy()))
    return levels


@pytest.mark.parametrize("seed", range(40))
def test_a_lower_level_never_degrades_a_higher_one(seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    levels = random_mixed_levels(rng)
    lower = -rng.uniform(0.2, 2.0, N)
    upper = rng.uniform(0.2, 2.0, N)
    solver = CascadeQPSolver()
    full = solver.solve(levels, lower=lower, upper=upper)
    assert np.all(full >= lower) and np.all(full <= upper)
    for k in range(len(levels)):
        partial = CascadeQPSolver().solve(levels[: k + 1], lower=lower, upper=upper)
        achieved = objective(levels[k], partial, solver.slack_weight)
        assert objective(levels[k], full, solver.slack_weight) <= achieved + 1e-6 * (1.0 + achieved)


def test_a_conflicting_lower_level_leaves_the_higher_level_alone() -> None:
    rng = np.random.default_rng(7)
    first = random_level(rng, 3, N)
    second = PriorityLevel(first.A.copy(), -first.ydot, np.ones(3))  # the exact opposite
    qdot = CascadeQPSolver().solve([first, second], lower=-np.full(N, 5.0), upper=np.full(N, 5.0))
    np.testing.assert_allclose(first.A @ qdot, first.ydot, atol=1e-6)


def test_an_inequality_level_keeps_its_relaxation_for_the_levels_below() -> None:
    a = np.zeros((1, N))
    a[0, 0] = 1.0
    # level 1: 2 ≤ q̇0 ≤ 3, impossible with |q̇| ≤ 1: gives way by exactly 1
    ineq = PriorityLevel(
        a, np.zeros(1), np.ones(1), np.array([True]), np.array([2.0]), np.array([3.0])
    )
    pull = PriorityLevel(a.copy(), np.array([-1.0]), np.ones(1))  # pulls q̇0 the other way
    solver = CascadeQPSolver()
    qdot = solver.solve([ineq, pull], lower=-np.ones(N), upper=np.ones(N))
    assert qdot[0] == pytest.approx(1.0, abs=1e-9)
    slacks = {(s.level, s.row, s.kind): s.amount for s in solver.last_report.slacks}
    assert slacks[(0, 0, "inequality")] == pytest.approx(1.0, abs=1e-6)
    assert slacks[(1, 0, "equality")] == pytest.approx(2.0, abs=1e-6)
    assert solver.last_report.statuses == ["solved", "solved"]


def test_two_contradictory_equalities_at_level_one_are_reported() -> None:
    a = np.zeros((2, N))
    a[:, 3] = 1.0
    level = PriorityLevel(a, np.array([1.0, 3.0]), np.ones(2))
    solver = CascadeQPSolver()
    qdot = solver.solve([level], lower=-np.full(N, 10.0), upper=np.full(N, 10.0))
    assert qdot[3] == pytest.approx(2.0, abs=1e-6)
    amounts = {(s.level, s.row): s.amount for s in solver.last_report.slacks}
    assert amounts == {(0, 0): pytest.approx(1.0, abs=1e-6), (0, 1): pytest.approx(1.0, abs=1e-6)}


def test_levels_that_are_switched_off_are_skipped() -> None:
    rng = np.random.default_rng(8)
    levels = [random_level(rng, 3, N), random_level(rng, 2, N), random_level(rng, 2, N)]
    levels[1].wy[:] = 0.0
    solver = CascadeQPSolver(regularization=1e-7)
    qdot = solver.solve(levels)
    assert len(solver.last_report.statuses) == 2
    expected = WDLSPrioritySolver(damping=0.0).solve([levels[0], levels[2]])
    np.testing.assert_allclose(qdot, expected, atol=1e-6)


def test_a_persistent_cascade_matches_a_fresh_one_and_sets_up_once() -> None:
    rng = np.random.default_rng(9)
    levels = [random_level(rng, 3, N), random_level(rng, 3, N), random_level(rng, 7, N)]
    persistent = CascadeQPSolver()
    for tick in range(30):
        for level in levels:
            level.A += 0.02 * rng.standard_normal(level.A.shape)
            level.ydot[:] = 2.0 * rng.standard_normal(level.ydot.shape)
        lower = -rng.uniform(0.1, 1.0, N)
        upper = rng.uniform(0.1, 1.0, N)
        warm = persistent.solve(levels, lower=lower, upper=upper)
        cold = CascadeQPSolver().solve(levels, lower=lower, upper=upper)
        np.testing.assert_allclose(warm, cold, rtol=0, atol=1e-6)
        assert persistent.last_report.setup == (tick == 0)
    assert persistent.last_report.setup_count == 1
    persistent.solve([*levels, random_level(rng, 2, N)], lower=lower, upper=upper)
    assert persistent.last_report.setup and persistent.last_report.setup_count == 2


def test_panda_random_targets_respect_position_and_velocity_limits() -> None:
    """5,000 ticks (the weighted QP's test runs 10,000): position and orientation as two
    strict levels, two QPs per tick, with targets that are mostly out of reach, where the
    position level's ADMM needs many iterations (~0.6 ms per tick here)."""
    stats = PandaTracker(split=True).run(CascadeQPSolver(), ticks=5_000, seed=2)
    assert stats.non_finite == 0
    assert stats.max_position_violation <= 1e-6
    assert stats.max_velocity_violation <= 1e-6
    assert stats.max_bound_violation <= 1e-6
    assert stats.ticks_at_velocity_limit > 500
    assert stats.ticks_in_margin > 250


def test_nan_input_never_gives_nan() -> None:
    level = PriorityLevel(np.eye(N)[:2], np.array([np.nan, 1.0]), np.ones(2))
    qdot = CascadeQPSolver().solve([level], lower=-np.ones(N), upper=np.ones(N))
    assert np.isfinite(qdot).all()


def test_invalid_input_is_rejected() -> None:
    with pytest.raises(ValueError, match="regularization"):
        CascadeQPSolver(regularization=-1.0)
    with pytest.raises(ValueError, match="wy must be ≥ 0"):
        CascadeQPSolver().solve([PriorityLevel(np.zeros((1, N)), np.zeros(1), -np.ones(1))])
