"""The cascade's certified shortcut for the usual tick: every level above the last achieved.

In the usual tick of a strict hierarchy every level above the last one is met exactly
(its equality rows at residual 0, its range rows inside their ranges) and few joint bounds
are active. Then the lexicographic optimum of the whole cascade is the solution of *one*
equality-constrained QP, and that can be checked exactly::

    min  ½ q̇ᵀ H q̇ − q̇ᵀ Aᵀ W ẏ°d          H = Aᵀ W A + ε Wq   (A, W, ẏ°d: the last level)
    s.t. E q̇ = e                          the equality rows of the levels above (e = ẏ°d)
                                          and their range rows held at an end (e = ẏmin
                                          or ẏmax)
         q̇_j = bound_j,  j ∈ X            X: the joints held at a bound

with the guess of what is held (joints, range rows) taken from the previous solution.

Certificate (:meth:`AchievedShortcut.solve` returns None unless all hold): the solution is
finite, inside ``[lower, upper]`` and the range rows that are not held inside their
ranges (1e-9 relative), it meets ``E q̇ = e`` (1e-9 relative), and the multipliers of the
held joints and held range rows have the sign of their bound (1e-9 relative). Why that is
the cascade's optimum: a level above the last is at cost 0 (no residual, no slack), the
global minimum of its cost, at a point feasible for its QP (inside the box, keeping what
the levels above it achieved); so every optimum of that level has cost 0, its equality
rows keep ``ẏ°d`` and its range rows stay in (and do not widen) their ranges, and the last
level's QP is exactly the QP above with the box and the ranges as inequalities. Its KKT
conditions hold: stationarity by the solve, primal feasibility and the multiplier signs by
the check, and a KKT point of a convex QP is its optimum. The last level's QP is strictly
convex (``ε > 0``), so that optimum is the very point the level-by-level cascade returns,
up to rounding.

The solve is a Schur complement on the free joints ``F``: with the Cholesky factor of
``H_FF`` (positive definite for ``ε > 0``), ``Y = H_FF⁻¹ [E_Fᵀ | r]`` in one LAPACK call,
``S = E_F Y_E`` (the Schur complement), ``λ = S⁻¹ (E_F x₀ − e')`` by a second Cholesky and
``q̇_F = x₀ − Y_E λ``; when either factor has a pivot ratio below 1e-4 (condition above
~1e8) one step of iterative refinement on the whole KKT system follows. A level above
that cannot be met (conflicting rows, or rows the held joints cannot serve) gives a
singular ``S`` (pivot ratio below 1e-7) or a residual ``E q̇ − e``: no certificate, and the
tick runs the level-by-level cascade. So does a tick whose active set changed; the guess is
then taken from that tick's solution (:meth:`AchievedShortcut.remember`), and only when
that solution met the levels above (otherwise the next ticks go level by level directly).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import lapack

from studio.solvers.levels import FloatArray
from studio.solvers.qp_stack import LevelStack

__all__ = ["AchievedShortcut"]

IndexArray = NDArray[np.intp]
_dpotrf = lapack.dpotrf
_dpotrs = lapack.dpotrs
_EMPTY: FloatArray = np.zeros(0)
#: Held-joint plans kept (the cache is cleared when full).
_PLAN_CACHE = 32


class _HeldPlan:
    """Index arrays of one guess of the active set: held joints ``X`` and held range rows.

    ``held``/``free``: the joints held at a bound / the others; ``bound``: indices into
    ``(lower, upper)`` side by side of each held joint's value; ``sign``: +1 for a joint
    held at its upper bound, −1 at its lower bound, 0 where both bounds are equal (either
    sign); ``ff``, ``fx``: flat indices of ``H[F, F]``, ``H[F, X]``. With range rows above
    the last level: ``rows`` the stacked rows that are equalities of the QP (the equality
    rows and the held range rows), ``e_take`` indices of their values in ``(ẏ°d, ẏmin,
    ẏmax)`` side by side, ``row_sign`` the sign of each (0 for equality rows) and
    ``free_rows`` the range rows that are not held.
    """

    __slots__ = (
        "bound",
        "codes",
        "e_take",
        "ff",
        "free",
        "free_rows",
        "fx",
        "held",
        "row_sign",
        "rows",
        "sign",
    )

    def __init__(
        self,
        lower: NDArray[np.bool_],
        upper: NDArray[np.bool_],
        eq_rows: IndexArray,
        row_lower: NDArray[np.bool_],
        row_upper: NDArray[np.bool_],
        ineq_rows: IndexArray,
        m: int,
    ) -> None:
        n = lower.size
        held = np.flatnonzero(lower | upper)
        self.held = held
        self.free = np.flatnonzero(~(lower | upper))
        self.bound = np.where(lower[held], held, n + held)
        self.sign = np.where(lower[held], -1.0, 1.0)
        self.sign[lower[held] & upper[held]] = 0.0
        #: (n,) for the compiled tick: −1 held at lower, +1 at upper, 2 at both, 0 free.
        self.codes = np.where(lower & upper, 2, np.where(lower, -1, np.where(upper, 1, 0)))
        self.codes = self.codes.astype(np.int8)
        free = self.free
        self.ff = (free[:, None] * n + free[None, :]).reshape(-1)
        self.fx = (free[:, None] * n + held[None, :]).reshape(-1)
        on = row_lower | row_upper
        held_rows = ineq_rows[on]
        self.rows = np.concatenate([eq_rows, held_rows]).astype(np.intp)
        self.e_take = np.concatenate(
            [eq_rows, np.where(row_lower[on], m + held_rows, 2 * m + held_rows)]
        ).astype(np.intp)
        self.row_sign = np.concatenate([np.zeros(eq_rows.size), np.where(row_lower[on], -1.0, 1.0)])
        self.free_rows = ineq_rows[~on]


class AchievedShortcut:
    """The certified one-QP solution of a cascade whose upper levels are all achieved.

    Args:
        stack: The cascade's stacked levels; the last level has only equality rows (the
            levels above may have range rows).

    Attributes:
        held: The guess of the active set (held joints and range rows) from the last
            solution (None: not known, e.g. before the first tick).
    """

    def __init__(self, stack: LevelStack) -> None:
        n = stack.n
        start = int(stack.offsets[-2]) if stack.offsets.size > 1 else 0
        self.stack = stack
        self.n = n
        self.m_above = start
        is_ineq = stack.is_ineq[:start]
        #: Whether the levels above have range rows (then ``E`` depends on the active set).
        self.ranges = bool(is_ineq.any())
        self._eq_rows = np.flatnonzero(~is_ineq)
        self._ineq_rows = np.flatnonzero(is_ineq)
        self.E = stack.A[:start]
        self.e = stack.ydot[:start]
        self.A_last = stack.A[start:]
        self.w_last = stack.wy[start:]
        self.b_last = stack.ydot[start:]
        self.AtW = np.zeros((n, stack.M - start))
        self.H = np.zeros((n, n))
        self.H_diag = self.H.reshape(-1)[:: n + 1]
        #: [Eᵀ | Aᵀ W ẏ°d]: the right-hand sides of the first Cholesky solve.
        self.B = np.zeros((n, start + 1))
        self.Et = self.B[:, :start]
        self.r = np.zeros(n)
        self._bounds = np.zeros(2 * n)  # lower and upper side by side
        self.held: _HeldPlan | None = None
        #: How many solves the compiled kernel certified (:meth:`solve_compiled`).
        self.compiled_solves = 0
        self._plans: dict[tuple[bytes, ...], _HeldPlan] = {}

    def remember(
        self, qdot: FloatArray, lower: FloatArray | None, upper: FloatArray | None
    ) -> bool:
        """Guess the next tick's active set from a solution of the level-by-level cascade.

        Only where that solution met every level above the last (equality rows to 1e-9
        relative, range rows inside their range): else :meth:`forget` (the next tick goes
        level by level again). Held: the joints at a bound, the range rows at an end of
        their range (1e-9 relative).

        Returns:
            Whether the levels above were met (and a guess was taken).
        """
        stack = self.stack
        start = self.m_above
        if start:
            v = self.E.dot(qdot)
            v_list: list[float] = v.tolist()
            tolerance = 1e-9 * (1.0 + max(max(v_list), -min(v_list)))
            eq = self._eq_rows
            if eq.size:
                gap: list[float] = np.abs(v[eq] - stack.ydot[eq]).tolist()
                if not max(gap) <= tolerance:
                    self.forget()
                    return False
            ineq = self._ineq_rows
            if ineq.size:
                vi = v[ineq]
                low = stack.ydot_min[ineq]
                high = stack.ydot_max[ineq]
                outside = np.maximum(low - vi, vi - high)
                if not outside.max() <= tolerance:
                    self.forget()
                    return False
                row_lower = vi <= low + tolerance
                row_upper = ~row_lower & (vi >= high - tolerance)
            else:
                row_lower = row_upper = np.zeros(0, dtype=bool)
        else:
            row_lower = row_upper = np.zeros(0, dtype=bool)
        if lower is None or upper is None:
            at_lower = np.zeros(self.n, dtype=bool)
            at_upper = at_lower
        else:
            at_lower = qdot <= lower
            at_upper = qdot >= upper
        key = (at_lower.tobytes(), at_upper.tobytes(), row_lower.tobytes(), row_upper.tobytes())
        plan = self._plans.get(key)
        if plan is None:
            if len(self._plans) >= _PLAN_CACHE:
                self._plans.clear()
            plan = _HeldPlan(
                at_lower,
                at_upper,
                self._eq_rows,
                row_lower,
                row_upper,
                self._ineq_rows,
                stack.M,
            )
            self._plans[key] = plan
        self.held = plan
        return True

    def forget(self) -> None:
        """No active set known (the next tick runs the level-by-level cascade)."""
        self.held = None

    def solve_compiled(
        self,
        kernel: Callable[..., int],
        reg_wq: FloatArray,
        lower: FloatArray | None,
        upper: FloatArray | None,
    ) -> FloatArray | None:
        """:meth:`solve` by the compiled ``kernel`` (:func:`~studio.solvers.compiled_cascade.
        one_qp_tick`: the same bits) where it applies and certifies, else :meth:`solve`."""
        plan = self.held
        if plan is not None and not self.ranges and self.n and (lower is None) == (upper is None):
            x = np.empty(self.n)
            lo = _EMPTY if lower is None else lower
            hi = _EMPTY if upper is None else upper
            try:
                code = kernel(
                    self.A_last, self.w_last, self.b_last, self.E, self.e, reg_wq, lo, hi,
                    plan.codes, x,
                )
            except TypeError:  # arrays of another type or layout than the kernel's signature
                code = -1
            if code == 0:
                self.compiled_solves += 1
                return x
        return self.solve(reg_wq, lower, upper)

    def solve(
        self, reg_wq: FloatArray, lower: FloatArray | None, upper: FloatArray | None
    ) -> FloatArray | None:
        """The certified cascade solution q̇ (n,) of the current stack values, or None.

        Args:
            reg_wq: (n,) ``ε Wq`` (positive) of the last level.
            lower, upper: (n,) consistent joint-velocity bounds, or None for none.

        Returns:
            q̇ (a fresh array), or None when the certificate of the module docstring fails.
        """
        plan = self.held
        if plan is None or not self.n:
            return None
        # Cost of the last level (the whole cost: the levels above are constraints).
        np.multiply(self.A_last.T, self.w_last, out=self.AtW)
        self.AtW.dot(self.A_last, out=self.H)  # (the method: a third of np.matmul's µs)
        self.H_diag += reg_wq
        self.AtW.dot(self.b_last, out=self.r)
        if self.ranges:  # the equality rows of this active set
            stack = self.stack
            E = stack.A.take(plan.rows, axis=0)
            e = np.concatenate((stack.ydot, stack.ydot_min, stack.ydot_max)).take(plan.e_take)
            B = np.empty((self.n, plan.rows.size + 1))
            B[:, :-1] = E.T
        else:
            E = self.E
            e = self.e
            B = self.B
            B[:, :-1] = E.T
        B[:, -1] = self.r
        held = plan.held
        if not held.size:
            solved = self._schur(self.H, B, E, e)
            if solved is None:
                return None
            x, lam = solved
        else:
            assert lower is not None and upper is not None
            bounds = self._bounds
            bounds[: self.n] = lower
            bounds[self.n :] = upper
            x_held = bounds.take(plan.bound)
            free = plan.free
            nf = free.size
            if not nf:  # every joint held: nothing to solve, and the multipliers not unique
                return None
            flat = self.H.reshape(-1)
            H_ff = flat.take(plan.ff).reshape(nf, nf)
            H_fx = flat.take(plan.fx).reshape(nf, held.size)
            B_f = B.take(free, axis=0)
            B_f[:, -1] -= H_fx.dot(x_held)
            E_x = E.take(held, axis=1)
            solved = self._schur(H_ff, B_f, E.take(free, axis=1), e - E_x.dot(x_held))
            if solved is None:
                return None
            x_free, lam = solved
            x = np.empty(self.n)
            x[free] = x_free
            x[held] = x_held
            # Multipliers of the held joints: μ_X = (Aᵀ W ẏ°d − H q̇ − Eᵀ λ)_X, sign-checked.
            mu = self.r[held] - self.H[held].dot(x)
            if lam.size:
                mu -= E_x.T.dot(lam)
            signed: list[float] = (plan.sign * mu).tolist()
            mu_list: list[float] = mu.tolist()
            if not min(signed) >= -1e-9 * (1.0 + max(max(mu_list), -min(mu_list))):
                return None
        # Finite, inside the box, every level above achieved, held range rows sign-correct.
        x_list: list[float] = x.tolist()
        total = sum(x_list)
        if total - total != 0.0:
            return None
        tolerance = 1e-9 * (1.0 + max(max(x_list), -min(x_list)))
        if (
            lower is not None
            and upper is not None
            and not (
                max(np.subtract(lower, x).tolist()) <= tolerance
                and max(np.subtract(x, upper).tolist()) <= tolerance
            )
        ):
            return None
        if e.size:
            residual = E.dot(x)
            residual -= e
            res_list: list[float] = residual.tolist()
            e_list: list[float] = e.tolist()
            scale = 1e-9 * (1.0 + max(max(e_list), -min(e_list)))
            if not max(max(res_list), -min(res_list)) <= scale:
                return None
        if self.ranges and not self._ranges_hold(plan, x, lam):
            return None
        return x

    def _ranges_hold(self, plan: _HeldPlan, x: FloatArray, lam: FloatArray) -> bool:
        """Range rows above: the free ones inside their range, the held ones sign-correct."""
        stack = self.stack
        free_rows = plan.free_rows
        if free_rows.size:
            v = stack.A[free_rows].dot(x)
            v_list: list[float] = v.tolist()
            tolerance = 1e-9 * (1.0 + max(max(v_list), -min(v_list)))
            if not (
                max((stack.ydot_min[free_rows] - v).tolist()) <= tolerance
                and max((v - stack.ydot_max[free_rows]).tolist()) <= tolerance
            ):
                return False
        if lam.size:
            signed: list[float] = (plan.row_sign * lam).tolist()
            lam_list: list[float] = lam.tolist()
            if not min(signed) >= -1e-9 * (1.0 + max(max(lam_list), -min(lam_list))):
                return False
        return True

    def _schur(
        self, H: FloatArray, B: FloatArray, E: FloatArray, e: FloatArray
    ) -> tuple[FloatArray, FloatArray] | None:
        """``(x, λ)`` of ``[H Eᵀ; E 0] (x, λ) = (B[:, -1], e)`` by the Schur complement.

        ``B = [Eᵀ | r]``. None where ``H`` is not positive definite or ``S = E H⁻¹ Eᵀ`` is
        (nearly) singular (pivot ratio of its Cholesky factor below 1e-7).
        """
        R, info = _dpotrf(H, lower=0, clean=0)
        if info:
            return None
        pivots: list[float] = R.diagonal().tolist()
        ratio = min(pivots) / max(pivots)
        if not ratio > 1e-7:
            return None
        Y: FloatArray
        Y, info = _dpotrs(R, B)
        m = B.shape[1] - 1
        x0 = Y[:, m]
        if not m:
            x = x0.copy()
            if ratio < 1e-4:
                x += _dpotrs(R, B[:, m] - H.dot(x))[0]
            return x, _EMPTY
        Y_E = Y[:, :m]
        S = E.dot(Y_E)
        Rs, info = _dpotrf(S, lower=0, clean=0)
        if info:
            return None
        s_pivots: list[float] = Rs.diagonal().tolist()
        s_ratio = min(s_pivots) / max(s_pivots)
        if not s_ratio > 1e-7:
            return None
        rhs = E.dot(x0)
        rhs -= e
        lam: FloatArray
        lam, info = _dpotrs(Rs, rhs)
        x = x0 - Y_E.dot(lam)
        if ratio < 1e-4 or s_ratio < 1e-4:
            # One step of iterative refinement on the whole KKT system.
            r1 = B[:, m] - H.dot(x)
            r1 -= B[:, :m].dot(lam)
            r2 = e - E.dot(x)
            d0 = _dpotrs(R, r1)[0]
            rhs2 = E.dot(d0)
            rhs2 -= r2
            d_lam = _dpotrs(Rs, rhs2)[0]
            x += d0
            x -= Y_E.dot(d_lam)
            lam = lam + d_lam
        return x, lam
