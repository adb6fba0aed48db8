"""LAPACK and BLAS for the compiled (numba) tick kernels, bit for bit as the NumPy code.

The tick kernels of the solvers (:mod:`studio.solvers.compiled_kkt`) must return exactly
what the NumPy/SciPy code they replace returns: the weighted QP's cost is stiff (a hard level
weighted 1e6 against a regularisation of 1e-6: condition ~1e12), so a different rounding of
one product moves ``q̇`` in the regularised directions by up to ~1e-5, far beyond the 1e-12
to which the control tick must reproduce its recorded trajectories. So the kernels perform
the *same* floating-point operations in the same order, through the same libraries:

* LAPACK: SciPy's own routines (``dpotrf``, ``dpotrs``), the ones ``scipy.linalg.lapack``
  wraps, called through the function pointers of ``scipy.linalg.cython_lapack`` (registered
  as LLVM symbols, so the kernels can be cached on disk);
* BLAS: numba's ``np.dot`` calls the BLAS of ``scipy.linalg.cython_blas`` (``dgemm``,
  ``dgemv``, ``ddot``), which returns the same bits as NumPy's ``ndarray.dot`` on the
  shapes of these problems, except a 1-row matrix times a vector, which NumPy computes as
  a dot product: :func:`matvec` does the same (``tests/studio/solvers/
  test_compiled_kkt.py`` checks both against NumPy bit for bit).

Everything here is called inside ``@numba.njit`` code only.
"""

from __future__ import annotations

from typing import Any

import llvmlite.binding as llvm
import numba
import numpy as np
from numba import types
from numba.extending import get_cython_function_address

from studio.solvers.levels import FloatArray

__all__ = ["cholesky_solve", "cholesky_solve_many", "cholesky_upper", "finite_sum", "matvec"]


def _lapack(name: str, arguments: int) -> Any:
    """SciPy's LAPACK routine ``name`` (all ``arguments`` passed by pointer) for numba."""
    symbol = f"itasc_studio_{name}"
    llvm.add_symbol(symbol, get_cython_function_address("scipy.linalg.cython_lapack", name))
    return types.ExternalFunction(symbol, types.void(*([types.voidptr] * arguments)))


_dpotrf = _lapack("dpotrf", 5)  # (uplo, n, a, lda, info)
_dpotrs = _lapack("dpotrs", 8)  # (uplo, n, nrhs, a, lda, b, ldb, info)
_UPPER = 85  # ord("U")


@numba.njit(cache=True)
def cholesky_upper(M: FloatArray) -> tuple[FloatArray, int]:
    """``dpotrf('U')`` of ``M`` (k, k) as ``scipy.linalg.lapack.dpotrf(M, lower=0, clean=0)``.

    Returns:
        ``(F, info)``: ``F`` is a C-ordered buffer that holds the factor in Fortran order
        (``F[j, i]`` is the factor's entry ``(i, j)``; its diagonal is the factor's), for
        :func:`cholesky_solve`; ``info`` LAPACK's (0: positive definite).
    """
    k = M.shape[0]
    F = np.empty((k, k))
    for i in range(k):
        for j in range(k):
            F[j, i] = M[i, j]
    uplo = np.full(1, _UPPER, dtype=np.uint8)
    ints = np.full(3, k, dtype=np.int32)  # n, lda, info
    _dpotrf(uplo.ctypes, ints[0:1].ctypes, F.ctypes, ints[1:2].ctypes, ints[2:3].ctypes)
    return F, int(ints[2])


@numba.njit(cache=True)
def cholesky_solve(F: FloatArray, rhs: FloatArray) -> FloatArray:
    """``dpotrs('U')`` with the factor of :func:`cholesky_upper`: a fresh solution of (k,)."""
    x = rhs.copy()
    _potrs_in_place(F, x, F.shape[0], 1)
    return x


@numba.njit(cache=True)
def matvec(M: FloatArray, x: FloatArray) -> FloatArray:
    """``M x`` for a C-contiguous ``M`` (r, k), rounded as NumPy's ``M.dot(x)`` / ``M @ x``."""
    if M.shape[0] == 1:
        out = np.empty(1)
        out[0] = np.dot(M[0], x)
        return out
    product: FloatArray = np.dot(M, x)
    return product


@numba.njit(cache=True)
def cholesky_solve_many(F: FloatArray, B: FloatArray) -> FloatArray:
    """``dpotrs('U')`` with several right-hand sides ``B`` (k, c), as
    ``scipy.linalg.lapack.dpotrs(factor, B)``: returns a C-ordered (c, k) buffer ``Y`` whose
    transpose is the (Fortran-ordered) solution."""
    k, count = B.shape
    Y = np.empty((count, k))
    for i in range(k):
        for c in range(count):
            Y[c, i] = B[i, c]
    _potrs_in_place(F, Y, k, count)
    return Y


@numba.njit(cache=True)
def _potrs_in_place(F: FloatArray, X: FloatArray, k: int, count: int) -> None:
    """``dpotrs('U')`` of the (k, k) factor ``F`` on ``count`` right-hand sides stored
    column after column in ``X`` (overwritten by the solutions)."""
    uplo = np.full(1, _UPPER, dtype=np.uint8)
    ints = np.full(5, k, dtype=np.int32)  # n, nrhs, lda, ldb, info
    ints[1] = count
    _dpotrs(
        uplo.ctypes,
        ints[0:1].ctypes,
        ints[1:2].ctypes,
        F.ctypes,
        ints[2:3].ctypes,
        X.ctypes,
        ints[3:4].ctypes,
        ints[4:5].ctypes,
    )


@numba.njit(cache=True)
def finite_sum(x: FloatArray) -> bool:
    """Whether ``sum(x.tolist())`` is finite, the NumPy paths' test of a solution (a NaN or
    inf entry, or an overflowing sum, fails it): summed left to right as Python does."""
    total = 0.0
    for value in x:
        total += value
    return bool(total - total == 0.0)
