"""The damping rule of the WDLS priority solver (:mod:`studio.solvers.wdls`).

Variable damping (Maciejewski–Klein) per level, with ``dλ = 1 / bound_max``::

    λ = dλ/2                      if σmin ≤ dλ/2
    λ = √(σmin (dλ − σmin))       if dλ/2 < σmin < dλ
    λ = 0                         if σmin ≥ dλ

``σmin`` is the smallest *structurally available* singular value of the level, i.e. the
k-th one with ``k = min(active rows, remaining null-space dimension)``. Because the solver
works on ``Ã_i N`` with the switched-off rows (``wy = 0``) removed, this is simply the last
singular value of that matrix. Both of the solver's paths apply this rule inline in their
per-level loop (:mod:`studio.solvers.wdls_numpy`, :mod:`studio.solvers.compiled_wdls`);
:func:`variable_damping` is its reference.
"""

from __future__ import annotations

import math

__all__ = ["DEFAULT_BOUND_MAX", "variable_damping"]

#: Default ``bound_max`` [rad/s] of the original iTaSC solver (from the KUKA LWR limits).
DEFAULT_BOUND_MAX = 5.75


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
