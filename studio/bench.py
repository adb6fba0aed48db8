"""Benchmarks of the control tick and the solvers (``itasc-studio bench``).

Each case measures many single ticks (or solves) with ``time.perf_counter_ns`` after a
warm-up and reports the median and the 99th percentile in microseconds. Figures depend on
the machine and its load: compare them within one run, not across machines.

Cases are named ``<project>/<solver>`` (full ticks) and ``<project>/<solver>:solver`` (the
solver alone on the levels of one tick, with the joint-limit bounds for the QP solvers).
``avoid_obstacle/<solver>`` (and ``:no_pairs``, ``collisions:exact_query``) are the cases of
:mod:`studio.collision.bench`. Where the ``bench`` extra (pin-pink) is installed, the cases of
:func:`studio.solvers.benchmarking.qp_benchmark_cases` (our QP solvers against pink on the
same problem) are added; pink's entry gives ``ratio_pink_over_weighted_qp`` (pink's step over
our weighted QP's on the same problem) and ``ratio_pink_over_trace_line_wdls`` (over our
whole trace_line/wdls tick), all three measured in round-robin rounds of 50 ticks
(:func:`_solver_comparison_cases`; the table notes which figures are interleaved).
``laser_tracing/...``, ``laser_tracing_uncertain/...`` (with their skills) and the scale
family ``pandas_<N>/<solver>`` with its growth exponent are the cases of
:mod:`studio.bench_applications`.
"""

from __future__ import annotations

import copy
import importlib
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


#: (project, solver) pairs measured by :func:`run_benchmarks`, in this order.
PROJECT_CASES: tuple[tuple[str, str], ...] = (
    ("trace_line", "wdls"),
    ("trace_line", "weighted_qp"),
    ("trace_line", "cascade_qp"),
    ("keep_distance", "wdls"),
    ("keep_distance", "weighted_qp"),
    ("keep_distance", "cascade_qp"),
)


def bench_project_tick(
    project: str, *, ticks: int = 2500, solver: str | None = None
) -> dict[str, float]:
    """Full control ticks of an example project (after 250 warm-up ticks)."""
    app = open_project(PROJECTS / project, solver=solver)
    return _measure(app.tick, ticks, 250)


def bench_solver_alone(
    project: str, *, solves: int = 5000, solver: str | None = None
) -> dict[str, float]:
    """The project's solver on the priority levels of one of its ticks."""
    app = open_project(PROJECTS / project, solver=solver)
    for _ in range(100):
        app.tick()
    the_solver = app.solver
    assert the_solver is not None and app.robots is not None
    levels = copy.deepcopy(app.levels)
    wq = app.joint_weights.copy()
    if app.joint_limits is not None:
        lower, upper = app.joint_limits.velocity_bounds(app.robots.q)
        lower, upper = lower.copy(), upper.copy()
        return _measure(
            lambda: the_solver.solve(levels, wq=wq, lower=lower, upper=upper), solves, 500
        )
    return _measure(lambda: the_solver.solve(levels, wq=wq), solves, 500)


def _solver_comparison_cases(quick: bool) -> dict[str, dict[str, float]]:
    """The QP-against-pink cases, or none when the benchmark extra is not installed.

    pink is measured in turns with the weighted QP on its problem and the whole
    ``trace_line/wdls`` tick (rounds of 50 steps of pink, 50 of a weighted QP of its own,
    then 50 ticks of a trace_line application of its own), which gives its entry
    ``weighted_qp_us_median``, ``trace_line_wdls_us_median`` and the ratios
    ``ratio_pink_over_weighted_qp`` and ``ratio_pink_over_trace_line_wdls`` from those
    interleaved rounds: a burst of load falls on all sides alike."""
    try:
        module = importlib.import_module("studio.solvers.benchmarking")
    except ImportError:
        return {}
    from studio.bench_applications import timed_ticks

    app = open_project(PROJECTS / "trace_line", solver="wdls")
    against = [("trace_line_wdls", lambda ticks: timed_ticks(app, None, ticks))]
    try:
        cases: dict[str, dict[str, float]] = module.qp_benchmark_cases(
            quick=quick, against=against
        )
    except ImportError:  # pink (the bench extra) missing
        return {}
    return cases


def run_benchmarks(*, quick: bool = False) -> dict[str, Any]:
    """Run every case; returns ``{"cases": {"<project>/<solver>": {...}, ...}}``."""
    scale = 0.2 if quick else 1.0
    cases: dict[str, dict[str, float]] = {}
    for project, solver in PROJECT_CASES:
        name = f"{project}/{solver}"
        cases[name] = bench_project_tick(project, ticks=int(2500 * scale), solver=solver)
        cases[f"{name}:solver"] = bench_solver_alone(
            project, solves=int(5000 * scale), solver=solver
        )
    from studio.collision.bench import collision_cases

    cases.update(collision_cases(PROJECTS, ticks=int(2500 * scale)))
    from studio.bench_applications import application_cases, scale_cases

    cases.update(application_cases(PROJECTS, quick=quick))
    cases.update(scale_cases(quick=quick))
    cases.update(_solver_comparison_cases(quick))
    return {"cases": cases}


def format_benchmarks(results: dict[str, Any]) -> str:
    """The benchmark figures as a table, with a note under it for every entry measured in
    turns with others (one with ``interleaved_rounds``)."""
    lines = [f"{'case':40s} {'median [us]':>12s} {'p99 [us]':>10s} {'samples':>8s}"]
    notes: list[str] = []
    for name, case in results["cases"].items():
        extra = "".join(
            f"  {key} {value:.3g}"
            for key, value in case.items()
            if key not in ("tick_us_median", "tick_us_p99", "samples")
            and isinstance(value, int | float)
        )
        lines.append(
            f"{name:40s} {case['tick_us_median']:12.1f} {case['tick_us_p99']:10.1f} "
            f"{int(case.get('samples', 0)):8d}{extra}"
        )
        if "interleaved_rounds" in case:
            notes.append(_interleaved_note(name, case))
    return "\n".join(lines + notes)


def _interleaved_note(name: str, case: dict[str, float]) -> str:
    """Which figures of ``case`` come from rounds in turns with other ticks."""
    from studio.solvers.benchmarking import ROUND_TICKS

    others = [key.removeprefix("ratio_pink_over_") for key in case
              if key.startswith("ratio_pink_over_")]
    figures = ", ".join(f"{label}_us_median and ratio_pink_over_{label}" for label in others)
    return (
        f"interleaved: {name}'s median and p99, {figures} come from "
        f"{int(case['interleaved_rounds'])} round-robin rounds of {ROUND_TICKS} ticks of "
        "each (the rows of those ticks' own cases are separate runs)"
    )
