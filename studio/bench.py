"""Benchmarks of the control tick and the solvers (``itasc-studio bench``).

Each case measures many single ticks (or solves) with ``time.perf_counter_ns`` after a
warm-up and reports the median and the 99th percentile in microseconds. Figures depend on
the machine and its load: compare them within one run, not across machines.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from studio.project.io import open_project

REPOSITORY = Path(__file__).resolve().parent.parent
PROJECTS = REPOSITORY / "projects"


def _measure(function: Callable[[], object], repeats: int, warmup: int) -> dict[str, float]:
    for _ in range(warmup):
        function()
    samples = np.empty(repeats)
    perf_counter_ns = time.perf_counter_ns
    for i in range(repeats):
        started = perf_counter_ns()
        function()
        samples[i] = perf_counter_ns() - started
    samples /= 1e3
    return {
        "tick_us_median": float(np.median(samples)),
        "tick_us_p99": float(np.percentile(samples, 99)),
        "samples": repeats,
    }


def bench_project_tick(project: str, *, ticks: int = 2500) -> dict[str, float]:
    """Full control ticks of an example project (after 250 warm-up ticks)."""
    app = open_project(PROJECTS / project)
    return _measure(app.tick, ticks, 250)


def bench_solver_alone(project: str, *, solves: int = 5000) -> dict[str, float]:
    """The project's solver on the priority levels of one of its ticks."""
    app = open_project(PROJECTS / project)
    for _ in range(100):
        app.tick()
    solver = app.solver
    assert solver is not None
    levels = copy.deepcopy(app.levels)
    wq = app.joint_weights.copy()
    return _measure(lambda: solver.solve(levels, wq=wq), solves, 500)


def run_benchmarks(*, quick: bool = False) -> dict[str, Any]:
    """Run every case; returns ``{"cases": {"<project>/<solver>": {...}, ...}}``."""
    scale = 0.2 if quick else 1.0
    cases: dict[str, dict[str, float]] = {}
    cases["trace_line/wdls"] = bench_project_tick("trace_line", ticks=int(2500 * scale))
    cases["trace_line/wdls:solver"] = bench_solver_alone("trace_line", solves=int(5000 * scale))
    return {"cases": cases}


def format_benchmarks(results: dict[str, Any]) -> str:
    """The benchmark figures as a table."""
    lines = [f"{'case':32s} {'median [us]':>12s} {'p99 [us]':>10s} {'samples':>8s}"]
    for name, case in results["cases"].items():
        lines.append(
            f"{name:32s} {case['tick_us_median']:12.1f} {case['tick_us_p99']:10.1f} "
            f"{case['samples']:8d}"
        )
    return "\n".join(lines)
