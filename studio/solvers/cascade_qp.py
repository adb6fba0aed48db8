"""Cascade (hierarchical) QP priority solver: a strict hierarchy of any number of levels.

As in hierarchical QP (Kanoun et al. 2011, Escande et al. 2014, eTaSL), level ``k`` is one
QP over ``x = (q̇, s_k)`` that minimises its own weighted residual subject to the joint
bounds and to what the levels above achieved::

    min  ‖A_k^eq q̇ − ẏ°d_k^eq‖²_{Wy_k} + slack_weight Σ_r wy_r s_r²  (+ ε q̇ᵀ Wq q̇, last level)
    s.t. ẏmin_r ≤ a_r q̇ − s_r ≤ ẏmax_r                 inequality rows r of level k
         a_j q̇ = a_j q̇*                                equality rows of levels j < k
         min(ẏmin_j, a_j q̇*) ≤ a_j q̇ ≤ max(ẏmax_j, a_j q̇*)   inequality rows of levels j < k
         lower ≤ q̇ ≤ upper

where ``q̇*`` is the solution of the level before. So a level keeps every output value that
the levels above achieved, and every inequality keeps the relaxation its own level needed
(its range widened by exactly that level's slack, no more); a lower level can never degrade
a higher one. ``q̇*`` is itself feasible for the next level (it is clipped into the box
before the achieved values are taken from it), so no level's QP is ever infeasible; the
inequality rows of the level being solved are elastic. Within a level the inequality slacks
weigh ``slack_weight`` times the equality rows (default 1e6: an inequality gives way only
when the level's equalities cannot make room); ``slack_weight=1`` treats both alike.

Regularisation and the minimum-norm solution: the levels are solved without regularisation
(OSQP handles the semidefinite cost, and the achieved outputs of a least-squares level are
unique even where q̇ is not), except the *last* level that has active rows, which adds
``ε q̇ᵀ Wq q̇``. That selects, among all q̇ that are lexicographically optimal, the one
closest to the ``Wq``-minimum-norm solution — the solution of the undamped WDLS solver when
no bound or inequality is active — up to a bias of order ``ε / σ²`` (σ the smallest
singular value of the last level's rows in the remaining null space); no extra QP is
needed. With ``ε = 0`` q̇ is not unique in redundant directions (OSQP returns the one
closest to its warm start).

The last level's QP is polished to its exact optimum (coarse ADMM, then the active-set
KKT solve of :meth:`~studio.solvers.osqp_problem.PersistentQP._polish`); the levels above
run ADMM to the full tolerance ``eps`` and are then polished too (their cost is only
semidefinite, so their ``q̇`` is not unique, but their achieved outputs are; the polished
point is one exact optimum). Every level takes the certified shortcut of
:mod:`studio.solvers.osqp_problem` when the previous tick's active set still gives a KKT
point of its QP (no ADMM run). Before all that, a tick of a cascade whose last level has
only equality rows, and whose upper levels were met in the tick before, tries the one-QP
shortcut of :mod:`studio.solvers.cascade_shortcut` (every level above the last met
exactly: one Schur-complement KKT solve, certified, instead of one QP per level). In the
rare case that OSQP neither converges nor can be polished (seen only with levels whose
inequality rows are far out of reach), the level's result is used only if it keeps what
the levels above achieved (to 1e-7); otherwise the level keeps the q̇ of the levels above
and its status says ``(unusable result, level skipped)`` — strictness is never traded for
a lower level.

Levels whose rows are all switched off (``wy = 0``) are skipped (no QP solved). OSQP is set
up once per structure (one persistent problem per level); before an ADMM run it is updated
with the tick's values and warm-started; see :mod:`studio.solvers.osqp_problem`. The
final q̇ is clipped into ``[lower, upper]`` (the exact projection onto the box).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from studio.solvers.cascade_shortcut import AchievedShortcut
from studio.solvers.levels import FloatArray, PriorityLevel
from studio.solvers.osqp_problem import COARSE_EPS, PersistentQP
from studio.solvers.qp_base import Box, QPSolverBase, QPStructure
from studio.solvers.qp_stack import LevelStack
from studio.solvers.reports import SolveReport

__all__ = ["CascadeQPSolver"]


@functools.cache
def _one_qp_kernel() -> Callable[..., int]:
    """The compiled one-QP tick, compiled (or loaded from numba's cache) on the first call,
    when a cascade solver is built: never in a control tick."""
    # deferred: numba is imported only where a QP solver is built
    from studio.solvers.compiled_cascade import one_qp_kernel

    return one_qp_kernel()

#: Largest violation [row units] of the constraints of the levels above that an unconverged,
#: unpolished level result may have to be used (else the level keeps the q̇ from above).
_FEASIBILITY = 1e-7


class _CascadeLevel:
    """The persistent QP of one level of the cascade and the rows it reads."""

    def __init__(
        self,
        stack: LevelStack,
        k: int,
        nb: int,
        slack_weight: float,
        settings: dict[str, object],
        polish: bool,
        coarse_eps: float | None,
    ) -> None:
        n = stack.n
        self.start = int(stack.offsets[k])
        self.stop = int(stack.offsets[k + 1])
        self.prev = self.start  # rows 0 … start−1 belong to the levels above
        own_ineq = np.flatnonzero(stack.is_ineq[self.start : self.stop])
        self.ineq_rows = self.start + own_ineq  # stacked indices
        self.eq_mask = (~stack.is_ineq[self.start : self.stop]).astype(np.float64)
        self.prev_ineq = stack.is_ineq[: self.prev].copy()
        self.prev_has_ineq = bool(self.prev_ineq.any())
        ns = self.ineq_rows.size
        self.nb = nb
        m = nb + self.prev + ns
        mask = np.zeros((m, n + ns), dtype=bool)
        mask[np.arange(nb), np.arange(nb)] = True
        mask[nb:, :n] = True
        mask[nb + self.prev + np.arange(ns), n + np.arange(ns)] = True
        self.qp = PersistentQP(
            n, ns, mask, settings, polish=polish, coarse_eps=coarse_eps, n_box=nb
        )
        self.qp.C[np.arange(nb), np.arange(nb)] = 1.0
        self.qp.C[nb + self.prev + np.arange(ns), n + np.arange(ns)] = -1.0
        self.slack_weight = slack_weight
        rows = self.stop - self.start
        self.weff = np.zeros(rows)
        self.AtW = np.zeros((n, rows))
        self.g = np.zeros(n)
        self.H_diag = self.qp.H_diag
        self.H_contiguous = bool(self.qp.H.flags.c_contiguous)
        qp = self.qp
        #: Views of the buffers this level reads and writes every tick.
        self.A_k = stack.A[self.start : self.stop]
        self.wy_k = stack.wy[self.start : self.stop]
        self.ydot_k = stack.ydot[self.start : self.stop]
        self.all_eq = not own_ineq.size
        self.A_prev = stack.A[: self.prev]
        self.q_dense = qp.q[:n]
        self.l_box = qp.l[:nb]
        self.u_box = qp.u[:nb]
        self.C_prev = qp.C[nb : nb + self.prev, :n]
        self.l_prev = qp.l[nb : nb + self.prev]
        self.u_prev = qp.u[nb : nb + self.prev]


class _CascadeStructure(QPStructure):
    """Stacked level buffers, one :class:`_CascadeLevel` per level and the shortcut.

    ``shortcut`` (:class:`AchievedShortcut`) exists where the last level's rows are all
    equalities.
    """

    def __init__(
        self,
        n: int,
        rows: list[int],
        inequality: list[NDArray[np.bool_] | None],
        has_bounds: bool,
        slack_weight: float,
        settings: dict[str, object],
        polish: bool,
    ) -> None:
        super().__init__(n, rows, inequality, has_bounds)
        self.levels = [
            _CascadeLevel(
                self.stack,
                k,
                self.nb,
                slack_weight,
                settings,
                polish,
                COARSE_EPS if k == len(rows) - 1 else None,
            )
            for k in range(len(rows))
        ]
        self.reg_wq = np.zeros(n)
        self.has_ineq = bool(self.stack.is_ineq.any())
        # The one-QP shortcut needs a last level of equality rows (the levels above may have
        # range rows).
        last_ineq = bool(rows) and bool(self.stack.is_ineq[int(self.stack.offsets[-2]) :].any())
        self.shortcut = None if last_ineq or not rows else AchievedShortcut(self.stack)
        self.prox = 1e-8
        self._prox_for: tuple[float, list[float]] | None = None

    def set_prox(self, regularization: float, wq: FloatArray) -> None:
        """Polishing proximal weight and ``ε Wq`` of the regularised (last) level, cached."""
        wq_list: list[float] = wq.tolist()
        if self._prox_for != (regularization, wq_list):
            np.multiply(regularization, wq, out=self.reg_wq)
            prox = 1e-8
            if regularization > 0.0 and wq_list:
                prox = min(prox, 1e-2 * regularization * min(wq_list))
            self.prox = max(prox, 1e-14)
            self._prox_for = (regularization, wq_list)


class CascadeQPSolver(QPSolverBase[_CascadeStructure]):
    """Strict-priority cascade of QPs (hierarchical QP), one OSQP problem per level.

    See the module docstring for the QP of every level. Units: ``q̇`` in rad/s (m/s), rows
    in the output velocity units of their level.

    Attributes:
        last_report: Diagnostics of the last :meth:`solve` (:class:`SolveReport`): a slack
            entry for every row of every level that gave way by more than 1e-7 (an equality
            row's residual ``|a q̇ − ẏ°d|``, an inequality row's distance outside its range),
            joint bounds that had to be repaired (``lower > upper``), the OSQP status and
            iterations of every level solved, and whether OSQP was set up in that call.
    """

    name = "cascade_qp"
    _repr_options = (*QPSolverBase._repr_options, "compiled")

    def __init__(
        self,
        *,
        regularization: float = 1e-6,
        slack_weight: float = 1e6,
        eps: float = 1e-9,
        max_iter: int = 4000,
        polishing: bool = True,
        compiled: bool = True,
    ) -> None:
        """Create the solver.

        Args:
            regularization: ``ε`` of ``ε q̇ᵀ Wq q̇`` in the last level (≥ 0) [cost per
                (rad/s)²].
            slack_weight: Weight of a level's inequality slacks relative to its equality rows
                (> 0).
            eps: Absolute and relative OSQP tolerance (> 0).
            max_iter: OSQP iteration limit per level (≥ 1).
            polishing: Polish the ADMM solution on its active set (exact to ~1e-10;
                recommended; see :meth:`PersistentQP._polish`); it also enables the
                certified shortcuts.
            compiled: Solve the one-QP ticks with the compiled kernel (numba; compiled or
                loaded from its cache here; the same bits as the NumPy path; see
                :mod:`studio.solvers.compiled_cascade`).

        Raises:
            ValueError: On an out-of-range argument.
        """
        super().__init__(
            regularization=regularization,
            slack_weight=slack_weight,
            eps=eps,
            max_iter=max_iter,
            polishing=polishing,
        )
        self.compiled = bool(compiled)
        #: The compiled one-QP tick (None: off), and how many solves it took so far.
        self._one_qp = _one_qp_kernel() if compiled and polishing else None
        self.compiled_solves = 0

    def __getstate__(self) -> dict[str, object]:
        """Pickled without the kernel: :meth:`__setstate__` takes the unpickling process's."""
        return {**self.__dict__, "_one_qp": None}

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self._one_qp = _one_qp_kernel() if self.compiled and self.polishing else None

    def _build(
        self, n: int, rows: list[int], inequality: list[NDArray[np.bool_] | None], has_bounds: bool
    ) -> _CascadeStructure:
        return _CascadeStructure(
            n, rows, inequality, has_bounds, self.slack_weight, self._settings, self.polishing
        )

    def solve(
        self,
        levels: Sequence[PriorityLevel],
        *,
        wq: FloatArray | None = None,
        lower: FloatArray | None = None,
        upper: FloatArray | None = None,
    ) -> FloatArray:
        """Return the joint velocities ``q̇`` (n,) [rad/s, m/s] of the strict hierarchy.

        Args:
            levels: Priority levels, ``levels[0]`` highest.
            wq: (n,) diagonal of ``Wq`` (> 0); default ones.
            lower: (n,) lower joint-velocity bounds (−inf allowed), or None.
            upper: (n,) upper joint-velocity bounds (+inf allowed), or None.

        Returns:
            The joint velocities (n,), within ``[lower, upper]``.

        Raises:
            ValueError: On inconsistent shapes, a negative ``wy`` or an invalid ``wq``, or if
                there are no levels and no ``wq``/bounds to tell n.
        """
        structure, n, box, weights, report = self._begin(levels, wq, lower, upper)
        stack = structure.stack
        structure.set_prox(self.regularization, weights)
        if box is not None and box[2].size:
            report.add_amounts(box[2], np.full(n, -1, dtype=np.intp), np.arange(n), "bound")
        lo, hi = (None, None) if box is None else (box[0], box[1])

        shortcut = structure.shortcut
        qdot: FloatArray | None = None
        if shortcut is not None and self.polishing and self.regularization and stack.wy_positive:
            # Every level above the last achieved: one certified QP (no OSQP, no per-level
            # KKT solves; see studio.solvers.cascade_shortcut).
            if self._one_qp is None:
                qdot = shortcut.solve(structure.reg_wq, lo, hi)
            else:
                before = shortcut.compiled_solves
                qdot = shortcut.solve_compiled(self._one_qp, structure.reg_wq, lo, hi)
                self.compiled_solves += shortcut.compiled_solves - before
            if qdot is not None:
                count = len(structure.levels)
                report.statuses.extend(["solved"] * count)
                report.iterations.extend([0] * count)
                report.certified.extend([True] * count)
        levelwise = qdot is None
        if qdot is None:
            qdot = self._solve_levels(structure, box, report)
        if box is not None:
            np.maximum(qdot, box[0], out=qdot)
            np.minimum(qdot, box[1], out=qdot)

        # Slack report: every row of every level that gave way.
        A = stack.A
        if stack.M:
            residual = A.dot(qdot)
            residual -= stack.ydot
            if not structure.has_ineq and stack.wy_positive:  # the usual case
                np.abs(residual, out=residual)
                report.add_amounts(residual, stack.level_of, stack.row_of, "equality")
            else:
                self._report_general(report, stack, qdot)
        if levelwise and shortcut is not None:
            # The active set for the next tick's shortcut, only where it could have held in
            # this one (a cascade whose upper levels conflict does not pay for a failing
            # attempt every tick).
            if stack.wy_positive:
                shortcut.remember(qdot, lo, hi)
            else:
                shortcut.forget()
        self.last_report = report
        return qdot

    def _solve_levels(
        self, structure: _CascadeStructure, box: Box, report: SolveReport
    ) -> FloatArray:
        """The cascade level by level: one persistent QP per level (module docstring)."""
        stack = structure.stack
        n = stack.n
        qdot = np.zeros(n)
        if box is not None:
            np.maximum(qdot, box[0], out=qdot)
            np.minimum(qdot, box[1], out=qdot)
        wy = stack.wy
        levels_k = structure.levels
        if stack.wy_positive:  # the usual case: every level has active rows
            active = None
            last = len(levels_k) - 1
        else:
            active = [bool(wy[cl.start : cl.stop].any()) for cl in levels_k]
            last = max((k for k, on in enumerate(active) if on), default=-1)
        A = stack.A
        nb = structure.nb
        for k, cl in enumerate(levels_k):
            if active is not None and not active[k]:
                continue
            qp = cl.qp
            # Cost of the level's equality rows (+ ε Wq on the last level).
            A_k = cl.A_k
            if cl.all_eq:
                np.multiply(A_k.T, cl.wy_k, out=cl.AtW)
            else:
                np.multiply(cl.wy_k, cl.eq_mask, out=cl.weff)
                np.multiply(A_k.T, cl.weff, out=cl.AtW)
            if cl.H_contiguous:
                cl.AtW.dot(A_k, out=qp.H)
            else:
                np.matmul(cl.AtW, A_k, out=qp.H)
            if k == last and self.regularization:
                np.add(cl.H_diag, structure.reg_wq, out=cl.H_diag)
                if qp.prox != structure.prox:
                    qp.prox = structure.prox
            elif qp.prox != 1e-8:
                qp.prox = 1e-8
            cl.AtW.dot(cl.ydot_k, out=cl.g)  # (ndarray.dot: the fewest µs per call)
            np.negative(cl.g, out=cl.q_dense)
            if box is not None:
                cl.l_box[...] = box[0]
                cl.u_box[...] = box[1]
            # What the levels above achieved.
            prev = cl.prev
            if prev:
                cl.C_prev[...] = cl.A_prev
                if not cl.prev_has_ineq and stack.wy_positive:  # the usual case
                    cl.A_prev.dot(qdot, out=cl.l_prev)
                    cl.u_prev[...] = cl.l_prev
                else:
                    self._achieved_ranges(stack, cl, cl.A_prev @ qdot, nb)
            # The level's own inequality rows, elastic.
            ineq_rows = cl.ineq_rows
            if ineq_rows.size:
                w_ineq = wy[ineq_rows]
                on_i = w_ineq > 0.0
                qp.p_diag[:] = np.where(on_i, w_ineq * cl.slack_weight, 1.0)
                qp.C[nb + prev :, :n] = A[ineq_rows]
                qp.l[nb + prev :] = np.where(on_i, stack.ydot_min[ineq_rows], -np.inf)
                qp.u[nb + prev :] = np.where(on_i, stack.ydot_max[ineq_rows], np.inf)
            x = qp.solve()
            report.statuses.append(qp.status)
            report.iterations.append(qp.iterations)
            report.certified.append(qp.certified)
            candidate = x[:n]
            trusted = True
            if not qp.certified:  # a certified solution is finite (it passed the KKT checks)
                total = float(candidate.sum())
                trusted = total - total == 0.0  # finite (NaN or inf would give NaN)
            if trusted and not qp.polished and qp.status != "solved":
                # ADMM did not converge and could not be polished: only a q̇ that keeps what
                # the levels above achieved may replace theirs.
                trusted = qp.max_violation(x) <= _FEASIBILITY
            if trusted:
                qdot = candidate
                if box is not None:
                    np.maximum(qdot, box[0], out=qdot)
                    np.minimum(qdot, box[1], out=qdot)
            else:  # keep the previous level's q̇ (feasible for this level's constraints)
                report.statuses[-1] = f"{qp.status} (unusable result, level skipped)"

        return qdot

    @staticmethod
    def _achieved_ranges(stack: LevelStack, cl: _CascadeLevel, v: FloatArray, nb: int) -> None:
        """Bounds of the rows above level ``cl`` from their achieved values ``v``.

        Equality rows: ``l = u = v``; inequality rows: ``[min(ẏmin, v), max(ẏmax, v)]``
        (the range widened by exactly the relaxation its level needed); rows that are off
        (``wy = 0``): free.
        """
        prev = cl.prev
        qp = cl.qp
        on = stack.wy[:prev] > 0.0
        lo = np.where(cl.prev_ineq, np.minimum(stack.ydot_min[:prev], v), v)
        hi = np.where(cl.prev_ineq, np.maximum(stack.ydot_max[:prev], v), v)
        qp.l[nb : nb + prev] = np.where(on, lo, -np.inf)
        qp.u[nb : nb + prev] = np.where(on, hi, np.inf)

    @staticmethod
    def _report_general(report: SolveReport, stack: LevelStack, qdot: FloatArray) -> None:
        """Slack entries of levels with inequality rows or rows that are off."""
        v = stack.A @ qdot
        on_all = stack.wy > 0.0
        eq_rows = np.flatnonzero(on_all & ~stack.is_ineq)
        if eq_rows.size:
            report.add_amounts(
                np.abs(v[eq_rows] - stack.ydot[eq_rows]),
                stack.level_of[eq_rows],
                stack.row_of[eq_rows],
                "equality",
            )
        in_rows = np.flatnonzero(on_all & stack.is_ineq)
        if in_rows.size:
            vi = v[in_rows]
            outside = np.maximum(stack.ydot_min[in_rows] - vi, vi - stack.ydot_max[in_rows])
            report.add_amounts(
                np.maximum(outside, 0.0),
                stack.level_of[in_rows],
                stack.row_of[in_rows],
                "inequality",
            )
