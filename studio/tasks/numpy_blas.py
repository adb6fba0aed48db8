"""NumPy's own ``cblas_ddot``, callable from numba kernels: ``x·y`` with the bits of
``ndarray.dot`` on two float64 vectors, since it is the very routine of the very library
NumPy calls there (the OpenBLAS that NumPy's wheel bundles; its kernels use fused
multiply-adds and an order of their own, so no hand-written sum would give its bits).

numba's own ``np.dot`` goes to SciPy's BLAS, another build of OpenBLAS: not necessarily
the same bits. The routine is bound by a symbol name (as :mod:`studio.tasks.lapack_kernels`
binds LAPACK's) so that the kernels calling it can be cached. Where NumPy's BLAS cannot be
found, :data:`AVAILABLE` is False and the callers keep their NumPy path.
"""

from __future__ import annotations

import ctypes
import glob
import os
from typing import Any

import llvmlite.binding
import numba
import numpy as np
from numba import types

__all__ = ["AVAILABLE", "ddot"]

_SYMBOL = "itasc_studio_numpy_cblas_ddot"
#: symbol names of cblas_ddot in NumPy's bundled OpenBLAS: ILP64 (int64 sizes) first
_CANDIDATES = (("scipy_cblas_ddot64_", True), ("cblas_ddot64_", True), ("cblas_ddot", False))


def _find_ddot() -> tuple[int, bool] | None:
    """Address of NumPy's ``cblas_ddot`` and whether its integers are 64-bit."""
    libraries = os.path.join(os.path.dirname(np.__file__), os.pardir, "numpy.libs")
    for path in sorted(glob.glob(os.path.join(libraries, "*openblas*.so*"))):
        try:
            library = ctypes.CDLL(path)
        except OSError:
            continue
        for name, ilp64 in _CANDIDATES:
            if hasattr(library, name):
                address = ctypes.cast(getattr(library, name), ctypes.c_void_p).value
                if address:
                    return int(address), ilp64
    return None


_found = _find_ddot()
#: whether NumPy's ``cblas_ddot`` was found (the kernels that need it are used only then)
AVAILABLE = _found is not None
_ILP64 = _found[1] if _found is not None else True
_integer = types.int64 if _ILP64 else types.int32
if _found is not None:
    llvmlite.binding.add_symbol(_SYMBOL, _found[0])
_cblas_ddot: Any = types.ExternalFunction(
    _SYMBOL, types.float64(_integer, types.voidptr, _integer, types.voidptr, _integer))


@numba.njit(cache=True)
def ddot(x: Any, y: Any) -> Any:  # pragma: no cover - compiled
    """``x·y`` of two contiguous float64 vectors of one length, by NumPy's ``cblas_ddot``
    (only where :data:`AVAILABLE`)."""
    return _cblas_ddot(x.shape[0], x.ctypes, 1, y.ctypes, 1)
