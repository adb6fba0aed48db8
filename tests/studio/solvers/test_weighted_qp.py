"""Tests of the weighted QP priority solver (one OSQP problem, level 1 hard and elastic)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pytest
from qp_helpers import FloatArray, PandaTracker, random_level

from studio.solvers.levels import PriorityLevel
from studio.solvers.limits import JointLimits
from studio.solvers.reports import SlackEntry
from studio.solvers.weighted_qp import WeightedQPSolver

N = 7


def stacked_least_squares(
    levels: Sequence[PriorityLevel], wq: FloatArray, regularization: float, hard: float = 1.0
) -> FloatArray:
    """``argmin Σ c_i ‖Ly_i (A_i q̇ − ẏ_i)‖² + ε q̇ᵀ Wq q̇`` (c_1 = hard, others 1), numpy."""
    H = regularization * np.diag(wq)
    g = np.zeros(wq.size)
    for i, level in enumerate(levels):
        c = hard if i == 0 else 1.0
        H = H + c * level.A.T @ (level.wy[:, None] * level.A)
        g = g + c * level.A.T @ (level.wy * level.ydot)
    return np.linalg.solve(H, g)


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("rows", [(6, 7), (3, 2), (2, 2, 1), (4,), (3, 3, 3)])
def test_all_soft_equals_the_weighted_least_squares_solution(
    seed: int, rows: tuple[int, ...]
) -> None:
    rng = np.random.default_rng(seed)
    levels = [random_level(rng, m, N) for m in rows]
    wq = rng.uniform(0.5, 2.0, N)
    solver = WeightedQPSolver(hard_first_level=False)
    qdot = solver.solve(levels, wq=wq)
    expected = stacked_least_squares(levels, wq, solver.regularization)
    np.testing.assert_allclose(qdot, expected, rtol=0, atol=1e-6 * (1 + np.abs(expected).max()))
    # with inactive (wide) bounds too
    wide = np.full(N, 1e3)
    qdot = solver.solve(levels, wq=wq, lower=-wide, upper=wide)
    np.testing.assert_allclose(qdot, expected, rtol=0, atol=1e-6 * (1 + np.abs(expected).max()))


@pytest.mark.parametrize("seed", range(8))
def test_hard_first_level_equals_the_elastic_penalty_solution(seed: int) -> None:
    """Level 1 enters with slack_weight · wy: the same optimum as the penalty form."""
    rng = np.random.default_rng(100 + seed)
    levels = [random_level(rng, 4, N), random_level(rng, 5, N)]
    wq = rng.uniform(0.5, 2.0, N)
    solver = WeightedQPSolver()
    qdot = solver.solve(levels, wq=wq)
    # The penalty optimum through its well-conditioned KKT form: with λ = c W1 (A1 q̇ − ẏ1),
    # [H₂ + ε Wq, A1ᵀ; A1, −(c W1)⁻¹] [q̇; λ] = [A2ᵀ W2 ẏ2; ẏ1].
    first, second = levels
    H = second.A.T @ (second.wy[:, None] * second.A) + solver.regularization * np.diag(wq)
    K = np.block([[H, first.A.T], [first.A, -np.diag(1.0 / (solver.slack_weight * first.wy))]])
    rhs = np.concatenate([second.A.T @ (second.wy * second.ydot), first.ydot])
    expected = np.linalg.solve(K, rhs)[:N]
    np.testing.assert_allclose(qdot, expected, rtol=0, atol=1e-7)
    # The hard level (4 rows, 7 joints: no conflict) gives way only by the pull of level 2
    # divided by slack_weight (quadratic elastic rows): ~1e-6 here, ~1e-8 with 1e8.
    np.testing.assert_allclose(first.A @ qdot, first.ydot, rtol=0, atol=1e-4)
    stiff = WeightedQPSolver(slack_weight=1e8)
    qdot = stiff.solve(levels, wq=wq)
    np.testing.assert_allclose(first.A @ qdot, first.ydot, rtol=0, atol=1e-6)
    assert stiff.last_report.slacks == [] or max(e.amount for e in stiff.last_report.slacks) < 1e-6


@pytest.mark.parametrize("seed", range(10))
def test_bounds_are_met_and_the_result_is_the_box_constrained_optimum(seed: int) -> None:
    rng = np.random.default_rng(200 + seed)
    levels = [random_level(rng, 3, N), random_level(rng, 7, N)]
    levels[1].ydot[:] *= 5.0
    wq = rng.uniform(0.5, 2.0, N)
    lower = -rng.uniform(0.05, 0.5, N)
    upper = rng.uniform(0.05, 0.5, N)
    solver = WeightedQPSolver(hard_first_level=False)
    qdot = solver.solve(levels, wq=wq, lower=lower, upper=upper)
    assert np.all(qdot >= lower - 1e-6) and np.all(qdot <= upper + 1e-6)
    # KKT of the box-constrained QP: gradient 0 on free joints, pushing outward at bounds
    H = solver.regularization * np.diag(wq)
    g = np.zeros(N)
    for level in levels:
        H += level.A.T @ (level.wy[:, None] * level.A)
        g -= level.A.T @ (level.wy * level.ydot)
    gradient = H @ qdot + g
    at_lower = qdot <= lower + 1e-9
    at_upper = qdot >= upper - 1e-9
    free = ~(at_lower | at_upper)
    assert at_lower.any() or at_upper.any()  # the bounds are active in this test
    np.testing.assert_allclose(gradient[free], 0.0, atol=1e-6)
    assert np.all(gradient[at_lower] >= -1e-6) and np.all(gradient[at_upper] <= 1e-6)


def test_inequality_rows_are_kept_in_their_range_and_off_with_zero_weight() -> None:
    rng = np.random.default_rng(3)
    task = random_level(rng, 3, N)
    a = rng.standard_normal((1, N))
    free = np.linalg.lstsq(task.A, task.ydot, rcond=None)[0]  # the unconstrained choice
    value = (a @ free).item()
    ineq = PriorityLevel(
        A=a,
        ydot=np.zeros(1),
        wy=np.ones(1),
        inequality=np.array([True]),
        ydot_min=np.array([value + 0.5]),  # excludes the unconstrained choice
        ydot_max=np.array([np.inf]),
    )
    solver = WeightedQPSolver()
    qdot = solver.solve([ineq, task])
    assert (a @ qdot).item() >= value + 0.5 - 1e-6
    assert solver.last_report.slacks == []
    ineq.wy[:] = 0.0  # switched off
    qdot_off = solver.solve([ineq, task])
    assert (a @ qdot_off).item() < value + 0.5 - 0.1
    assert not solver.last_report.setup  # switching a row off is a value change


def test_two_contradictory_hard_equalities_give_way_and_are_reported() -> None:
    a = np.zeros((2, N))
    a[:, 0] = 1.0
    level = PriorityLevel(A=a, ydot=np.array([1.0, -1.0]), wy=np.ones(2))
    solver = WeightedQPSolver()
    qdot = solver.solve([level])
    assert np.isfinite(qdot).all()
    assert qdot[0] == pytest.approx(0.0, abs=1e-6)  # equal weights: both give way by 1
    slacks = solver.last_report.slacks
    assert [(s.level, s.row, s.kind) for s in slacks] == [(0, 0, "equality"), (0, 1, "equality")]
    assert [s.amount for s in slacks] == pytest.approx([1.0, 1.0], abs=1e-6)


def test_a_hard_task_against_a_joint_bound_gives_way_and_is_reported() -> None:
    a = np.zeros((1, N))
    a[0, 2] = 1.0  # only joint 2 can realise the task
    level = PriorityLevel(A=a, ydot=np.array([3.0]), wy=np.ones(1))
    solver = WeightedQPSolver()
    qdot = solver.solve([level], lower=np.full(N, -1.0), upper=np.full(N, 1.0))
    assert qdot[2] == pytest.approx(1.0, abs=1e-9)
    assert solver.last_report.slacks == [SlackEntry(0, 0, pytest.approx(2.0, abs=1e-6), "equality")]


def test_crossed_bounds_are_repaired_and_reported() -> None:
    level = PriorityLevel(A=np.eye(N)[:2], ydot=np.ones(2), wy=np.ones(2))
    lower = np.zeros(N)
    upper = np.ones(N)
    lower[4] = 0.6
    upper[4] = 0.4
    solver = WeightedQPSolver()
    qdot = solver.solve([level], lower=lower, upper=upper)
    assert qdot[4] == pytest.approx(0.5)
    bounds = [s for s in solver.last_report.slacks if s.kind == "bound"]
    assert bounds == [SlackEntry(-1, 4, pytest.approx(0.2), "bound")]


def test_a_persistent_problem_matches_a_fresh_one_over_a_sequence_of_ticks() -> None:
    rng = np.random.default_rng(5)
    levels = [random_level(rng, 6, N), random_level(rng, 7, N)]
    persistent = WeightedQPSolver()
    for tick in range(40):
        for level in levels:
            level.A += 0.02 * rng.standard_normal(level.A.shape)
            level.ydot[:] = rng.standard_normal(level.ydot.shape)
        lower = -rng.uniform(0.1, 1.0, N)
        upper = rng.uniform(0.1, 1.0, N)
        warm = persistent.solve(levels, lower=lower, upper=upper)
        cold = WeightedQPSolver().solve(levels, lower=lower, upper=upper)
        np.testing.assert_allclose(warm, cold, rtol=0, atol=1e-6)
        assert persistent.last_report.setup == (tick == 0)
    assert persistent.last_report.setup_count == 1


def test_the_structure_key_triggers_setup_only_on_structural_changes() -> None:
    rng = np.random.default_rng(6)
    levels = [random_level(rng, 3, N), random_level(rng, 2, N)]
    solver = WeightedQPSolver()
    solver.solve(levels)
    assert solver.last_report.setup and solver.last_report.setup_count == 1
    levels[0].A[:] = 0.0  # entries that are 0 now keep their slots
    levels[1].wy[:] = 0.0
    solver.solve(levels)
    assert not solver.last_report.setup
    levels[0].A[:] = rng.standard_normal((3, N))
    solver.solve(levels)
    assert not solver.last_report.setup
    solver.solve([*levels, random_level(rng, 4, N)])  # a level added
    assert solver.last_report.setup and solver.last_report.setup_count == 2
    solver.solve([random_level(rng, 5, N), levels[1]])  # rows added to a level
    assert solver.last_report.setup_count == 3
    solver.solve([random_level(rng, 5, N), levels[1]], lower=-np.ones(N), upper=np.ones(N))
    assert solver.last_report.setup_count == 4  # bounds given now
    ineq = PriorityLevel(
        rng.standard_normal((2, N)),
        np.zeros(2),
        np.ones(2),
        np.array([True, False]),
        np.array([-1.0, 0.0]),
        np.array([1.0, 0.0]),
    )
    solver.solve([ineq], lower=-np.ones(N), upper=np.ones(N))
    assert solver.last_report.setup_count == 5
    ineq.ydot_min[:] = -2.0
    solver.solve([ineq], lower=-np.ones(N), upper=np.ones(N))
    assert solver.last_report.setup_count == 5
    assert solver.last_report.statuses == ["solved"]


def test_panda_random_targets_respect_position_and_velocity_limits() -> None:
    """10,000 ticks at 500 Hz toward random, often unreachable targets."""
    stats = PandaTracker(split=False).run(WeightedQPSolver(), ticks=10_000, seed=1)
    assert stats.non_finite == 0
    assert stats.max_position_violation <= 1e-6
    assert stats.max_velocity_violation <= 1e-6
    assert stats.max_bound_violation <= 1e-6
    # the test means something: limits were hit and hard tasks gave way
    assert stats.ticks_at_velocity_limit > 1000
    assert stats.ticks_in_margin > 500
    assert stats.slack_ticks > 100


def test_a_target_outside_the_workspace_with_a_joint_limit_gives_a_bounded_solution() -> None:
    tracker = PandaTracker(split=False)
    robot = tracker.robot
    limits = JointLimits(robot.lower, robot.upper, robot.velocity_limit)
    solver = WeightedQPSolver()
    import pinocchio as pin

    q = robot.home.copy()
    goal = np.array([3.0, 0.0, 0.5])  # 3 m away: unreachable
    for _ in range(1500):
        pin.computeJointJacobians(tracker.model, tracker.data, q)
        pin.updateFramePlacements(tracker.model, tracker.data)
        J = pin.getFrameJacobian(
            tracker.model, tracker.data, tracker.frame, pin.LOCAL_WORLD_ALIGNED
        )
        level = PriorityLevel(
            J[:3].copy(), 10.0 * (goal - tracker.data.oMf[tracker.frame].translation), np.ones(3)
        )
        lower, upper = limits.velocity_bounds(q)
        qdot = solver.solve([level], lower=lower, upper=upper)
        assert np.isfinite(qdot).all()
        assert np.all(qdot >= lower - 1e-9) and np.all(qdot <= upper + 1e-9)
        q = q + qdot / 500.0
    slacks = solver.last_report.slacks
    assert slacks and all(s.level == 0 and s.kind == "equality" for s in slacks)
    assert max(s.amount for s in slacks) > 1.0  # the task gave way by a lot
    assert np.all(q >= robot.lower) and np.all(q <= robot.upper)


def test_nan_input_never_gives_nan() -> None:
    level = PriorityLevel(A=np.eye(N)[:3], ydot=np.array([1.0, math.nan, 0.0]), wy=np.ones(3))
    qdot = WeightedQPSolver().solve([level], lower=-np.ones(N), upper=np.ones(N))
    assert np.isfinite(qdot).all()
    assert np.all(np.abs(qdot) <= 1.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"regularization": -1.0}, "regularization"),
        ({"slack_weight": 0.0}, "slack_weight"),
        ({"eps": 0.0}, "eps"),
        ({"max_iter": 0}, "max_iter"),
    ],
)
def test_invalid_settings_are_rejected(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        WeightedQPSolver(**kwargs)  # type: ignore[arg-type]


def test_invalid_levels_are_rejected() -> None:
    solver = WeightedQPSolver()
    good = PriorityLevel(np.zeros((2, N)), np.zeros(2), np.ones(2))
    with pytest.raises(ValueError, match="level 1 A"):
        solver.solve([good, PriorityLevel(np.zeros((2, 3)), np.zeros(2), np.ones(2))])
    with pytest.raises(ValueError, match="wy must be ≥ 0"):
        solver.solve([PriorityLevel(np.zeros((2, N)), np.zeros(2), np.array([1.0, -1.0]))])
    with pytest.raises(ValueError, match="wq"):
        solver.solve([good], wq=np.zeros(N))
    with pytest.raises(ValueError, match="lower and upper"):
        solver.solve([good], lower=np.zeros(3))
    with pytest.raises(ValueError, match="n is unknown"):
        solver.solve([])


def test_no_levels_with_bounds_gives_the_smallest_feasible_velocity() -> None:
    lower = np.array([0.2, -1.0, -1.0])
    qdot = WeightedQPSolver().solve([], lower=lower, upper=np.ones(3))
    np.testing.assert_allclose(qdot, [0.2, 0.0, 0.0], atol=1e-6)
