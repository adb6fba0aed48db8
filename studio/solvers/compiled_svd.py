"""A small SVD and orthogonal complement for the compiled WDLS kernel (numba).

:func:`jacobi_svd` is the one-sided (Hestenes) Jacobi SVD: it rotates pairs of rows of a
matrix ``X`` (k × p) until all rows are mutually orthogonal, to ``max(p, 4)·ε`` relative,
applying the same rotations to the rows of ``G`` (k × k, the identity on entry). Then
``X_out = G X_in`` with an orthogonal ``G`` and orthogonal rows of ``X_out``, i.e. the SVD
``X_in = Σ_i g_i σ_i v_iᵀ`` with ``σ_i = ‖X_out[i]‖``, ``v_i = X_out[i]/σ_i`` and
``g_i = G[i]``. Each rotation zeroes ``x_aᵀ x_b`` exactly in exact arithmetic
(``t = sign(ζ)/(|ζ| + √(1+ζ²))``, ``ζ = (‖x_b‖² − ‖x_a‖²)/(2 x_aᵀ x_b)``); the iteration
converges quadratically (5–6 sweeps for a 6 × 7 matrix). Rows whose squared norm falls
below ``1e-30`` of ``‖X‖_F²`` are numerically zero and are not rotated any more (without
this, noise-level rows of a rank-deficient matrix would keep the iteration from stopping).
Like LAPACK's SVD it is backward stable; its singular values have a high relative accuracy.

:func:`orthogonal_complement` gives an orthonormal basis of the complement of the span of
orthonormal rows, from their Householder QR.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from studio.solvers.levels import FloatArray

__all__ = [
    "MAX_SWEEPS",
    "first_columns_times",
    "jacobi_svd",
    "keep_null_space",
    "orthogonal_complement",
    "row_dot",
]

#: Jacobi sweeps before :func:`jacobi_svd` gives up (5–6 are typical for a 6 × 7 matrix).
MAX_SWEEPS = 40
_EPS = 2.220446049250313e-16
_ZERO_ROW = 1e-30  # a row with ‖x‖² ≤ 1e-30 ‖X‖_F² is numerically zero


@numba.njit(cache=True)
def row_dot(x: FloatArray, y: FloatArray) -> float:
    """``xᵀ y`` of two rows, summed in order (inlined: no BLAS call for a few entries)."""
    total = 0.0
    for a in range(x.size):
        total += x[a] * y[a]
    return total


@numba.njit(cache=True)
def first_columns_times(M: FloatArray, x: FloatArray, r: int) -> FloatArray:
    """``M[:, :r] x[:r]`` as a new vector, each entry summed in column order."""
    rows = M.shape[0]
    out = np.empty(rows)
    for j in range(rows):
        total = 0.0
        for a in range(r):
            total += M[j, a] * x[a]
        out[j] = total
    return out


@numba.njit(cache=True)
def keep_null_space(M: FloatArray, basis: FloatArray, r: int) -> None:
    """``M[:, :k] ← M[:, :r] basisᵀ`` in place, ``basis`` (k × r): the columns of the
    null-space basis that remain after a level (each entry summed in column order)."""
    rows, remaining = M.shape[0], basis.shape[0]
    new_M = np.empty((rows, remaining))
    for t in range(remaining):
        for j in range(rows):
            total = 0.0
            for a in range(r):
                total += M[j, a] * basis[t, a]
            new_M[j, t] = total
    M[:, :remaining] = new_M


@numba.njit(cache=True)
def jacobi_svd(Bt: FloatArray, V: FloatArray) -> bool:
    """One-sided Jacobi on the rows of ``Bt`` (k × p), the rotations accumulated in the rows
    of ``V`` (k × k, the identity on entry); see the module docstring. False if
    :data:`MAX_SWEEPS` sweeps do not suffice. ``Bt`` should be scaled to a largest entry
    of order 1 (the WDLS kernel scales it by a power of 2), so that no product of squared
    norms under- or overflows."""
    r, count = Bt.shape
    norms2 = np.empty(r)
    tol = max(count, 4) * _EPS
    tol2 = tol * tol
    for _sweep in range(MAX_SWEEPS):
        fro2 = 0.0
        for c in range(r):
            norms2[c] = row_dot(Bt[c], Bt[c])
            fro2 += norms2[c]
        zero2 = _ZERO_ROW * fro2
        rotated = False
        for p in range(r - 1):
            bp_row = Bt[p]
            vp_row = V[p]
            for s in range(p + 1, r):
                alpha = norms2[p]
                beta = norms2[s]
                if alpha <= zero2 or beta <= zero2:
                    continue
                bs_row = Bt[s]
                gamma = row_dot(bp_row, bs_row)
                if gamma * gamma <= tol2 * alpha * beta:  # |γ| ≤ tol √(αβ), without a √
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = math.copysign(1.0, zeta) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                cs = 1.0 / math.sqrt(1.0 + t * t)
                sn = cs * t
                for a in range(count):
                    bp = bp_row[a]
                    bs = bs_row[a]
                    bp_row[a] = cs * bp - sn * bs
                    bs_row[a] = sn * bp + cs * bs
                vs_row = V[s]
                for a in range(r):
                    vp = vp_row[a]
                    vs = vs_row[a]
                    vp_row[a] = cs * vp - sn * vs
                    vs_row[a] = sn * vp + cs * vs
                norms2[p] = alpha - t * gamma
                norms2[s] = beta + t * gamma
        if not rotated:
            return True
    return False


@numba.njit(cache=True)
def orthogonal_complement(P: FloatArray) -> FloatArray:
    """Rows ``(p − k) × p``: an orthonormal basis of the complement of the span of the
    orthonormal rows of ``P`` (k × p, k < p), from the Householder QR ``Pᵀ = Q R``: the
    rows are ``Q e_j`` for ``j ≥ k`` (``Q = H_0 … H_{k−1}``, ``H_j = I − τ_j w_j w_jᵀ``)."""
    k, p = P.shape
    W = P.copy()  # row j receives the Householder vector w_j in entries j … p−1
    tau = np.zeros(k)
    for j in range(k):
        norm2 = 0.0
        for b in range(j, p):
            norm2 += W[j, b] * W[j, b]
        if norm2 == 0.0:
            continue
        alpha = -math.copysign(math.sqrt(norm2), W[j, j])
        W[j, j] -= alpha
        ww = 0.0  # ‖x − α e_1‖²
        for b in range(j, p):
            ww += W[j, b] * W[j, b]
        tau[j] = 2.0 / ww
        for a in range(j + 1, k):
            s = 0.0
            for b in range(j, p):
                s += W[j, b] * W[a, b]
            s *= tau[j]
            for b in range(j, p):
                W[a, b] -= s * W[j, b]
    basis = np.zeros((p - k, p))
    for t in range(p - k):
        y = basis[t]
        y[k + t] = 1.0
        for j in range(k - 1, -1, -1):
            s = 0.0
            for b in range(j, p):
                s += W[j, b] * y[b]
            s *= tau[j]
            for b in range(j, p):
                y[b] -= s * W[j, b]
    return basis
