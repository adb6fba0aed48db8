"""The VKC tick's LAPACK kernels give the bits of ``scipy.linalg.lapack.dgesv``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.linalg.lapack import dgesv

from studio.project.io import open_project
from studio.tasks import lapack_kernels

PROJECTS = Path(__file__).resolve().parents[3] / "projects"


def test_solve_vector_is_dgesv_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    for _ in range(500):
        A = rng.normal(size=(6, 6))
        b = rng.normal(size=6)
        x = np.empty(6)
        info = lapack_kernels.solve_vector(A, b, x)
        _lu, _piv, expected, expected_info = dgesv(A, b)
        assert info == expected_info == 0
        np.testing.assert_array_equal(x, expected)
        np.testing.assert_allclose(A @ x, b, atol=1e-9)


def test_invert_is_dgesv_of_the_identity_with_its_pivot_ratio() -> None:
    rng = np.random.default_rng(4)
    for _ in range(500):
        A = rng.normal(size=(6, 6))
        inverse = lapack_kernels.fortran_buffer(6, 6)
        rcond = lapack_kernels.invert(A, inverse.T)
        lu, _piv, expected, _info = dgesv(A, np.eye(6))
        np.testing.assert_array_equal(inverse, expected)
        pivots = np.abs(np.diagonal(lu))
        assert rcond == pivots.min() / pivots.max()
        np.testing.assert_allclose(A @ inverse, np.eye(6), atol=1e-8)


def test_a_singular_matrix_reports_lapack_info_and_a_zero_pivot_ratio() -> None:
    A = np.eye(6)
    A[3, 3] = 0.0
    assert lapack_kernels.solve_vector(A, np.ones(6), np.empty(6)) > 0
    assert lapack_kernels.invert(A, lapack_kernels.fortran_buffer(6, 6).T) == 0.0


def test_the_tick_compiles_nothing_beyond_the_warm_up() -> None:
    lapack_kernels.warm_up()
    before = {kernel: len(kernel.signatures)
              for kernel in (lapack_kernels.solve_vector, lapack_kernels.invert)}
    app = open_project(PROJECTS / "laser_tracing")
    for _ in range(20):
        app.tick()
    after = {kernel: len(kernel.signatures) for kernel in before}
    assert after == before  # no argument type the warm-up did not compile
