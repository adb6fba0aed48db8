"""The block-by-block WDLS solve (studio/solvers/block_wdls_solve.py, compiled_block_*.py,
run by the compiled WDLS solve of compiled_wdls_solve.py) against the NumPy path on the
whole matrix (``WDLSPrioritySolver(compiled=False)``).

The problems are block diagonal after a permutation of rows and columns; the block solve
must give the whole-matrix solve's joint velocities and diagnostics (one damping and one
rank threshold per level over all blocks), to rounding.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from studio.bench_applications import pandas_application
from studio.solvers.block_wdls_solve import BLOCK_MIN_COLUMNS
from studio.solvers.compiled_wdls_solve import CompiledWDLS
from studio.solvers.levels import PriorityLevel
from studio.solvers.wdls import DEFAULT_BOUND_MAX, WDLSPrioritySolver

FloatArray = NDArray[np.float64]
HALF_D_LAMBDA = 0.5 / DEFAULT_BOUND_MAX
Damping = str | float


def _block(damping: Damping = "variable", min_columns: int = 0) -> CompiledWDLS:
    """The compiled solve, scanning for blocks from ``min_columns`` + 1 joints on (the
    default 0: every problem, so that small ones exercise the block solve too)."""
    fixed = None if damping == "variable" else float(damping)
    return CompiledWDLS(1e-10, fixed, DEFAULT_BOUND_MAX, block_min_columns=min_columns)


def _reference(levels: list[PriorityLevel], wq: FloatArray | None,
               damping: Damping = "variable") -> tuple[WDLSPrioritySolver, FloatArray]:
    """The NumPy path on the whole matrix: the solver (its diagnostics) and ``q̇``."""
    solver = WDLSPrioritySolver(damping=damping, compiled=False)  # type: ignore[arg-type]
    return solver, solver.solve(levels, wq=wq)


def _assert_matches(levels: list[PriorityLevel], wq: FloatArray | None, *,
                    damping: Damping = "variable", blocks: int | None = None,
                    tol: float = 1e-13) -> tuple[FloatArray, list[float], list[float]]:
    """The block solve equals the whole-matrix NumPy solve; it took the block path."""
    reference, expected = _reference(levels, wq, damping)
    solver = _block(damping)
    result = solver.solve(levels, wq)
    assert result is not None
    qdot, lam, sigma_min, rank = result
    assert solver.blocks.block_solves == 1
    if blocks is not None:
        assert solver.blocks.last_blocks == blocks
    scale = max(1.0, float(np.abs(expected).max()))
    np.testing.assert_allclose(qdot, expected, rtol=0.0, atol=tol * scale)
    assert rank == reference.last_rank
    np.testing.assert_allclose(lam, reference.last_damping, rtol=tol, atol=tol)
    # σmin: 0 where the whole-matrix SVD gives a structural zero as ~1e-17
    np.testing.assert_allclose(sigma_min, reference.last_sigma_min, rtol=1e-12, atol=1e-14)
    return qdot, lam, sigma_min


def _permuted_blocks(
    rng: np.random.Generator, sizes: list[int], rows: list[list[int]]
) -> tuple[list[FloatArray], NDArray[np.int64]]:
    """Level matrices ``A_i`` with ``rows[i][b]`` random rows on block b's columns (blocks of
    ``sizes`` columns), columns and rows permuted; and the column of each joint's block."""
    n = sum(sizes)
    permutation = rng.permutation(n)
    block_of = np.repeat(np.arange(len(sizes)), sizes)[np.argsort(permutation)]
    matrices = []
    for counts in rows:
        parts = []
        for b, count in enumerate(counts):
            block = np.zeros((count, n))
            block[:, block_of == b] = rng.normal(size=(count, sizes[b]))
            parts.append(block)
        A = np.vstack(parts) if parts else np.zeros((0, n))
        matrices.append(A[rng.permutation(A.shape[0])])
    return matrices, block_of


def _levels(rng: np.random.Generator, matrices: list[FloatArray],
            unit: bool = False) -> list[PriorityLevel]:
    levels = []
    for A in matrices:
        m = A.shape[0]
        wy = np.ones(m) if unit else rng.uniform(0.2, 3.0, m)
        levels.append(PriorityLevel(A, rng.normal(size=m), wy))
    return levels


