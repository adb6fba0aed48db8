"""Benchmark cases of the distance constraints (``itasc-studio bench``).

``avoid_obstacle/<solver>`` and ``avoid_obstacle/<solver>:no_pairs`` time the same window
of full ticks of ``projects/avoid_obstacle`` (from ``start_s``: the box approaching and
passing the arm) with and without its collision pairs; ``collisions:exact_query`` times one
exact coal query (``ComputeDistance``) of every couple of the project at a tick inside that
window, and reports the couples and the exact queries a tick made on average.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from studio.application import Application
from studio.project.io import build_application, load_project


def avoid_obstacle_app(projects: Path, *, pairs: bool, solver: str | None = None) -> Application:
    """``projects/avoid_obstacle`` built with or without its collision pairs."""
    directory = projects / "avoid_obstacle"
    spec = load_project(directory)
    if not pairs:
        spec.collisions.pairs = []
    return build_application(spec, directory, solver=solver)


def collision_cases(
    projects: Path, *, ticks: int = 2500, start_s: float = 6.0
) -> dict[str, dict[str, float]]:
    """The cases of the module docstring (``ticks`` timed ticks from ``start_s``).

    The ticks of the project with and without its pairs are timed alternately (one of
    each in turn), so that a change of the machine's load touches both alike;
    ``ratio_to_no_pairs`` is the quotient of the medians.
    """
    cases: dict[str, dict[str, float]] = {}
    with_pairs: Application | None = None
    for solver in ("weighted_qp", "cascade_qp"):
        apps = [avoid_obstacle_app(projects, pairs=p, solver=solver) for p in (True, False)]
        for app in apps:
            for _ in range(round(start_s * app.rate_hz)):
                app.tick()
        queries = apps[0].collisions.queries
        samples = np.empty((2, ticks))
        perf_counter_ns = time.perf_counter_ns
        for k in range(ticks):
            for which, app in enumerate(apps):
                started = perf_counter_ns()
                app.tick()
                samples[which, k] = perf_counter_ns() - started
        samples /= 1e3
        medians = np.median(samples, axis=1)
        for which, name in enumerate((f"avoid_obstacle/{solver}",
                                      f"avoid_obstacle/{solver}:no_pairs")):
            cases[name] = {
                "tick_us_median": float(medians[which]),
                "tick_us_p99": float(np.percentile(samples[which], 99)),
                "samples": ticks,
            }
        cases[f"avoid_obstacle/{solver}"]["ratio_to_no_pairs"] = float(medians[0] / medians[1])
        cases[f"avoid_obstacle/{solver}"]["queries_per_tick"] = (
            apps[0].collisions.queries - queries
        ) / ticks
        with_pairs = apps[0]
    assert with_pairs is not None
    cases["collisions:exact_query"] = exact_query_time(with_pairs)
    return cases


def exact_query_time(app: Application, repeats: int = 2000) -> dict[str, float]:
    """Median and p99 [µs] of one exact query over all couples of ``app``'s pairs."""
    couples = app.collisions.couples
    samples = np.empty(repeats * len(couples))
    perf_counter_ns = time.perf_counter_ns
    k = 0
    for _ in range(repeats):
        for couple in couples:
            T1, T2 = couple.piece1.T_world_piece, couple.piece2.T_world_piece
            started = perf_counter_ns()
            couple.functor(T1, T2, couple.request, couple.result)
            samples[k] = perf_counter_ns() - started
            k += 1
    samples /= 1e3
    return {
        "tick_us_median": float(np.median(samples)),
        "tick_us_p99": float(np.percentile(samples, 99)),
        "samples": int(samples.size),
        "couples": len(couples),
    }
