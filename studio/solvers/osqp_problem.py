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

from collections.abc import Sequence
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.linalg import lapack

from studio.solvers.levels import FloatArray, PriorityLevel

__all__ = [
    "COARSE_EPS",
    "LevelStack",
    "PersistentQP",
    "joint_count",
    "joint_weights",
    "qp_settings",
    "structure_key",
    "velocity_box",
]

IndexArray = NDArray[np.intp]

#: Primal-dual active-set steps of the polishing after ADMM's guess (see PersistentQP._polish).
_ACTIVE_SET_STEPS = 10
#: Refinement steps of the polishing beyond the first two, while the KKT residual is large.
_EXTRA_REFINEMENTS = 4
_dgetrf = lapack.dgetrf
_dpotrf = lapack.dpotrf
_dpotrs = lapack.dpotrs
#: Active-set plans kept per problem (the cache is cleared when full).
_PLAN_CACHE = 64
_dgetrs = lapack.dgetrs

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
_EMPTY: FloatArray = np.zeros(0)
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


class _Plan:
    """Index arrays of one active set (cached: the active set rarely changes between ticks).

    ``lower`` / ``upper``: (m,) row masks; ``active``: the active rows; ``sign``: −1 on
    lower-active, +1 on upper-active rows (a multiplier times its sign is ≥ 0 at a KKT
    point); ``box``: whether every active row is a box row (then the fast path of
    :meth:`PersistentQP._kkt_box` applies); ``fixed`` / ``free``: the variables held at a
    bound by an active box row / the others; ``ff``, ``fx``, ``xf``: flat indices of the
    blocks ``P[free, free]``, ``P[free, fixed]``, ``P[fixed, :]`` into ``P``; ``bound``:
    indices into ``(l, u)`` side by side of the value of every fixed variable.
    """

    __slots__ = (
        "active",
        "bound",
        "box",
        "ff",
        "fixed",
        "free",
        "fx",
        "k_prox",
        "k_reg",
        "k_size",
        "k_take",
        "lower",
        "proximal",
        "r_take",
        "sign",
        "upper",
        "xf",
    )

    def __init__(
        self, lower: NDArray[np.bool_], upper: NDArray[np.bool_], n_box: int, nv: int, m: int
    ) -> None:
        self.lower = lower.copy()
        self.upper = upper.copy()
        active = np.flatnonzero(lower | upper)
        self.active = active
        self.sign = np.where(lower[active], -1.0, 1.0)
        self.box = bool(active.size == 0 or active[-1] < n_box)
        #: Whether the free block of P was found (nearly) singular for this active set (the
        #: box path then goes to its proximal iteration directly).
        self.proximal = False
        #: Take indices of the KKT matrix and right-hand side, ``K_δ − K``, and the δ_p it
        #: was built for (set by PersistentQP._robust_plan on first use).
        self.k_take: IndexArray | None = None
        self.k_reg: FloatArray | None = None
        self.k_size = 0
        self.k_prox = 0.0
        self.r_take: IndexArray | None = None
        fixed = active if self.box else active[:0]
        free = np.setdiff1d(np.arange(nv), fixed)
        self.fixed = fixed
        self.free = free
        self.ff = (free[:, None] * nv + free[None, :]).reshape(-1)
        self.fx = (free[:, None] * nv + fixed[None, :]).reshape(-1)
        self.xf = (fixed[:, None] * nv + np.arange(nv)[None, :]).reshape(-1)
        self.bound = np.where(lower[fixed], fixed, m + fixed) if fixed.size else fixed