@pytest.mark.parametrize("damping", ["variable", 0.0, 0.05])
@pytest.mark.parametrize("seed", range(12))
def test_random_block_diagonal_problems_match_the_whole_matrix(seed: int,
                                                               damping: Damping) -> None:
    rng = np.random.default_rng(seed)
    blocks = int(rng.integers(2, 5))
    sizes = [int(s) for s in rng.integers(2, 8, blocks)]
    count = int(rng.integers(2, 5))
    rows = [[int(c) for c in rng.integers(1, 5, blocks)] for _ in range(count)]
    matrices, _ = _permuted_blocks(rng, sizes, rows)
    levels = _levels(rng, matrices, unit=seed % 3 == 0)
    wq = None if seed % 2 else rng.uniform(0.5, 4.0, sum(sizes))
    _assert_matches(levels, wq, damping=damping, blocks=blocks)


def test_a_row_coupling_two_blocks_merges_them() -> None:
    rng = np.random.default_rng(20)
    matrices, block_of = _permuted_blocks(rng, [4, 5, 3], [[2, 2, 1], [1, 2, 2]])
    coupling = np.zeros((1, 12))
    coupling[0, block_of == 0] = rng.normal(size=4)
    coupling[0, np.flatnonzero(block_of == 2)[0]] = 0.7
    matrices.append(np.vstack([rng.normal(size=(2, 12)) * (block_of == 1), coupling]))
    _assert_matches(_levels(rng, matrices), None, blocks=2)


def test_locked_joints_and_rows_only_on_locked_joints() -> None:
    rng = np.random.default_rng(21)
    matrices, block_of = _permuted_blocks(rng, [4, 6, 3], [[2, 3, 1], [2, 2, 2], [3, 3, 2]])
    wq = rng.uniform(0.5, 2.0, 13)
    locked = np.flatnonzero(block_of == 1)[:2]
    wq[locked] = np.inf
    only_locked = np.zeros((1, 13))
    only_locked[0, locked] = [1.0, -2.0]  # a zero row of Ly A Lq⁻¹
    # a row coupling blocks 0 and 1 through a locked joint only: they stay apart
    through_locked = np.zeros((1, 13))
    through_locked[0, block_of == 0] = rng.normal(size=4)
    through_locked[0, locked[0]] = 3.0
    matrices[1] = np.vstack([matrices[1], only_locked, through_locked])
    qdot, _, _ = _assert_matches(_levels(rng, matrices), wq, blocks=3)
    assert np.all(qdot[locked] == 0.0)


def test_switched_off_and_inequality_rows_do_not_couple() -> None:
    rng = np.random.default_rng(22)
    matrices, _ = _permuted_blocks(rng, [5, 4], [[2, 2], [2, 1]])
    coupling = rng.normal(size=(2, 9))
    levels = _levels(rng, [matrices[0], np.vstack([matrices[1], coupling])])
    level = levels[1]
    m = level.A.shape[0]
    level.wy[-2] = 0.0  # switched off
    inequality = np.zeros(m, dtype=bool)
    inequality[-1] = True  # inside its range: switched off too
    levels[1] = PriorityLevel(level.A, level.ydot, level.wy, inequality,
                              np.full(m, -1.0), np.full(m, 1.0))
    _assert_matches(levels, None, blocks=2)
    # out of range, the inequality row becomes an equality and couples the blocks
    levels[1].ydot_min[-1] = 0.3  # type: ignore[index]
    solver = _block()
    result = solver.solve(levels, None)
    assert result is not None and solver.blocks.last_blocks == 1
    np.testing.assert_allclose(result[0], _reference(levels, None)[1], rtol=0.0, atol=1e-13)


def test_zero_rows_give_structural_zero_singular_values() -> None:
    rng = np.random.default_rng(23)
    matrices, _ = _permuted_blocks(rng, [3, 4], [[1, 1], [1, 2]])
    matrices[0] = np.vstack([matrices[0], np.zeros((1, 7))])
    _, lam, sigma_min = _assert_matches(_levels(rng, matrices), None, blocks=2)
    assert sigma_min[0] == 0.0  # 3 rows on 7 directions, one row zero
    assert lam[0] == HALF_D_LAMBDA


