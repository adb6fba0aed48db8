"""Tests of the iTaSC weighted damped least-squares priority solver."""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.linalg import null_space

import studio.solvers.wdls_numpy as wdls_numpy
from studio.solvers.levels import PriorityLevel
from studio.solvers.wdls import DEFAULT_BOUND_MAX, WDLSPrioritySolver, variable_damping

FloatArray = NDArray[np.float64]
D_LAMBDA = 1.0 / DEFAULT_BOUND_MAX


# --------------------------------------------------------------------------------------
# Independent references
# --------------------------------------------------------------------------------------
def weighted_pinv_solution(A: FloatArray, ydot: FloatArray, wq: FloatArray) -> FloatArray:
    """``Wq⁻¹ Aᵀ (A Wq⁻¹ Aᵀ)⁻¹ ẏ`` for a full-row-rank A."""
    Wq_inv = np.diag(1.0 / wq)
    return Wq_inv @ A.T @ np.linalg.solve(A @ Wq_inv @ A.T, ydot)


def hierarchical_reference(levels: Sequence[PriorityLevel], wq: FloatArray) -> FloatArray:
    """Exact lexicographic weighted least squares via explicit null-space bases.

    The set of optimal q̇ is kept as the affine set ``c + M v``; each level minimises its
    weighted residual over it (lstsq) and shrinks it to ``null(Ly A M)``. Finally the
    remaining freedom is used to minimise ``‖Lq q̇‖``.
    """
    n = levels[0].A.shape[1]
    c = np.zeros(n)
    M = np.eye(n)
    for level in levels:
        if M.shape[1] == 0:
            break
        ly = np.sqrt(level.wy)
        G = ly[:, None] * level.A @ M
        h = ly * (level.ydot - level.A @ c)
        v, *_ = np.linalg.lstsq(G, h, rcond=None)
        c = c + M @ v
        M = M @ null_space(G, rcond=1e-10)
    if M.shape[1]:
        lq = np.sqrt(wq)
        v, *_ = np.linalg.lstsq(lq[:, None] * M, -lq * c, rcond=None)
        c = c + M @ v
    return c


def random_level(
    rng: np.random.Generator, m: int, n: int, *, weights: bool = True
) -> PriorityLevel:
    wy = rng.uniform(0.2, 5.0, m) if weights else np.ones(m)
    return PriorityLevel(A=rng.standard_normal((m, n)), ydot=rng.standard_normal(m), wy=wy)


def matrix_with_singular_values(rng: np.random.Generator, S: Sequence[float], n: int) -> FloatArray:
    """(len(S) × n) matrix ``U diag(S) Vᵀ`` with random orthonormal U, V."""
    m = len(S)
    U, _ = np.linalg.qr(rng.standard_normal((m, m)))
    V, _ = np.linalg.qr(rng.standard_normal((n, m)))
    return np.asarray(U @ np.diag(S) @ V.T)


def undamped() -> WDLSPrioritySolver:
    return WDLSPrioritySolver(damping=0.0)


