"""Dense active-set KKT solves of a small QP: the polishing and the certified shortcut.

The QP is ``min ½ xᵀ P x + qᵀ x  s.t.  l ≤ C x ≤ u`` with dense buffers of ``P``, ``C``,
``q``, ``l`` and ``u`` (:class:`ActiveSetKKT` owns them; :class:`~studio.solvers.
osqp_problem.PersistentQP` adds the OSQP problem on the same buffers). Given an active set
(the rows held at a bound, :class:`ActiveSetPlan`), the KKT system is solved exactly: where every
active row is a box row an active bound fixes its variable and the free variables solve a
Cholesky system (:meth:`ActiveSetKKT._kkt_box`); elsewhere, and where that block is (nearly)
singular, a regularised LU with iterative refinement (:meth:`ActiveSetKKT._kkt_robust`).
A solution is accepted only if it is a KKT point (primal feasible, multipliers of the active
rows of the right sign, 1e-9 relative): for a convex QP that *is* the optimum.
:meth:`ActiveSetKKT._polish` takes the active set from an ADMM iterate and repairs a wrong
guess with a few primal-dual active-set steps; :meth:`ActiveSetKKT._certify` tries the
previous accepted active set (the certified shortcut of :mod:`studio.solvers.osqp_problem`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import lapack

from studio.solvers.active_set import ActiveSetPlan
from studio.solvers.levels import FloatArray

__all__ = ["ActiveSetKKT"]

IndexArray = NDArray[np.intp]

#: Primal-dual active-set steps of the polishing after ADMM's guess (see ActiveSetKKT._polish).
_ACTIVE_SET_STEPS = 10
#: Refinement steps of the polishing beyond the first two, while the KKT residual is large.
_EXTRA_REFINEMENTS = 4
_dgetrf = lapack.dgetrf
_dpotrf = lapack.dpotrf
_dpotrs = lapack.dpotrs
#: Active-set plans kept per problem (the cache is cleared when full).
_PLAN_CACHE = 64
_dgetrs = lapack.dgetrs
_EMPTY: FloatArray = np.zeros(0)


class ActiveSetKKT:
    """The dense buffers of a QP and the exact KKT solves on an active set.

    Args:
        n_dense: Number of leading variables whose block of ``P`` is dense.
        n_var: Number of variables (the rest have a diagonal block of ``P``).
        m: Number of constraint rows.
        n_box: The first ``n_box`` rows of ``C`` are the box rows ``x_j`` (``C[j, j] = 1``).

    Attributes:
        C, P, H, H_diag, p_diag, q, l, u: the buffers (see
            :class:`~studio.solvers.osqp_problem.PersistentQP`).
        prox: Primal proximal weight δ_p of the polishing.
    """

    def __init__(self, n_dense: int, n_var: int, m: int, n_box: int) -> None:
        nv = n_var
        self.n_var = nv
        self.m = m
        self.n_box = n_box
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
        #: Primal proximal weight δ_p of the numpy polishing (see :meth:`_polish`); keep it
        #: about 1/100 of the smallest positive curvature of the cost (the regularisation) so
        #: the refinement contracts by ~100 per step. :meth:`set_prox` sets it.
        self.prox = 1e-8
        self._plans: dict[tuple[bytes, bytes], ActiveSetPlan] = {}
        #: Active set and multipliers of the last accepted KKT solution (None: none).
        self._plan: ActiveSetPlan | None = None
        self._ys: FloatArray = _EMPTY
        self._x_last: FloatArray = _EMPTY
        self._warm_plan: ActiveSetPlan | None = None

    def _get_plan(self, lower: NDArray[np.bool_], upper: NDArray[np.bool_]) -> ActiveSetPlan:
        """The (cached) :class:`ActiveSetPlan` of an active set."""
        key = (lower.tobytes(), upper.tobytes())
        plan = self._plans.get(key)
        if plan is None:
            if len(self._plans) >= _PLAN_CACHE:
                self._plans.clear()
            plan = ActiveSetPlan(lower, upper, self.n_box, self.n_var, self.m)
            self._plans[key] = plan
        return plan

    def _accept(self, plan: ActiveSetPlan, xs: FloatArray, ys: FloatArray) -> None:
        """Remember an accepted KKT solution: its active set starts the next solve."""
        self._plan = plan
        self._warm_plan = plan
        self._ys = ys
        self._x_last = xs

    @property
    def warm_plan(self) -> ActiveSetPlan | None:
        """The active set of the last accepted KKT solution (the next shortcut's guess)."""
        return self._plan

    def accept(self, plan: ActiveSetPlan, xs: FloatArray, ys: FloatArray) -> None:
        """Accept ``(xs, ys)``, certified on ``plan`` by the caller (a compiled tick)."""
        self._accept(plan, xs, ys)

    def _certify(self, plan: ActiveSetPlan) -> FloatArray | None:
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

    def _kkt(self, plan: ActiveSetPlan) -> tuple[FloatArray | None, FloatArray]:
        """``(x, y_active)`` of the KKT system on ``plan``'s active set (x None: failed).

        Where every active row is a box row, :meth:`_kkt_box` (Cholesky of the free block
        of ``P``); elsewhere, or if that fails, :meth:`_kkt_robust`.
        """
        if plan.box:
            result = self._kkt_box(plan)
            if result is not None:
                return result
        return self._kkt_robust(plan)

    def _kkt_box(self, plan: ActiveSetPlan) -> tuple[FloatArray, FloatArray] | None:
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

    def _cholesky_solve(
        self, M: FloatArray, rhs: FloatArray, plan: ActiveSetPlan
    ) -> FloatArray | None:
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

    def _kkt_robust(self, plan: ActiveSetPlan) -> tuple[FloatArray | None, FloatArray]:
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

    def _robust_plan(self, plan: ActiveSetPlan) -> None:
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