def test_a_level_of_zero_rows_only() -> None:
    rng = np.random.default_rng(27)
    matrices, _ = _permuted_blocks(rng, [3, 4], [[1, 2], [1, 1]])
    matrices.insert(1, np.zeros((2, 7)))
    _, lam, sigma_min = _assert_matches(_levels(rng, matrices), None, blocks=2)
    assert sigma_min[1] == 0.0 and lam[1] == HALF_D_LAMBDA


def test_inequality_rows_inside_the_blocks() -> None:
    """Rows out of their range become equalities toward the bound, rows in range are off."""
    rng = np.random.default_rng(28)
    matrices, _ = _permuted_blocks(rng, [4, 5, 3], [[2, 3, 2], [2, 2, 1]])
    levels = _levels(rng, matrices)
    level = levels[0]
    m = level.A.shape[0]
    inequality = np.zeros(m, dtype=bool)
    inequality[[0, 2, 4, 5]] = True
    low = np.array([0.3, -1.0, -1.0, -1.0, -2.0, -0.5, -1.0])
    high = np.array([1.0, 1.0, 1.0, 1.0, -0.4, 0.5, 1.0])  # rows 0, 4 out of range
    levels[0] = PriorityLevel(level.A, level.ydot, level.wy, inequality, low, high)
    _assert_matches(levels, None, blocks=3)


def test_the_damping_comes_from_the_whole_level_not_per_block() -> None:
    """Block 0 well conditioned (σ ≥ 1), block 1 nearly singular: the level's σmin is block
    1's, and its λ damps block 0 too. Solving the blocks separately (per-block damping)
    gives another answer, so this test fails for per-block damping."""
    A0 = np.array([[1.0, 0.2, 0.0], [0.0, 1.5, 0.3]])
    A1 = np.array([[1.0, 1.0], [1.0, 1.0 + 1e-3]])
    A = np.zeros((4, 5))
    A[:2, :3] = A0
    A[2:, 3:] = A1
    ydot = np.array([0.5, -0.2, 0.1, 0.3])
    levels = [PriorityLevel(A, ydot, np.ones(4))]
    qdot, lam, sigma_min = _assert_matches(levels, None, blocks=2)
    assert lam[0] > 0.0 and sigma_min[0] < 1e-2
    separately = np.concatenate([
        WDLSPrioritySolver(compiled=False).solve([PriorityLevel(A0, ydot[:2], np.ones(2))]),
        WDLSPrioritySolver(compiled=False).solve([PriorityLevel(A1, ydot[2:], np.ones(2))]),
    ])
    assert np.abs(separately - qdot).max() > 1e-3


def test_the_structural_zero_of_a_tall_and_a_wide_block() -> None:
    """Block 0: 3 rows on 1 column, block 1: 1 row on 3 columns. Each block alone has
    σmin > dλ (no damping), but the whole 4 × 4 level has two structural zeros: λ = dλ/2."""
    A = np.zeros((4, 4))
    A[:3, 0] = [1.0, 2.0, -1.0]
    A[3, 1:] = [0.5, 1.0, 2.0]
    levels = [PriorityLevel(A, np.array([0.1, 0.2, 0.3, 0.4]), np.ones(4)),
              PriorityLevel(np.eye(4), np.ones(4), np.ones(4))]
    _, lam, sigma_min = _assert_matches(levels, None, blocks=2)
    assert sigma_min[0] == 0.0
    assert lam[0] == HALF_D_LAMBDA


def test_rank_deficient_blocks_and_a_block_out_of_null_space() -> None:
    rng = np.random.default_rng(24)
    # block 0 (3 columns) is used up by level 0; block 1 (6 columns) by levels 0–2
    matrices, block_of = _permuted_blocks(rng, [3, 6], [[3, 2], [2, 2], [1, 3]])
    duplicate = np.zeros((1, 9))
    duplicate[0] = matrices[1][np.flatnonzero(matrices[1][:, block_of == 1].any(axis=1))[0]]
    matrices[1] = np.vstack([matrices[1], 2.0 * duplicate])  # a rank-deficient block
    _assert_matches(_levels(rng, matrices), None, blocks=2)


