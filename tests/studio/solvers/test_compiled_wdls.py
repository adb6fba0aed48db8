"""The compiled WDLS level kernel (studio/solvers/compiled_wdls.py) against the NumPy path.

The kernel uses another SVD (one-sided Jacobi instead of LAPACK ``dgesvd``), so it must
agree with the NumPy path (``compiled=False``) and with ``np.linalg.svd`` to rounding
(~1e-13), take every well-formed problem (``compiled_solves``), and leave whatever it
declines to the NumPy path, which raises the same errors as before.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from numpy.typing import NDArray

from studio.solvers.compiled_svd import jacobi_svd, orthogonal_complement
from studio.solvers.compiled_wdls import MAX_ROTATED
from studio.solvers.levels import PriorityLevel
from studio.solvers.wdls import DEFAULT_BOUND_MAX, WDLSPrioritySolver

FloatArray = NDArray[np.float64]
D_LAMBDA = 1.0 / DEFAULT_BOUND_MAX
TOLERANCE = 1e-13


def level(rng: np.random.Generator, A: FloatArray, *, weights: bool = True) -> PriorityLevel:
    m = A.shape[0]
    wy = rng.uniform(0.2, 5.0, m) if weights else np.ones(m)
    return PriorityLevel(A=A, ydot=rng.standard_normal(m), wy=wy)


def with_singular_values(rng: np.random.Generator, S: list[float], n: int) -> FloatArray:
    """(len(S) × n) ``U diag(S) Vᵀ``; zeros in S make it rank deficient."""
    m = len(S)
    U, _ = np.linalg.qr(rng.standard_normal((m, m)))
    V, _ = np.linalg.qr(rng.standard_normal((n, m)))
    return np.asarray(U @ np.diag(S) @ V.T)


def assert_same_as_numpy(
    levels: list[PriorityLevel], wq: FloatArray | None = None, *,
    damping: str | float = "variable", tolerance: float = TOLERANCE,
) -> WDLSPrioritySolver:
    """Solve with the compiled kernel and with the NumPy path; both must agree (and the
    kernel must have taken the solve)."""
    fast = WDLSPrioritySolver(damping=damping)  # type: ignore[arg-type]
    numpy_path = WDLSPrioritySolver(damping=damping, compiled=False)  # type: ignore[arg-type]
    qdot = fast.solve(levels, wq=wq)
    expected = numpy_path.solve(levels, wq=wq)
    assert fast.compiled_solves == 1
    assert numpy_path.compiled_solves == 0
    scale = max(1.0, float(np.abs(expected).max()))
    np.testing.assert_allclose(qdot, expected, rtol=0.0, atol=tolerance * scale)
    assert fast.last_rank == numpy_path.last_rank
    np.testing.assert_allclose(fast.last_damping, numpy_path.last_damping, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(
        fast.last_sigma_min, numpy_path.last_sigma_min, rtol=1e-12, atol=1e-14
    )
    assert all(isinstance(rank, int) for rank in fast.last_rank)
    return fast


@pytest.mark.parametrize("shape", [(7, 4), (3, 7), (6, 7), (7, 7), (9, 7), (12, 5), (1, 7)])
@pytest.mark.parametrize("seed", range(4))
def test_jacobi_svd_is_an_svd(shape: tuple[int, int], seed: int) -> None:
    """The rotated columns are ``B V`` with orthonormal V, their norms B's singular values."""
    rng = np.random.default_rng(seed)
    B = rng.standard_normal(shape)
    if seed == 3 and shape[0] > 2:
        B[:, 0] = B[:, 1]  # rank deficient
    Bt = B.T.copy()
    V = np.eye(shape[1])
    assert jacobi_svd(Bt, V)
    np.testing.assert_allclose(V @ V.T, np.eye(shape[1]), atol=1e-14)
    np.testing.assert_allclose(Bt, (B @ V.T).T, atol=1e-14)  # rows of V: right vectors
    gram = Bt @ Bt.T
    np.testing.assert_allclose(gram - np.diag(np.diag(gram)), 0.0, atol=1e-13)
    sigma = np.sort(np.sqrt(np.diag(gram)))[::-1][: min(shape)]
    np.testing.assert_allclose(sigma, np.linalg.svd(B, compute_uv=False), atol=1e-14 * sigma[0])


@pytest.mark.parametrize(("k", "p"), [(1, 2), (1, 7), (3, 7), (6, 7), (4, 12)])
def test_orthogonal_complement(k: int, p: int) -> None:
    rng = np.random.default_rng(k * 100 + p)
    P = np.linalg.qr(rng.standard_normal((p, k)))[0].T.copy()  # k orthonormal rows
    basis = orthogonal_complement(P)
    assert basis.shape == (p - k, p)
    full = np.vstack([P, basis])
    np.testing.assert_allclose(full @ full.T, np.eye(p), atol=1e-14)