class PersistentQP:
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
        # P and C in one buffer (and a 0 at its end), so that the KKT matrix of an active
        # set is one np.take (see _kkt_robust); likewise −q, l and u.
        self._PC = np.zeros(nv * nv + m * nv + 1)
        self._P_flat = self._PC[: nv * nv]
        self._C_flat = self._PC[nv * nv : nv * nv + m * nv]
        self.C = self._C_flat.reshape(m, nv)
        self.C[np.arange(n_box), np.arange(n_box)] = 1.0
        self.P = self._P_flat.reshape(nv, nv)
        self.H = self.P[:n_dense, :n_dense]
        self.H_diag = self._P_flat[: n_dense * (nv + 1) : nv + 1]
        self.p_diag = self._P_flat[n_dense * (nv + 1) :: nv + 1]
        self.p_diag[:] = 1.0
        self.q = np.zeros(nv)
        self._V = np.zeros(nv + 2 * m)  # −q, l, u
        self._neg_q = self._V[:nv]
        self._lu_all = self._V[nv:]  # l and u side by side: one clamp for both
        self.l = self._lu_all[:m]
        self.u = self._lu_all[m:]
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
        #: Primal proximal weight δ_p of the numpy polishing (see :meth:`_polish`); keep it
        #: about 1/100 of the smallest positive curvature of the cost (the regularisation) so
        #: the refinement contracts by ~100 per step. :meth:`set_prox` sets it.
        self.prox = 1e-8
        self._plans: dict[tuple[bytes, bytes], _Plan] = {}
        #: Active set and multipliers of the last accepted KKT solution (None: none).
        self._plan: _Plan | None = None
        self._ys: FloatArray = _EMPTY
        self._x_last: FloatArray = _EMPTY
        self._warm_plan: _Plan | None = None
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
                self.certified = True
                self.certified_solves += 1
                self.polished = True
                self.status = "solved"
                self.iterations = 0
                self._stale = True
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

    def _get_plan(self, lower: NDArray[np.bool_], upper: NDArray[np.bool_]) -> _Plan:
        """The (cached) :class:`_Plan` of an active set."""
        key = (lower.tobytes(), upper.tobytes())
        plan = self._plans.get(key)
        if plan is None:
            if len(self._plans) >= _PLAN_CACHE:
                self._plans.clear()
            plan = _Plan(lower, upper, self.n_box, self.n_var, self.m)
            self._plans[key] = plan
        return plan

    def _accept(self, plan: _Plan, xs: FloatArray, ys: FloatArray) -> None:
        """Remember an accepted KKT solution: its active set starts the next solve."""
        self._plan = plan
        self._warm_plan = plan
        self._ys = ys
        self._x_last = xs

    def _certify(self, plan: _Plan) -> FloatArray | None:
        """The KKT solution on ``plan``'s active set if it is a KKT point of the QP, or None.

        A KKT point: primal feasible (``l ≤ C x ≤ u`` to 1e-9 relative) and the multipliers
        of the active inequality rows of the right sign (1e-9 relative; equality rows, where
        ``l = u``, take either sign); stationarity holds by construction (the KKT system was
        solved). For a convex QP a KKT point is an optimum.
        """
        xs, ys = self._kkt(plan)
        if xs is None:
            return None
        # The checks work on Python lists: for these sizes list → min/max costs a third of
        # a NumPy reduction (the tick is bounded by the number of calls, not arithmetic).
        x_list: list[float] = xs.tolist()
        total = sum(x_list)
        if total - total != 0.0:  # NaN or inf somewhere
            return None
        if self.m:
            # z = C x (just the variables when every row is a box row)
            if self.m == self.n_box == self.n_var:
                zs = xs
                z_list = x_list
            else:
                zs = xs[: self.m] if self.m == self.n_box else self.C.dot(xs)
                z_list = zs.tolist()
            tolerance = 1e-9 * (1.0 + max(max(z_list), -min(z_list)))
            if not (
                max(np.subtract(self.l, zs).tolist()) <= tolerance
                and max(np.subtract(zs, self.u).tolist()) <= tolerance
            ):
                return None
            active = plan.active
            if active.size:
                signed = plan.sign * ys
                signed[self.l[active] == self.u[active]] = 0.0  # equality rows: either sign
                y_list: list[float] = ys.tolist()
                scale = 1.0 + max(max(y_list), -min(y_list))
                if not min(signed.tolist()) >= -1e-9 * scale:
                    return None
        self._accept(plan, xs, ys)
        return xs

    def _polish(self, x: FloatArray, y: FloatArray) -> FloatArray | None:
        """Exact solution on the active set guessed from the ADMM solution, or None.

        The active set comes from ADMM's ``z = C x`` and multipliers ``y`` as in OSQP's own
        polishing: a row is lower-active where ``z + y < l`` and upper-active where
        ``z + y > u``. The equality-constrained QP on it is solved through its KKT system
        (:meth:`_kkt`), and the result is accepted when it is a KKT point: primal feasible
        (1e-9 relative) and with multipliers of the right sign on inequality rows (1e-9
        relative); being a KKT point of a convex QP, it is then *the* optimum, whichever
        active set ADMM suggested. If it is not, up to nine primal-dual active-set steps
        follow (add the violated rows, drop the rows whose multiplier has the wrong sign),
        which repair a guess from an ADMM run that did not converge; if that does not give
        a KKT point either, None.

        OSQP's own polishing is not used: in OSQP 1.1 it prints "Polishing not needed" on
        stdout whenever it finds no active set (whatever ``verbose`` says), its LDLᵀ
        factorisation fails on linearly dependent active rows (which the cascade has: the
        achieved outputs of several levels), and its refinement does not converge in the
        flat directions of the regularisation.
        """
        C = self.C
        lo = self.l
        hi = self.u
        w = C @ x
        w += y
        lower = w < lo
        upper = w > hi
        equal = lo == hi
        for _ in range(_ACTIVE_SET_STEPS):
            plan = self._get_plan(lower, upper)
            xs, ys = self._kkt(plan)
            if xs is None:
                return None
            if not self.m:
                total = xs.sum()
                if total - total != 0.0:  # NaN or inf
                    return None
                self._accept(plan, xs, ys)
                return xs
            active = plan.active
            # A KKT point? Else one primal-dual active-set step: add the violated rows,
            # drop the active inequality rows whose multiplier has the wrong sign.
            zs = C @ xs
            tolerance = 1e-9 * (1.0 + float(np.abs(zs).max()))
            primal_ok = np.maximum(lo - zs, zs - hi).max() <= tolerance
            dual_ok = True
            if active.size:
                signed = plan.sign * ys  # ≥ 0 at a KKT point
                signed[equal[active]] = 0.0  # equality rows take either sign
                dual_tolerance = 1e-9 * (1.0 + float(np.abs(ys).max()))
                dual_ok = signed.min() >= -dual_tolerance
            if primal_ok and dual_ok:
                self._accept(plan, xs, ys)
                return xs
            below = zs < lo - tolerance
            beyond = zs > hi + tolerance
            lower = plan.lower.copy()
            upper = plan.upper.copy()
            if not dual_ok:
                wrong = active[signed < -dual_tolerance]
                lower[wrong] = False
                upper[wrong] = False
            lower |= below
            upper |= beyond & ~below
        return None

    def max_violation(self, x: FloatArray) -> float:
        """Largest violation of ``l ≤ C x ≤ u`` by ``x`` (0 if feasible or no rows)."""
        if not self.m:
            return 0.0
        z = self.C @ x
        return float(np.maximum(np.maximum(self.l - z, z - self.u), 0.0).max())

    def _kkt(self, plan: _Plan) -> tuple[FloatArray | None, FloatArray]:
        """``(x, y_active)`` of the KKT system on ``plan``'s active set (x None: failed).

        Where every active row is a box row, :meth:`_kkt_box` (Cholesky of the free block
        of ``P``); elsewhere, or if that fails, :meth:`_kkt_robust`.
        """
        if plan.box:
            result = self._kkt_box(plan)
            if result is not None:
                return result
        return self._kkt_robust(plan)

    def _kkt_box(self, plan: _Plan) -> tuple[FloatArray, FloatArray] | None:
        """KKT solution when every active row is a box row, or None (then robust).

        An active box row fixes its variable at the bound; the free variables solve
        ``P_FF x_F = −q_F − P_FX x_X`` (:meth:`_cholesky_solve`); the multiplier of a fixed
        variable is ``−(P x + q)_j``.
        """
        q = self.q
        fixed = plan.fixed
        if not fixed.size:
            x = self._cholesky_solve(self.P, np.negative(q), plan)
            return None if x is None else (x, _EMPTY)  # NaN/inf: caught by the callers
        flat = self._P_flat
        free = plan.free
        nf = free.size
        nx = fixed.size
        x = np.empty(self.n_var)
        x_fixed = self._lu_all.take(plan.bound)
        x[fixed] = x_fixed
        if nf:
            P_ff = flat.take(plan.ff).reshape(nf, nf)
            rhs = flat.take(plan.fx).reshape(nf, nx) @ x_fixed
            rhs += q[free]
            np.negative(rhs, out=rhs)
            x_free = self._cholesky_solve(P_ff, rhs, plan)
            if x_free is None:
                return None
            x[free] = x_free
        ys = flat.take(plan.xf).reshape(nx, self.n_var) @ x
        ys += q[fixed]
        np.negative(ys, out=ys)
        return x, ys  # NaN or inf are caught by the callers' checks

    def _cholesky_solve(self, M: FloatArray, rhs: FloatArray, plan: _Plan) -> FloatArray | None:
        """``M⁻¹ rhs`` for a symmetric positive semidefinite ``M`` (None: not even that).

        Where the pivots of the Cholesky factor of ``M`` stay above 1e-7 of the largest (a
        condition number below ~1e14): that factor and one step of iterative refinement.
        Otherwise (``M`` singular or nearly, e.g. the unregularised levels of the cascade;
        remembered in the plan) the proximal-point iteration of :meth:`_kkt_robust` with the
        Cholesky factor of ``M + δ_p I``: directions where ``M`` is singular stay at 0.
        """
        if not plan.proximal:
            factor, info = _dpotrf(M, lower=0, clean=0)
            if not info:
                # (Python's min/max of a short list cost a third of NumPy's reductions)
                pivots: list[float] = factor.diagonal().tolist()
                if min(pivots) > 1e-7 * max(pivots):
                    x: FloatArray
                    x, info = _dpotrs(factor, rhs)
                    correction, info = _dpotrs(factor, rhs - M.dot(x))
                    x += correction
                    return x
            plan.proximal = True  # singular here: the proximal iteration from now on
        Md = M.copy()
        Md.reshape(-1)[:: M.shape[0] + 1] += self.prox
        factor, info = _dpotrf(Md, lower=0, clean=0, overwrite_a=1)
        if info:
            return None
        x_prox: FloatArray
        x_prox, info = _dpotrs(factor, rhs)
        rhs_list: list[float] = rhs.tolist()
        target = 1e-12 * (1.0 + max(max(rhs_list), -min(rhs_list)))
        for step in range(2 + _EXTRA_REFINEMENTS):
            residual = rhs - M.dot(x_prox)
            if step >= 2:
                res_list: list[float] = residual.tolist()
                if not max(max(res_list), -min(res_list)) > target:
                    break
            correction, info = _dpotrs(factor, residual)
            x_prox += correction
        return x_prox

    def _kkt_robust(self, plan: _Plan) -> tuple[FloatArray | None, FloatArray]:
        """KKT solution on any active set, by iterative refinement with a regularised matrix::

            K = [P   Caᵀ]      K_δ = K + [δ_p I    0   ]      (δ_p = prox, δ_d = 1e-10)
                [Ca   0 ]                [0    −δ_d I  ]
            w ← 0;  w ← w + K_δ⁻¹ ((−q, b) − K w)   three times (up to seven while the
                                                      residual exceeds 1e-12 relative)

        This is the proximal-point iteration: each step shrinks the error by
        ``δ_p / (δ_p + λ)`` in a direction of curvature λ (≤ 1/100 for the regularisation,
        see :meth:`set_prox`), directions where ``P`` is singular and unconstrained stay at
        0, and linearly dependent active rows are fine.
        """
        nv = self.n_var
        if plan.k_take is None or plan.k_prox != self.prox:
            self._robust_plan(plan)
        assert plan.k_take is not None and plan.k_reg is not None and plan.r_take is not None
        size = plan.k_size
        K = self._PC.take(plan.k_take).reshape(size, size)
        Kd = np.add(K, plan.k_reg)
        np.negative(self.q, out=self._neg_q)
        rhs = self._V.take(plan.r_take)
        # K_δ is symmetric: its transpose is the Fortran-ordered matrix LAPACK wants.
        lu, piv, info = _dgetrf(Kd.T, overwrite_a=1)
        if info != 0:
            return None, _EMPTY
        sol: FloatArray
        sol, info = _dgetrs(lu, piv, rhs)
        # Two refinement steps; stiff problems (large slack weights, dependent rows) may
        # need a few more.
        rhs_list: list[float] = rhs.tolist()
        target = 1e-12 * (1.0 + max(max(rhs_list), -min(rhs_list)))
        for step in range(2 + _EXTRA_REFINEMENTS):
            residual = rhs - K.dot(sol)
            if step >= 2:
                res_list: list[float] = residual.tolist()
                if not max(max(res_list), -min(res_list)) > target:
                    break
            correction, info = _dgetrs(lu, piv, residual)
            sol += correction
        total = sum(sol.tolist())
        if total - total != 0.0:  # NaN or inf
            return None, _EMPTY
        return sol[:nv], sol[nv:]

    def _robust_plan(self, plan: _Plan) -> None:
        """The take indices of the KKT matrix and right-hand side of ``plan`` (and ``K_δ − K``)."""
        nv = self.n_var
        m = self.m
        active = plan.active
        na = active.size
        size = nv + na
        zero = self._PC.size - 1
        take = np.full((size, size), zero, dtype=np.intp)
        take[:nv, :nv] = np.arange(nv * nv).reshape(nv, nv)
        rows = nv * nv + active[:, None] * nv + np.arange(nv)[None, :]
        take[nv:, :nv] = rows
        take[:nv, nv:] = rows.T
        plan.k_take = take.reshape(-1)
        plan.k_size = size
        reg = np.zeros((size, size))
        reg[np.arange(nv), np.arange(nv)] = self.prox
        reg[np.arange(nv, size), np.arange(nv, size)] = -1e-10
        plan.k_reg = reg
        plan.k_prox = self.prox
        plan.r_take = np.concatenate(
            [np.arange(nv), nv + np.where(plan.lower[active], active, m + active)]
        ).astype(np.intp)