def test_a_nearly_singular_block_in_every_damping_branch() -> None:
    for epsilon in (1e-4, 0.12, 0.3):  # σmin ≤ dλ/2, between, ≥ dλ
        A = np.zeros((4, 6))
        A[:2, :3] = [[1.0, 0.0, 0.5], [0.0, 1.0, -0.5]]
        A[2:, 3:] = [[epsilon, 0.0, 0.0], [0.0, 2.0, 1.0]]
        levels = [PriorityLevel(A, np.array([0.2, -0.1, 0.4, 0.3]), np.ones(4)),
                  PriorityLevel(np.eye(6), np.zeros(6), np.full(6, 0.1))]
        _assert_matches(levels, None, blocks=3)  # ε's column is a block of its own


def test_pandas_8_real_levels_match_the_numpy_path() -> None:
    app = pandas_application(8, "wdls")
    for _ in range(30):
        app.tick()
    solver = _block(min_columns=BLOCK_MIN_COLUMNS)
    result = solver.solve(app.levels, app.joint_weights)
    assert result is not None and solver.blocks.block_solves == 1 and solver.blocks.last_blocks == 8
    reference = WDLSPrioritySolver(compiled=False)
    expected = reference.solve(app.levels, wq=app.joint_weights)
    np.testing.assert_allclose(result[0], expected, rtol=0.0, atol=1e-13)
    assert result[3] == reference.last_rank == [24, 24, 8]
    np.testing.assert_allclose(result[1], reference.last_damping, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(result[2], reference.last_sigma_min, rtol=1e-12)
    # the application's own solver takes the block path and gives the same
    qdot = app.solver.solve(app.levels, wq=app.joint_weights)  # type: ignore[union-attr]
    np.testing.assert_allclose(qdot, expected, rtol=0.0, atol=1e-13)


def test_a_single_block_takes_the_whole_matrix_kernel_bit_for_bit() -> None:
    app = pandas_application(1, "wdls")
    for _ in range(5):
        app.tick()
    solver = _block()  # scans even the 7 joints
    whole = CompiledWDLS(1e-10, None, DEFAULT_BOUND_MAX)
    for _ in range(3):
        result = solver.solve(app.levels, app.joint_weights)
        expected = whole.solve(app.levels, app.joint_weights)
        assert result is not None and expected is not None
        assert np.array_equal(result[0], expected[0])
        assert result[1:] == expected[1:]
        app.tick()
    assert solver.blocks.last_blocks == 1 and solver.blocks.block_solves == 0
    small = _block(min_columns=BLOCK_MIN_COLUMNS)  # 7 ≤ BLOCK_MIN_COLUMNS: no scan
    assert small.solve(app.levels, app.joint_weights) is not None
    assert small.blocks.last_blocks == 0 and small.blocks.block_solves == 0


@pytest.mark.parametrize("damping", ["variable", 0.0])
def test_blocks_too_large_for_jacobi_take_lapack(damping: Damping) -> None:
    """Beyond 16 rows and directions a block takes LAPACK's SVD: a wide block (18 rows on
    20 joints, then 1 row on the 2 directions left) and a tall one (19 rows on 17 joints)
    next to a small one, over two levels."""
    rng = np.random.default_rng(25)
    matrices, _ = _permuted_blocks(rng, [20, 17, 3], [[18, 19, 1], [1, 2, 1]])
    levels = _levels(rng, matrices)
    qdot, _, _ = _assert_matches(levels, None, damping=damping, blocks=3)
    assert np.array_equal(qdot, WDLSPrioritySolver(damping=damping).solve(levels))


def test_invalid_input_still_gets_the_numpy_path_messages() -> None:
    rng = np.random.default_rng(26)
    matrices, _ = _permuted_blocks(rng, [10, 10], [[3, 3]])
    levels = _levels(rng, matrices)
    levels[0].wy[1] = -1.0
    with pytest.raises(ValueError, match="wy must be ≥ 0"):
        WDLSPrioritySolver().solve(levels)
    levels[0].wy[1] = 1.0
    with pytest.raises(ValueError, match="wq must be finite"):
        WDLSPrioritySolver().solve(levels, wq=np.full(20, -1.0))
    levels[0].A[0, 0] = np.nan  # a non-finite entry of an active row: the NumPy path runs
    block = _block()
    assert block.solve(levels, None) is None
    assert block.blocks.last_blocks == 0 and block.blocks.block_solves == 0
