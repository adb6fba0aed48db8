"""What a headless run writes: the CSV time series, the progress line and the summary.

The time series has, per recorded tick, ``t``, ``q:<joint>``, ``qdot:<joint>`` and per CC
``<CC>:error:<unit>`` (the norm of its errors of that unit kind, m or rad: never summed
across kinds), ``<CC>:wy_global``, ``<CC>:y:<output>`` and ``<CC>:yd:<output>``, then the
estimation's columns (:mod:`studio.estimation`) and the collision pairs' (:mod:`studio.collision`).
"""

from __future__ import annotations

import csv
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from studio.application import Application
from studio.spatial import FloatArray

ProgressCallback = Callable[[int, int, float], None]


class SeriesRecorder:
    """Records the time series of a run (the columns of the module docstring)."""

    def __init__(self, app: Application) -> None:
        self.app = app
        joints = app.scene.joint_names()
        self.header: list[str] = ["t", *(f"q:{j}" for j in joints)]
        self.header += [f"qdot:{j}" for j in joints]
        self._unit_masks: list[list[FloatArray]] = []
        for cc in app.ccs.values():
            units = cc.output_units
            kinds = sorted(set(units))
            self.header += [f"{cc.name}:error:{kind}" for kind in kinds]
            self.header.append(f"{cc.name}:wy_global")
            self.header += [f"{cc.name}:y:{o}" for o in cc.output_names]
            self.header += [f"{cc.name}:yd:{o}" for o in cc.output_names]
            self._unit_masks.append(
                [np.array([1.0 if u == kind else 0.0 for u in units]) for kind in kinds]
            )
        if app.estimator is not None:
            self.header += app.estimator.series_header()
        self.rows: list[list[float]] = []

    def record(self, qdot: FloatArray, extra: Sequence[float] = ()) -> None:
        """One row at the tick that just ran (``app.time`` is the next tick's time), with
        ``extra`` values at its end (the collision columns)."""
        app = self.app
        assert app.robots is not None
        row = [app.time - app.dt, *app.robots.q.tolist(), *qdot.tolist()]
        for cc, masks in zip(app.ccs.values(), self._unit_masks, strict=True):
            squared = cc.error * cc.error
            row += [float(np.sqrt(squared @ mask)) for mask in masks]
            row += [cc.wy_global, *cc.y.tolist(), *cc.yd.tolist()]
        if app.estimator is not None:
            row += app.estimator.series_row()
        row += extra
        self.rows.append(row)


def write_csv(path: Path, header: list[str], rows: list[list[float]]) -> None:
    """Write a time series as CSV (one row per recorded tick)."""
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows(rows)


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


def _task_lines(report: dict[str, Any]) -> list[str]:
    """One line per CC and unit kind: the norm of its errors of that unit."""
    if not report["tasks"]:
        return []
    lines = [
        f"{'task':28s} {'prio':>4s} {'unit':>4s} {'rms':>11s} {'max':>11s} {'final':>11s} "
        f"{'active':>8s}"
    ]
    for name, task in report["tasks"].items():
        for unit, errors in task["by_unit"].items():
            lines.append(
                f"{name:28s} {task['priority']:4d} {unit:>4s} {errors['rms_error']:11.3e} "
                f"{errors['max_error']:11.3e} {errors['final_error']:11.3e} "
                f"{task['active_s']:7.2f}s"
            )
    return lines


def format_summary(report: dict[str, Any]) -> str:
    """A short human-readable summary of a run report."""
    tick = report["tick_us"]
    lines = [
        f"project {report['project']}: {report['duration_s']:.3f} s simulated at "
        f"{report['rate_hz']:g} Hz ({report['steps']} ticks, solver {report['solver']}) "
        f"in {report['wall_s']:.2f} s wall",
        f"tick: median {tick['median']:.1f} us, p99 {tick['p99']:.1f} us, max {tick['max']:.1f} us",
    ]
    skills = report.get("skills_us")
    if skills:
        lines.append(
            f"skills (supervisor step, part of the tick): median {skills['median']:.1f} us, "
            f"p99 {skills['p99']:.1f} us, max {skills['max']:.1f} us; "
            f"{len(report['fsm_trace'])} state changes, {len(report['events'])} events"
        )
    ends = report.get("skills_end")
    if ends:
        lines.append("skills at the end: " + ", ".join(
            f"{machine} {end['state']} ({'done' if end['done'] else 'not an intended end'})"
            for machine, end in ends.items()))
    lines += [
        f"loop closure residual max: {report['loop_closure_residual_max']:.2e}",
        f"limit saturations: {report['limit_saturations']['total']}"
        + ("" if report.get("joint_limits") else " (joint limits not enforced by the solver)"),
    ]
    lines += _task_lines(report)
    for name, ranged in report.get("ranges", {}).items():
        low, high = ranged["range"]
        lines.append(
            f"range {name} [{'-inf' if low is None else f'{low:g}'}, "
            f"{'inf' if high is None else f'{high:g}'}]: y in [{ranged['y_min']:.6g}, "
            f"{ranged['y_max']:.6g}], outside {ranged['outside_ticks']} ticks "
            f"(max {ranged['outside_max']:.3e})"
        )
    for name, slack in report.get("slacks", {}).items():
        lines.append(f"gave way: {name} in {slack['ticks']} ticks (max {slack['max']:.3e})")
    for name, item in report.get("estimation", {}).items():
        lines.append(
            f"estimate {name}: {item['final_estimate']:+.6f} {item.get('unit', 'm')} "
            f"(truth {item['truth']:+.6f}, "
            f"sigma {item['final_sigma']:.2e})"
        )
    for name, counts in report.get("measurements", {}).items():
        lines.append(
            f"sensor {name}: {counts['readings']} readings, {counts['used']} used, "
            f"{counts['dropouts']} dropouts, {counts['misses']} misses, "
            f"{counts['unmatched']} unmatched, {counts['rejected']} rejected"
        )
    lines += [f"warning: {w}" for w in report["warnings"]]
    return "\n".join(lines)
