# Long module: the WDLS recursion of every tick is one documented hot path with its math.
"""The iTaSC 2.0 weighted damped least-squares (WDLS) priority solver.

The solver of the iTaSC manual resolves the priority levels one after the other::

    q̇_1 = A_1^{λ,#W1} ẏ°d_1
    q̇_i = q̇_{i−1} + (A_i P_{i−1})^{λ,#Wi} (ẏ°d_i − A_i q̇_{i−1})
    P_i = P_{i−1} − (A_i P_{i−1})^{#Wi} (A_i P_{i−1}),      P_0 = I

where ``X^{λ,#W}`` is the weighted damped pseudo-inverse and the projector update uses the
undamped one. With ``Wy = Lyᵀ Ly`` (``Ly = diag(√wy)``) and ``Wq = Lqᵀ Lq``
(``Lq = diag(√wq)``) and the SVD ``Ly (A_i P) Lq⁻¹ = U S Vᵀ``, the damped step is
``Lq⁻¹ V diag(σ/(σ² + λ²)) Uᵀ Ly (rhs)``.

Implementation: everything is done in scaled joint coordinates ``z = Lq q̇``. There the
level matrix is ``Ã_i = Ly_i A_i Lq⁻¹`` and the oblique q-space projector is
``P = Lq⁻¹ P̃ Lq`` with an *orthogonal* projector ``P̃ = N Nᵀ``. The solver keeps the
orthonormal basis ``N`` (n × r) of the remaining null space, so level ``i`` only decomposes
the smaller matrix ``Ã_i N`` (m_i × r). With ``Ã_i N = U S Vᵀ`` (V of size r × r) the
undamped projector update ``P̃ ← P̃ − N V_r V_rᵀ Nᵀ`` becomes ``N ← N V_⊥``, where ``V_r``
are the right singular vectors whose σ lies above the rank tolerance and ``V_⊥`` the rest;
it needs no division by σ. The step of level ``i`` is
``z ← z + N V_r diag(σ/(σ² + λ²)) U_rᵀ Ly_i (ẏ°d_i − A_i q̇_{i−1})`` and finally
``q̇ = Lq⁻¹ z``. The code keeps ``M = Lq⁻¹ N`` and ``q̇`` itself instead of ``N`` and ``z``
(``Ã_i N = (Ly_i A_i) M``, ``Ã_i z = (Ly_i A_i) q̇``, the step ``N w`` is ``M w``), which
saves the rescaling of every level matrix and of the result.

Locked joints: a weight ``wq_j = +inf`` gives ``(Lq⁻¹)_jj = 1/√inf = 0``, so column ``j`` of
every scaled level matrix ``Ly A Lq⁻¹`` is zero and ``q̇_j = (Lq⁻¹ z)_j = 0`` exactly: the
joint is locked, and the other joints solve the levels as if it were not there (the limit
``wq_j → ∞`` of the weighted problem).

Performance: :meth:`WDLSPrioritySolver.solve` runs in every control tick on small matrices
(typically n = 7), where the fixed cost of each Python statement and NumPy call is as large
as the arithmetic. So it validates with shape tuples and one pass over ``wy`` as Python
floats, decomposes the Fortran-ordered ``(Ã_i N)ᵀ`` in place with LAPACK ``dgesvd`` (the thin
SVD unless the null-space basis must be updated), skips the scaling for unit weights,
caches ``Lq⁻¹`` by the values of ``wq`` and solves a level with one null-space direction left
(r = 1, e.g. the second level of a 7-joint arm whose first level is a 6-D pose) in closed
form: there ``Ã_i N`` is a column ``b`` with the SVD ``σ = ‖b‖``.

By default a solve runs the compiled kernel of :mod:`studio.solvers.compiled_wdls` (the same
recursion, one numba call per level, a one-sided Jacobi SVD instead of ``dgesvd``; by blocks
of joints that no row couples: :mod:`studio.solvers.block_wdls_solve`); the code below is
the NumPy path, taken where the kernel declines (invalid input, which it then rejects with
its messages; non-finite values; other dtypes) or with ``compiled=False``.

Inequality rows (``ẏmin ≤ a q̇ ≤ ẏmax``) cannot be expressed by WDLS; they are approximated
per tick: a row whose range excludes 0 (its output is out of range and must come back)
becomes the equality toward the nearest bound, a row whose range contains 0 is switched off
(see :func:`inequality_rows_as_equalities`). Levels without inequality rows pay one
attribute check for this.

Variable damping (Maciejewski–Klein) per level, with ``dλ = 1 / bound_max``::

    λ = dλ/2                      if σmin ≤ dλ/2
    λ = √(σmin (dλ − σmin))       if dλ/2 < σmin < dλ
    λ = 0                         if σmin ≥ dλ

``σmin`` is the smallest *structurally available* singular value of the level, i.e. the
k-th one with ``k = min(active rows, remaining null-space dimension)``. Because the solver
works on ``Ã_i N`` with the switched-off rows (``wy = 0``) removed, this is simply the last
singular value of that matrix.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from operator import mul as _mul
from typing import TYPE_CHECKING, Literal

import numpy as np
from scipy.linalg import lapack

from studio.solvers.base import PrioritySolver
from studio.solvers.inequality_rows import inequality_rows_as_equalities
from studio.solvers.levels import FloatArray, PriorityLevel
from studio.solvers.reports import SolveReport

if TYPE_CHECKING:
    from studio.solvers.compiled_wdls_solve import CompiledWDLS

__all__ = ["DEFAULT_BOUND_MAX", "WDLSPrioritySolver", "variable_damping"]

#: Default ``bound_max`` [rad/s] of the original iTaSC solver (from the KUKA LWR limits).
DEFAULT_BOUND_MAX = 5.75

_dgesvd = lapack.dgesvd
_dot = np.dot
_sqrt = np.sqrt
_NAN = math.nan
#: Range of ``b·b`` in which the closed-form SVD of a single column ``b`` is used (no under-
#: or overflow of the squares; outside it LAPACK's scaled computation is used).
_BB_MIN = 1e-280
_BB_MAX = 1e280


def compiled_wdls(
    rank_tolerance: float, fixed_damping: float | None, bound_max: float
) -> CompiledWDLS:
    """A compiled WDLS level kernel with its buffers (:mod:`studio.solvers.compiled_wdls`),
    compiled or loaded from numba's cache; solvers build it in their constructor, so that
    neither numba's import nor the compilation falls into a control tick."""
    # deferred: numba is imported only where a compiled solver is built
    from studio.solvers.compiled_wdls_solve import CompiledWDLS

    return CompiledWDLS(rank_tolerance, fixed_damping, bound_max)


