"""A configured application runs BLAS on one thread (studio/solvers/blas_threads.py)."""

from __future__ import annotations

import ctypes
import sys

import pytest

from studio.bench_applications import pandas_application
from studio.solvers.blas_threads import limit_blas_threads, loaded_openblas_libraries

GETTERS = (
    "openblas_get_num_threads",
    "scipy_openblas_get_num_threads",
    "scipy_openblas_get_num_threads64_",
    "openblas_get_num_threads64_",
)


def thread_counts() -> dict[str, int]:
    counts = {}
    for path in loaded_openblas_libraries():
        library = ctypes.CDLL(path)
        for name in GETTERS:
            getter = getattr(library, name, None)
            if getter is not None:
                getter.restype = ctypes.c_int
                counts[path] = int(getter())
                break
    return counts


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/maps")
def test_configure_sets_every_openblas_to_one_thread() -> None:
    pandas_application(1)  # configure() limits the threads
    counts = thread_counts()
    assert counts, "numpy's OpenBLAS is loaded and was found"
    assert set(counts.values()) == {1}
    assert limit_blas_threads(0) == {}  # 0: leave BLAS alone


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/maps")
def test_limit_blas_threads_sets_the_count_given() -> None:
    try:
        set_to = limit_blas_threads(2)
        assert set_to and set(set_to.values()) == {2}
        assert set(thread_counts().values()) == {2}
    finally:
        limit_blas_threads(1)
    assert set(thread_counts().values()) == {1}
