"""The cascade's one-QP tick (:mod:`studio.solvers.cascade_shortcut`) as one numba kernel.

:func:`one_qp_tick` does what :meth:`~studio.solvers.cascade_shortcut.AchievedShortcut.
solve` does for a cascade without range rows above its last level: the last level's cost
``H = Aᵀ W A + ε Wq``, ``r = Aᵀ W ẏ°d``, the Schur-complement KKT solve with the equality
rows ``E q̇ = e`` of the levels above and the guessed held joints, and the certificate
(finite, inside the box, ``E q̇ = e`` to 1e-9 relative, the held joints' multipliers of the
right sign). Every step is the operation sequence of the NumPy code, through the same BLAS
and LAPACK (:mod:`studio.solvers.compiled_lapack`), so the result is the NumPy path's to the
bit; where the NumPy code would refine (a pivot ratio below 1e-4) the kernel declines, and
whatever it declines :meth:`AchievedShortcut.solve` decides as before.
"""

from __future__ import annotations

from collections.abc import Callable

import numba
import numpy as np
from numpy.typing import NDArray

from studio.solvers.compiled_lapack import (
    cholesky_solve,
    cholesky_solve_many,
    cholesky_upper,
    finite_sum,
    matvec,
)
from studio.solvers.levels import FloatArray

__all__ = ["ONE_QP_SIGNATURE", "one_qp_kernel", "one_qp_tick"]

#: Return values of :func:`one_qp_tick`.
CERTIFIED = 0
_DECLINED = 1

_VECTOR = numba.float64[::1]
_MATRIX = numba.float64[:, ::1]
#: The one signature the cascade calls :func:`one_qp_tick` with.
ONE_QP_SIGNATURE = numba.intp(
    _MATRIX, _VECTOR, _VECTOR, _MATRIX, _VECTOR, _VECTOR, _VECTOR, _VECTOR, numba.int8[::1],
    _VECTOR,
)


def one_qp_kernel() -> Callable[..., int]:
    """:func:`one_qp_tick` compiled for :data:`ONE_QP_SIGNATURE` (or loaded from the cache),
    further compilation disabled (other argument types raise ``TypeError``)."""
    one_qp_tick.compile(ONE_QP_SIGNATURE)
    one_qp_tick.disable_compile()
    kernel: Callable[..., int] = one_qp_tick
    return kernel


@numba.njit(cache=True)
def _pivot_ratio(F: FloatArray) -> float:
    low = F[0, 0]
    high = F[0, 0]
    for i in range(1, F.shape[0]):
        low = min(low, F[i, i])
        high = max(high, F[i, i])
    return float(low / high)


@numba.njit(cache=True)
def _schur(
    H: FloatArray, B: FloatArray, E: FloatArray, e: FloatArray
) -> tuple[FloatArray, FloatArray, bool]:
    """``AchievedShortcut._schur`` without its refinement: ``(x, λ, ok)``."""
    nothing = np.empty(0)
    R, info = cholesky_upper(H)
    if info != 0:
        return nothing, nothing, False
    ratio = _pivot_ratio(R)
    if not ratio > 1e-7 or ratio < 1e-4:
        return nothing, nothing, False
    Yt = cholesky_solve_many(R, B)
    m = B.shape[1] - 1
    x0 = Yt[m].copy()
    if m == 0:
        return x0, nothing, True
    Y_E = Yt[:m].T  # Fortran-ordered, as the NumPy path's Y[:, :m]
    S = np.dot(E, Y_E)
    Rs, info = cholesky_upper(S)
    if info != 0:
        return nothing, nothing, False
    s_ratio = _pivot_ratio(Rs)
    if not s_ratio > 1e-7 or s_ratio < 1e-4:
        return nothing, nothing, False
    rhs = matvec(E, x0) - e
    lam = cholesky_solve(Rs, rhs)
    x = x0 - _matvec_any(Y_E, lam)
    return x, lam, True


@numba.njit(cache=True)
def _matvec_any(M: FloatArray, x: FloatArray) -> FloatArray:
    """``M x`` for a C- or Fortran-ordered ``M``, rounded as NumPy's ``M.dot(x)``."""
    if M.shape[0] == 1:
        out = np.empty(1)
        out[0] = np.dot(M[0].copy(), x)
        return out
    product: FloatArray = np.dot(M, x)
    return product


