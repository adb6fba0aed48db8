"""Headless runs: tick an application faster than real time and report what happened.

The report (a JSON-ready dict) holds, at least: ``project``, ``rate_hz``, ``duration_s``,
``steps``, ``tick_us`` {``median``, ``p99``, ``max``}, ``tasks`` {CC name: {``priority``,
``rms_error``, ``max_error``, ``final_error``, ``active_s``}} (error = ‖yd − y‖ over the
CC's outputs, SI units, angles wrapped, counted while the CC is active),
``loop_closure_residual_max``, ``limit_saturations``, ``fsm_trace`` and ``events``.
"""

from __future__ import annotations

import csv
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from studio.application import Application

ProgressCallback = Callable[[int, int, float], None]


@dataclass
class _TaskStatistics:
    priority: int
    sum_squared: float = 0.0
    maximum: float = 0.0
    final: float = 0.0
    active_ticks: int = 0


@dataclass
class _ChainStatistics:
    residual_max: float = 0.0
    iterations_max: int = 0
    near_singular_ticks: int = 0


@dataclass
class RunResult:
    """What a headless run produced: the report and, if asked for, the time series."""

    report: dict[str, Any]
    series_header: list[str] = field(default_factory=list)
    series: list[list[float]] = field(default_factory=list)


def run_application(
    app: Application,
    duration_s: float,
    *,
    project_name: str = "",
    series_rate_hz: float | None = None,
    progress: ProgressCallback | None = None,
) -> RunResult:
    """Tick ``app`` for ``duration_s`` of simulated time as fast as possible.

    Args:
        app: a configured application.
        duration_s: simulated time to run [s].
        project_name: the name written into the report.
        series_rate_hz: if given, record a time series at this rate (≤ the tick rate).
        progress: called as ``progress(step, steps, wall_s)`` about every 2 % of the run.

    Returns:
        The report and the optional time series.
    """
    if not app.configured:
        app.configure()
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration must be a positive number of seconds, got {duration_s}")
    robots = app.robots
    assert robots is not None
    steps = max(1, round(duration_s * app.rate_hz))
    ccs = list(app.ccs.values())
    vkcs = list(app.vkcs.values())
    task_stats = {cc.name: _TaskStatistics(cc.priority) for cc in ccs}
    chain_stats = {vkc.name: _ChainStatistics() for vkc in vkcs}
    tick_ns = np.zeros(steps, dtype=np.int64)
    series_every = 0
    header: list[str] = []
    series: list[list[float]] = []
    if series_rate_hz is not None:
        series_every = max(1, round(app.rate_hz / series_rate_hz))
        header = ["t", *(f"q:{j}" for j in app.scene.joint_names())]
        header += [f"qdot:{j}" for j in app.scene.joint_names()]
        for cc in ccs:
            header += [f"{cc.name}:error"]
            header += [f"{cc.name}:y:{o}" for o in cc.output_names]
            header += [f"{cc.name}:yd:{o}" for o in cc.output_names]
    warnings: list[str] = []
    progress_every = max(1, steps // 50)
    perf_counter_ns = time.perf_counter_ns
    wall_start = time.perf_counter()
    finite = True
    step = 0
    for step in range(steps):
        started = perf_counter_ns()
        qdot = app.tick()
        tick_ns[step] = perf_counter_ns() - started
        for cc in ccs:
            if cc.wy_global > 0.0:
                stats = task_stats[cc.name]
                error = float(np.sqrt(cc.error @ cc.error))
                stats.sum_squared += error * error
                stats.maximum = max(stats.maximum, error)
                stats.final = error
                stats.active_ticks += 1
        for vkc in vkcs:
            chain = chain_stats[vkc.name]
            chain.residual_max = max(chain.residual_max, vkc.residual)
            chain.iterations_max = max(chain.iterations_max, vkc.iterations)
            chain.near_singular_ticks += vkc.near_singular
        if series_every and step % series_every == 0:
            row = [app.time - app.dt, *robots.q.tolist(), *qdot.tolist()]
            for cc in ccs:
                row += [float(np.linalg.norm(cc.error)), *cc.y.tolist(), *cc.yd.tolist()]
            series.append(row)
        if not np.all(np.isfinite(qdot)):
            finite = False
            warnings.append(f"non-finite joint velocities at t = {app.time:.4f} s; run stopped")
            break
        if progress is not None and step % progress_every == 0:
            progress(step, steps, time.perf_counter() - wall_start)
    done = step + 1
    if progress is not None:
        progress(done, steps, time.perf_counter() - wall_start)
    for vkc_name, chain in chain_stats.items():
        if chain.near_singular_ticks:
            warnings.append(
                f"VKC {vkc_name!r} was near a singularity for {chain.near_singular_ticks} ticks"
            )
    ticks_us = tick_ns[:done] / 1e3
    joint_names = app.scene.joint_names()
    report: dict[str, Any] = {
        "project": project_name,
        "rate_hz": app.rate_hz,
        "duration_s": done / app.rate_hz,
        "steps": done,
        "solver": app.solver.name if app.solver is not None else "",
        "wall_s": time.perf_counter() - wall_start,
        "tick_us": {
            "median": float(np.median(ticks_us)),
            "p99": float(np.percentile(ticks_us, 99)),
            "max": float(ticks_us.max()),
        },
        "tasks": {
            name: {
                "priority": stats.priority,
                "rms_error": math.sqrt(stats.sum_squared / stats.active_ticks)
                if stats.active_ticks
                else 0.0,
                "max_error": stats.maximum,
                "final_error": stats.final,
                "active_s": stats.active_ticks / app.rate_hz,
            }
            for name, stats in task_stats.items()
        },
        "loop_closure_residual_max": max(
            (chain.residual_max for chain in chain_stats.values()), default=0.0
        ),
        "loop_closure": {
            name: {
                "residual_max": chain.residual_max,
                "iterations_max": chain.iterations_max,
                "near_singular_ticks": chain.near_singular_ticks,
            }
            for name, chain in chain_stats.items()
        },
        "limit_saturations": {
            "total": robots.total_saturations,
            "velocity": {
                joint_names[i]: int(c) for i, c in enumerate(robots.velocity_saturations) if c
            },
            "position": {
                joint_names[i]: int(c) for i, c in enumerate(robots.position_saturations) if c
            },
        },
        "finite": finite,
        "fsm_trace": [],
        "events": [],
        "warnings": warnings,
    }
    return RunResult(report, header, series)


def write_series(path: Path, result: RunResult) -> None:
    """Write the time series of a run as CSV (one row per recorded tick)."""
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(result.series_header)
        writer.writerows(result.series)


def terminal_progress(stream: TextIO = sys.stderr) -> ProgressCallback:
    """A progress callback printing ``[run]  42% 4.2/10.0 s`` lines (in place on a TTY)."""
    last_percent = -1
    interactive = stream.isatty()

    def show(step: int, steps: int, wall_s: float) -> None:
        nonlocal last_percent
        percent = 100 * step // steps
        if wall_s < 1.0 and last_percent < 0:
            return  # short runs need no progress display
        if not interactive and percent // 10 == last_percent // 10 and percent < 100:
            return
        if percent == last_percent:
            return
        last_percent = percent
        end = "\r" if interactive and percent < 100 else "\n"
        stream.write(f"[run] {percent:3d}%  step {step}/{steps}  wall {wall_s:5.1f} s{end}")
        stream.flush()

    return show


def format_summary(report: dict[str, Any]) -> str:
    """A short human-readable summary of a run report."""
    tick = report["tick_us"]
    lines = [
        f"project {report['project']}: {report['duration_s']:.3f} s simulated at "
        f"{report['rate_hz']:g} Hz ({report['steps']} ticks, solver {report['solver']}) "
        f"in {report['wall_s']:.2f} s wall",
        f"tick: median {tick['median']:.1f} us, p99 {tick['p99']:.1f} us, max {tick['max']:.1f} us",
        f"loop closure residual max: {report['loop_closure_residual_max']:.2e}",
        f"limit saturations: {report['limit_saturations']['total']}",
    ]
    if report["tasks"]:
        lines.append(
            f"{'task':28s} {'prio':>4s} {'rms':>11s} {'max':>11s} {'final':>11s} {'active':>8s}"
        )
        for name, task in report["tasks"].items():
            lines.append(
                f"{name:28s} {task['priority']:4d} {task['rms_error']:11.3e} "
                f"{task['max_error']:11.3e} {task['final_error']:11.3e} {task['active_s']:7.2f}s"
            )
    lines += [f"warning: {w}" for w in report["warnings"]]
    return "\n".join(lines)
