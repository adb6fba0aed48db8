"""The index arrays of one active set of a small dense QP (cached between ticks)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from studio.solvers.levels import FloatArray

__all__ = ["ActiveSetPlan"]

IndexArray = NDArray[np.intp]


class ActiveSetPlan:
    """Index arrays of one active set (cached: the active set rarely changes between ticks).

    ``lower`` / ``upper``: (m,) row masks; ``active``: the active rows; ``sign``: −1 on
    lower-active, +1 on upper-active rows (a multiplier times its sign is ≥ 0 at a KKT
    point); ``box``: whether every active row is a box row (then the fast path of
    :meth:`ActiveSetKKT._kkt_box` applies); ``fixed`` / ``free``: the variables held at a
    bound by an active box row / the others; ``ff``, ``fx``, ``xf``: flat indices of the
    blocks ``P[free, free]``, ``P[free, fixed]``, ``P[fixed, :]`` into ``P``; ``bound``:
    indices into ``(l, u)`` side by side of the value of every fixed variable.
    """

    __slots__ = (
        "active",
        "bound",
        "box",
        "codes",
        "ff",
        "fixed",
        "free",
        "fx",
        "k_prox",
        "k_reg",
        "k_size",
        "k_take",
        "lower",
        "proximal",
        "r_take",
        "sign",
        "upper",
        "xf",
    )

    def __init__(
        self, lower: NDArray[np.bool_], upper: NDArray[np.bool_], n_box: int, nv: int, m: int
    ) -> None:
        self.lower = lower.copy()
        self.upper = upper.copy()
        active = np.flatnonzero(lower | upper)
        self.active = active
        self.sign = np.where(lower[active], -1.0, 1.0)
        #: (m,) −1 on lower-active rows, +1 on upper-active rows, 0 elsewhere (for the
        #: compiled tick of :mod:`studio.solvers.compiled_kkt`).
        self.codes = np.zeros(m, dtype=np.int8)
        self.codes[active] = np.where(lower[active], -1, 1)
        self.box = bool(active.size == 0 or active[-1] < n_box)
        #: Whether the free block of P was found (nearly) singular for this active set (the
        #: box path then goes to its proximal iteration directly).
        self.proximal = False
        #: Take indices of the KKT matrix and right-hand side, ``K_δ − K``, and the δ_p it
        #: was built for (set by ActiveSetKKT._robust_plan on first use).
        self.k_take: IndexArray | None = None
        self.k_reg: FloatArray | None = None
        self.k_size = 0
        self.k_prox = 0.0
        self.r_take: IndexArray | None = None
        fixed = active if self.box else active[:0]
        free = np.setdiff1d(np.arange(nv), fixed)
        self.fixed = fixed
        self.free = free
        self.ff = (free[:, None] * nv + free[None, :]).reshape(-1)
        self.fx = (free[:, None] * nv + fixed[None, :]).reshape(-1)
        self.xf = (fixed[:, None] * nv + np.arange(nv)[None, :]).reshape(-1)
        self.bound = np.where(lower[fixed], fixed, m + fixed) if fixed.size else fixed