class LevelStack:
    """All rows of the priority levels stacked into preallocated buffers.

    The structure (rows per level, which rows are inequalities) is fixed at construction;
    :meth:`fill` copies the current values of the levels in with a few NumPy calls.

    Args:
        n: Number of joints (columns of every ``A``).
        rows: Number of rows ``m_i`` of every level.
        inequality: Per level the (m_i,) inequality flags, or None for an equality-only level.

    Attributes:
        A, ydot, wy, ydot_min, ydot_max: Stacked values (M total rows); ``ydot_min`` /
            ``ydot_max`` are ∓inf on equality rows.
        is_ineq: (M,) whether a stacked row is an inequality.
        offsets: (L + 1,) first stacked row of every level (and M at the end).
        level_of, row_of: (M,) level index and row within the level of every stacked row.
    """

    def __init__(self, n: int, rows: list[int], inequality: list[NDArray[np.bool_] | None]) -> None:
        self.n = n
        self.offsets = np.concatenate([[0], np.cumsum(rows, dtype=np.intp)]).astype(np.intp)
        M = int(self.offsets[-1])
        self.M = M
        self.A = np.zeros((M, n))
        self.ydot = np.zeros(M)
        self.wy = np.zeros(M)
        self.ydot_min = np.full(M, -np.inf)
        self.ydot_max = np.full(M, np.inf)
        self.is_ineq = np.zeros(M, dtype=bool)
        self.level_of = np.zeros(M, dtype=np.intp)
        self.row_of = np.zeros(M, dtype=np.intp)
        self.ineq_levels: list[int] = []
        #: Views of every level's rows in A, ydot and wy (filled by :meth:`fill`).
        bounds = list(zip(self.offsets[:-1].tolist(), self.offsets[1:].tolist(), strict=True))
        self._A_of = [self.A[a:b] for a, b in bounds]
        self._ydot_of = [self.ydot[a:b] for a, b in bounds]
        self._wy_of = [self.wy[a:b] for a, b in bounds]
        #: Whether every ``wy`` was > 0 in the last :meth:`fill`.
        self.wy_positive = True
        for i, (m, flags) in enumerate(zip(rows, inequality, strict=True)):
            start = int(self.offsets[i])
            self.level_of[start : start + m] = i
            self.row_of[start : start + m] = np.arange(m)
            if flags is not None:
                self.is_ineq[start : start + m] = flags
                self.ineq_levels.append(i)

    def fill(self, levels: Sequence[PriorityLevel]) -> None:
        """Copy the current ``A``, ``ydot``, ``wy`` (and inequality bounds) of ``levels``.

        Raises:
            ValueError: If some ``wy`` is negative or NaN.
        """
        if self.M == 0:
            return
        # (slice assignment costs half of np.copyto per call)
        for level, A, ydot, wy in zip(levels, self._A_of, self._ydot_of, self._wy_of, strict=True):
            A[...] = level.A
            ydot[...] = level.ydot
            wy[...] = level.wy
        weights: list[float] = self.wy.tolist()
        wy_min = min(weights)
        total = sum(weights)
        if not (wy_min >= 0.0 and total == total):  # negative, or NaN (which min may skip)
            raise ValueError(f"QP solver: every wy must be ≥ 0, got {self.wy}")
        self.wy_positive = wy_min > 0.0
        offsets = self.offsets
        for i in self.ineq_levels:
            level = levels[i]
            start = offsets[i]
            stop = offsets[i + 1]
            assert level.ydot_min is not None and level.ydot_max is not None
            # Equality rows of a level with inequalities keep ∓inf (their entries are unused).
            flags = self.is_ineq[start:stop]
            self.ydot_min[start:stop] = np.where(flags, level.ydot_min, -np.inf)
            self.ydot_max[start:stop] = np.where(flags, level.ydot_max, np.inf)


