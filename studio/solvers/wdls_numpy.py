"""The NumPy/LAPACK path of the WDLS priority solver: its recursion over the levels.

:class:`~studio.solvers.wdls.WDLSPrioritySolver` runs this where the compiled kernel declines
(or with ``compiled=False``); the math, in scaled joint coordinates with ``M = Lq⁻¹ N``, is
in the module docstring of :mod:`studio.solvers.wdls`, the damping rule in
:mod:`studio.solvers.wdls_damping`.

Performance: it runs in a control tick on small matrices (typically n = 7), where the fixed
cost of each Python statement and NumPy call is as large as the arithmetic. So it validates
with shape tuples and one pass over ``wy`` as Python floats, decomposes the Fortran-ordered
``(Ã_i N)ᵀ`` in place with LAPACK ``dgesvd`` (the thin SVD unless the null-space basis must
be updated), skips the scaling for unit weights, and solves a level with one null-space
direction left (r = 1, e.g. the second level of a 7-joint arm whose first level is a 6-D
pose) in closed form: there ``Ã_i N`` is a column ``b`` with the SVD ``σ = ‖b‖``. (The
solver caches ``Lq⁻¹`` by the values of ``wq`` and passes it in.)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from operator import mul as _mul
from typing import TYPE_CHECKING

import numpy as np
from scipy.linalg import lapack

from studio.solvers.inequality_rows import inequality_rows_as_equalities
from studio.solvers.levels import FloatArray, PriorityLevel
from studio.solvers.wdls_checks import level_error

if TYPE_CHECKING:
    from studio.solvers.compiled_wdls_solve import WDLSResult

__all__ = ["numpy_wdls_solve"]

_dgesvd = lapack.dgesvd
_dot = np.dot
_sqrt = np.sqrt
_NAN = math.nan
#: Range of ``b·b`` in which the closed-form SVD of a single column ``b`` is used (no under-
#: or overflow of the squares; outside it LAPACK's scaled computation is used).
_BB_MIN = 1e-280
_BB_MAX = 1e280


def numpy_wdls_solve(
    levels: Sequence[PriorityLevel],
    n: int,
    inv_lq: FloatArray | None,
    *,
    rank_tolerance: float,
    fixed_damping: float | None,
    half_d_lambda: float,
    d_lambda: float,
) -> WDLSResult:
    """The WDLS solution ``q̇`` (n,) of ``levels`` and its diagnostics per level.

    Args:
        levels: Priority levels, ``levels[0]`` highest (validated here as they are solved).
        n: The number of joints (columns).
        inv_lq: ``Lq⁻¹ = diag(1/√wq)`` as an (n,) array (``wq`` already checked), or None
            for unit joint weights.
        rank_tolerance: A singular value counts when ``σ > rank_tolerance · max(1, σmax)``.
        fixed_damping: A fixed λ for every level, or None for the variable damping of
            :mod:`studio.solvers.wdls_damping`.
        half_d_lambda: ``dλ/2 = 0.5 / bound_max`` of the variable damping.
        d_lambda: ``dλ = 1 / bound_max``.

    Returns:
        ``(q̇, λ per level, σmin per level, rank per level)``; a skipped level (no rows, all
        ``wy = 0`` or no null space left) has λ = 0, σmin = nan and rank 0.

    Raises:
        ValueError: With the message of :func:`~studio.solvers.wdls_checks.level_error` for
            the first invalid level.
    """
    damping_log: list[float] = []
    sigma_log: list[float] = []
    rank_log: list[int] = []

    # The loop works directly in q-space: ``q = Lq⁻¹ z`` and ``M = Lq⁻¹ N``, so
    # ``Ã N = (Ly A) M``, ``Ã z = (Ly A) q`` and the step ``N w`` becomes ``M w``.
    q: FloatArray | None = None  # joint velocities so far (None: still zero)
    M: FloatArray | None = None  # Lq⁻¹ N, n × r (None: N is the identity, M = Lq⁻¹)
    r = n  # remaining null-space dimension
    tol = rank_tolerance
    fixed = fixed_damping
    dot = _dot
    last = len(levels) - 1

    for i, level in enumerate(levels):
        A = level.A
        ydot = level.ydot
        wy = level.wy
        shape = A.shape
        if len(shape) != 2 or shape[1] != n:
            raise ValueError(level_error(levels, n))
        m = shape[0]
        m_shape = (m,)
        if ydot.shape != m_shape or wy.shape != m_shape:
            raise ValueError(level_error(levels, n))
        if level.inequality is not None:
            ydot, wy = inequality_rows_as_equalities(level, ydot, wy)
        if m:
            wy_list = wy.tolist()
            total = sum(wy_list)  # NaN iff some wy is NaN (given min(wy) ≥ 0)
            if not (min(wy_list) >= 0.0 and total == total):
                raise ValueError(level_error(levels, n))
            m_active = m - wy_list.count(0.0) if r else 0
        else:
            m_active = 0
        if m_active == 0:  # no rows, all switched off, or no null space left
            damping_log.append(0.0)
            sigma_log.append(_NAN)
            rank_log.append(0)
            continue
        unit = False  # all wy = 1: Ly A = A and Ly ẏ°d = ẏ°d need no arithmetic
        if m_active < m:
            active = wy > 0.0
            A = A[active]
            wy = wy[active]
            ydot = ydot[active]
            wy_list = wy.tolist()
        elif wy_list.count(1.0) == m:
            unit = True

        rank_one = False
        if r == 1 and M is not None:
            # One null-space direction m_dir is left: B = Ly A m_dir is a column b with
            # the SVD σ = ‖b‖, u = b/σ, v = ±1, so only weighted inner products are
            # needed: σ² = Σ wy c² and σ uᵀ rhs = Σ wy c (ẏ°d − A q̇) with c = A m_dir.
            # They are summed as Python floats (cheaper for a few rows than NumPy, and
            # an overflow gives inf instead of a warning); where σ² under- or overflows,
            # LAPACK's scaled computation below is used instead.
            m_dir = M[:, 0]
            c_list = dot(A, m_dir).tolist()
            wc_list = c_list if unit else list(map(_mul, wy_list, c_list))
            bb = sum(map(_mul, wc_list, c_list))
            if _BB_MIN < bb < _BB_MAX:
                rank_one = True
                k = 1
                sigma_min = sigma_max = math.sqrt(bb)
        if not rank_one:
            # Bᵀ = (Ly A M)ᵀ (r × m_active) in Fortran order, so that LAPACK can work in
            # place (own_bt False: Bᵀ is a view of the caller's A and must be copied).
            own_bt = True
            if unit:
                LAt = A.T
                rhs = ydot if q is None else ydot - dot(A, q)
            else:
                ly = _sqrt(wy)
                LAt = A.T * ly  # (Ly A)ᵀ
                rhs = ly * ydot  # Ly (ẏ°d − A q̇)
                if q is not None:
                    rhs -= dot(q, LAt)
            if M is not None:
                Bt = dot(LAt.T, M).T
            elif inv_lq is None:
                Bt = LAt
                own_bt = not unit
            elif unit:
                Bt = LAt * inv_lq[:, None]
            else:
                LAt *= inv_lq[:, None]  # q is still None, so LAt is not needed any more
                Bt = LAt
            # Bᵀ = V S Uᵀ. All r right singular vectors of B are needed to update N,
            # except after the last level.
            full = 1 if (m_active < r and i != last) else 0
            V, s, Ut, info = _dgesvd(Bt, compute_uv=1, full_matrices=full, overwrite_a=own_bt)
            if info != 0:  # LAPACK did not converge (or refused the input): NumPy fallback
                B = A if unit else _sqrt(wy)[:, None] * A  # Bt may have been overwritten
                if M is not None:
                    B = dot(B, M)
                elif inv_lq is not None:
                    B = B * inv_lq
                V, s, Ut = np.linalg.svd(B.T, full_matrices=bool(full))
            # s holds the min(m_active, r) structurally available σ, sorted descending.
            s_list = s.tolist()
            k = len(s_list)
            sigma_min = s_list[-1]
            sigma_max = s_list[0]

        # Damping (as variable_damping) and rank.
        if fixed is not None:
            lam = fixed
        elif sigma_min <= half_d_lambda:
            lam = half_d_lambda
        elif sigma_min >= d_lambda:
            lam = 0.0
        else:
            lam = math.sqrt(sigma_min * (d_lambda - sigma_min))
        threshold = tol * (sigma_max if sigma_max > 1.0 else 1.0)
        if sigma_min > threshold:
            rank = k
        else:
            rank = 0 if rank_one else int(np.count_nonzero(s > threshold))
        damping_log.append(lam)
        sigma_log.append(sigma_min)
        rank_log.append(rank)
        if rank == 0:
            continue

        if rank_one:
            # Step m_dir v σ/(σ²+λ²) uᵀ rhs = m_dir Σ wy (A m_dir)(ẏ°d − A q̇) / (σ² + λ²);
            # it uses up the null space.
            assert q is not None  # M exists only after a step was taken
            e_list = (ydot - dot(A, q)).tolist()
            q += m_dir * (sum(map(_mul, wc_list, e_list)) / (bb + lam * lam))
            r = 0
            continue

        # x = diag(σ/(σ²+λ²)) U_rᵀ rhs; the step in null-space coordinates is V_r x.
        if rank == k:
            x = dot(Ut, rhs)
            s_r = s
        else:
            x = dot(Ut[:rank], rhs)
            s_r = s[:rank]
        if lam == 0.0:
            x /= s_r
        else:
            x *= s_r / (s_r * s_r + lam * lam)
        x = dot(V, x) if V.shape[1] == rank else dot(V[:, :rank], x)
        if M is not None:
            step = dot(M, x)
        elif inv_lq is not None:
            step = x * inv_lq
        else:
            step = x
        if q is None:
            q = step
        else:
            q += step
        r -= rank
        if r and i != last:
            V_perp = V[:, rank:]
            if M is not None:
                M = dot(M, V_perp)
            elif inv_lq is not None:
                M = V_perp * inv_lq[:, None]
            else:
                M = V_perp

    if q is None:
        return np.zeros(n), damping_log, sigma_log, rank_log
    return q, damping_log, sigma_log, rank_log
