"""The compiled (numba) certified tick of the weighted QP against its NumPy path, bit for bit.

The kernels must return exactly what the NumPy code returns (the weighted QP is stiff: a
rounding difference in one product moves q̇ by up to ~1e-5, see
studio/solvers/compiled_lapack.py), so every comparison here is ``assert_array_equal``.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable

import numba
import numpy as np
import pytest
from qp_helpers import drifting_levels
from scipy.linalg import lapack

from studio.solvers.benchmarking import PandaFrameProblem
from studio.solvers.compiled_lapack import cholesky_solve, cholesky_upper, matvec
from studio.solvers.levels import FloatArray, PriorityLevel
from studio.solvers.weighted_qp import WeightedQPSolver


@numba.njit(cache=True)
def _gemm(a: FloatArray, b: FloatArray) -> FloatArray:
    product: FloatArray = np.dot(a, b)
    return product


def test_lapack_calls_return_scipys_bits() -> None:
    rng = np.random.default_rng(0)
    for k in range(1, 9):
        for _ in range(20):
            X = rng.standard_normal((k + 3, k)) * 10.0 ** rng.uniform(-3, 3)
            M = X.T @ X + np.diag(rng.uniform(1e-6, 1.0, k))
            M[0, -1] += 1e-9  # not symmetric: only the upper triangle may be read
            F, info = cholesky_upper(M)
            factor, expected_info = lapack.dpotrf(M, lower=0, clean=0)
            assert info == expected_info == 0
            np.testing.assert_array_equal(np.triu(F.T), np.triu(factor))
            rhs = rng.standard_normal(k)
            np.testing.assert_array_equal(cholesky_solve(F, rhs), lapack.dpotrs(factor, rhs)[0])
    _, info = cholesky_upper(-np.eye(3))
    assert info > 0


def test_products_return_numpys_bits() -> None:
    rng = np.random.default_rng(1)
    for rows in range(1, 9):
        for cols in range(1, 9):
            for _ in range(10):
                M = rng.standard_normal((rows, cols)) * 10.0 ** rng.uniform(-4, 6)
                x = rng.standard_normal(cols)
                np.testing.assert_array_equal(matvec(M, x), M @ x)
                np.testing.assert_array_equal(matvec(M, x), M.dot(x))
                B = rng.standard_normal((rows, cols))
                np.testing.assert_array_equal(_gemm(M.T.copy(), B), M.T.copy().dot(B))


def _drifting(
    rng: np.random.Generator, rows: list[int], n: int, zero_rows: int = 0
) -> Callable[[int], list[PriorityLevel]]:
    """Levels whose values drift slowly tick by tick (the active set mostly persists)."""
    return drifting_levels(rng, rows, n, zero_rows=zero_rows)


def _compare(
    levels_at: Callable[[int], list[PriorityLevel]],
    bounds: tuple[FloatArray, FloatArray] | None,
    ticks: int = 150,
    wq: FloatArray | None = None,
    **options: object,
) -> tuple[int, int]:
    """Run both paths tick by tick; every q̇ and report equal. (compiled, slack) ticks."""
    fast = WeightedQPSolver(**options)  # type: ignore[arg-type]
    reference = WeightedQPSolver(compiled=False, **options)  # type: ignore[arg-type]
    slack_ticks = 0
    for tick in range(ticks):
        levels = levels_at(tick)
        lower, upper = (None, None) if bounds is None else bounds
        qdot = fast.solve(levels, wq=wq, lower=lower, upper=upper)
        expected = reference.solve(levels, wq=wq, lower=lower, upper=upper)
        np.testing.assert_array_equal(qdot, expected)
        assert fast.last_report.slacks == reference.last_report.slacks
        assert fast.last_report.statuses == reference.last_report.statuses
        assert fast.last_report.certified == reference.last_report.certified
        slack_ticks += bool(fast.last_report.slacks)
    assert reference.compiled_solves == 0
    return fast.compiled_solves, slack_ticks


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_active_bounds(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 7
    bounds = (-rng.uniform(0.05, 0.3, n), rng.uniform(0.05, 0.3, n))
    compiled, _ = _compare(_drifting(rng, [3, n], n), bounds)
    assert 0 < compiled < 150  # the NumPy path ran at least on the first tick


def test_without_bounds_and_with_joint_weights() -> None:
    rng = np.random.default_rng(3)
    compiled, _ = _compare(_drifting(rng, [6, 7], 7), None, wq=rng.uniform(0.5, 2.0, 7))
    assert compiled == 149


def test_rank_deficient_hard_level_and_rows_switched_off() -> None:
    rng = np.random.default_rng(4)
    at = _drifting(rng, [4, 7], 7, zero_rows=1)

    def dependent(tick: int) -> list[PriorityLevel]:
        levels = at(tick)
        levels[0].A[3] = 2.0 * levels[0].A[2]  # rank 3 of 4 rows (one of them off)
        levels[0].ydot[3] = 2.0 * levels[0].ydot[2]
        return levels

    compiled, _ = _compare(dependent, (-np.full(7, 0.5), np.full(7, 0.5)))
    assert compiled > 100


def test_hard_level_against_the_bounds_gives_way_identically() -> None:
    rng = np.random.default_rng(5)
    at = _drifting(rng, [6, 7], 7)

    def unreachable(tick: int) -> list[PriorityLevel]:
        levels = at(tick)
        levels[0].ydot *= 50.0  # far beyond what the bounds allow
        return levels

    compiled, slack_ticks = _compare(unreachable, (-np.full(7, 0.1), np.full(7, 0.1)))
    assert compiled > 100 and slack_ticks == 150


def test_soft_levels_and_three_levels() -> None:
    rng = np.random.default_rng(6)
    bounds = (-np.full(7, 0.4), np.full(7, 0.4))
    compiled, _ = _compare(_drifting(rng, [2, 3, 7], 7), bounds, hard_first_level=False)
    assert compiled > 100


def test_singular_cost_falls_back_to_the_proximal_numpy_path() -> None:
    rng = np.random.default_rng(7)
    # No regularisation and too few rows: H is singular, the kernel must decline every tick.
    compiled, _ = _compare(_drifting(rng, [3], 7), None, regularization=0.0)
    assert compiled == 0


def test_the_panda_benchmark_trajectory_is_bit_for_bit_the_same() -> None:
    problem = PandaFrameProblem()
    reference_problem = PandaFrameProblem()
    fast = WeightedQPSolver()
    reference = WeightedQPSolver(compiled=False)
    for _ in range(400):
        problem.update_levels()
        reference_problem.update_levels()
        qdot = fast.solve(problem.levels, lower=problem.bounds()[0], upper=problem.bounds()[1])
        lower, upper = reference_problem.bounds()
        expected = reference.solve(reference_problem.levels, lower=lower, upper=upper)
        np.testing.assert_array_equal(qdot, expected)
        problem.advance(qdot)
        reference_problem.advance(expected)
    assert fast.compiled_solves > 350


def test_other_array_types_and_bad_input_take_the_numpy_path() -> None:
    rng = np.random.default_rng(8)
    levels = _drifting(rng, [6, 7], 7)(0)
    fast = WeightedQPSolver()
    reference = WeightedQPSolver(compiled=False)
    lower, upper = -np.full(7, 0.3), np.full(7, 0.3)
    for solver in (fast, reference):
        solver.solve(levels, lower=lower, upper=upper)
    for lo, hi in [
        (lower.astype(np.float32), upper),  # another dtype: the kernel's signature refuses it
        (np.repeat(lower, 2)[::2], upper),  # not contiguous
        (upper, lower),  # crossed: repaired by the NumPy path (and reported)
    ]:
        before = fast.compiled_solves
        np.testing.assert_array_equal(
            fast.solve(levels, lower=lo, upper=hi), reference.solve(levels, lower=lo, upper=hi)
        )
        assert fast.last_report.slacks == reference.last_report.slacks
        assert fast.compiled_solves == before
    levels[1].wy[0] = -1.0
    for solver in (fast, reference):
        with pytest.raises(ValueError, match="every wy must be ≥ 0"):
            solver.solve(levels, lower=lower, upper=upper)
    levels[1].wy[0] = np.nan
    with pytest.raises(ValueError, match="every wy must be ≥ 0"):
        fast.solve(levels, lower=lower, upper=upper)


def test_a_pickled_solver_takes_the_kernel_of_the_unpickling_process() -> None:
    rng = np.random.default_rng(9)
    at = _drifting(rng, [6, 7], 7)
    lower, upper = -np.full(7, 0.3), np.full(7, 0.3)
    solver = pickle.loads(pickle.dumps(WeightedQPSolver()))
    reference = WeightedQPSolver(compiled=False)
    for tick in range(20):
        levels = at(tick)
        np.testing.assert_array_equal(
            solver.solve(levels, lower=lower, upper=upper),
            reference.solve(levels, lower=lower, upper=upper),
        )
    assert solver.compiled_solves == 19
