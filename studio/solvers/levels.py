"""One priority level of the iTaSC solver problem.

All constraint-controllers of the same priority number are stacked into one level

    A q̇ ≈ ẏ°d        with weights Wy = diag(wy)

(or, for inequality rows, ``ẏmin ≤ A q̇ ≤ ẏmax``) where ``A`` is (m × n) for m stacked
outputs and n stacked robot joints, ``ydot`` is the desired output velocity ``ẏ°d``
(already including the feed-forward ``−B χ̂̇u`` term where uncertainty exists) and ``wy``
the diagonal of the effective output weights ``Wy = Wy_global · Wy_local``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(slots=True)
class PriorityLevel:
    """A priority level ``A q̇ ≈ ydot`` with diagonal output weights ``wy``.

    Args:
        A: (m, n) task Jacobian of the level, maps joint velocities [rad/s, m/s] to output
            velocities (SI units of the outputs per second).
        ydot: (m,) desired output velocities ``ẏ°d``.
        wy: (m,) diagonal of the output weight matrix ``Wy`` (≥ 0; 0 switches a row off).
    """

    A: FloatArray
    ydot: FloatArray
    wy: FloatArray
    #: Rows that are inequalities ``ydot_min ≤ (A q̇)_i ≤ ydot_max`` instead of equalities
    #: (their ``ydot`` entry is ignored). None: every row is an equality.
    inequality: NDArray[np.bool_] | None = None
    #: Lower bounds of the inequality rows (m,) [−inf: none]; entries of equality rows unused.
    ydot_min: FloatArray | None = None
    #: Upper bounds of the inequality rows (m,) [+inf: none]; entries of equality rows unused.
    ydot_max: FloatArray | None = None

    def __post_init__(self) -> None:
        if self.A.ndim != 2:
            raise ValueError(f"PriorityLevel: A must be a 2-D matrix, got shape {self.A.shape}")
        m = self.A.shape[0]
        if self.ydot.shape != (m,):
            raise ValueError(
                f"PriorityLevel: ydot must have shape ({m},) to match A {self.A.shape}, "
                f"got {self.ydot.shape}"
            )
        if self.wy.shape != (m,):
            raise ValueError(
                f"PriorityLevel: wy must have shape ({m},) to match A {self.A.shape}, "
                f"got {self.wy.shape}"
            )

        if self.inequality is not None:
            for name, array in (
                ("inequality", self.inequality),
                ("ydot_min", self.ydot_min),
                ("ydot_max", self.ydot_max),
            ):
                if array is None or array.shape != (m,):
                    raise ValueError(
                        f"PriorityLevel: {name} must have shape ({m},) when inequality rows "
                        "are given"
                    )

    @property
    def has_inequalities(self) -> bool:
        """Whether any row of the level is an inequality."""
        return self.inequality is not None and bool(self.inequality.any())

    @property
    def dimension(self) -> int:
        """Number of stacked outputs m of this level."""
        return int(self.A.shape[0])


def kernel_range_arrays(
    level: PriorityLevel, no_flags: NDArray[np.bool_], no_bounds: FloatArray
) -> tuple[NDArray[np.bool_], FloatArray, FloatArray]:
    """The level's inequality flags and range bounds as a compiled kernel takes them:
    ``(inequality, ydot_min, ydot_max)``, or ``(no_flags, no_bounds, no_bounds)`` (empty
    arrays: every row an equality) where the level has no inequality rows."""
    flags, low, high = level.inequality, level.ydot_min, level.ydot_max
    if flags is None or low is None or high is None:
        return no_flags, no_bounds, no_bounds
    return flags, low, high