# --------------------------------------------------------------------------------------
# One level
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("m", [1, 3, 6, 7])
@pytest.mark.parametrize("seed", range(5))
def test_single_full_row_rank_level_is_weighted_pseudo_inverse(m: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 7
    level = random_level(rng, m, n)
    wq = rng.uniform(0.1, 10.0, n)
    qdot = undamped().solve([level], wq=wq)
    expected = weighted_pinv_solution(level.A, level.ydot, wq)
    np.testing.assert_allclose(qdot, expected, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(level.A @ qdot, level.ydot, atol=1e-9)
    # For full row rank the output weights must not matter.
    unweighted = PriorityLevel(A=level.A, ydot=level.ydot, wy=np.ones(m))
    np.testing.assert_allclose(undamped().solve([unweighted], wq=wq), qdot, atol=1e-9)


@pytest.mark.parametrize("seed", range(5))
def test_default_wq_is_the_unweighted_pseudo_inverse(seed: int) -> None:
    rng = np.random.default_rng(seed)
    level = random_level(rng, 4, 7)
    qdot = undamped().solve([level])
    np.testing.assert_allclose(qdot, np.linalg.pinv(level.A) @ level.ydot, atol=1e-10)


@pytest.mark.parametrize("seed", range(5))
def test_variable_damping_is_off_for_a_well_conditioned_level(seed: int) -> None:
    rng = np.random.default_rng(seed)
    A = matrix_with_singular_values(rng, [3.0, 2.0, 1.5, 1.0, 0.5], 7)
    level = PriorityLevel(A=A, ydot=rng.standard_normal(5), wy=np.ones(5))
    solver = WDLSPrioritySolver()
    qdot = solver.solve([level])
    assert solver.last_damping == [0.0]
    assert solver.last_rank == [5]
    assert solver.last_sigma_min[0] == pytest.approx(0.5, rel=1e-12)
    np.testing.assert_allclose(qdot, weighted_pinv_solution(A, level.ydot, np.ones(7)), atol=1e-10)


@pytest.mark.parametrize("seed", range(5))
def test_overdetermined_level_is_weighted_least_squares(seed: int) -> None:
    rng = np.random.default_rng(seed)
    m, n = 10, 4
    level = random_level(rng, m, n)
    wq = rng.uniform(0.1, 10.0, n)
    qdot = undamped().solve([level], wq=wq)
    ly = np.sqrt(level.wy)
    expected, *_ = np.linalg.lstsq(ly[:, None] * level.A, ly * level.ydot, rcond=None)
    np.testing.assert_allclose(qdot, expected, rtol=1e-9, atol=1e-10)
    # ... and here the output weights do matter.
    unweighted, *_ = np.linalg.lstsq(level.A, level.ydot, rcond=None)
    assert np.linalg.norm(unweighted - expected) > 1e-3


def test_rank_deficient_level_uses_the_pseudo_inverse() -> None:
    rng = np.random.default_rng(3)
    n = 6
    row = rng.standard_normal(n)
    A = np.vstack([row, row, rng.standard_normal(n)])
    ydot = np.array([1.0, 0.4, -0.3])
    wy = np.array([1.0, 3.0, 2.0])
    wq = rng.uniform(0.5, 2.0, n)
    solver = undamped()
    qdot = solver.solve([PriorityLevel(A=A, ydot=ydot, wy=wy)], wq=wq)
    assert solver.last_rank == [2]
    ly, inv_lq = np.sqrt(wy), 1.0 / np.sqrt(wq)
    expected = inv_lq * (np.linalg.pinv(ly[:, None] * A * inv_lq) @ (ly * ydot))
    np.testing.assert_allclose(qdot, expected, atol=1e-10)
    assert np.all(np.isfinite(qdot))


# --------------------------------------------------------------------------------------
# Several levels
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("damping", ["variable", 0.0])
def test_level_two_never_changes_the_output_of_a_feasible_level_one(damping: str | float) -> None:
    n = 7
    for seed in range(60):
        rng = np.random.default_rng(seed)
        m1 = int(rng.integers(1, n))
        m2 = int(rng.integers(1, 9))
        level1 = random_level(rng, m1, n)
        level2 = random_level(rng, m2, n)
        wq = rng.uniform(0.2, 5.0, n)
        solver = WDLSPrioritySolver(damping=damping)  # type: ignore[arg-type]
        alone = solver.solve([level1], wq=wq)
        both = solver.solve([level1, level2], wq=wq)
        np.testing.assert_allclose(level1.A @ both, level1.A @ alone, atol=1e-9)
        assert solver.last_rank[0] == m1


@pytest.mark.parametrize("seed", range(30))
def test_two_levels_match_the_exact_hierarchical_solution(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 7
    m1 = int(rng.integers(1, n))
    m2 = int(rng.integers(1, 9))
    levels = [random_level(rng, m1, n), random_level(rng, m2, n)]
    wq = rng.uniform(0.2, 5.0, n)
    solver = undamped()
    qdot = solver.solve(levels, wq=wq)
    np.testing.assert_allclose(qdot, hierarchical_reference(levels, wq), atol=1e-8)
    assert solver.last_rank == [m1, min(m2, n - m1)]


@pytest.mark.parametrize("seed", range(20))
def test_three_and_four_levels_match_the_exact_hierarchical_solution(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    n = 9
    dims = [int(rng.integers(1, 4)) for _ in range(4)]
    levels = [random_level(rng, m, n) for m in dims]
    wq = rng.uniform(0.2, 5.0, n)
    for count in (3, 4):
        solver = undamped()
        qdot = solver.solve(levels[:count], wq=wq)
        np.testing.assert_allclose(qdot, hierarchical_reference(levels[:count], wq), atol=1e-8)
        remaining = n
        expected_ranks = []
        for m in dims[:count]:
            expected_ranks.append(min(m, remaining))
            remaining -= expected_ranks[-1]
        assert solver.last_rank == expected_ranks


def test_levels_beyond_the_exhausted_null_space_change_nothing() -> None:
    rng = np.random.default_rng(7)
    n = 5
    level1 = random_level(rng, 5, n)
    level2 = random_level(rng, 3, n)
    solver = undamped()
    alone = solver.solve([level1])
    both = solver.solve([level1, level2])
    np.testing.assert_array_equal(both, alone)
    assert solver.last_rank == [5, 0]
    assert math.isnan(solver.last_sigma_min[1])


@pytest.mark.parametrize("position", [0, 1, 2])
def test_all_zero_weight_level_changes_nothing(position: int) -> None:
    rng = np.random.default_rng(11)
    n = 7
    levels = [random_level(rng, 3, n), random_level(rng, 3, n)]
    wq = rng.uniform(0.5, 2.0, n)
    off = PriorityLevel(A=rng.standard_normal((4, n)), ydot=rng.standard_normal(4), wy=np.zeros(4))
    solver = WDLSPrioritySolver()
    reference = solver.solve(levels, wq=wq)
    with_off = [*levels[:position], off, *levels[position:]]
    qdot = solver.solve(with_off, wq=wq)
    np.testing.assert_allclose(qdot, reference, atol=1e-12)
    assert solver.last_rank[position] == 0
    assert solver.last_damping[position] == 0.0
    assert math.isnan(solver.last_sigma_min[position])
    assert len(solver.last_rank) == 3


def test_only_zero_weight_levels_give_zero_velocity() -> None:
    off = PriorityLevel(A=np.ones((2, 3)), ydot=np.ones(2), wy=np.zeros(2))
    np.testing.assert_array_equal(WDLSPrioritySolver().solve([off]), np.zeros(3))


def test_level_with_zero_rows_is_skipped() -> None:
    rng = np.random.default_rng(5)
    n = 6
    level = random_level(rng, 3, n)
    empty = PriorityLevel(A=np.zeros((0, n)), ydot=np.zeros(0), wy=np.zeros(0))
    solver = WDLSPrioritySolver()
    reference = solver.solve([level])
    np.testing.assert_array_equal(solver.solve([empty, level, empty]), reference)
    assert solver.last_rank == [0, 3, 0]


@pytest.mark.parametrize("damping", ["variable", 0.0])
@pytest.mark.parametrize("row", [0, 2, 4])
def test_zero_weight_row_is_switched_off(damping: str | float, row: int) -> None:
    rng = np.random.default_rng(row)
    n = 7
    level1 = random_level(rng, 5, n)
    level2 = random_level(rng, 4, n)
    wq = rng.uniform(0.5, 2.0, n)
    wy = level1.wy.copy()
    wy[row] = 0.0
    # The switched-off row gets a large wrong target: it must have no effect at all.
    ydot = level1.ydot.copy()
    ydot[row] = 1e6
    switched = PriorityLevel(A=level1.A, ydot=ydot, wy=wy)
    keep = np.arange(5) != row
    removed = PriorityLevel(A=level1.A[keep], ydot=level1.ydot[keep], wy=level1.wy[keep])
    solver = WDLSPrioritySolver(damping=damping)  # type: ignore[arg-type]
    qdot = solver.solve([switched, level2], wq=wq)
    ranks = list(solver.last_rank)
    np.testing.assert_allclose(qdot, solver.solve([removed, level2], wq=wq), atol=1e-12)
    assert ranks == solver.last_rank == [4, 3]


def test_structurally_projected_rows_do_not_force_damping() -> None:
    """Level 2 has 3 rows but only one null-space direction is left (n=7, level 1 rank 6)."""
    rng = np.random.default_rng(2)
    n = 7
    A1 = matrix_with_singular_values(rng, [3.0, 2.5, 2.0, 1.5, 1.2, 1.0], n)
    level1 = PriorityLevel(A=A1, ydot=rng.standard_normal(6), wy=np.ones(6))
    null_dir = null_space(A1)[:, 0]
    # Level 2 acts strongly along the remaining direction: its one available σ is ≈ 2.
    A2 = np.outer([1.0, 1.0, 1.0], null_dir) * (2.0 / math.sqrt(3.0))
    A2 += 0.1 * rng.standard_normal((3, n))
    level2 = PriorityLevel(A=A2, ydot=rng.standard_normal(3), wy=np.ones(3))
    solver = WDLSPrioritySolver()
    qdot = solver.solve([level1, level2])
    expected_sigma = float(np.linalg.norm(A2 @ null_dir))
    assert solver.last_sigma_min[1] == pytest.approx(expected_sigma, rel=1e-9)
    assert solver.last_sigma_min[1] > D_LAMBDA
    assert solver.last_damping == [0.0, 0.0]
    assert solver.last_rank == [6, 1]
    np.testing.assert_allclose(
        qdot, hierarchical_reference([level1, level2], np.ones(n)), atol=1e-9
    )


# --------------------------------------------------------------------------------------
# Damping
# --------------------------------------------------------------------------------------
def test_variable_damping_formula_branches_and_continuity() -> None:
    d = D_LAMBDA
    assert variable_damping(0.0) == pytest.approx(d / 2)
    assert variable_damping(0.3 * d) == pytest.approx(d / 2)
    assert variable_damping(0.75 * d) == pytest.approx(math.sqrt(0.75 * 0.25) * d)
    assert variable_damping(d) == 0.0
    assert variable_damping(3.0 * d) == 0.0
    eps = 1e-9
    assert variable_damping(d / 2 + eps) == pytest.approx(d / 2, abs=1e-6)
    assert variable_damping(d - eps) == pytest.approx(0.0, abs=1e-3)
    assert variable_damping(0.1, bound_max=2.0) == pytest.approx(0.25)


@pytest.mark.parametrize(
    ("sigma_min_factor", "expected_factor"),
    [
        (0.0, 0.5),  # exactly singular
        (0.2, 0.5),  # σmin ≤ dλ/2: maximal damping dλ/2
        (0.5, 0.5),  # boundary of the first branch
        (0.6, math.sqrt(0.6 * 0.4)),  # between: √(σmin (dλ − σmin))
        (0.9, math.sqrt(0.9 * 0.1)),
        (1.0, 0.0),  # boundary of the last branch
        (1.7, 0.0),  # σmin ≥ dλ: no damping
    ],
)
@pytest.mark.parametrize("bound_max", [DEFAULT_BOUND_MAX, 2.0])
def test_solver_chooses_damping_per_branch(
    sigma_min_factor: float, expected_factor: float, bound_max: float
) -> None:
    rng = np.random.default_rng(int(10 * sigma_min_factor))
    d = 1.0 / bound_max
    n, S = 6, [3.0, 1.0, sigma_min_factor * d]
    U, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    V, _ = np.linalg.qr(rng.standard_normal((n, 3)))
    A = U @ np.diag(S) @ V.T
    ydot = rng.standard_normal(3)
    solver = WDLSPrioritySolver(bound_max=bound_max)
    qdot = solver.solve([PriorityLevel(A=A, ydot=ydot, wy=np.ones(3))])
    lam = expected_factor * d
    # abs: at σmin = dλ rounding leaves λ = √(σmin · O(1e-16)) ≈ 1e-8 (λ is continuous there).
    assert solver.last_damping[0] == pytest.approx(lam, rel=1e-9, abs=1e-7)
    assert solver.last_sigma_min[0] == pytest.approx(S[-1], abs=1e-12)
    # The step is V diag(σ/(σ²+λ²)) Uᵀ ẏ over the numerically non-zero σ.
    s = np.array(S)
    gain = np.divide(s, s**2 + lam**2, out=np.zeros(3), where=s > 1e-12)
    np.testing.assert_allclose(qdot, V @ (gain * (U.T @ ydot)), atol=1e-10)


def test_fixed_damping_is_used_for_every_level() -> None:
    rng = np.random.default_rng(4)
    n = 6
    A = matrix_with_singular_values(rng, [2.0, 1.0], n)
    ydot = rng.standard_normal(2)
    lam = 0.3
    solver = WDLSPrioritySolver(damping=lam)
    level2 = random_level(rng, 2, n)
    qdot = solver.solve([PriorityLevel(A=A, ydot=ydot, wy=np.ones(2))])
    assert solver.last_damping == [lam]
    expected = A.T @ np.linalg.solve(A @ A.T + lam**2 * np.eye(2), ydot)
    np.testing.assert_allclose(qdot, expected, atol=1e-10)
    solver.solve([PriorityLevel(A=A, ydot=ydot, wy=np.ones(2)), level2])
    assert solver.last_damping == [lam, lam]


def test_identical_rows_give_finite_bounded_velocity() -> None:
    row = np.array([0.3, -1.0, 0.5, 0.2])
    A = np.vstack([row, row])
    ydot = np.array([1.0, -1.0])  # contradictory targets for the same output
    solver = WDLSPrioritySolver()
    qdot = solver.solve([PriorityLevel(A=A, ydot=ydot, wy=np.ones(2))])
    assert np.all(np.isfinite(qdot))
    assert solver.last_damping == [pytest.approx(D_LAMBDA / 2)]
    assert np.linalg.norm(qdot) <= DEFAULT_BOUND_MAX * np.linalg.norm(ydot) * (1 + 1e-12)


def gain_bound(ydot: FloatArray) -> float:
    """Bound on ‖q̇‖ (Wy = Wq = I): every gain σ/(σ²+λ²) ≤ 1/(2λ) = 1/dλ = bound_max.

    For σmin ≤ dλ/2 the damping is λ = dλ/2, so σ/(σ²+λ²) ≤ 1/(2λ) = bound_max. For
    dλ/2 < σmin < dλ, λ < σmin and the gain decreases for σ ≥ σmin from its value
    σmin/(σmin dλ) = bound_max. For σmin ≥ dλ, λ = 0 and the gain 1/σ ≤ bound_max.
    """
    return DEFAULT_BOUND_MAX * float(np.linalg.norm(ydot))


def test_sweep_through_a_singularity_keeps_velocity_bounded() -> None:
    rng = np.random.default_rng(9)
    n = 7
    U, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    V, _ = np.linalg.qr(rng.standard_normal((n, 3)))
    ydot = U[:, 2] + 0.5 * U[:, 0]  # has a component along the vanishing direction
    damped = WDLSPrioritySolver()
    norms, pinv_norms = [], []
    for s in np.concatenate([np.linspace(-0.5, 0.5, 201), [1e-9, -1e-9, 0.0]]):
        A = U @ np.diag([2.0, 1.0, s]) @ V.T
        qdot = damped.solve([PriorityLevel(A=A, ydot=ydot, wy=np.ones(3))])
        assert np.all(np.isfinite(qdot))
        norms.append(np.linalg.norm(qdot))
        if s != 0.0:
            pinv_norms.append(np.linalg.norm(np.linalg.pinv(A, rcond=1e-15) @ ydot))
    assert max(norms) <= gain_bound(ydot) * (1 + 1e-9)
    assert max(pinv_norms) > 1e8  # the undamped pseudo-inverse blows up


def two_link_jacobian(q1: float, q2: float, l1: float = 0.5, l2: float = 0.4) -> FloatArray:
    s1, c1 = math.sin(q1), math.cos(q1)
    s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
    return np.array([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12]])


def test_two_link_arm_at_full_stretch_stays_bounded() -> None:
    q1 = 0.3
    ydot = np.array([math.cos(q1), math.sin(q1)]) * 0.2  # radial: impossible at full stretch
    damped = WDLSPrioritySolver()
    undamped_norms = []
    for q2 in np.linspace(-0.2, 0.2, 401):
        J = two_link_jacobian(q1, q2)
        qdot = damped.solve([PriorityLevel(A=J, ydot=ydot, wy=np.ones(2))])
        assert np.all(np.isfinite(qdot))
        assert np.linalg.norm(qdot) <= gain_bound(ydot) * (1 + 1e-9)
        if abs(q2) > 1e-12:
            undamped_norms.append(np.linalg.norm(np.linalg.solve(J, ydot)))
    assert max(undamped_norms) > 100 * gain_bound(ydot)
    damped.solve([PriorityLevel(A=two_link_jacobian(q1, 0.0), ydot=ydot, wy=np.ones(2))])
    assert damped.last_damping == [pytest.approx(D_LAMBDA / 2)]


# --------------------------------------------------------------------------------------
# Bounds, validation, joint weights, robustness
# --------------------------------------------------------------------------------------
def test_bounds_warn_once_per_instance_and_are_ignored() -> None:
    rng = np.random.default_rng(1)
    n = 5
    levels = [random_level(rng, 3, n)]
    lower, upper = -0.01 * np.ones(n), 0.01 * np.ones(n)
    solver = WDLSPrioritySolver()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        free = solver.solve(levels)  # no bounds: no warning
    with pytest.warns(RuntimeWarning, match=r"ignores.*bounds.*QP") as record:
        bounded = solver.solve(levels, lower=lower, upper=upper)
    assert len(record) == 1
    np.testing.assert_array_equal(bounded, free)
    assert np.max(np.abs(free)) > 0.01  # the bounds would have been active
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        again = solver.solve(levels, lower=lower)
        solver.solve(levels, upper=upper)
    np.testing.assert_array_equal(again, free)
    with pytest.warns(RuntimeWarning, match="QP"):
        WDLSPrioritySolver().solve(levels, upper=upper)  # a new instance warns again


def test_solver_metadata() -> None:
    solver = WDLSPrioritySolver()
    assert solver.name == "wdls"
    assert solver.supports_bounds is False


def test_validation_of_level_shapes() -> None:
    a = PriorityLevel(A=np.ones((2, 4)), ydot=np.ones(2), wy=np.ones(2))
    b = PriorityLevel(A=np.ones((2, 5)), ydot=np.ones(2), wy=np.ones(2))
    solver = WDLSPrioritySolver()
    with pytest.raises(ValueError, match=r"level 1 A has shape \(2, 5\), expected \(m, 4\)"):
        solver.solve([a, b])
    mutated = PriorityLevel(A=np.ones((2, 4)), ydot=np.ones(2), wy=np.ones(2))
    mutated.ydot = np.ones(3)
    with pytest.raises(ValueError, match="level 0 ydot"):
        solver.solve([mutated])
    negative = PriorityLevel(A=np.ones((2, 4)), ydot=np.ones(2), wy=np.array([1.0, -1.0]))
    with pytest.raises(ValueError, match="wy must be ≥ 0"):
        solver.solve([negative])
    nan_wy = PriorityLevel(A=np.ones((2, 4)), ydot=np.ones(2), wy=np.array([1.0, np.nan]))
    with pytest.raises(ValueError, match="wy must be ≥ 0"):
        solver.solve([nan_wy])


@pytest.mark.parametrize(
    ("wq", "match"),
    [
        (np.ones(3), r"wq must have shape \(4,\), got \(3,\)"),
        (np.ones((4, 1)), r"wq must have shape \(4,\)"),
        (np.array([1.0, 0.0, 1.0, 1.0]), "wq must be finite and > 0"),
        (np.array([1.0, -2.0, 1.0, 1.0]), "wq must be finite and > 0"),
        (np.array([1.0, -np.inf, 1.0, 1.0]), "wq must be finite and > 0"),
        (np.array([1.0, np.nan, 1.0, 1.0]), "wq must be finite and > 0"),
    ],
)
def test_validation_of_wq(wq: FloatArray, match: str) -> None:
    level = PriorityLevel(A=np.ones((2, 4)), ydot=np.ones(2), wy=np.ones(2))
    with pytest.raises(ValueError, match=match):
        WDLSPrioritySolver().solve([level], wq=wq)


def test_infinite_wq_locks_the_joint() -> None:
    """wq = inf is the locked joint (tests/studio/solvers/test_joint_weights.py has more)."""
    level = PriorityLevel(A=np.ones((2, 4)), ydot=np.ones(2), wy=np.ones(2))
    qdot = WDLSPrioritySolver().solve([level], wq=np.array([1.0, np.inf, 1.0, 1.0]))
    assert qdot[1] == 0.0 and np.all(np.isfinite(qdot))


def test_no_levels() -> None:
    with pytest.raises(ValueError, match="no levels and no wq"):
        WDLSPrioritySolver().solve([])
    np.testing.assert_array_equal(WDLSPrioritySolver().solve([], wq=np.ones(3)), np.zeros(3))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"bound_max": 0.0},
        {"bound_max": -1.0},
        {"damping": "adaptive"},
        {"damping": -0.1},
        {"damping": math.nan},
        {"rank_tolerance": -1e-3},
    ],
)
def test_constructor_validation(kwargs: dict[str, object]) -> None:
    with pytest.raises(ValueError, match="WDLSPrioritySolver"):
        WDLSPrioritySolver(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("seed", range(10))
def test_expensive_joint_is_used_less(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n, j = 7, int(seed % 7)
    level = random_level(rng, 3, n)
    solver = WDLSPrioritySolver()
    plain = solver.solve([level], wq=np.ones(n))
    wq = np.ones(n)
    wq[j] = 100.0
    weighted = solver.solve([level], wq=wq)
    assert abs(weighted[j]) < abs(plain[j])
    assert abs(weighted[j]) < 0.5 * abs(plain[j]) + 1e-12
    if solver.last_damping == [0.0]:
        np.testing.assert_allclose(level.A @ weighted, level.ydot, atol=1e-9)


def test_lapack_non_convergence_falls_back_to_numpy(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(8)
    levels = [random_level(rng, 3, 7), random_level(rng, 5, 7)]
    wq = rng.uniform(0.5, 2.0, 7)
    reference = WDLSPrioritySolver().solve(levels, wq=wq)
    calls: list[int] = []

    def failing(a: FloatArray, **_: object) -> tuple[FloatArray, FloatArray, FloatArray, int]:
        calls.append(1)
        return np.zeros((1, 1)), np.zeros(1), np.zeros((1, 1)), 1

    monkeypatch.setattr(wdls_numpy, "_dgesvd", failing)
    qdot = WDLSPrioritySolver(compiled=False).solve(levels, wq=wq)  # the NumPy path
    assert len(calls) == 2
    np.testing.assert_allclose(qdot, reference, atol=1e-10)


def test_inputs_are_not_modified_and_memory_layout_does_not_matter() -> None:
    rng = np.random.default_rng(12)
    levels = [random_level(rng, 4, 7), random_level(rng, 5, 7)]
    wq = rng.uniform(0.5, 2.0, 7)
    copies = [(lv.A.copy(), lv.ydot.copy(), lv.wy.copy()) for lv in levels]
    solver = WDLSPrioritySolver()
    qdot = solver.solve(levels, wq=wq)
    for lv, (A, ydot, wy) in zip(levels, copies, strict=True):
        np.testing.assert_array_equal(lv.A, A)
        np.testing.assert_array_equal(lv.ydot, ydot)
        np.testing.assert_array_equal(lv.wy, wy)
    fortran = [PriorityLevel(A=np.asfortranarray(lv.A), ydot=lv.ydot, wy=lv.wy) for lv in levels]
    np.testing.assert_allclose(solver.solve(fortran, wq=wq), qdot, atol=1e-12)
    for lv, (A, _, _) in zip(fortran, copies, strict=True):
        np.testing.assert_array_equal(lv.A, A)
    strided = [
        PriorityLevel(A=np.repeat(lv.A, 2, axis=1)[:, ::2], ydot=lv.ydot, wy=lv.wy) for lv in levels
    ]
    np.testing.assert_allclose(solver.solve(strided, wq=wq), qdot, atol=1e-12)


def test_diagnostics_are_reset_every_call() -> None:
    rng = np.random.default_rng(13)
    solver = WDLSPrioritySolver()
    solver.solve([random_level(rng, 2, 5), random_level(rng, 2, 5), random_level(rng, 1, 5)])
    assert len(solver.last_damping) == len(solver.last_sigma_min) == len(solver.last_rank) == 3
    solver.solve([random_level(rng, 2, 5)])
    assert len(solver.last_damping) == len(solver.last_sigma_min) == len(solver.last_rank) == 1
    assert all(isinstance(r, int) for r in solver.last_rank)
    assert all(isinstance(v, float) for v in solver.last_damping + solver.last_sigma_min)


# --------------------------------------------------------------------------------------
# Fast paths of the implementation (closed-form r = 1 level, unit weights, wq cache)
# --------------------------------------------------------------------------------------
def pose_then_task(rng: np.random.Generator, m2: int, *, scale: float = 1.0) -> list[PriorityLevel]:
    """A 6-row level and an m2-row level for n = 7: the second level has r = 1 left."""
    second = random_level(rng, m2, 7)
    second.A = scale * second.A
    return [random_level(rng, 6, 7), second]


@pytest.mark.parametrize("damping", ["variable", 0.0, 0.3])
@pytest.mark.parametrize("with_wq", [False, True])
@pytest.mark.parametrize("seed", range(8))
def test_one_direction_left_closed_form_matches_lapack(
    monkeypatch: pytest.MonkeyPatch, damping: str | float, with_wq: bool, seed: int
) -> None:
    rng = np.random.default_rng(200 + seed)
    m2 = int(rng.integers(1, 8))
    levels = pose_then_task(rng, m2)
    if seed % 2:  # make the remaining direction weak, so that the level is damped
        levels[1] = PriorityLevel(A=1e-2 * levels[1].A, ydot=levels[1].ydot, wy=levels[1].wy)
    if seed % 4 == 3 and m2 > 1:  # a switched-off row in the r = 1 level
        wy = levels[1].wy.copy()
        wy[0] = 0.0
        levels[1] = PriorityLevel(A=levels[1].A, ydot=levels[1].ydot, wy=wy)
    wq = rng.uniform(0.2, 5.0, 7) if with_wq else None
    solver = WDLSPrioritySolver(damping=damping, compiled=False)  # type: ignore[arg-type]
    fast = solver.solve(levels, wq=wq)
    diagnostics = (solver.last_damping, solver.last_sigma_min, solver.last_rank)
    monkeypatch.setattr(wdls_numpy, "_BB_MAX", 0.0)  # disables the closed form
    lapack_solver = WDLSPrioritySolver(damping=damping, compiled=False)  # type: ignore[arg-type]
    reference = lapack_solver.solve(levels, wq=wq)
    np.testing.assert_allclose(fast, reference, rtol=1e-12, atol=1e-12)
    assert diagnostics[2] == lapack_solver.last_rank == [6, 1]
    np.testing.assert_allclose(diagnostics[0], lapack_solver.last_damping, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(diagnostics[1], lapack_solver.last_sigma_min, rtol=1e-12)
    if damping == 0.0:
        np.testing.assert_allclose(
            fast, hierarchical_reference(levels, np.ones(7) if wq is None else wq), atol=1e-9
        )


@pytest.mark.parametrize("scale", [1e160, 1e-150])
def test_one_direction_left_with_extreme_scale(scale: float) -> None:
    """Where σ² would over- or underflow, the solver uses LAPACK's scaled SVD."""
    rng = np.random.default_rng(31)
    levels = pose_then_task(rng, 3, scale=scale)
    solver = undamped()
    qdot = solver.solve(levels)
    null_dir = null_space(np.sqrt(levels[0].wy)[:, None] * levels[0].A)[:, 0]
    ly2 = np.sqrt(levels[1].wy)
    b = (ly2[:, None] * levels[1].A) @ null_dir
    b_max = float(np.max(np.abs(b)))
    expected_sigma = b_max * float(np.linalg.norm(b / b_max))  # ‖b‖ without overflow
    assert solver.last_sigma_min[1] == pytest.approx(expected_sigma, rel=1e-9)
    assert np.all(np.isfinite(qdot))
    if scale > 1.0:
        assert solver.last_rank == [6, 1]
        np.testing.assert_allclose(qdot, hierarchical_reference(levels, np.ones(7)), atol=1e-9)
    else:  # σ is far below the rank tolerance: the level is rank 0 and changes nothing
        assert solver.last_rank == [6, 0]
        np.testing.assert_array_equal(qdot, solver.solve(levels[:1]))


@pytest.mark.parametrize("with_wq", [False, True])
@pytest.mark.parametrize("seed", range(6))
def test_unit_weights_match_the_general_path(with_wq: bool, seed: int) -> None:
    rng = np.random.default_rng(300 + seed)
    n = 7
    dims = [int(rng.integers(1, 9)) for _ in range(3)]
    unit = [random_level(rng, m, n, weights=False) for m in dims]
    wq = rng.uniform(0.2, 5.0, n) if with_wq else None
    copies = [(lv.A.copy(), lv.ydot.copy(), lv.wy.copy()) for lv in unit]
    solver = undamped()
    qdot = solver.solve(unit, wq=wq)
    ranks = list(solver.last_rank)
    # All inputs untouched (LAPACK must not work in place on the caller's A) ...
    for lv, (A, ydot, wy) in zip(unit, copies, strict=True):
        np.testing.assert_array_equal(lv.A, A)
        np.testing.assert_array_equal(lv.ydot, ydot)
        np.testing.assert_array_equal(lv.wy, wy)
    # ... and the same result as through the general (weighted) arithmetic.
    np.testing.assert_allclose(
        qdot, hierarchical_reference(unit, np.ones(n) if wq is None else wq), atol=1e-8
    )
    almost = [PriorityLevel(A=lv.A, ydot=lv.ydot, wy=np.nextafter(lv.wy, 2.0)) for lv in unit]
    np.testing.assert_allclose(solver.solve(almost, wq=wq), qdot, atol=1e-12)
    assert solver.last_rank == ranks
    fortran = [PriorityLevel(A=np.asfortranarray(lv.A), ydot=lv.ydot, wy=lv.wy) for lv in unit]
    np.testing.assert_allclose(solver.solve(fortran, wq=wq), qdot, atol=1e-12)
    for lv, (A, _, _) in zip(fortran, copies, strict=True):
        np.testing.assert_array_equal(lv.A, A)


def test_wq_cache_follows_the_values_not_the_array() -> None:
    rng = np.random.default_rng(41)
    levels = [random_level(rng, 3, 7), random_level(rng, 2, 7)]
    wq = rng.uniform(0.5, 2.0, 7)
    solver = WDLSPrioritySolver()
    first = solver.solve(levels, wq=wq)
    np.testing.assert_array_equal(solver.solve(levels, wq=wq.copy()), first)
    wq[2] = 50.0  # changed in place: same object, new values
    changed = solver.solve(levels, wq=wq)
    np.testing.assert_array_equal(changed, WDLSPrioritySolver().solve(levels, wq=wq))
    assert np.linalg.norm(changed - first) > 1e-3
    wq[4] = 0.0  # and an invalid value is still rejected
    with pytest.raises(ValueError, match="wq must be finite and > 0"):
        solver.solve(levels, wq=wq)
    np.testing.assert_array_equal(solver.solve(levels), WDLSPrioritySolver().solve(levels))
    # The result is a fresh writeable array, never the cached Lq⁻¹ or an input.
    result = solver.solve(levels, wq=np.ones(7))
    expected = result.copy()
    assert result.flags.writeable
    result += 1.0
    np.testing.assert_array_equal(solver.solve(levels, wq=np.ones(7)), expected)


def test_invalid_input_is_rejected_before_any_state_change() -> None:
    rng = np.random.default_rng(43)
    good = random_level(rng, 3, 5)
    solver = WDLSPrioritySolver()
    solver.solve([good, random_level(rng, 2, 5)])
    diagnostics = (solver.last_damping, solver.last_sigma_min, solver.last_rank)
    bad_wy = PriorityLevel(A=np.ones((2, 5)), ydot=np.ones(2), wy=np.array([1.0, -1.0]))
    # The level error wins over the wq error, as with a validation pass before solving.
    with pytest.raises(ValueError, match="level 1 wy must be ≥ 0"):
        solver.solve([good, bad_wy], wq=np.ones(4), lower=-np.ones(5))
    with pytest.raises(ValueError, match="wq must have shape"):
        solver.solve([good], wq=np.ones(4), lower=-np.ones(5))
    # A later invalid level is found even when the null space is already used up.
    full = random_level(rng, 5, 5)
    with pytest.raises(ValueError, match="level 1 wy must be ≥ 0"):
        solver.solve([full, bad_wy])
    assert (solver.last_damping, solver.last_sigma_min, solver.last_rank) == diagnostics
    # No bounds warning was used up by the failed calls.
    with pytest.warns(RuntimeWarning, match="QP"):
        solver.solve([good], lower=-np.ones(5))


@pytest.mark.parametrize("weights", [False, True])
@pytest.mark.parametrize("with_wq", [False, True])
def test_lapack_fallback_rebuilds_an_overwritten_input(
    monkeypatch: pytest.MonkeyPatch, weights: bool, with_wq: bool
) -> None:
    rng = np.random.default_rng(44)
    levels = [random_level(rng, 3, 7, weights=weights), random_level(rng, 9, 7, weights=weights)]
    wq = rng.uniform(0.5, 2.0, 7) if with_wq else None
    copies = [lv.A.copy() for lv in levels]
    reference = WDLSPrioritySolver().solve(levels, wq=wq)
    calls: list[bool] = []

    def failing(a: FloatArray, **kwargs: object) -> tuple[FloatArray, FloatArray, FloatArray, int]:
        calls.append(bool(kwargs.get("overwrite_a")))
        if calls[-1]:
            a[...] = np.nan  # LAPACK may leave garbage in an input it may overwrite
        return np.zeros((1, 1)), np.zeros(1), np.zeros((1, 1)), 1

    monkeypatch.setattr(wdls_numpy, "_dgesvd", failing)
    qdot = WDLSPrioritySolver(compiled=False).solve(levels, wq=wq)  # the NumPy path
    assert len(calls) == 2
    np.testing.assert_allclose(qdot, reference, atol=1e-10)
    for lv, A in zip(levels, copies, strict=True):
        np.testing.assert_array_equal(lv.A, A)