def variable_damping(sigma_min: float, bound_max: float = DEFAULT_BOUND_MAX) -> float:
    """Maciejewski–Klein damping factor λ for a level with smallest singular value σmin.

    With ``dλ = 1 / bound_max``: ``λ = dλ/2`` if ``σmin ≤ dλ/2``, ``λ = 0`` if
    ``σmin ≥ dλ``, otherwise ``λ = √(σmin (dλ − σmin))``. The function is continuous in
    σmin. Since the damped gain ``σ/(σ² + λ²)`` never exceeds ``1/(2λ)``, ``λ ≥ dλ/2``
    bounds the gain by ``bound_max``.

    Args:
        sigma_min: Smallest structurally available singular value of the (scaled) level
            matrix ``Ly A P Lq⁻¹`` (≥ 0).
        bound_max: Velocity bound [rad/s] that defines ``dλ = 1 / bound_max`` (> 0).

    Returns:
        The damping factor λ (≥ 0), in the units of σ.
    """
    d_lambda = 1.0 / bound_max
    if sigma_min <= 0.5 * d_lambda:
        return 0.5 * d_lambda
    if sigma_min >= d_lambda:
        return 0.0
    return math.sqrt(sigma_min * (d_lambda - sigma_min))


class WDLSPrioritySolver(PrioritySolver):
    """Weighted damped least-squares priority solver of iTaSC 2.0 (no bounds).

    Every level ``A_i q̇ ≈ ẏ°d_i`` is solved, in the null space of all higher levels, in the
    weighted damped least-squares sense: it minimises
    ``‖Ly_i (A_i q̇ − ẏ°d_i)‖² + λ_i² ‖Lq Δq̇_i‖²`` over the admissible step ``Δq̇_i``,
    and among equally good steps the one of smallest ``‖Lq Δq̇_i‖`` (joint cost ``Wq``).
    Lower levels never change the output of a higher level (up to the rank tolerance), also
    when that level is damped.

    Joint-velocity bounds are not supported (:attr:`supports_bounds` is ``False``); if they
    are passed, a :class:`RuntimeWarning` is emitted once per solver instance and they are
    ignored.

    After each :meth:`solve` the following diagnostics are available (one entry per level in
    the order given; a skipped level — no rows, all ``wy = 0`` or no null space left — has
    ``λ = 0``, ``σmin = nan`` and rank 0):

    Attributes:
        last_damping: Damping factor λ used per level.
        last_sigma_min: Smallest structurally available singular value of ``Ly A P Lq⁻¹``
            per level.
        last_rank: Numerical rank of ``Ly A P Lq⁻¹`` per level (number of null-space
            dimensions the level consumed).
    """

    name = "wdls"
    supports_bounds = False

    def __init__(
        self,
        *,
        bound_max: float = DEFAULT_BOUND_MAX,
        damping: Literal["variable"] | float = "variable",
        rank_tolerance: float = 1e-10,
        compiled: bool = True,
    ) -> None:
        """Create the solver.

        Args:
            bound_max: Velocity bound [rad/s] of the variable damping, ``dλ = 1/bound_max``
                (> 0). Unused with a fixed damping.
            damping: ``"variable"`` for the Maciejewski–Klein damping per level (see
                :func:`variable_damping`) or a fixed λ ≥ 0 for all levels (``0.0`` gives
                the undamped weighted pseudo-inverse).
            rank_tolerance: Relative rank tolerance: a singular value counts when
                ``σ > rank_tolerance · max(1, σmax)`` (≥ 0). Directions below it are neither
                used for the step nor removed from the null space.
            compiled: Solve with the compiled level kernel (numba, a one-sided Jacobi SVD;
                compiled when the solver is built; see :mod:`studio.solvers.compiled_wdls`),
                the NumPy/LAPACK path where it declines. ``False``: always the NumPy path.

        Raises:
            ValueError: On a non-positive ``bound_max``, a negative or unknown ``damping``
                or a negative ``rank_tolerance``.
        """
        if not (math.isfinite(bound_max) and bound_max > 0.0):
            raise ValueError(f"WDLSPrioritySolver: bound_max must be > 0, got {bound_max!r}")
        fixed: float | None
        if isinstance(damping, str):
            if damping != "variable":
                raise ValueError(
                    f"WDLSPrioritySolver: damping must be 'variable' or a float ≥ 0, "
                    f"got {damping!r}"
                )
            fixed = None
        else:
            fixed = float(damping)
            if not (math.isfinite(fixed) and fixed >= 0.0):
                raise ValueError(
                    f"WDLSPrioritySolver: a fixed damping must be a finite float ≥ 0, "
                    f"got {damping!r}"
                )
        if not (math.isfinite(rank_tolerance) and rank_tolerance >= 0.0):
            raise ValueError(
                f"WDLSPrioritySolver: rank_tolerance must be ≥ 0, got {rank_tolerance!r}"
            )
        self.bound_max: float = float(bound_max)
        self.damping: Literal["variable"] | float = "variable" if fixed is None else fixed
        self.rank_tolerance: float = float(rank_tolerance)
        self._fixed_damping = fixed
        self._half_d_lambda = 0.5 / self.bound_max
        self._d_lambda = 1.0 / self.bound_max
        self._warned_bounds = False
        self._wq_cache: tuple[list[float], FloatArray] | None = None
        self.last_damping: list[float] = []
        self.last_sigma_min: list[float] = []
        self.last_rank: list[int] = []
        #: Always empty (WDLS relaxes no constraint); the same object after every solve, for
        #: code that reads the QP solvers' ``last_report``.
        self.last_report = SolveReport(self.name)
        #: Whether the compiled kernel is used, and how many solves it took so far.
        self.compiled = bool(compiled)
        self.compiled_solves = 0
        self._compiled = self._build_compiled()

    def _build_compiled(self) -> CompiledWDLS | None:
        if not self.compiled:
            return None
        return compiled_wdls(self.rank_tolerance, self._fixed_damping, self.bound_max)

    def __getstate__(self) -> dict[str, object]:
        """Pickled without the kernel: :meth:`__setstate__` takes the unpickling process's."""
        return {**self.__dict__, "_compiled": None}

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self._compiled = self._build_compiled()

    def __repr__(self) -> str:
        return (
            f"WDLSPrioritySolver(bound_max={self.bound_max!r}, damping={self.damping!r}, "
            f"rank_tolerance={self.rank_tolerance!r}, compiled={self.compiled!r})"
        )

    def solve(
        self,
        levels: Sequence[PriorityLevel],
        *,
        wq: FloatArray | None = None,
        lower: FloatArray | None = None,
        upper: FloatArray | None = None,
    ) -> FloatArray:
        """Return the joint velocities ``q̇`` (n,) [rad/s, m/s] for the priority levels.

        Args:
            levels: Priority levels, ``levels[0]`` highest; all with the same n columns.
            wq: (n,) diagonal of the joint cost weights ``Wq`` (> 0, larger = joint used
                less; ``inf`` locks the joint: its ``q̇`` is exactly 0); default all ones.
            lower: Ignored (this solver cannot enforce bounds; a warning is emitted once).
            upper: Ignored, as ``lower``.

        Returns:
            The joint velocities ``q̇`` (n,).

        Raises:
            ValueError: If the levels disagree on n, a level's ``ydot``/``wy`` does not match
                its ``A``, some ``wy < 0``, ``wq`` has the wrong shape or is not positive
                (NaN, ≤ 0), or there are no levels and no ``wq`` to tell n.
        """
        compiled = self._compiled
        if compiled is not None:
            result = compiled.solve(levels, wq)
            if result is not None:
                qdot, self.last_damping, self.last_sigma_min, self.last_rank = result
                self.compiled_solves += 1
                self._warn_about_bounds(lower, upper)
                return qdot
        # Hot path (see the module docstring). The levels are validated inside the solving
        # loop with shape-tuple comparisons and one pass over wy as Python floats; only when
        # that finds a problem does _level_error() produce the message of the first invalid
        # level, so the errors are those of a validation pass before solving (level errors
        # before wq errors). Diagnostics and the bounds warning come only after success.
        if levels:
            shape = levels[0].A.shape
            n = shape[1] if len(shape) == 2 else -1
        elif wq is not None:
            n = wq.shape[0] if wq.ndim == 1 else -1
        else:
            raise ValueError("WDLSPrioritySolver.solve: no levels and no wq, n is unknown")
        inv_lq: FloatArray | None = None
        if wq is not None:
            # Lq⁻¹ = diag(1/√wq), cached by the values of wq (which are usually constant).
            if wq.shape != (n,):
                raise ValueError(_level_error(levels, n) or _wq_error(wq, n))
            wq_list: list[float] = wq.tolist()
            cached = self._wq_cache
            if cached is not None and cached[0] == wq_list:
                inv_lq = cached[1]
            else:
                wq_error = _wq_error(wq, n)
                if wq_error is not None:
                    raise ValueError(_level_error(levels, n) or wq_error)
                inv_lq = np.asarray(wq, dtype=np.float64) ** -0.5
                inv_lq.flags.writeable = False
                self._wq_cache = (wq_list, inv_lq)  # one attribute: replaced atomically

        damping_log: list[float] = []
        sigma_log: list[float] = []
        rank_log: list[int] = []

        # The loop works directly in q-space: ``q = Lq⁻¹ z`` and ``M = Lq⁻¹ N``, so
        # ``Ã N = (Ly A) M``, ``Ã z = (Ly A) q`` and the step ``N w`` becomes ``M w``.
        q: FloatArray | None = None  # joint velocities so far (None: still zero)
        M: FloatArray | None = None  # Lq⁻¹ N, n × r (None: N is the identity, M = Lq⁻¹)
        r = n  # remaining null-space dimension
        tol = self.rank_tolerance
        fixed = self._fixed_damping
        half_d_lambda = self._half_d_lambda
        d_lambda = self._d_lambda
        dot = _dot
        last = len(levels) - 1

        for i, level in enumerate(levels):
            A = level.A
            ydot = level.ydot
            wy = level.wy
            shape = A.shape
            if len(shape) != 2 or shape[1] != n:
                raise ValueError(_level_error(levels, n))
            m = shape[0]
            m_shape = (m,)
            if ydot.shape != m_shape or wy.shape != m_shape:
                raise ValueError(_level_error(levels, n))
            if level.inequality is not None:
                ydot, wy = inequality_rows_as_equalities(level, ydot, wy)
            if m:
                wy_list = wy.tolist()
                total = sum(wy_list)  # NaN iff some wy is NaN (given min(wy) ≥ 0)
                if not (min(wy_list) >= 0.0 and total == total):
                    raise ValueError(_level_error(levels, n))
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

        self.last_damping = damping_log
        self.last_sigma_min = sigma_log
        self.last_rank = rank_log
        self._warn_about_bounds(lower, upper)
        if q is None:
            return np.zeros(n)
        return q

    def _warn_about_bounds(self, lower: FloatArray | None, upper: FloatArray | None) -> None:
        """The once-per-instance warning that joint-velocity bounds are ignored."""
        if (lower is not None or upper is not None) and not self._warned_bounds:
            self._warned_bounds = True
            warnings.warn(
                "WDLSPrioritySolver ignores the joint-velocity bounds (lower/upper); use a "
                "QP priority solver (e.g. 'weighted_qp') to enforce them",
                RuntimeWarning,
                stacklevel=3,
            )


