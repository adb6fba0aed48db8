"""Timing of :class:`studio.solvers.wdls.WDLSPrioritySolver` (500 Hz tick budget: 2 ms).

Run with ``.venv/bin/python benchmarks/bench_wdls.py``.
"""

from __future__ import annotations

import timeit

import numpy as np

from studio.solvers.levels import PriorityLevel
from studio.solvers.wdls import WDLSPrioritySolver


def _level(rng: np.random.Generator, m: int, n: int) -> PriorityLevel:
    return PriorityLevel(
        A=rng.standard_normal((m, n)), ydot=rng.standard_normal(m), wy=rng.uniform(0.5, 2.0, m)
    )


def main() -> None:
    rng = np.random.default_rng(0)
    n = 7
    one = [_level(rng, 6, n)]
    two = [_level(rng, 6, n), _level(rng, 7, n)]
    wq = rng.uniform(0.5, 2.0, n)
    solver = WDLSPrioritySolver()
    cases = {
        "1 level 6x7": lambda: solver.solve(one),
        "1 level 6x7, wq": lambda: solver.solve(one, wq=wq),
        "2 levels 6+7 rows, n=7": lambda: solver.solve(two),
        "2 levels 6+7 rows, n=7, wq": lambda: solver.solve(two, wq=wq),
    }
    number = 20000
    for label, fn in cases.items():
        best = min(timeit.repeat(fn, number=number, repeat=5)) / number
        print(f"{label:32s} {best * 1e6:7.1f} µs")


if __name__ == "__main__":
    main()