StructureKey = tuple[object, ...]


def structure_key(
    levels: Sequence[PriorityLevel], n: int, has_bounds: bool
) -> tuple[StructureKey, list[int], list[NDArray[np.bool_] | None]]:
    """The structure of a solve: n, bounds given, rows and inequality rows of every level.

    Two solves with the same key can share an OSQP problem (only values differ).

    Returns:
        ``(key, rows, inequality)`` with the rows ``m_i`` per level and the inequality flags
        per level (None for a level without inequality rows).

    Raises:
        ValueError: If a level's ``A`` is not (m, n) or its vectors do not match it.
    """
    parts: list[object] = [n, has_bounds]
    rows: list[int] = []
    flags: list[NDArray[np.bool_] | None] = []
    for i, level in enumerate(levels):
        shape = level.A.shape
        if len(shape) != 2 or shape[1] != n:
            raise ValueError(
                f"QP solver: level {i} A has shape {shape}, expected (m, {n}) like level 0"
            )
        m = shape[0]
        if level.ydot.shape != (m,) or level.wy.shape != (m,):
            raise ValueError(
                f"QP solver: level {i} ydot {level.ydot.shape} and wy {level.wy.shape} must "
                f"both have shape ({m},) to match A {shape}"
            )
        inequality = level.inequality
        if inequality is not None and inequality.any():
            if (
                inequality.shape != (m,)
                or level.ydot_min is None
                or level.ydot_max is None
                or level.ydot_min.shape != (m,)
                or level.ydot_max.shape != (m,)
            ):
                raise ValueError(
                    f"QP solver: level {i} inequality, ydot_min and ydot_max must have shape ({m},)"
                )
            parts.append((m, inequality.tobytes()))
            flags.append(inequality.astype(bool))
        else:
            parts.append(m)
            flags.append(None)
        rows.append(m)
    return tuple(parts), rows, flags