def _level_error(levels: Sequence[PriorityLevel], n: int) -> str | None:
    """Message for the first invalid level (n columns expected), ``None`` if all are valid."""
    for i, level in enumerate(levels):
        A = level.A
        if A.ndim != 2 or A.shape[1] != n:
            return (
                f"WDLSPrioritySolver.solve: level {i} A has shape {A.shape}, expected "
                f"(m, {n}) like level 0"
            )
        m = A.shape[0]
        if level.ydot.shape != (m,) or level.wy.shape != (m,):
            return (
                f"WDLSPrioritySolver.solve: level {i} ydot {level.ydot.shape} and wy "
                f"{level.wy.shape} must both have shape ({m},) to match A {A.shape}"
            )
        if m and not level.wy.min() >= 0.0:  # also catches NaN
            return f"WDLSPrioritySolver.solve: level {i} wy must be ≥ 0, got {level.wy}"
    return None


def _wq_error(wq: FloatArray, n: int) -> str | None:
    """Message if ``wq`` is not an (n,) array of finite positive weights, else ``None``."""
    if wq.shape != (n,):
        return f"WDLSPrioritySolver.solve: wq must have shape ({n},), got {wq.shape}"
    if n:
        wq_list = wq.tolist()
        total = sum(wq_list)  # NaN iff some wq is NaN (given min(wq) > 0)
        if not (min(wq_list) > 0.0 and total == total):
            return (
                "WDLSPrioritySolver.solve: wq must be finite and > 0, or inf to lock a "
                f"joint, got {wq}"
            )
    return None
