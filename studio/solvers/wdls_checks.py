"""The messages of the WDLS priority solver's input checks (:mod:`studio.solvers.wdls`).

The solver's hot path validates with shape-tuple comparisons and one pass over ``wy`` as
Python floats; only when that finds a problem are these functions called, to name the first
invalid level (or ``wq``) as a validation pass before solving would.
"""

from __future__ import annotations

from collections.abc import Sequence

from studio.solvers.levels import FloatArray, PriorityLevel

__all__ = ["level_error", "wq_error"]


def level_error(levels: Sequence[PriorityLevel], n: int) -> str | None:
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


def wq_error(wq: FloatArray, n: int) -> str | None:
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
