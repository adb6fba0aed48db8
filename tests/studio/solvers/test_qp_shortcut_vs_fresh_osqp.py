"""The certified shortcut against *fresh OSQP problems* built from scratch in the test.

The QP solvers skip OSQP on a tick whose previous active set certifies the optimum, and
only then push the tick's values into OSQP (instead of ``update()`` on every tick). These
tests check both halves of that against OSQP problems that are set up anew from the
levels on every tick (no warm start, no shared state, tight tolerance):

* the shortcut's answer equals the fresh solve (1e-6) over many ticks in which the set of
  joints at a bound changes;
* on a tick that is not certified, the ADMM run of the persistent problem (with the pushed
  values) is the ADMM answer of a fresh problem with the same values, and so is the final
  answer.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import osqp
import pytest
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.optimize import lsq_linear

from studio.solvers.benchmarking import PandaFrameProblem
from studio.solvers.cascade_qp import CascadeQPSolver
from studio.solvers.levels import PriorityLevel
from studio.solvers.osqp_problem import PersistentQP, qp_settings
from studio.solvers.weighted_qp import WeightedQPSolver

FloatArray = NDArray[np.float64]
N = 7
TIGHT = {
    "verbose": False,
    "eps_abs": 1e-11,
    "eps_rel": 1e-11,
    "max_iter": 400000,
    "eps_prim_inf": 1e-12,
    "eps_dual_inf": 1e-12,
    "polishing": False,
    "warm_starting": False,
}

USABLE = (
    osqp.SolverStatus.OSQP_SOLVED,
    osqp.SolverStatus.OSQP_SOLVED_INACCURATE,
    osqp.SolverStatus.OSQP_MAX_ITER_REACHED,
)


def fresh_osqp(
    P: FloatArray, q: FloatArray, C: FloatArray, lo: FloatArray, hi: FloatArray
) -> FloatArray:
    """``argmin ½ xᵀPx + qᵀx  s.t. lo ≤ Cx ≤ hi`` by a new OSQP problem (tight tolerance)."""
    problem = osqp.OSQP()
    problem.setup(
        sp.csc_matrix(np.triu(P)),
        q.copy(),
        sp.csc_matrix(C),
        np.clip(lo, -1e30, 1e30),
        np.clip(hi, -1e30, 1e30),
        **TIGHT,
    )
    result = problem.solve(raise_error=False)
    assert result.info.status_val == osqp.SolverStatus.OSQP_SOLVED, result.info.status
    return np.array(result.x)


def fresh_osqp_exact(
    P: FloatArray, q: FloatArray, C: FloatArray, lo: FloatArray, hi: FloatArray
) -> FloatArray:
    """:func:`fresh_osqp`, then the exact KKT solution on the active set OSQP found.

    ADMM alone is accurate only to its (scaled) tolerance, which on the weighted QP's cost
    (condition ~1e8: hard rows weigh 1e6) leaves errors of ~1e-3; OSQP's own polishing
    gives up when it sees no active row. So the active rows (equalities, and rows with a
    multiplier or at a bound) get the textbook treatment: ``[P Caᵀ; Ca 0] (x, λ) =
    (−q, b)`` by least squares (fine for a semidefinite P and dependent rows).
    """
    problem = osqp.OSQP()
    problem.setup(
        sp.csc_matrix(np.triu(P)),
        q.copy(),
        sp.csc_matrix(C),
        np.clip(lo, -1e30, 1e30),
        np.clip(hi, -1e30, 1e30),
        **TIGHT,
    )
    result = problem.solve(raise_error=False)
    # (ADMM's answer only suggests the active set: an inaccurate one is good enough)
    assert result.info.status_val in USABLE, result.info.status
    x = np.array(result.x)
    y = np.array(result.y)
    z = C @ x
    scale = 1e-6 * (1.0 + np.abs(y).max())
    at_lower = (lo == hi) | (y < -scale) | (z <= lo + 1e-9)
    at_upper = ~at_lower & ((y > scale) | (z >= hi - 1e-9))
    n = P.shape[0]
    for _ in range(20):  # primal-dual active-set steps until a KKT point
        rows = np.flatnonzero(at_lower | at_upper)
        b = np.where(at_lower, lo, hi)[rows]
        Ca = C[rows]
        na = rows.size
        K = np.block([[P, Ca.T], [Ca, np.zeros((na, na))]])
        solution = np.linalg.lstsq(K, np.concatenate([-q, b]), rcond=None)[0]
        x, lam = solution[:n], solution[n:]
        z = C @ x
        primal = 1e-9 * (1.0 + np.abs(z).max())
        dual = 1e-9 * (1.0 + np.abs(lam).max(initial=0.0))
        below = z < lo - primal
        beyond = z > hi + primal
        # λ > 0 pushes C x down: a row held at its lower bound needs λ ≤ 0, at upper ≥ 0.
        wrong = np.zeros(C.shape[0], dtype=bool)
        wrong[rows] = (lo[rows] != hi[rows]) & (
            (at_lower[rows] & (lam > dual)) | (at_upper[rows] & (lam < -dual))
        )
        if not (below.any() or beyond.any()) and (
            not wrong.any()
            or _sign_correct_multipliers_exist(P @ x + q, Ca, at_lower[rows], lo[rows] == hi[rows])
        ):
            return x
        at_lower = (at_lower & ~wrong) | below
        at_upper = (at_upper & ~wrong) | beyond
    raise AssertionError("no KKT point on the active sets around OSQP's solution")


def _sign_correct_multipliers_exist(
    gradient: FloatArray, Ca: FloatArray, lower: NDArray[np.bool_], equal: NDArray[np.bool_]
) -> bool:
    """Whether ``gradient + Caᵀ λ = 0`` has a solution with λ ≤ 0 on lower-active rows and
    λ ≥ 0 on upper-active ones (equality rows free): with dependent active rows the
    least-squares λ may have a wrong sign although a right one exists."""
    lb = np.where(equal | ~lower, np.where(equal, -np.inf, 0.0), -np.inf)
    ub = np.where(equal | lower, np.where(equal, np.inf, 0.0), np.inf)
    fit = lsq_linear(Ca.T, -gradient, bounds=(lb, ub), method="bvls", tol=1e-14)
    residual = np.abs(Ca.T @ fit.x + gradient).max()
    return bool(residual <= 1e-8 * (1.0 + np.abs(gradient).max()))


def cost(level: PriorityLevel, factor: float = 1.0) -> tuple[FloatArray, FloatArray]:
    """``(AᵀWA, −AᵀWẏ°d)`` of an equality level, times ``factor``."""
    AtW = level.A.T * (factor * level.wy)
    return AtW @ level.A, -AtW @ level.ydot


def fresh_weighted(
    levels: list[PriorityLevel], lo: FloatArray, hi: FloatArray, *, slack_weight: float = 1e6
) -> FloatArray:
    """The weighted QP (level 1 hard with ``slack_weight``, ε = 1e-6) by fresh OSQP."""
    P = 1e-6 * np.eye(N)
    q = np.zeros(N)
    for k, level in enumerate(levels):
        Pk, qk = cost(level, slack_weight if k == 0 else 1.0)
        P += Pk
        q += qk
    return fresh_osqp_exact(P, q, np.eye(N), lo, hi)


def fresh_cascade(levels: list[PriorityLevel], lo: FloatArray, hi: FloatArray) -> FloatArray:
    """The cascade level by level (achieved outputs as equalities) by fresh OSQP problems."""
    x = np.clip(np.zeros(N), lo, hi)
    for k, level in enumerate(levels):
        P, q = cost(level)
        if k == len(levels) - 1:
            P = P + 1e-6 * np.eye(N)
        above = np.vstack([np.eye(N)] + [lv.A for lv in levels[:k]])
        achieved = above[N:] @ x
        x = fresh_osqp_exact(
            P, q, above, np.concatenate([lo, achieved]), np.concatenate([hi, achieved])
        )
        x = np.clip(x, lo, hi)  # (the exact solve may leave the box by rounding)
    return x


def held_joints(qdot: FloatArray, lo: FloatArray, hi: FloatArray) -> tuple[bool, ...]:
    """Which joints are at a bound (the box part of the active set)."""
    return tuple(bool(v) for v in (np.abs(qdot - lo) < 1e-9) | (np.abs(qdot - hi) < 1e-9))


@pytest.mark.parametrize("kind", ["weighted", "cascade"])
def test_shortcut_equals_fresh_osqp_across_active_set_changes(kind: str) -> None:
    """400 Panda ticks, bounds squeezed in phases: certified answers = fresh OSQP (1e-6)."""
    split = kind == "cascade"
    problem = PandaFrameProblem(split=split)
    solver = WeightedQPSolver() if kind == "weighted" else CascadeQPSolver()
    reference = fresh_weighted if kind == "weighted" else fresh_cascade
    certified_sets: set[tuple[bool, ...]] = set()
    uncertified = 0
    for tick in range(400):
        problem.update_levels()
        lower, upper = problem.bounds()
        lower, upper = lower.copy(), upper.copy()
        # Phases with different squeezed joints: the held joints change several times.
        phase = (tick // 50) % 4
        if phase == 1:
            lower = np.maximum(lower, -0.05)
            upper = np.minimum(upper, 0.05)
        elif phase == 2:
            upper[[0, 3]] = np.minimum(upper[[0, 3]], -0.01)
            lower[[0, 3]] = np.minimum(lower[[0, 3]], -0.5)
        elif phase == 3:
            lower[5] = max(lower[5], 0.02)
            upper[5] = max(upper[5], 0.5)
        qdot = solver.solve(problem.levels, lower=lower, upper=upper).copy()
        report = solver.last_report
        expected = reference(problem.levels, lower, upper)
        np.testing.assert_allclose(qdot, expected, rtol=0, atol=1e-6, err_msg=f"tick {tick}")
        if all(report.certified):
            certified_sets.add(held_joints(qdot, lower, upper))
        else:
            uncertified += 1
        problem.advance(qdot)
    # The shortcut was taken with several different sets of held joints, and the active
    # set changes forced ADMM runs too.
    assert len(certified_sets) >= 3, certified_sets
    assert uncertified >= 4


def _recording(qp: PersistentQP, runs: list[FloatArray]) -> None:
    """Record the raw ADMM solution of every OSQP run of ``qp`` (before polishing)."""
    original: Callable[..., Any] = qp._run

    def run(problem: Any, raw: Any) -> tuple[int, FloatArray, FloatArray]:
        status, x, y = original(problem, raw)
        runs.append(x.copy())
        return status, x, y

    qp._run = run  # type: ignore[method-assign]


def test_admm_after_certified_ticks_sees_the_pushed_values() -> None:
    """Certified ticks leave OSQP behind; the next ADMM run must solve the *current* QP."""
    rng = np.random.default_rng(5)
    M = rng.standard_normal((N, N))
    P0 = M @ M.T + 0.5 * np.eye(N)
    mask = np.eye(N, dtype=bool)
    settings = qp_settings(eps=1e-11, max_iter=400000)
    qp = PersistentQP(N, 0, mask, settings, polish=True, coarse_eps=None, n_box=N, shortcut=True)
    runs: list[FloatArray] = []
    _recording(qp, runs)
    lo = -np.ones(N)
    hi = np.ones(N)
    q = rng.standard_normal(N)
    certified = 0
    for tick in range(60):
        q += 0.02 * rng.standard_normal(N)  # small changes: the shortcut holds
        qp.H[...] = P0 + 0.01 * np.sin(0.1 * tick) * np.eye(N)
        qp.q[...] = q
        qp.l[...] = lo
        qp.u[...] = hi
        x = qp.solve().copy()
        certified += qp.certified
        np.testing.assert_allclose(x, fresh_osqp(qp.P, qp.q, np.eye(N), lo, hi), atol=1e-6)
    assert certified >= 55  # OSQP has not seen the values of these ticks
    old_optimum = x

    # A jump that changes the active set: no certificate, ADMM must run on the new values.
    q_new = 5.0 * rng.standard_normal(N)
    qp.q[...] = q_new
    qp.l[...] = lo - 0.3
    runs.clear()
    x = qp.solve().copy()
    assert not qp.certified and runs
    expected = fresh_osqp(qp.P, qp.q, np.eye(N), qp.l, qp.u)
    assert np.abs(expected - old_optimum).max() > 1e-2  # a stale OSQP would be far off
    np.testing.assert_allclose(runs[0], expected, rtol=0, atol=1e-6)  # the raw ADMM answer
    np.testing.assert_allclose(x, expected, rtol=0, atol=1e-6)  # and the polished one


@pytest.mark.parametrize("kind", ["weighted", "cascade"])
def test_uncertified_ticks_of_the_solvers_equal_fresh_osqp(kind: str) -> None:
    """After certified ticks, a jump of the target: the ADMM tick = a fresh OSQP solve."""
    problem = PandaFrameProblem(split=kind == "cascade")
    solver = WeightedQPSolver() if kind == "weighted" else CascadeQPSolver()
    reference = fresh_weighted if kind == "weighted" else fresh_cascade
    checked = 0
    for tick in range(240):
        problem.update_levels()
        lower, upper = problem.bounds()
        lower, upper = lower.copy(), upper.copy()
        if tick % 60 == 59:  # a sudden squeeze of every bound: the active set changes
            lower = np.maximum(lower, -0.02)
            upper = np.minimum(upper, 0.02)
        qdot = solver.solve(problem.levels, lower=lower, upper=upper).copy()
        if tick % 60 == 59:
            assert not all(solver.last_report.certified)
            np.testing.assert_allclose(
                qdot, reference(problem.levels, lower, upper), rtol=0, atol=1e-6
            )
            checked += 1
        elif tick % 60 == 58:
            assert all(solver.last_report.certified)  # the ticks before were certified
        problem.advance(qdot)
    assert checked == 4


def test_cascade_one_qp_shortcut_with_held_joints_equals_fresh_osqp() -> None:
    """The cascade's one-QP shortcut (upper levels achieved) with a joint held at a bound."""
    problem = PandaFrameProblem(split=True)
    solver = CascadeQPSolver()
    one_qp: list[tuple[int, int]] = []
    for tick in range(120):
        problem.update_levels()
        lower, upper = problem.bounds()
        lower, upper = lower.copy(), upper.copy()
        if tick >= 20:  # joint 2 must move down faster than it wants: held at −0.3
            upper[2] = -0.3
            lower[2] = min(lower[2], -0.6)
        before = len(one_qp)
        qdot = solver.solve(problem.levels, lower=lower, upper=upper).copy()
        if tick == 0:
            _count_one_qp_ticks(solver, one_qp)
        if len(one_qp) > before and tick > 25:  # this tick was the one-QP shortcut's
            assert one_qp[-1] == (6, 1)  # 6 rows above as equalities, 1 joint held
            np.testing.assert_allclose(
                qdot, fresh_cascade(problem.levels, lower, upper), rtol=0, atol=1e-6
            )
            assert qdot[2] == pytest.approx(-0.3, abs=1e-12)
            for level in problem.levels[:2]:  # the shortcut's premise: levels above met
                np.testing.assert_allclose(level.A @ qdot, level.ydot, atol=1e-8)
        problem.advance(qdot)
    assert sum(1 for _, held in one_qp if held == 1) > 80