def joint_weights(wq: FloatArray | None, n: int, cache: dict[int, FloatArray]) -> FloatArray:
    """``wq`` validated as (n,) finite positive weights, or (cached, read-only) ones if None.

    Raises:
        ValueError: On a wrong shape or a non-positive or non-finite weight.
    """
    if wq is None:
        ones = cache.get(n)
        if ones is None:
            ones = np.ones(n)
            ones.flags.writeable = False
            cache[n] = ones
        return ones
    if wq.shape != (n,):
        raise ValueError(f"QP solver: wq must have shape ({n},), got {wq.shape}")
    if n:
        weights: list[float] = wq.tolist()
        total = sum(weights)  # NaN if any is NaN (Python's min/max may skip a NaN)
        if not (min(weights) > 0.0 and total < np.inf and total == total):
            raise ValueError(f"QP solver: wq must be finite and > 0, got {wq}")
    return wq


def velocity_box(
    lower: FloatArray | None, upper: FloatArray | None, n: int
) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """The joint-velocity box ``[lower, upper]`` made consistent, or None without bounds.

    A missing side is ∓inf. Where ``lower > upper`` both are replaced by their midpoint (the
    returned third array holds ``max(lower − upper, 0)``, the amount the bound gave way;
    it is empty when no bound was crossed).

    Raises:
        ValueError: On a wrong shape or NaN.
    """
    if lower is None and upper is None:
        return None
    lo = np.full(n, -np.inf) if lower is None else lower
    hi = np.full(n, np.inf) if upper is None else upper
    if lo.shape != (n,) or hi.shape != (n,):
        raise ValueError(
            f"QP solver: lower and upper must have shape ({n},), got {lo.shape} and {hi.shape}"
        )
    if all(map(float.__le__, lo.tolist(), hi.tolist())):  # the usual case (rules out NaN)
        return lo, hi, _EMPTY
    crossed = lo - hi
    if np.isnan(crossed).any():
        raise ValueError("QP solver: lower and upper must not be NaN")
    mid = np.where(crossed > 0.0, 0.5 * (lo + hi), 0.0)
    lo = np.where(crossed > 0.0, mid, lo)
    hi = np.where(crossed > 0.0, mid, hi)
    return lo, hi, np.maximum(crossed, 0.0)


def joint_count(
    levels: Sequence[PriorityLevel],
    wq: FloatArray | None,
    lower: FloatArray | None,
    upper: FloatArray | None,
) -> int:
    """Number of joints n from the first level, else from ``wq`` or the bounds."""
    if levels:
        shape = levels[0].A.shape
        if len(shape) != 2:
            raise ValueError(f"QP solver: level 0 A must be 2-D, got shape {shape}")
        return int(shape[1])
    for array in (wq, lower, upper):
        if array is not None and array.ndim == 1:
            return int(array.shape[0])
    raise ValueError("QP solver: no levels and no wq or bounds, n is unknown")