@pytest.mark.parametrize("damping", ["variable", 0.0, 0.3])
@pytest.mark.parametrize("seed", range(12))
def test_random_multi_level_problems(damping: str | float, seed: int) -> None:
    rng = np.random.default_rng(500 + seed)
    n = int(rng.integers(2, 11))
    levels = [
        level(rng, rng.standard_normal((int(rng.integers(1, 9)), n)), weights=bool(seed % 3))
        for _ in range(int(rng.integers(1, 5)))
    ]
    wq = rng.uniform(0.2, 5.0, n) if seed % 2 else None
    assert_same_as_numpy(levels, wq, damping=damping)


@pytest.mark.parametrize("n", [5, 7, 12])
def test_wide_and_tall_levels(n: int) -> None:
    rng = np.random.default_rng(n)
    for m in (1, 3, n - 1, n, n + 1, 2 * n):
        assert_same_as_numpy([level(rng, rng.standard_normal((m, n)))])
        assert_same_as_numpy([level(rng, rng.standard_normal((m, n)))], damping=0.0)
        assert_same_as_numpy(
            [level(rng, rng.standard_normal((2, n))), level(rng, rng.standard_normal((m, n)))],
            rng.uniform(0.5, 2.0, n),
        )


@pytest.mark.parametrize("sigma_min", [0.0, 1e-12, 0.02, 0.6 * D_LAMBDA, 0.9 * D_LAMBDA])
@pytest.mark.parametrize("damping", ["variable", 0.0, 0.1])
def test_rank_deficient_and_near_singular_levels(sigma_min: float, damping: str | float) -> None:
    """σmin below the rank tolerance, below dλ/2 and in the smooth branch of the damping."""
    rng = np.random.default_rng(int(sigma_min * 1e6) + 7)
    first = with_singular_values(rng, [2.0, 1.0, sigma_min], 7)
    second = with_singular_values(rng, [1.5, 0.5 * sigma_min + 0.3, sigma_min], 7)
    levels = [level(rng, first, weights=False), level(rng, second)]
    # Undamped, σmin = 0.02 makes the problem ill-conditioned (κ ≈ 100 per level, the step
    # is ~300): any two SVDs agree only to ~ε κ² relative there.
    tolerance = 1e-11 if damping == 0.0 else TOLERANCE
    assert_same_as_numpy(levels, rng.uniform(0.5, 2.0, 7), damping=damping, tolerance=tolerance)
    solver = assert_same_as_numpy(levels, damping=damping, tolerance=tolerance)  # σ as given
    if damping == "variable" and sigma_min > 0.5 * D_LAMBDA:
        assert 0.0 < solver.last_damping[0] < 0.5 * D_LAMBDA  # the smooth branch was taken


@pytest.mark.parametrize("damping", ["variable", 0.1])
def test_a_tiny_singular_value_above_the_rank_tolerance(damping: str | float) -> None:
    """σmin = 1e-9 counts (tolerance 1e-10 σmax) and is damped. Only as the last level:
    its direction is defined only to ε σmax / 1e-9 ≈ 2e-7 against the structurally zero
    ones, so the null space left to a next level is too (in any SVD, both paths differ)."""
    rng = np.random.default_rng(12)
    A = with_singular_values(rng, [2.0, 1.0, 1e-9], 7)
    solver = assert_same_as_numpy([level(rng, A)], rng.uniform(0.5, 2.0, 7), damping=damping)
    assert solver.last_rank == [3]


def test_duplicated_rows_and_a_fully_used_null_space() -> None:
    rng = np.random.default_rng(3)
    A = rng.standard_normal((4, 7))
    A[2] = A[0]
    A[3] = -2.0 * A[1]
    levels = [level(rng, A), level(rng, rng.standard_normal((6, 7))),
              level(rng, rng.standard_normal((3, 7)))]
    solver = assert_same_as_numpy(levels)
    assert solver.last_rank == [2, 5, 0]


def test_zero_weight_rows_empty_levels_and_locked_joints() -> None:
    rng = np.random.default_rng(4)
    first = level(rng, rng.standard_normal((4, 7)))
    first.wy[1] = 0.0
    off = PriorityLevel(A=np.ones((2, 7)), ydot=np.ones(2), wy=np.zeros(2))
    empty = PriorityLevel(A=np.zeros((0, 7)), ydot=np.zeros(0), wy=np.zeros(0))
    wq = rng.uniform(0.5, 2.0, 7)
    wq[2] = np.inf
    levels = [first, off, empty, level(rng, rng.standard_normal((5, 7)))]
    solver = WDLSPrioritySolver()
    qdot = solver.solve(levels, wq=wq)
    assert qdot[2] == 0.0  # the locked joint does not move
    assert solver.last_rank[1:3] == [0, 0]
    assert_same_as_numpy(levels, wq)


