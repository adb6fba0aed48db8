"""One BLAS thread for the control tick.

The solvers' matrices are small (tens of rows and joints). OpenBLAS, which NumPy and SciPy
ship, splits a factorization or a product over several threads once it passes a size
threshold; for matrices of this size the threads cost far more than they save, and on a
loaded machine (more runnable threads than cores) a thread that waits for the others loses
its core for whole scheduler slices. Measured on the project's 2-core machine under load
(``pandas_8/cascade_qp``: 56 joints, the cascade's Schur-complement solve): 40 ms per tick
with OpenBLAS's default threads, 7 ms with one thread.

:func:`limit_blas_threads` sets the thread count of every OpenBLAS library loaded in the
process (through the library's own ``*_set_num_threads`` function, found by ``ctypes``),
the way ``threadpoolctl`` does, without adding it as a dependency. ``Application.configure``
calls it; the environment variable ``ITASC_BLAS_THREADS`` overrides the count (``0``: leave
BLAS as it is).
"""

from __future__ import annotations

import ctypes
import os
import sys
from pathlib import Path

__all__ = ["BLAS_THREADS_VARIABLE", "limit_blas_threads", "loaded_openblas_libraries"]

BLAS_THREADS_VARIABLE = "ITASC_BLAS_THREADS"
#: names of the thread-count setter in the OpenBLAS builds of NumPy/SciPy wheels and distros
_SETTERS = (
    "openblas_set_num_threads",
    "scipy_openblas_set_num_threads",
    "scipy_openblas_set_num_threads64_",
    "openblas_set_num_threads64_",
)
_done: dict[str, int] = {}


def loaded_openblas_libraries() -> list[str]:
    """Paths of the OpenBLAS shared libraries mapped into this process (Linux only)."""
    maps = Path("/proc/self/maps")
    if not sys.platform.startswith("linux") or not maps.exists():
        return []
    paths = set()
    for line in maps.read_text().splitlines():
        path = line.rsplit(" ", 1)[-1]
        if path.startswith("/") and "openblas" in Path(path).name.lower():
            paths.add(path)
    return sorted(paths)


def limit_blas_threads(threads: int | None = None) -> dict[str, int]:
    """Set every loaded OpenBLAS to ``threads`` threads (default: ``ITASC_BLAS_THREADS``,
    else 1); returns ``{library path: threads}`` of the libraries set. Cheap to repeat: a
    library already set to the same count is not set again."""
    if threads is None:
        threads = int(os.environ.get(BLAS_THREADS_VARIABLE, "1"))
    if threads <= 0:
        return {}
    for path in loaded_openblas_libraries():
        if _done.get(path) == threads:
            continue
        try:
            library = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _SETTERS:
            setter = getattr(library, name, None)
            if setter is not None:
                setter.argtypes = [ctypes.c_int]
                setter.restype = None
                setter(threads)
                _done[path] = threads
                break
    return dict(_done)
