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

By default a solve runs the compiled kernel of :mod:`studio.solvers.compiled_wdls` (the same
recursion, one numba call per level, a one-sided Jacobi SVD instead of ``dgesvd``; by blocks
of joints that no row couples: :mod:`studio.solvers.block_wdls_solve`); the NumPy path
(:func:`studio.solvers.wdls_numpy.numpy_wdls_solve`, LAPACK ``dgesvd``) is taken where the
kernel declines (invalid input, which it then rejects with its messages,
:mod:`studio.solvers.wdls_checks`; non-finite values; other dtypes) or with
``compiled=False``.

Inequality rows (``ẏmin ≤ a q̇ ≤ ẏmax``) cannot be expressed by WDLS; they are approximated
per tick: a row whose range excludes 0 (its output is out of range and must come back)
becomes the equality toward the nearest bound, a row whose range contains 0 is switched off
(:func:`~studio.solvers.inequality_rows.inequality_rows_as_equalities`). Levels without
inequality rows pay one attribute check for this.

Every level is damped by the variable damping of Maciejewski–Klein (or a fixed λ); the rule
and its ``σmin`` are in :mod:`studio.solvers.wdls_damping`.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING, Literal

import numpy as np

from studio.solvers.base import PrioritySolver
from studio.solvers.levels import FloatArray, PriorityLevel
from studio.solvers.reports import SolveReport
from studio.solvers.wdls_checks import level_error, wq_error
from studio.solvers.wdls_damping import DEFAULT_BOUND_MAX, variable_damping
from studio.solvers.wdls_numpy import numpy_wdls_solve

if TYPE_CHECKING:
    from studio.solvers.compiled_wdls_solve import CompiledWDLS

__all__ = ["DEFAULT_BOUND_MAX", "WDLSPrioritySolver", "variable_damping"]


def compiled_wdls(
    rank_tolerance: float, fixed_damping: float | None, bound_max: float
) -> CompiledWDLS:
    """A compiled WDLS level kernel with its buffers (:mod:`studio.solvers.compiled_wdls`),
    compiled or loaded from numba's cache; solvers build it in their constructor, so that
    neither numba's import nor the compilation falls into a control tick."""
    # deferred: numba is imported only where a compiled solver is built
    from studio.solvers.compiled_wdls_solve import CompiledWDLS

    return CompiledWDLS(rank_tolerance, fixed_damping, bound_max)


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
        # Hot path (see studio.solvers.wdls_numpy). The levels are validated inside the solving
        # loop with shape-tuple comparisons and one pass over wy as Python floats; only when
        # that finds a problem does level_error() produce the message of the first invalid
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
                raise ValueError(level_error(levels, n) or wq_error(wq, n))
            wq_list: list[float] = wq.tolist()
            cached = self._wq_cache
            if cached is not None and cached[0] == wq_list:
                inv_lq = cached[1]
            else:
                message = wq_error(wq, n)
                if message is not None:
                    raise ValueError(level_error(levels, n) or message)
                inv_lq = np.asarray(wq, dtype=np.float64) ** -0.5
                inv_lq.flags.writeable = False
                self._wq_cache = (wq_list, inv_lq)  # one attribute: replaced atomically

        qdot, damping, sigma_min, rank = numpy_wdls_solve(
            levels,
            n,
            inv_lq,
            rank_tolerance=self.rank_tolerance,
            fixed_damping=self._fixed_damping,
            half_d_lambda=self._half_d_lambda,
            d_lambda=self._d_lambda,
        )
        self.last_damping = damping
        self.last_sigma_min = sigma_min
        self.last_rank = rank
        self._warn_about_bounds(lower, upper)
        return qdot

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

