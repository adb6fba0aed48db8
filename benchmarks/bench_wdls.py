"""Timing of :class:`studio.solvers.wdls.WDLSPrioritySolver`.

The solver runs in every 500 Hz control tick, whose budget for it is 50 µs, on small
matrices (n = 7 joints), so the per-call overhead matters as much as the LAPACK work.

Run with ``.venv/bin/python benchmarks/bench_wdls.py [repeats]``; every case reports the best
of ``repeats`` (default 7) timings of 20000 calls, of the compiled kernel (the default,
:mod:`studio.solvers.compiled_wdls`) and of the NumPy path (``compiled=False``), measured
alternately in one process, and their ratio.
"""

from __future__ import annotations

import functools
import math
import sys
import timeit
from collections.abc import Callable

import numpy as np

from studio.solvers.levels import PriorityLevel
from studio.solvers.wdls import WDLSPrioritySolver


def _level(rng: np.random.Generator, m: int, n: int) -> PriorityLevel:
    return PriorityLevel(
        A=rng.standard_normal((m, n)), ydot=rng.standard_normal(m), wy=rng.uniform(0.5, 2.0, m)
    )


def _damped_level(rng: np.random.Generator, n: int) -> PriorityLevel:
    """6 × n level with σmin = 0.05 < dλ/2: the variable damping is active."""
    U, _ = np.linalg.qr(rng.standard_normal((6, 6)))
    V, _ = np.linalg.qr(rng.standard_normal((n, 6)))
    A = U @ np.diag([3.0, 2.0, 1.5, 1.0, 0.5, 0.05]) @ V.T
    return PriorityLevel(A=A, ydot=rng.standard_normal(6), wy=rng.uniform(0.5, 2.0, 6))


def main(repeats: int = 7) -> None:
    rng = np.random.default_rng(0)
    n = 7
    one = [_level(rng, 6, n)]
    two = [_level(rng, 6, n), _level(rng, 7, n)]
    wq = rng.uniform(0.5, 2.0, n)
    unit = [PriorityLevel(A=one[0].A, ydot=one[0].ydot, wy=np.ones(6))]
    damped = [_damped_level(rng, n)]
    three = [_level(rng, 3, n), _level(rng, 2, n), _level(rng, 2, n)]
    solvers = {"compiled": WDLSPrioritySolver(), "numpy": WDLSPrioritySolver(compiled=False)}
    cases: dict[str, Callable[[WDLSPrioritySolver], object]] = {
        "1 level 6x7": lambda s: s.solve(one),
        "1 level 6x7, wq": lambda s: s.solve(one, wq=wq),
        "2 levels 6+7 rows, n=7": lambda s: s.solve(two),
        "2 levels 6+7 rows, n=7, wq": lambda s: s.solve(two, wq=wq),
        "1 level 6x7, all wy = 1": lambda s: s.solve(unit),
        "1 level 6x7, damped": lambda s: s.solve(damped),
        "3 levels 3+2+2 rows, n=7": lambda s: s.solve(three),
    }
    number = 20000
    print(f"{'case':32s} {'compiled':>9s} {'numpy':>9s}  ratio")
    for label, fn in cases.items():
        best = {name: math.inf for name in solvers}
        for _ in range(repeats):  # alternately, so that both see the same load
            for name, solver in solvers.items():
                seconds = timeit.timeit(functools.partial(fn, solver), number=number) / number
                best[name] = min(best[name], seconds)
        fast, slow = best["compiled"], best["numpy"]
        print(f"{label:32s} {fast * 1e6:6.1f} µs {slow * 1e6:6.1f} µs  {slow / fast:5.2f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 7)