def test_inequality_rows() -> None:
    rng = np.random.default_rng(5)
    base = level(rng, rng.standard_normal((4, 7)))
    flags = np.array([True, False, True, True])
    ydot_min = np.array([0.3, 0.0, -1.0, -2.0])  # out of range below, inside, out above
    ydot_max = np.array([1.0, 0.0, 1.0, -0.5])
    ranged = PriorityLevel(base.A, base.ydot, base.wy, flags, ydot_min, ydot_max)
    assert_same_as_numpy([level(rng, rng.standard_normal((3, 7))), ranged])


@pytest.mark.parametrize("scale", [1e160, 1e-150])
def test_extreme_scales(scale: float) -> None:
    rng = np.random.default_rng(6)
    levels = [level(rng, scale * rng.standard_normal((5, 7))),
              level(rng, rng.standard_normal((3, 7)))]
    assert_same_as_numpy(levels, damping=0.0)


def test_a_tick_sequence_through_a_singularity() -> None:
    """The trace_line shape (one 6 × 7 level, unit weights) along a path where σmin crosses
    dλ and dλ/2: every tick compiled, every tick as the NumPy path."""
    rng = np.random.default_rng(8)
    U, _ = np.linalg.qr(rng.standard_normal((6, 6)))
    V, _ = np.linalg.qr(rng.standard_normal((7, 6)))
    fast = WDLSPrioritySolver()
    numpy_path = WDLSPrioritySolver(compiled=False)
    for sigma in np.linspace(0.3, 0.0, 61):
        A = U @ np.diag([3.0, 2.0, 1.5, 1.0, 0.5, sigma]) @ V.T
        levels = [PriorityLevel(A=A, ydot=rng.standard_normal(6), wy=np.ones(6))]
        np.testing.assert_allclose(
            fast.solve(levels), numpy_path.solve(levels), rtol=0.0, atol=TOLERANCE
        )
        assert fast.last_rank == numpy_path.last_rank
    assert fast.compiled_solves == 61


def test_declined_input_takes_the_numpy_path() -> None:
    rng = np.random.default_rng(9)
    solver = WDLSPrioritySolver()
    good = level(rng, rng.standard_normal((3, 5)))
    integer = PriorityLevel(A=np.ones((2, 5), dtype=np.int64), ydot=np.ones(2), wy=np.ones(2))
    expected = WDLSPrioritySolver(compiled=False).solve([good, integer])
    np.testing.assert_array_equal(solver.solve([good, integer]), expected)
    nan = PriorityLevel(A=np.full((2, 5), np.nan), ydot=np.ones(2), wy=np.ones(2))
    with np.errstate(invalid="ignore"):
        try:
            reference: FloatArray | None = WDLSPrioritySolver(compiled=False).solve([nan])
        except (ValueError, np.linalg.LinAlgError):
            reference = None
        if reference is None:
            with pytest.raises((ValueError, np.linalg.LinAlgError)):
                solver.solve([nan])
        else:
            np.testing.assert_array_equal(solver.solve([nan]), reference)
    bad = PriorityLevel(A=np.ones((2, 5)), ydot=np.ones(2), wy=np.array([1.0, -1.0]))
    with pytest.raises(ValueError, match="level 1 wy must be ≥ 0"):
        solver.solve([good, bad])
    with pytest.raises(ValueError, match="wq must be finite and > 0"):
        solver.solve([good], wq=np.array([1.0, 0.0, 1.0, 1.0, 1.0]))
    assert solver.compiled_solves == 0


def test_pickled_solver_builds_its_kernel_again() -> None:
    rng = np.random.default_rng(10)
    levels = [level(rng, rng.standard_normal((4, 7)))]
    solver = WDLSPrioritySolver(damping=0.2)
    qdot = solver.solve(levels)
    copy = pickle.loads(pickle.dumps(solver))
    np.testing.assert_array_equal(copy.solve(levels), qdot)
    assert copy.compiled_solves == 2
    assert "compiled=True" in repr(copy)


def test_results_are_fresh_arrays() -> None:
    rng = np.random.default_rng(11)
    levels = [level(rng, rng.standard_normal((4, 7)))]
    solver = WDLSPrioritySolver()
    first = solver.solve(levels)
    expected = first.copy()
    first += 1.0
    np.testing.assert_array_equal(solver.solve(levels), expected)


def test_large_levels_go_to_lapack() -> None:
    """A level with more than MAX_ROTATED rows and directions is LAPACK's (faster there)."""
    rng = np.random.default_rng(13)
    levels = [level(rng, rng.standard_normal((MAX_ROTATED + 1, 30)))]
    solver = WDLSPrioritySolver()
    np.testing.assert_array_equal(
        solver.solve(levels), WDLSPrioritySolver(compiled=False).solve(levels)
    )
    assert solver.compiled_solves == 0
    assert_same_as_numpy([level(rng, rng.standard_normal((MAX_ROTATED, 30)))])
