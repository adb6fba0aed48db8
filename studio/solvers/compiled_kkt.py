"""The certified weighted-QP tick as one compiled (numba) kernel.

:func:`weighted_box_tick` does, in one call, what :meth:`~studio.solvers.weighted_qp.
WeightedQPSolver.solve` does in a tick that the certified shortcut solves (see
:mod:`studio.solvers.osqp_problem`), for the usual structure (no inequality rows; joint
bounds or none; the hard rows, if any, are the first level's): the cost
``H = Aᵀ diag(c wy) A + ε Wq``, ``q = −Aᵀ diag(c wy) ẏ°d``, the KKT solve on the previous
tick's active set (every active row a box row: the active bounds fix their joints and the
free joints solve ``H_FF x_F = −q_F − H_FX x_X`` by Cholesky with one refinement step; the
multipliers of the fixed joints are ``−(H x + q)_X``), the certificate (primal feasible,
multipliers of the right sign, 1e-9 relative), the clip into the box and the hard rows'
residuals for the slack report.

Each step is the floating-point operation sequence of the NumPy code it replaces
(:meth:`~studio.solvers.kkt_polish.ActiveSetKKT._certify`, ``_kkt_box``,
``_cholesky_solve``), through the same BLAS and LAPACK (:mod:`studio.solvers.
compiled_lapack`): the result is bit for bit the NumPy path's. Whatever the kernel does not
handle (a non-finite input, crossed bounds, a (nearly) singular free block, a failed
certificate) it reports by its return value without touching the solver's state, and the
solver runs its NumPy path, which decides as before.
"""

from __future__ import annotations

from collections.abc import Callable

import numba
import numpy as np
from numpy.typing import NDArray

from studio.solvers.compiled_lapack import cholesky_solve, cholesky_upper, finite_sum, matvec
from studio.solvers.levels import FloatArray

__all__ = ["CERTIFIED", "weighted_box_tick", "weighted_tick_kernel"]

#: Return value of :func:`weighted_box_tick` for a certified solution (else NumPy path).
CERTIFIED = 0
_NOT_CERTIFIED = 1
_UNSUPPORTED = 2


@numba.njit(cache=True)
def _finite(values: FloatArray) -> bool:
    for value in values.ravel():  # noqa: SIM110 (a loop: numba compiles no all(generator))
        if not np.isfinite(value):
            return False
    return True


@numba.njit(cache=True)
def _ordered(lo: FloatArray, hi: FloatArray) -> bool:
    """Whether ``lo ≤ hi`` everywhere (False also for NaN)."""
    for j in range(lo.size):  # noqa: SIM110 (as in _finite)
        if not lo[j] <= hi[j]:
            return False
    return True


