"""Weighted QP priority solver: one OSQP problem, level 1 hard (elastic), the rest soft.

With ``Wy_i = diag(wy_i)``, ``Wq = diag(wq)`` and one slack variable ``s_r`` for every
inequality row r, the solver solves one QP over ``x = (q̇, s)``::

    min  Σ_i c_i ‖A_i^eq q̇ − ẏ°d_i^eq‖²_{Wy_i} + Σ_r c_r wy_r s_r² + ε q̇ᵀ Wq q̇
    s.t. ẏmin_r ≤ a_r q̇ − s_r ≤ ẏmax_r           inequality rows r (all levels)
         lower ≤ q̇ ≤ upper                        joint-velocity bounds (hard: physical)

with ``c = slack_weight`` on the first (hard) level and ``c = 1`` on the others (an
inequality of a soft level is a one-sided soft task), and ``ε`` the ``regularization``;
``hard_first_level=False`` makes level 1 soft too. The hard level is *elastic*: its
equality rows enter with the weight ``slack_weight · wy``, which is exactly the constraint
``a q̇ − s = ẏ°d`` with the slack ``s`` penalised by ``slack_weight · wy · s²`` and
eliminated (this keeps the QP at n variables and n rows: 7 instead of 13 of each for a 6-D
hard task, ~25 % faster, and ADMM converges in a tenth of the iterations), and its
inequality rows get penalised slacks. So the QP is never infeasible: when the hard rows
contradict each other or the joint bounds they give way in the least-squares sense
(weighted by ``wy``), and :attr:`WeightedQPSolver.last_report` names them. Because the
penalty is quadratic, a hard row also gives way without any conflict, by the pull of the
soft levels divided by ``slack_weight · wy``: ~1e-7–1e-5 with the default 1e6;
``slack_weight=1e8`` makes that ~1e-9–1e-7 (the polished solution stays accurate).

A row with ``wy = 0`` is switched off (an inequality row too). Equality rows use ``ẏ°d``;
inequality rows use ``ẏmin ≤ a q̇ ≤ ẏmax`` (±inf for a one-sided range) and ignore ``ẏ°d``.

OSQP (see :mod:`studio.solvers.osqp_problem`) is set up once per structure of the levels
(number of levels, rows per level, which rows are inequalities, n, bounds given or not) and
then only updated with new values and warm-started; a tick whose optimum keeps the previous
tick's active set is solved by the certified shortcut (the KKT solution on that set,
verified to be the optimum, no ADMM run; ``last_report.certified``). After OSQP the
solution is clipped into
``[lower, upper]`` (a box: the clip is the exact projection, and it removes the last
~1e-9 of ADMM tolerance from the bounds); a non-finite OSQP result (never seen in practice)
is replaced by the clipped zero velocity and shows in the report's status.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from studio.solvers.levels import FloatArray, PriorityLevel
from studio.solvers.osqp_problem import COARSE_EPS, PersistentQP
from studio.solvers.qp_base import QPSolverBase, QPStructure
from studio.solvers.qp_stack import joint_weights, structure_key
from studio.solvers.reports import SolveReport

__all__ = ["WeightedQPSolver"]

#: Return value of the compiled tick for a certified solution.
_CERTIFIED = 0


@functools.cache
def compiled_tick() -> Callable[..., int]:
    """The compiled tick :func:`~studio.solvers.compiled_kkt.weighted_box_tick`, compiled
    (or loaded from numba's cache) on the first call: solvers call it when they are built,
    so that neither numba's import nor the compilation falls into a control tick."""
    # deferred: numba is imported only where a QP solver is built
    from studio.solvers.compiled_kkt import weighted_tick_kernel

    return weighted_tick_kernel()


class _WeightedStructure(QPStructure):
    """Buffers and the persistent OSQP problem of one structure of the weighted QP.

    Equality rows are in the cost (the hard level's with ``slack_weight``); the *elastic*
    rows are the inequality rows, each with a slack variable and a constraint row
    ``ẏmin ≤ a q̇ − s ≤ ẏmax``.
    """

    def __init__(
        self,
        n: int,
        rows: list[int],
        inequality: list[NDArray[np.bool_] | None],
        has_bounds: bool,
        *,
        hard_first_level: bool,
        slack_weight: float,
        settings: dict[str, object],
        polish: bool,
    ) -> None:
        super().__init__(n, rows, inequality, has_bounds)
        stack = self.stack
        M = stack.M
        hard = np.zeros(M, dtype=bool)
        if hard_first_level and rows:
            hard[: rows[0]] = True
        coef = np.where(hard, slack_weight, 1.0)
        elastic = stack.is_ineq
        self.cost_coef = np.where(elastic, 0.0, coef)  # cost weight factor of every row
        self.hard_eq_rows = np.flatnonzero(hard & ~elastic)
        self.elastic_rows = np.flatnonzero(elastic)
        self.elastic_level = stack.level_of[self.elastic_rows]
        self.elastic_row = stack.row_of[self.elastic_rows]
        ns = self.elastic_rows.size
        self.coef_slack = coef[self.elastic_rows]
        nb = self.nb
        mask = np.zeros((nb + ns, n + ns), dtype=bool)
        mask[np.arange(nb), np.arange(nb)] = True
        mask[nb:, :n] = True
        mask[nb + np.arange(ns), n + np.arange(ns)] = True
        self.qp = PersistentQP(
            n, ns, mask, settings, polish=polish, coarse_eps=COARSE_EPS, n_box=nb
        )
        self.qp.C[np.arange(nb), np.arange(nb)] = 1.0
        self.qp.C[nb + np.arange(ns), n + np.arange(ns)] = -1.0
        self.weff = np.zeros(M)
        self.AtW = np.zeros((n, M))
        self.g = np.zeros(n)
        self.H_diag = self.qp.H_diag
        self.H_contiguous = bool(self.qp.H.flags.c_contiguous)
        self.reg_wq = np.zeros(n)
        self.prox_for: list[float] | None = None
        self.prox_source: FloatArray | None = None
        self.q_dense = self.qp.q[:n]
        self.l_box = self.qp.l[:nb]
        self.u_box = self.qp.u[:nb]
        self.hard_level = stack.level_of[self.hard_eq_rows]
        self.hard_row = stack.row_of[self.hard_eq_rows]
        #: The hard rows are rows 0 … hard_stop − 1 (the first level, all equalities), or 0.
        self.hard_stop = 0
        if self.hard_eq_rows.size and self.hard_eq_rows.size == rows[0]:
            self.hard_stop = rows[0]
        #: Views of the hard rows (when ``hard_stop``) for the slack report.
        self.A_hard = stack.A[: self.hard_stop]
        self.ydot_hard = stack.ydot[: self.hard_stop]
        #: Whether the compiled tick (:mod:`studio.solvers.compiled_kkt`) applies: no
        #: inequality rows, the hard rows (if any) the first level's.
        self.compiled = bool(
            n and M and polish and not ns and (not self.hard_eq_rows.size or self.hard_stop)
        )
        self.free_codes = np.zeros(n, dtype=np.int8)  # the active set without bounds
        self.level_count = len(rows)
        self.first_rows = rows[0] if rows else 0
        self.empty_block = (np.zeros((0, n)), np.zeros(0), np.zeros(0))
        self.no_bounds = np.zeros(0)
        self.joint_shape = (n,)


class WeightedQPSolver(QPSolverBase[_WeightedStructure]):
    """One weighted QP over all levels (level 1 hard and elastic, the others soft).

    See the module docstring for the QP. Units: ``q̇`` in rad/s (m/s), rows in the output
    velocity units of their level.

    Attributes:
        last_report: Diagnostics of the last :meth:`solve` (:class:`SolveReport`): slack
            entries for the hard level's equality rows and for every inequality row that gave
            way by more than 1e-7, joint bounds that had to be repaired (``lower > upper``),
            the OSQP status and iterations, and whether OSQP was set up in that call.
    """

    name = "weighted_qp"
    priorities = "weighted"  # levels 2.. are soft with their weights, not strict
    _repr_options = ("hard_first_level", *QPSolverBase._repr_options, "compiled")

    def __init__(
        self,
        *,
        hard_first_level: bool = True,
        regularization: float = 1e-6,
        slack_weight: float = 1e6,
        eps: float = 1e-9,
        max_iter: int = 4000,
        polishing: bool = True,
        compiled: bool = True,
    ) -> None:
        """Create the solver.

        Args:
            hard_first_level: Make the first level hard (elastic with ``slack_weight``);
                False: every level soft with its weights.
            regularization: ``ε`` of the regularisation ``ε q̇ᵀ Wq q̇`` (≥ 0) [cost per
                (rad/s)²]; it selects the ``Wq``-smallest q̇ in redundant directions.
            slack_weight: Weight factor of the hard level's rows (> 0).
            eps: Absolute and relative OSQP tolerance (> 0).
            max_iter: OSQP iteration limit (≥ 1).
            polishing: Polish the ADMM solution on its active set (exact to ~1e-10;
                recommended; see :meth:`PersistentQP._polish`).
            compiled: Solve the certified ticks with the compiled kernel (numba; compiled
                or loaded from its cache here; the same result to the bit as the NumPy
                path, several times faster; see :mod:`studio.solvers.compiled_kkt`).

        Raises:
            ValueError: On an out-of-range argument.
        """
        self.hard_first_level = bool(hard_first_level)
        #: The compiled certified tick (None: off), and how many solves it took so far.
        self.compiled = bool(compiled)
        self._tick = compiled_tick() if compiled and polishing else None
        self.compiled_solves = 0
        super().__init__(
            regularization=regularization,
            slack_weight=slack_weight,
            eps=eps,
            max_iter=max_iter,
            polishing=polishing,
        )

    def __getstate__(self) -> dict[str, object]:
        """Pickled without the kernel: :meth:`__setstate__` takes the unpickling process's."""
        return {**self.__dict__, "_tick": None}

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self._tick = compiled_tick() if self.compiled and self.polishing else None

    def _build(
        self, n: int, rows: list[int], inequality: list[NDArray[np.bool_] | None], has_bounds: bool
    ) -> _WeightedStructure:
        return _WeightedStructure(
            n,
            rows,
            inequality,
            has_bounds,
            hard_first_level=self.hard_first_level,
            slack_weight=self.slack_weight,
            settings=self._settings,
            polish=self.polishing,
        )

    def _set_weights(self, structure: _WeightedStructure, weights: FloatArray) -> None:
        """``ε Wq`` and the polishing's proximal weight of the joint weights (cached)."""
        # (the cached read-only ones of wq=None need no value comparison)
        if weights is not structure.prox_source or weights.flags.writeable:
            wq_list: list[float] = weights.tolist()
            if structure.prox_for != wq_list:
                structure.qp.set_prox(self.regularization, weights)
                np.multiply(self.regularization, weights, out=structure.reg_wq)
                structure.prox_for = wq_list
            structure.prox_source = weights

    def _blocks(
        self, structure: _WeightedStructure, levels: Sequence[PriorityLevel], bounds: bool
    ) -> tuple[FloatArray, ...] | None:
        """The two row blocks of the compiled tick, or None where the structure changed.

        One or two equality-only levels: their own arrays (the kernel checks their shapes
        against the structure); otherwise the structure key is compared and the levels are
        stacked into the structure's buffers.
        """
        count = len(levels)
        if count == structure.level_count and count <= 2 and bounds == bool(structure.nb):
            first = levels[0]
            if first.inequality is None and first.A.shape[0] == structure.first_rows:
                if count == 1:
                    return (first.A, first.ydot, first.wy, *structure.empty_block)
                second = levels[1]
                if second.inequality is None:
                    return (first.A, first.ydot, first.wy, second.A, second.ydot, second.wy)
        try:
            key = structure_key(levels, structure.stack.n, bounds)[0]
        except (ValueError, AttributeError):
            return None
        if key != self._key:
            return None
        stack = structure.stack
        stack.copy_values(levels)
        return (stack.A, stack.ydot, stack.wy, *structure.empty_block)

    def _compiled_solve(
        self,
        levels: Sequence[PriorityLevel],
        wq: FloatArray | None,
        lower: FloatArray | None,
        upper: FloatArray | None,
    ) -> FloatArray | None:
        """The tick by the compiled kernel where it certifies the previous active set, or
        None (then :meth:`solve` runs the NumPy path, which also raises on bad input).

        The same structure as the last solve, the certified shortcut on, the previous
        tick's active set known and not singular; :func:`~studio.solvers.compiled_kkt.
        weighted_box_tick` returns the very bits the NumPy path would.
        """
        structure = self._structure
        tick = self._tick
        if tick is None or structure is None or not structure.compiled or not levels:
            return None
        qp = structure.qp
        plan = qp.warm_plan
        if plan is None or plan.proximal or not qp.shortcut:
            return None
        if lower is None and upper is None:
            lo = hi = structure.no_bounds
            codes = structure.free_codes
        elif lower is None or upper is None:
            return None
        else:
            lo, hi = lower, upper
            codes = plan.codes
            if lo.shape != structure.joint_shape or hi.shape != structure.joint_shape:
                return None
        stack = structure.stack
        n = stack.n
        try:
            weights = joint_weights(wq, n, self._ones)
        except (ValueError, AttributeError):
            return None
        blocks = self._blocks(structure, levels, lo is not structure.no_bounds)
        if blocks is None:
            return None
        self._set_weights(structure, weights)
        x = np.empty(n)
        ys = np.empty(n)
        residual = np.empty(structure.hard_stop)
        try:
            code = tick(
                *blocks, structure.cost_coef, structure.reg_wq, lo, hi, codes,
                structure.hard_stop, x, ys, residual,
            )
        except TypeError:  # arrays of another type or layout than the kernel's signature
            return None
        if code != _CERTIFIED:
            return None
        qp.accept_certified(plan, x, ys[: plan.active.size])
        self.compiled_solves += 1
        report = SolveReport(self.name, setup=False, setup_count=self._setup_count)
        report.statuses.append("solved")
        report.iterations.append(0)
        report.certified.append(True)
        if structure.hard_stop:
            report.add_amounts(residual, structure.hard_level, structure.hard_row, "equality")
        self.last_report = report
        return x

    def solve(
        self,
        levels: Sequence[PriorityLevel],
        *,
        wq: FloatArray | None = None,
        lower: FloatArray | None = None,
        upper: FloatArray | None = None,
    ) -> FloatArray:
        """Return the joint velocities ``q̇`` (n,) [rad/s, m/s] of the weighted QP.

        Args:
            levels: Priority levels, ``levels[0]`` highest (the hard one).
            wq: (n,) diagonal of ``Wq`` (> 0); default ones.
            lower: (n,) lower joint-velocity bounds (−inf allowed), or None.
            upper: (n,) upper joint-velocity bounds (+inf allowed), or None.

        Returns:
            The joint velocities (n,), within ``[lower, upper]``.

        Raises:
            ValueError: On inconsistent shapes, a negative ``wy`` or an invalid ``wq``, or if
                there are no levels and no ``wq``/bounds to tell n.
        """
        qdot = self._compiled_solve(levels, wq, lower, upper)
        if qdot is not None:
            return qdot
        structure, n, box, weights, report = self._begin(levels, wq, lower, upper)
        stack = structure.stack
        qp = structure.qp
        self._set_weights(structure, weights)

        # Cost: H = Aᵀ diag(c wy) A + ε Wq, q = −Aᵀ diag(c wy) ẏ°d (equality rows).
        np.multiply(stack.wy, structure.cost_coef, out=structure.weff)
        np.multiply(stack.A.T, structure.weff, out=structure.AtW)
        if structure.H_contiguous:  # (ndarray.dot costs a third of np.matmul's µs)
            structure.AtW.dot(stack.A, out=qp.H)
        else:
            np.matmul(structure.AtW, stack.A, out=qp.H)
        np.add(structure.H_diag, structure.reg_wq, out=structure.H_diag)
        structure.AtW.dot(stack.ydot, out=structure.g)  # (the method: fewest µs per call)
        np.negative(structure.g, out=structure.q_dense)

        nb = structure.nb
        if box is not None:
            structure.l_box[...] = box[0]
            structure.u_box[...] = box[1]
        elastic = structure.elastic_rows
        if elastic.size:
            # ẏmin ≤ a q̇ − s ≤ ẏmax with slack cost c wy s² (c = slack_weight on the hard
            # level); rows with wy = 0 are free (and their slack 0).
            w_el = stack.wy[elastic]
            on = w_el > 0.0
            qp.p_diag[:] = np.where(on, w_el * structure.coef_slack, 1.0)
            qp.C[nb:, :n] = stack.A[elastic]
            qp.l[nb:] = np.where(on, stack.ydot_min[elastic], -np.inf)
            qp.u[nb:] = np.where(on, stack.ydot_max[elastic], np.inf)

        x = qp.solve()
        report.statuses.append(qp.status)
        report.iterations.append(qp.iterations)
        report.certified.append(qp.certified)
        qdot = x[:n]
        if not qp.certified:  # a certified solution is finite (it passed the KKT checks)
            total = float(qdot.sum())
            if total - total != 0.0:  # NaN or inf somewhere (one NumPy call instead of two)
                qdot = np.zeros(n)
                report.statuses[-1] = f"{qp.status} (non-finite result replaced by 0)"
        if box is not None:
            np.maximum(qdot, box[0], out=qdot)
            np.minimum(qdot, box[1], out=qdot)
            if box[2].size:
                report.add_amounts(box[2], np.full(n, -1, dtype=np.intp), np.arange(n), "bound")

        # Slack report: the hard equality rows' residuals |a q̇ − ẏ°d| and the inequality
        # rows' slacks |s| (the distance of a q̇ outside [ẏmin, ẏmax]; 0 for rows that are off).
        hard = structure.hard_eq_rows
        if hard.size:
            stop = structure.hard_stop
            if stop:  # the usual case: the hard rows are the first level's, all equalities
                residual = structure.A_hard.dot(qdot)
                residual -= structure.ydot_hard
                np.abs(residual, out=residual)
                if not stack.wy_positive:
                    residual[stack.wy[:stop] == 0.0] = 0.0
            else:
                residual = np.abs(stack.A[hard] @ qdot - stack.ydot[hard])
                residual[stack.wy[hard] == 0.0] = 0.0
            report.add_amounts(residual, structure.hard_level, structure.hard_row, "equality")
        if elastic.size:
            report.add_amounts(
                np.abs(x[n:]), structure.elastic_level, structure.elastic_row, "inequality"
            )
        self.last_report = report
        return qdot
