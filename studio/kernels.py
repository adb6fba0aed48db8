"""Compile the control tick's numba kernels ahead of time (``python -m studio.kernels``).

The tick's hot spots are numba kernels with ``cache=True`` (the solvers' certified ticks,
the VKC update and its LAPACK calls, the kinematic driver's integrator; docs/solvers.md).
Each compiles when the object that uses it is built, never inside a tick; the first
compilation on a checkout takes from seconds to a minute or two on a loaded machine, and
numba keeps the result in the modules' ``__pycache__`` folders, from which a later process
loads it in about a second.

``scripts/bootstrap.sh`` runs this module once per checkout (a stamp in ``.venv`` records
the sources it compiled), so that neither the first ``itasc-studio serve`` nor the first
test waits for the compiler. It compiles by building and ticking an example application
with every registered solver: whichever kernels the engine uses, this builds them, and a
new kernel needs no entry here.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parent.parent
#: The example project whose applications compile the kernels.
WARM_PROJECT = REPOSITORY / "projects" / "trace_line"
#: Ticks of each application (the first ticks take the compiled paths already).
WARM_TICKS = 5


def warm_kernels(report: Callable[[str], None] = print) -> dict[str, float]:
    """Build and tick :data:`WARM_PROJECT` once per registered solver, which compiles (or
    loads from numba's cache) every kernel the tick uses; returns the seconds each took."""
    from studio.project.io import open_project
    from studio.solvers import SOLVER_NAMES

    seconds: dict[str, float] = {}
    for solver in SOLVER_NAMES:
        started = time.perf_counter()
        app = open_project(WARM_PROJECT, solver=solver)
        for _ in range(WARM_TICKS):
            app.tick()
        seconds[solver] = time.perf_counter() - started
        report(f"[setup] control-tick kernels for {solver}: {seconds[solver]:.1f} s")
    return seconds


def main(argv: list[str] | None = None) -> int:
    """``python -m studio.kernels``: compile (or load) the kernels, print the times."""
    parser = argparse.ArgumentParser(prog="python -m studio.kernels", description=__doc__
                                     .splitlines()[0])
    parser.parse_args(argv)
    warm_kernels()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