@numba.njit(cache=True)
def _held_solve(
    H: FloatArray, B: FloatArray, E: FloatArray, e: FloatArray, r: FloatArray,
    lo: FloatArray, hi: FloatArray, codes: NDArray[np.int8], x: FloatArray,
) -> bool:
    """The solve with held joints (codes: −1 lower, +1 upper, 2 both bounds equal)."""
    n = x.size
    held = np.flatnonzero(codes != 0)
    free = np.flatnonzero(codes == 0)
    nx = held.size
    nf = free.size
    if nf == 0:
        return False
    x_held = np.empty(nx)
    for a in range(nx):
        j = held[a]
        x_held[a] = hi[j] if codes[j] == 1 else lo[j]
    H_ff = np.empty((nf, nf))
    H_fx = np.empty((nf, nx))
    B_f = np.empty((nf, B.shape[1]))
    for a in range(nf):
        for b in range(nf):
            H_ff[a, b] = H[free[a], free[b]]
        for b in range(nx):
            H_fx[a, b] = H[free[a], held[b]]
        B_f[a] = B[free[a]]
    B_f[:, -1] -= matvec(H_fx, x_held)
    rows = E.shape[0]
    E_x = np.empty((rows, nx))
    E_f = np.empty((rows, nf))
    for i in range(rows):
        for b in range(nx):
            E_x[i, b] = E[i, held[b]]
        for b in range(nf):
            E_f[i, b] = E[i, free[b]]
    e_f = e - matvec(E_x, x_held) if rows else e.copy()
    x_free, lam, ok = _schur(H_ff, B_f, E_f, e_f)
    if not ok:
        return False
    for a in range(nf):
        x[free[a]] = x_free[a]
    for a in range(nx):
        x[held[a]] = x_held[a]
    H_x = np.empty((nx, n))
    for a in range(nx):
        H_x[a] = H[held[a]]
    mu = r[held] - matvec(H_x, x)
    if lam.size:
        mu -= _matvec_any(E_x.T, lam)
    lowest = np.inf
    for a in range(nx):
        code = codes[held[a]]
        sign = 0.0 if code == 2 else (1.0 if code == 1 else -1.0)
        lowest = min(lowest, sign * mu[a])
    return bool(lowest >= -1e-9 * (1.0 + max(mu.max(), -mu.min())))


@numba.njit(cache=True)
def one_qp_tick(
    A_last: FloatArray, w_last: FloatArray, b_last: FloatArray, E: FloatArray, e: FloatArray,
    reg_wq: FloatArray, lo: FloatArray, hi: FloatArray, codes: NDArray[np.int8],
    x: FloatArray,
) -> int:
    """The certified one-QP tick (module docstring) into ``x`` (n,); :data:`CERTIFIED` or not.

    Args:
        A_last, w_last, b_last: The last level's rows (m, n), weights and ``ẏ°d``.
        E, e: The equality rows (k, n) of the levels above and their ``ẏ°d``.
        reg_wq: (n,) ``ε Wq`` (positive).
        lo, hi: (n,) the consistent joint-velocity box, or both (0,) for none.
        codes: (n,) the held joints guessed: −1 at the lower bound, +1 at the upper bound,
            2 at both (equal bounds), 0 free.
        x: (n,) receives q̇.
    """
    n = x.size
    if n == 0 or reg_wq.size != n or codes.size != n or A_last.shape[1] != n:
        return _DECLINED
    m = A_last.shape[0]
    AtW = np.empty((n, m))
    for k in range(m):
        for i in range(n):
            AtW[i, k] = A_last[k, i] * w_last[k]
    H = np.dot(AtW, A_last)
    for i in range(n):
        H[i, i] += reg_wq[i]
    r = matvec(AtW, b_last)
    rows = E.shape[0]
    B = np.empty((n, rows + 1))
    B[:, :rows] = E.T
    B[:, rows] = r
    if not (codes != 0).any():
        solution, _, ok = _schur(H, B, E, e)
        if not ok:
            return _DECLINED
        x[:] = solution
    elif lo.size != n or not _held_solve(H, B, E, e, r, lo, hi, codes, x):
        return _DECLINED
    if not finite_sum(x):
        return _DECLINED
    tolerance = 1e-9 * (1.0 + max(x.max(), -x.min()))
    if lo.size and not ((lo - x).max() <= tolerance and (x - hi).max() <= tolerance):
        return _DECLINED
    if rows:
        residual = matvec(E, x) - e
        scale = 1e-9 * (1.0 + max(e.max(), -e.min()))
        if not max(residual.max(), -residual.min()) <= scale:
            return _DECLINED
    return CERTIFIED