def _count_one_qp_ticks(solver: CascadeQPSolver, seen: list[tuple[int, int]]) -> None:
    """Record, for every tick the one-QP shortcut answers, its equality rows and held joints."""
    structure = solver._structure
    assert structure is not None and structure.shortcut is not None
    shortcut = structure.shortcut
    original = shortcut.solve

    def solve(*args: Any) -> FloatArray | None:
        x = original(*args)
        if x is not None:
            assert shortcut.held is not None
            seen.append((int(shortcut.held.rows.size), int(shortcut.held.held.size)))
        return x

    shortcut.solve = solve  # type: ignore[method-assign]
    original_compiled = shortcut.solve_compiled

    def solve_compiled(*args: Any) -> FloatArray | None:
        """The compiled one-QP tick (its NumPy fallback calls ``solve`` above)."""
        before = shortcut.compiled_solves
        x = original_compiled(*args)
        if shortcut.compiled_solves > before:
            assert x is not None and shortcut.held is not None
            seen.append((int(shortcut.held.rows.size), int(shortcut.held.held.size)))
        return x

    shortcut.solve_compiled = solve_compiled  # type: ignore[method-assign]


def test_cascade_one_qp_shortcut_with_range_rows_above_equals_fresh_osqp() -> None:
    """Range rows on the level above (free at times, held at an end at others).

    With the range level met (its rows inside their ranges, slack 0), the cascade is one
    QP: the task + ε‖q̇‖² subject to the ranges and the box, here solved by fresh OSQP.
    """
    rng = np.random.default_rng(21)
    a = rng.standard_normal((2, N))
    ranges = PriorityLevel(
        a,
        np.zeros(2),
        np.ones(2),
        np.array([True, True]),
        np.array([-0.3, -np.inf]),
        np.array([0.3, 0.2]),
    )
    task = PriorityLevel(rng.standard_normal((3, N)), np.zeros(3), np.ones(3))
    solver = CascadeQPSolver()
    lower = -np.full(N, 1.5)
    upper = np.full(N, 1.5)
    C = np.vstack([np.eye(N), a])
    one_qp: list[tuple[int, int]] = []
    for tick in range(300):
        # The task wants velocities that move a q̇ in and out of the ranges.
        task.ydot[:] = 0.8 * np.sin(0.03 * tick + np.arange(3))
        qdot = solver.solve([ranges, task], lower=lower, upper=upper).copy()
        if tick == 0:
            _count_one_qp_ticks(solver, one_qp)
        P, q = cost(task)
        expected = fresh_osqp_exact(
            P + 1e-6 * np.eye(N),
            q,
            C,
            np.concatenate([lower, ranges.ydot_min]),
            np.concatenate([upper, ranges.ydot_max]),
        )
        np.testing.assert_allclose(qdot, expected, rtol=0, atol=1e-6, err_msg=f"tick {tick}")
    assert len(one_qp) > 200
    # the ranges free in some ticks, one held at an end in others
    assert {rows for rows, _ in one_qp} >= {0, 1}
