"""LAPACK's ``dgesv`` for the VKC tick, called from numba: the same routine of the same
library as ``scipy.linalg.lapack.dgesv`` (scipy's ``cython_lapack``), so the same bits,
without the wrapper's argument checks and copies (half its cost for a 6 × 6 system).

``dgesv`` solves ``A X = B`` by an LU factorisation with partial pivoting,
``P A = L U``; the diagonal of ``U`` gives the VKC's cheap conditioning estimate
``rcond = min |uᵢᵢ| / max |uᵢᵢ|`` (0 when a pivot is exactly zero: LAPACK's ``info`` > 0).
LAPACK works in column-major order: a C-ordered (r × n) array is the column-major (n × r)
matrix, which is how the kernels pass ``B`` and take ``X`` without copies.

The kernels compile (or load numba's cache) when :func:`warm_up` runs — when a VKC is
made — never in a control tick.
"""

from __future__ import annotations

from typing import Any

import llvmlite.binding
import numba
import numpy as np
from numba import types
from numba.extending import get_cython_function_address

from studio.spatial import FloatArray

__all__ = ["invert", "solve_vector", "warm_up"]

# dgesv(n, nrhs, a, lda, ipiv, b, ldb, info), Fortran calling convention, bound by a symbol
# name (registered at import), so that numba can cache the kernels that call it
_SYMBOL = "itasc_studio_scipy_dgesv"
llvmlite.binding.add_symbol(
    _SYMBOL, get_cython_function_address("scipy.linalg.cython_lapack", "dgesv"))
_dgesv: Any = types.ExternalFunction(_SYMBOL, types.void(*([types.voidptr] * 8)))


@numba.njit(cache=True)
def _factor_and_solve(A: Any, b_columns: Any) -> Any:  # pragma: no cover - compiled
    """``dgesv`` on ``A`` (n × n, any layout) with ``b_columns`` (r × n: ``B`` column-major,
    overwritten with ``X``); returns ``(lu_columns, info)``, ``lu_columns[j, i] = LU[i, j]``."""
    n = A.shape[0]
    lu_columns = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            lu_columns[j, i] = A[i, j]
    sizes = np.empty(5, dtype=np.int32)  # n, nrhs, lda, ldb, info
    sizes[0] = n
    sizes[1] = b_columns.shape[0]
    sizes[2] = n
    sizes[3] = n
    sizes[4] = 0
    pivots = np.empty(n, dtype=np.int32)
    _dgesv(sizes[0:1].ctypes, sizes[1:2].ctypes, lu_columns.ctypes, sizes[2:3].ctypes,
           pivots.ctypes, b_columns.ctypes, sizes[3:4].ctypes, sizes[4:5].ctypes)
    return lu_columns, sizes[4]


@numba.njit(cache=True)
def solve_vector(A: Any, b: Any, x: Any) -> int:  # pragma: no cover - compiled
    """``x = A⁻¹ b`` (``A`` n × n, ``b`` and ``x`` (n,)); returns LAPACK's ``info``
    (> 0: ``A`` is exactly singular and ``x`` is not a solution)."""
    x[:] = b
    _lu, info = _factor_and_solve(A, x.reshape(1, x.shape[0]))
    return int(info)


@numba.njit(cache=True)
def invert(A: Any, inverse_columns: Any) -> float:  # pragma: no cover - compiled
    """``A⁻¹`` of a square ``A`` (n × n) written column-major into ``inverse_columns``
    (pass the ``.T`` of a Fortran-ordered (n × n) buffer); returns the pivot ratio
    ``min |uᵢᵢ| / max |uᵢᵢ|`` of its LU (0 if a pivot is zero or all are)."""
    n = A.shape[0]
    for i in range(n):
        for j in range(n):
            inverse_columns[i, j] = 1.0 if i == j else 0.0
    lu_columns, info = _factor_and_solve(A, inverse_columns)
    largest = abs(lu_columns[0, 0])
    smallest = largest
    for i in range(1, n):
        pivot = abs(lu_columns[i, i])
        largest = max(largest, pivot)
        smallest = min(smallest, pivot)
    return smallest / largest if info == 0 and largest > 0.0 else 0.0


def fortran_buffer(rows: int, columns: int) -> FloatArray:
    """A zeroed Fortran-ordered buffer, the layout ``scipy``'s ``dgesv`` returns."""
    return np.zeros((rows, columns), order="F")


_warm = False


def warm_up() -> None:
    """Compile (or load) the kernels for the tick's argument types, once per process."""
    global _warm
    if _warm:
        return
    A = np.eye(6)  # C-ordered, as pinocchio's Jacobians are
    solve_vector(A, np.ones(6), np.empty(6))
    invert(A, fortran_buffer(6, 6).T)
    _warm = True
