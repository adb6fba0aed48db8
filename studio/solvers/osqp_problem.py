"""A persistent OSQP problem with a sparsity pattern fixed by the problem's *structure*.

OSQP solves ``min ½ xᵀ P x + qᵀ x  s.t.  l ≤ C x ≤ u`` (OSQP calls ``C`` "A"). Setting it
up (symbolic + numeric factorisation of the KKT matrix, scaling) costs far more than a solve
of a small warm-started problem, so the QP solvers keep one :class:`PersistentQP` per level
structure and, every tick, only write new *values* into the fixed pattern
(``update(q, l, u, Px, Ax)``) and solve from the previous solution (warm start).

The pattern must not depend on the current values: an entry of a task Jacobian that happens
to be 0 in one tick may be nonzero in the next, and OSQP can only update values in the
pattern it was set up with. So the pattern is given as boolean masks that describe which
entries *can* be nonzero (dense blocks for task Jacobians), and the CSC index arrays built
from them once. The variables are ``x = (q̇, s)``: ``n_dense`` variables whose block of ``P``
is dense (``q̇``) followed by ``n_diag`` variables with a diagonal block and no coupling in
``P`` (the slacks). ``Px`` is therefore ``[upper triangle of the dense block in CSC order,
diagonal of the slack block]`` and is filled with one ``np.take`` from a dense
``n_dense × n_dense`` matrix.

Accuracy: OSQP's ADMM is accurate only to its tolerance, and in the flat directions of a
cost regularised by ε ~ 1e-6 its iterate may be off by ``eps/ε``. So with polishing (the
default) each solve runs ADMM to the coarse tolerance :data:`COARSE_EPS` (1e-4), takes the
active set from its solution and solves the KKT system on it exactly (dense, in NumPy and
LAPACK: :meth:`PersistentQP._polish`), accepting the result only if it is a KKT point
(primal feasible and dual sign-correct to 1e-9 relative), which for a convex QP means it
*is* the optimum; a few primal-dual active-set steps repair a wrong guess, and if that
fails ADMM goes on to the full tolerance ``eps`` (default 1e-9, ``eps_abs = eps_rel``) and
the polishing is tried again. Without polishing ADMM runs to ``eps`` directly. Other
settings: warm starting, no output, ``check_termination = 5``, adaptive ρ. ``l``/``u`` may
hold ±inf (clamped to OSQP's ``OSQP_INFTY``).

Certified shortcut (an exact, optimality-certified skip of ADMM). At 500 Hz the active set
of the optimum rarely changes between ticks. So, with polishing, every solve after the
first one first solves the KKT system on the active set of the previous accepted solution
(the same :meth:`PersistentQP._kkt` as the polishing) and checks the result exactly as the
polishing does: primal feasible (``l ≤ C x ≤ u`` to 1e-9 relative) and the multipliers of
the active inequality rows of the right sign (1e-9 relative); stationarity holds because the
KKT system was solved. Such a point is a KKT point of *this* QP, hence (convexity) its
optimum — the same point ADMM + polishing would accept — and it is returned without running
ADMM (:attr:`PersistentQP.certified`, counted in ``certified_solves`` and reported per QP in
``SolveReport.certified``). If the check fails, the tick runs ADMM and polishing as above.
OSQP is then brought up to date *before* that ADMM run: ``update()`` overwrites every value
(``q``, ``l``, ``u``, ``Px``, ``Ax``), so writing the current tick's values just before the
run leaves OSQP in the state it would have after updates on every tick, and it is
warm-started from the last certified solution (primal and dual), which is closer than its
own older iterate. Skipping the per-tick update on certified ticks saves ~7 µs per QP
(the matrix update refactorises OSQP's KKT matrix).

The module is the OSQP wrapper; the dense buffers and the KKT solves on an active set are
:class:`~studio.solvers.kkt_polish.ActiveSetKKT` (its base class), the stacking of the
priority levels into one set of rows is :mod:`studio.solvers.qp_stack`.

The KKT solves: where every active row is a box row (``n_box``), an active bound fixes its
variable and the free variables solve a Cholesky system (:meth:`PersistentQP._kkt_box`);
elsewhere, and where that block is (nearly) singular, the regularised LU of
:meth:`PersistentQP._kkt_robust`. The index arrays of an active set are cached
(:class:`_Plan`).

Measured on the Panda frame-tracking benchmark (7 variables, 7 bound rows), the whole
weighted QP solve: ~54 µs when every tick runs the update, ADMM and the polishing, ~24 µs
with the certified shortcut (the KKT solve and its check are ~6 µs of it). The checks use
Python lists for the short reductions (``max(v.tolist())`` costs a third of ``v.max()``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp
from numpy.typing import NDArray

from studio.solvers.active_set import ActiveSetPlan
from studio.solvers.kkt_polish import ActiveSetKKT
from studio.solvers.levels import FloatArray

__all__ = ["COARSE_EPS", "PersistentQP", "check_qp_options", "qp_settings"]

IndexArray = NDArray[np.intp]

#: ADMM tolerance of the first solve when polishing (see PersistentQP.solve).
COARSE_EPS = 1e-4

#: OSQP statuses after which the solution is worth polishing (solved, solved inaccurate,
#: maximum iterations reached).
_POLISHABLE = frozenset(
    int(status)
    for status in (
        osqp.SolverStatus.OSQP_SOLVED,
        osqp.SolverStatus.OSQP_SOLVED_INACCURATE,
        osqp.SolverStatus.OSQP_MAX_ITER_REACHED,
    )
)
_SOLVED = int(osqp.SolverStatus.OSQP_SOLVED)
#: OSQP's infinity: bounds beyond it are treated as absent.
_OSQP_INFTY = float(osqp.constant("OSQP_INFTY"))
#: Status names as OSQP's Python interface spells them (``solved``, ``maximum iterations
#: reached``, ...), by status value.
_STATUS_NAMES = {
    int(status): status.name.removeprefix("OSQP_").replace("_", " ").lower()
    for status in osqp.SolverStatus
}


def check_qp_options(
    owner: str, *, regularization: float, slack_weight: float, eps: float, max_iter: int
) -> None:
    """Raise ``ValueError`` naming ``owner`` for an out-of-range QP solver option."""
    if not (np.isfinite(regularization) and regularization >= 0.0):
        raise ValueError(f"{owner}: regularization must be ≥ 0, got {regularization}")
    if not (np.isfinite(slack_weight) and slack_weight > 0.0):
        raise ValueError(f"{owner}: slack_weight must be > 0, got {slack_weight}")
    if not (np.isfinite(eps) and eps > 0.0):
        raise ValueError(f"{owner}: eps must be > 0, got {eps}")
    if int(max_iter) < 1:
        raise ValueError(f"{owner}: max_iter must be ≥ 1, got {max_iter}")


def qp_settings(*, eps: float, max_iter: int) -> dict[str, Any]:
    """The OSQP settings of the QP solvers (see the module docstring)."""
    return {
        "verbose": False,
        "eps_abs": eps,
        "eps_rel": eps,
        "eps_prim_inf": 1e-12,
        "eps_dual_inf": 1e-12,
        "max_iter": max_iter,
        "polishing": False,  # see PersistentQP._polish
        "warm_starting": True,
        "check_termination": 5,
        "adaptive_rho": True,
    }


class PersistentQP(ActiveSetKKT):
    """One OSQP problem set up once, then updated with new values and re-solved.

    Args:
        n_dense: Number of leading variables (``q̇``) whose block of ``P`` is dense.
        n_diag: Number of trailing variables (slacks) with a diagonal block of ``P``.
        c_mask: (m, n_dense + n_diag) booleans: which entries of the constraint matrix ``C``
            can be nonzero (its structure).
        settings: OSQP settings (:func:`qp_settings`).
        polish: Polish the ADMM solution (:meth:`_polish`). Without it a solve that did not
            converge (maximum iterations) is still polished if possible.
        coarse_eps: With ``polish``: the ADMM tolerance of the first solve (see
            :meth:`solve`); None: the settings' ``eps_abs`` throughout.
        n_box: The first ``n_box`` rows of ``C`` are the box rows ``x_j`` (``j < n_box``);
            their entries are set here (``C[j, j] = 1``) and the KKT solves treat an active
            box row as a fixed variable (:meth:`_kkt_box`).
        shortcut: Try the certified shortcut (module docstring) before ADMM; default
            ``polish``.

    Attributes:
        C: (m, n_dense + n_diag) dense buffer of the constraint matrix; write the current
            values into it (entries outside ``c_mask`` are ignored) before :meth:`solve`.
        P: (n_var, n_var) dense buffer of the cost matrix: ``H`` in its leading block, the
            slack diagonal ``p_diag`` on the rest of the diagonal, zeros elsewhere.
        H: (n_dense, n_dense) view of the ``q̇`` block of ``P`` (symmetric: write all of it).
        H_diag: (n_dense,) view of the diagonal of ``H``.
        p_diag: (n_diag,) view of the diagonal of the slack block of ``P`` (> 0).
        q: (n_dense + n_diag,) buffer of the linear cost.
        l, u: (m,) buffers of the constraint bounds (±inf allowed).
        setups: How many times OSQP was set up (1 after the first solve).
        status, iterations, polished, certified: OSQP status string, ADMM iterations,
            whether the solution was polished, and whether it came from the certified
            shortcut (no ADMM run; status ``solved``, 0 iterations), of the last
            :meth:`solve`.
        certified_solves: How many solves took the certified shortcut so far.
    """

    def __init__(
        self,
        n_dense: int,
        n_diag: int,
        c_mask: NDArray[np.bool_],
        settings: dict[str, Any],
        *,
        polish: bool = True,
        coarse_eps: float | None = None,
        n_box: int = 0,
        shortcut: bool | None = None,
    ) -> None:
        nv = n_dense + n_diag
        m = c_mask.shape[0]
        if c_mask.shape != (m, nv):
            raise ValueError(f"PersistentQP: c_mask must have shape (m, {nv}), got {c_mask.shape}")
        if not 0 <= n_box <= min(m, n_dense) or (
            n_box and not c_mask[np.arange(n_box), np.arange(n_box)].all()
        ):
            raise ValueError(f"PersistentQP: n_box = {n_box} does not fit the mask")
        self.n_dense = n_dense
        self.n_diag = n_diag
        self.n_var = nv
        self.m = m
        self.n_box = n_box
        self.polish = polish
        self.shortcut = polish if shortcut is None else bool(shortcut)
        self.settings = dict(settings)
        self.settings["polishing"] = False
        self.eps = float(self.settings.get("eps_abs", 1e-3))
        #: ADMM tolerance of the first solve when polishing (the polished solution is exact
        #: if ADMM found the right active set; if not, ADMM goes on to ``eps``).
        self.coarse_eps = self.eps
        if polish and coarse_eps is not None:
            self.coarse_eps = max(coarse_eps, self.eps)
        self.settings["eps_abs"] = self.coarse_eps
        self.settings["eps_rel"] = self.coarse_eps
        self.refinements = 0
        self._last_iterations = 0
        # P: upper triangle of the dense block, column by column (CSC), then the diagonal.
        p_rows: list[int] = []
        p_cols: list[int] = []
        for j in range(n_dense):
            p_rows.extend(range(j + 1))
            p_cols.extend([j] * (j + 1))
        tri_rows = np.array(p_rows, dtype=np.intp)
        tri_cols = np.array(p_cols, dtype=np.intp)
        diag = np.arange(n_dense, nv, dtype=np.intp)
        self._p_take: IndexArray = np.concatenate([tri_rows * nv + tri_cols, diag * (nv + 1)])
        self._p_indices = np.concatenate([tri_rows, diag]).astype(np.int32)
        p_counts = np.concatenate([np.arange(1, n_dense + 1), np.ones(nv - n_dense, np.intp)])
        self._p_indptr = np.concatenate([[0], np.cumsum(p_counts)]).astype(np.int32)
        # C: np.nonzero of the transposed mask gives (column, row) pairs in CSC order.
        c_cols, c_rows = np.nonzero(c_mask.T)
        self._c_take: IndexArray = (c_rows * nv + c_cols).astype(np.intp)
        self._c_indices = c_rows.astype(np.int32)
        self._c_indptr = np.concatenate([[0], np.cumsum(np.bincount(c_cols, minlength=nv))]).astype(
            np.int32
        )
        # the dense buffers of P, C, q, l, u (and the KKT solves on them)
        super().__init__(n_dense, nv, m, n_box)
        self._lu_osqp = np.zeros(2 * m)
        self._l_osqp = self._lu_osqp[:m]
        self._u_osqp = self._lu_osqp[m:]
        self.Px = np.zeros(self._p_take.size)
        self.Ax = np.zeros(self._c_take.size)
        self._problem: osqp.OSQP | None = None
        self._raw: Any = None  # the compiled OSQP solver object (fast path), if available
        self.setups = 0
        self.status = ""
        self.iterations = 0
        self.polished = False
        self.certified = False
        self.certified_solves = 0
        #: OSQP has not seen the values of the certified ticks since its last run.
        self._stale = False

    def set_prox(self, regularization: float, wq: FloatArray) -> None:
        """Set :attr:`prox` for a cost regularised by ``regularization · Wq`` (0: none)."""
        prox = 1e-8
        if regularization > 0.0 and wq.size:
            prox = min(prox, 1e-2 * regularization * float(wq.min()))
        self.prox = max(prox, 1e-14)

    def solve(self) -> FloatArray:
        """Solve with the current buffer values; returns ``x`` (a fresh (n_var,) array).

        With :attr:`shortcut` and an accepted solution in an earlier call, the KKT system
        on that solution's active set is solved first; if its solution is a KKT point of
        this QP (:meth:`_certify`) it is returned without an ADMM run (:attr:`certified`).
        Otherwise the first call sets OSQP up; later calls write the values (``Px``,
        ``Ax``, ``q``, ``l``, ``u``) into the fixed pattern and warm-start, from the last
        certified solution if there was one since the last ADMM run, else from OSQP's own
        last iterate; then the ADMM solution is polished (:meth:`_polish`). After the call
        :attr:`status` and :attr:`iterations` describe the solve. ``x`` may contain NaN if
        OSQP failed (the callers guard against it).

        The per-tick calls go straight to OSQP's compiled solver object (``update_data_vec``,
        ``update_data_mat``, ``solve``), skipping the Python wrapper, whose ``solve`` alone
        costs ~15 µs (it copies the whole info structure into a new namespace each call).
        """
        plan = self._plan
        if plan is not None and self.shortcut:
            xs = self._certify(plan)
            if xs is not None:
                self._mark_certified()
                return xs
        self.certified = False
        self._plan = None
        problem, raw = self._push()
        status_val, x, y = self._run(problem, raw)
        self.iterations = self._last_iterations
        self.polished = False
        if self.polish or status_val != _SOLVED:  # also rescue a solve that did not converge
            if status_val in _POLISHABLE:
                polished = self._polish(x, y)
                if polished is not None:
                    self.polished = True
                    return polished
            if self.polish and self.coarse_eps > self.eps:
                # The active set of the coarse solution was wrong: go on to the full accuracy
                # (warm-started from here), then polish again.
                self.refinements += 1
                problem.update_settings(eps_abs=self.eps, eps_rel=self.eps)
                status_val, x, y = self._run(problem, raw)
                self.iterations += self._last_iterations
                problem.update_settings(eps_abs=self.coarse_eps, eps_rel=self.coarse_eps)
                if status_val in _POLISHABLE:
                    polished = self._polish(x, y)
                    if polished is not None:
                        self.polished = True
                        return polished
        return x

    def _mark_certified(self) -> None:
        """The state after a certified solve (no ADMM run; OSQP has not seen its values)."""
        self.certified = True
        self.certified_solves += 1
        self.polished = True
        self.status = "solved"
        self.iterations = 0
        self._stale = True

    def accept_certified(self, plan: ActiveSetPlan, xs: FloatArray, ys: FloatArray) -> None:
        """Take ``xs`` (multipliers ``ys``), certified on ``plan`` by a compiled tick, as
        this solve's result: the same state as :meth:`solve` leaves after its shortcut."""
        self.accept(plan, xs, ys)
        self._mark_certified()

    def _push(self) -> tuple[osqp.OSQP, Any]:
        """Write the current values into OSQP (set it up the first time); warm start."""
        np.take(self._P_flat, self._p_take, out=self.Px)
        if self._c_take.size:
            np.take(self._C_flat, self._c_take, out=self.Ax)
        np.minimum(self._lu_all, _OSQP_INFTY, out=self._lu_osqp)
        np.maximum(self._lu_osqp, -_OSQP_INFTY, out=self._lu_osqp)
        problem = self._problem
        raw = self._raw
        if problem is None:
            P = sp.csc_matrix(
                (self.Px.copy(), self._p_indices, self._p_indptr), shape=(self.n_var, self.n_var)
            )
            C = sp.csc_matrix(
                (self.Ax.copy(), self._c_indices, self._c_indptr), shape=(self.m, self.n_var)
            )
            problem = osqp.OSQP()
            problem.setup(
                P, self.q.copy(), C, self._l_osqp.copy(), self._u_osqp.copy(), **self.settings
            )
            self._problem = problem
            raw = getattr(problem, "_solver", None)
            if not all(
                hasattr(raw, name)
                for name in ("update_data_vec", "update_data_mat", "solve", "warm_start")
            ):
                raw = None
            self._raw = raw
            self.setups += 1
        elif raw is not None:
            raw.update_data_vec(q=self.q, l=self._l_osqp, u=self._u_osqp)
            raw.update_data_mat(P_x=self.Px, P_i=None, A_x=self.Ax if self.m else None, A_i=None)
        elif self.m:
            problem.update(q=self.q, l=self._l_osqp, u=self._u_osqp, Px=self.Px, Ax=self.Ax)
        else:
            problem.update(q=self.q, Px=self.Px)
        if self._stale:
            # The ticks since the last ADMM run were certified: start from the last of
            # their solutions (a better start than OSQP's older iterate).
            self._stale = False
            y = np.zeros(self.m)
            if self._warm_plan is not None:
                y[self._warm_plan.active] = self._ys
            if raw is not None:
                raw.warm_start(self._x_last, y if self.m else None)
            else:
                problem.warm_start(x=self._x_last, y=y if self.m else None)
        return problem, raw

    def _run(self, problem: osqp.OSQP, raw: Any) -> tuple[int, FloatArray, FloatArray]:
        """One OSQP solve: ``(status value, x, y)``; sets :attr:`status`."""
        if raw is not None:
            raw.solve()
            info = raw.info
            solution = raw.solution
        else:
            result = problem.solve(raise_error=False)
            info = result.info
            solution = result
        status_val = int(info.status_val)
        self.status = _STATUS_NAMES.get(status_val, str(info.status))
        self._last_iterations = int(info.iter)
        return (
            status_val,
            np.array(solution.x, dtype=np.float64),
            np.array(solution.y, dtype=np.float64),
        )