@numba.njit(cache=True)
def _split(codes: NDArray[np.int8]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """``(free, fixed)``: the indices of the zero and of the nonzero codes, ascending."""
    n = codes.size
    free = np.empty(n, dtype=np.intp)
    fixed = np.empty(n, dtype=np.intp)
    nf = 0
    nx = 0
    for j in range(n):
        if codes[j] == 0:
            free[nf] = j
            nf += 1
        else:
            fixed[nx] = j
            nx += 1
    return free[:nf], fixed[:nx]


@numba.njit(cache=True)
def _solve_spd(M: FloatArray, rhs: FloatArray) -> tuple[FloatArray, bool]:
    """``ActiveSetKKT._cholesky_solve`` without its proximal branch: ``(x, ok)``."""
    F, info = cholesky_upper(M)
    if info != 0:
        return rhs, False
    k = M.shape[0]
    low = F[0, 0]
    high = F[0, 0]
    for i in range(1, k):
        low = min(low, F[i, i])
        high = max(high, F[i, i])
    if not low > 1e-7 * high:
        return rhs, False
    x = cholesky_solve(F, rhs)
    residual = rhs - matvec(M, x)
    x += cholesky_solve(F, residual)
    return x, True


@numba.njit(cache=True)
def _box_kkt(
    P: FloatArray, q: FloatArray, lo: FloatArray, hi: FloatArray, codes: NDArray[np.int8],
    x: FloatArray, ys: FloatArray,
) -> bool:
    """``ActiveSetKKT._kkt_box``: x (and the fixed joints' multipliers ys); False: failed."""
    n = q.size
    free, fixed = _split(codes)
    nf = free.size
    nx = fixed.size
    if nx == 0:
        solution, ok = _solve_spd(P, -q)
        x[:] = solution
        return ok
    x_fixed = np.empty(nx)
    for a in range(nx):
        j = fixed[a]
        x_fixed[a] = lo[j] if codes[j] < 0 else hi[j]
        x[j] = x_fixed[a]
    if nf:
        P_ff = np.empty((nf, nf))
        P_fx = np.empty((nf, nx))
        for a in range(nf):
            for b in range(nf):
                P_ff[a, b] = P[free[a], free[b]]
            for b in range(nx):
                P_fx[a, b] = P[free[a], fixed[b]]
        rhs = matvec(P_fx, x_fixed)
        for a in range(nf):
            rhs[a] = -(rhs[a] + q[free[a]])
        solution, ok = _solve_spd(P_ff, rhs)
        if not ok:
            return False
        for a in range(nf):
            x[free[a]] = solution[a]
    P_xf = np.empty((nx, n))
    for a in range(nx):
        P_xf[a] = P[fixed[a]]
    multipliers = matvec(P_xf, x)
    for a in range(nx):
        ys[a] = -(multipliers[a] + q[fixed[a]])
    return True


@numba.njit(cache=True)
def _certified(
    x: FloatArray, ys: FloatArray, lo: FloatArray, hi: FloatArray, codes: NDArray[np.int8]
) -> bool:
    """The checks of ``ActiveSetKKT._certify`` for box rows ``lo ≤ x ≤ hi`` (all rows)."""
    if not finite_sum(x):
        return False
    if lo.size == 0:
        return True
    tolerance = 1e-9 * (1.0 + max(x.max(), -x.min()))
    if not ((lo - x).max() <= tolerance and (x - hi).max() <= tolerance):
        return False
    fixed = _split(codes)[1]
    if fixed.size == 0:
        return True
    y = ys[: fixed.size]
    scale = 1.0 + max(y.max(), -y.min())
    lowest = np.inf
    for a in range(fixed.size):
        j = fixed[a]
        signed = 0.0 if lo[j] == hi[j] else codes[j] * y[a]
        lowest = min(lowest, signed)
    return bool(lowest >= -1e-9 * scale)


_VECTOR = numba.float64[::1]
_MATRIX = numba.float64[:, ::1]
#: The one signature the solver calls :func:`weighted_box_tick` with.
WEIGHTED_TICK_SIGNATURE = numba.intp(
    _MATRIX, _VECTOR, _VECTOR, _MATRIX, _VECTOR, _VECTOR, _VECTOR, _VECTOR, _VECTOR, _VECTOR,
    numba.int8[::1], numba.intp, _VECTOR, _VECTOR, _VECTOR,
)


def weighted_tick_kernel() -> Callable[..., int]:
    """:func:`weighted_box_tick` compiled for :data:`WEIGHTED_TICK_SIGNATURE` (or loaded
    from the cache), further compilation disabled: a call with other argument types raises
    ``TypeError`` instead of compiling inside a tick."""
    weighted_box_tick.compile(WEIGHTED_TICK_SIGNATURE)
    weighted_box_tick.disable_compile()
    kernel: Callable[..., int] = weighted_box_tick
    return kernel


@numba.njit(cache=True)
def _stacked(
    A0: FloatArray, y0: FloatArray, w0: FloatArray, A1: FloatArray, y1: FloatArray,
    w1: FloatArray, M: int, n: int,
) -> tuple[FloatArray, FloatArray, FloatArray, bool]:
    """The two row blocks stacked (as ``LevelStack.fill``), and whether their shapes fit."""
    m0 = A0.shape[0]
    m1 = A1.shape[0]
    fits = (
        m0 + m1 == M and A0.shape[1] == n and A1.shape[1] == n and y0.size == m0
        and w0.size == m0 and y1.size == m1 and w1.size == m1
    )
    A = np.empty((M, n))
    ydot = np.empty(M)
    wy = np.empty(M)
    if fits:
        A[:m0] = A0
        A[m0:] = A1
        ydot[:m0] = y0
        ydot[m0:] = y1
        wy[:m0] = w0
        wy[m0:] = w1
    return A, ydot, wy, fits


@numba.njit(cache=True)
def weighted_box_tick(
    A0: FloatArray, y0: FloatArray, w0: FloatArray, A1: FloatArray, y1: FloatArray,
    w1: FloatArray, cost_coef: FloatArray, reg_wq: FloatArray, lo: FloatArray,
    hi: FloatArray, codes: NDArray[np.int8], hard_stop: int, x: FloatArray, ys: FloatArray,
    residual: FloatArray,
) -> int:
    """One certified tick of the weighted QP (module docstring); :data:`CERTIFIED` or not.

    Args:
        A0, y0, w0, A1, y1, w1: The rows ``A``, ``ẏ°d``, ``wy`` of the levels in two blocks
            stacked one above the other (a solver of one or two levels passes the levels'
            own arrays, the second block empty for one; with more, the stacked rows and an
            empty block); every shape is checked here.
        cost_coef: (M,) cost factor of every stacked row (``slack_weight`` on the hard rows).
        reg_wq: (n,) ``ε Wq``.
        lo, hi: (n,) the joint-velocity box, or both (0,) for none.
        codes: (n,) the active set to try: −1 joint at its lower bound, +1 at its upper
            bound, 0 free (all 0 without a box).
        hard_stop: The hard rows are rows ``0 … hard_stop − 1`` (0: none).
        x: (n,) receives q̇ (clipped into the box).
        ys: (n,) receives the multipliers of the fixed joints (in joint order) first.
        residual: (hard_stop,) receives ``|a q̇ − ẏ°d|`` of the hard rows (0 where wy = 0).
    """
    M = cost_coef.size
    n = reg_wq.size
    if M == 0 or n == 0 or x.size != n or codes.size != n or residual.size != hard_stop:
        return _UNSUPPORTED
    A, ydot, wy, fits = _stacked(A0, y0, w0, A1, y1, w1, M, n)
    if not fits or hard_stop > M:
        return _UNSUPPORTED
    box = lo.size > 0
    if box and not (lo.size == n and hi.size == n and _ordered(lo, hi)):
        return _UNSUPPORTED  # crossed or NaN bounds: the NumPy path repairs or rejects them
    if not (_finite(A) and _finite(ydot) and _finite(wy) and wy.min() >= 0.0):
        return _UNSUPPORTED
    AtW = np.empty((n, M))
    for k in range(M):
        weight = wy[k] * cost_coef[k]
        for i in range(n):
            AtW[i, k] = A[k, i] * weight
    P = np.dot(AtW, A)
    for i in range(n):
        P[i, i] = P[i, i] + reg_wq[i]
    q = -np.dot(AtW, ydot)
    if not _box_kkt(P, q, lo, hi, codes, x, ys):
        return _NOT_CERTIFIED
    if not _certified(x, ys, lo, hi, codes):
        return _NOT_CERTIFIED
    if box:
        for j in range(n):
            x[j] = min(max(x[j], lo[j]), hi[j])
    if hard_stop:
        values = matvec(A[:hard_stop], x)
        for r in range(hard_stop):
            residual[r] = 0.0 if wy[r] == 0.0 else abs(values[r] - ydot[r])
    return CERTIFIED
