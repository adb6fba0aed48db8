"""A constraint-controller's rows of its priority level, written in one compiled call.

Each tick a CC whose outputs are feature coordinates (``y = χf[index]``, no joint
coordinates) writes into its level's buffers ``A = H[index]`` (the rows of its VKC's
``H``: a product with the selection matrix ``Cf`` adds only exact zeros), ``ẏ°d`` and
``wy = Wy_local · Wy_global``. As NumPy operations that is three calls (``take``, a copy,
``multiply``); :func:`gather_rows` does the same copies and the same IEEE products in one.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from studio.spatial import FloatArray

__all__ = ["gather_rows"]


@numba.njit(
    "boolean(float64[:, :], intp[:], float64[:], float64[:], float64, float64[:, :], "
    "float64[:], float64[:])",
    cache=True,
)
def gather_rows(
    H: FloatArray, index: NDArray[np.intp], ydot_desired: FloatArray, wy_local: FloatArray,
    wy_global: float, A: FloatArray, ydot: FloatArray, wy: FloatArray,
) -> bool:  # pragma: no cover - compiled (tested against the NumPy operations)
    """``A = H.take(index, axis=0, mode="clip")``, ``ydot = ẏ°d`` and
    ``wy = wy_local · wy_global`` (m rows, into the given buffers); True. False, nothing
    written, for sizes that disagree (the caller's NumPy operations then decide). Arrays
    of another dtype than the signature's raise TypeError."""
    m = index.shape[0]
    n = A.shape[1]
    rows = H.shape[0]
    if (A.shape[0] != m or H.shape[1] != n or rows == 0 or ydot.shape[0] != m
            or wy.shape[0] != m or ydot_desired.shape[0] != m or wy_local.shape[0] != m):
        return False
    for r in range(m):
        k = min(max(index[r], 0), rows - 1)  # mode="clip"
        for j in range(n):
            A[r, j] = H[k, j]
        ydot[r] = ydot_desired[r]
        wy[r] = wy_local[r] * wy_global
    return True
