"""Headless runs: tick an application faster than real time and report what happened.

The report (a JSON-ready dict) holds, at least: ``project``, ``rate_hz``, ``duration_s``,
``steps``, ``tick_us`` {``median``, ``p99``, ``max``}, ``tasks`` {CC name: {``priority``,
``rms_error``, ``max_error``, ``final_error``, ``active_s``}} (error = ‖yd − y‖ over the
CC's outputs, SI units, angles wrapped, counted while the CC is active),
``loop_closure_residual_max``, ``limit_saturations``, ``fsm_trace`` and ``events``.

With skills (a :class:`~studio.skills.Supervisor`, see :mod:`studio.skills.project`) the run
configures and starts the FSMs, and each control tick is ``app.tick()`` while the iTaSC FSM
is Running (otherwise the robots stand still) followed by ``supervisor.step(app.time)``;
events given as ``(T, NAME)`` are sent just before the first step at a time ≥ T, so that
step handles them. ``fsm_trace`` (every state change) and ``events`` (every event raised,
with its time and source) then come from the supervisor, ``tick_us`` includes the
supervisor step, and ``skills_us`` {``median``, ``p99``, ``max``} is the step alone.

It also names the ``solver``, says whether ``joint_limits`` were enforced (QP solvers), has
per range output ``ranges`` {``CC.output``: {``range``, ``y_min``, ``y_max``,
``outside_max``, ``outside_ticks``}} (the observed extremes of the output and how far and how
often it was outside its range, beyond 1e-6) and ``slacks`` {constraint: {``ticks``,
``max``}}: every constraint that gave way in the solver (its slack report) by more than
1e-6, named ``CC.output`` or ``joint Robot.joint``, with the number of ticks and the largest
amount.

With uncertainty coordinates (docs/estimation.md) the report has ``estimation``
{``Object.coordinate``: {``final_estimate``, ``truth`` (simulation), ``final_sigma``,
``final_error``, ``initial_estimate``, ``initial_sigma``, ``unit`` (m or rad)}} and
``measurements`` {sensor: {``readings``, ``used``, ``dropouts``, ``misses``, ``unmatched``,
``rejected``}} (both empty without), and the time series the columns ``est:``, ``sigma:``,
``truth:`` per coordinate and ``<sensor>:z``, ``:zhat`` (last reading and its prediction)
and ``:status`` (0 idle, 1 used, 2 dropout, 3 miss, 4 unmatched, 5 rejected) per sensor.
"""

from __future__ import annotations

import csv
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from studio.application import Application
from studio.collision.report import CollisionStatistics
from studio.skills.levels import EventRecord, Supervisor
from studio.skills.project import ProjectSkills, stand_still
from studio.solvers.reports import SlackEntry, SolveReport

ProgressCallback = Callable[[int, int, float], None]


@dataclass
class _TaskStatistics:
    priority: int
    sum_squared: float = 0.0
    maximum: float = 0.0
    final: float = 0.0
    active_ticks: int = 0


@dataclass
class _RangeStatistics:
    cc_index: int
    row: int
    low: float
    high: float
    y_min: float = math.inf
    y_max: float = -math.inf
    outside_max: float = 0.0
    outside_ticks: int = 0


#: Tolerance [s] of "an event's time has come" (ticks are at multiples of dt).
EVENT_TIME_TOLERANCE = 1e-9

#: Distance outside a range [SI units] that counts as outside in the report.
RANGE_TOLERANCE = 1e-6
#: A solver's slack entry counts as "gave way" in the report above this amount (the
#: solvers' own threshold is at their numerical accuracy; the QP bounds hold to 1e-6).
SLACK_TOLERANCE = 1e-6


def _slack_entries(solver: object) -> list[SlackEntry]:
    """The constraints that gave way in the solver's last solve (none for WDLS)."""
    report = getattr(solver, "last_report", None)
    if isinstance(report, SolveReport):
        return report.slacks
    return []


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
    skills: Supervisor | None = None,
    events: Sequence[tuple[float, str]] = (),
) -> RunResult:
    """Tick ``app`` for ``duration_s`` of simulated time as fast as possible.

    Args:
        app: a configured application.
        duration_s: simulated time to run [s].
        project_name: the name written into the report.
        series_rate_hz: if given, record a time series at this rate (≤ the tick rate).
        progress: called as ``progress(step, steps, wall_s)`` about every 2 % of the run.
        skills: the project's supervisor (not yet configured), or None: the CCs' ``active``
            flags of the project decide alone.
        events: ``(T, NAME)`` pairs: send ``NAME`` to the skills at time ``T`` [s]
            (``itasc-studio run --event T:NAME``); without skills they are only logged.

    Returns:
        The report and the optional time series.

    Raises:
        SkillError: the skills failed to configure, start or step.
    """
    if not app.configured:
        app.configure()
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration must be a positive number of seconds, got {duration_s}")
    pending = sorted(((float(t), str(name)) for t, name in events), key=lambda e: e[0])
    for t, name in pending:
        if not (math.isfinite(t) and t >= 0.0) or not name:
            raise ValueError(f"invalid event {t}:{name!r} (time ≥ 0 s and a name)")
    session = ProjectSkills(app, skills) if skills is not None else None
    if session is not None:
        session.start()
    robots = app.robots
    assert robots is not None
    steps = max(1, round(duration_s * app.rate_hz))
    ccs = list(app.ccs.values())
    vkcs = list(app.vkcs.values())
    task_stats = {cc.name: _TaskStatistics(cc.priority) for cc in ccs}
    range_stats = {
        f"{cc.name}.{output}": _RangeStatistics(
            index, row, float(cc.ymin[row]), float(cc.ymax[row])
        )
        for index, cc in enumerate(ccs)
        for row, output in enumerate(cc.output_names)
        if cc.kinds[row] == "range"
    }
    ranged = list(range_stats.values())
    slack_ticks: dict[str, int] = {}
    slack_max: dict[str, float] = {}
    solver = app.solver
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
            header += [f"{cc.name}:error", f"{cc.name}:wy_global"]
            header += [f"{cc.name}:y:{o}" for o in cc.output_names]
            header += [f"{cc.name}:yd:{o}" for o in cc.output_names]
        if app.estimator is not None:
            header += app.estimator.series_header()
    collisions = (
        CollisionStatistics(app.collisions, ccs, app.dt) if app.collisions.active else None
    )
    if collisions is not None and series_every:
        header += collisions.series_header()
    warnings: list[str] = []
    logged_events: list[EventRecord] = []
    if session is not None:
        unknown = sorted({name for _, name in pending} - session.known_events)
        if unknown:
            warnings.append(
                f"no skill waits for the event(s) {', '.join(unknown)}: they change nothing"
            )
    elif pending:
        warnings.append("the project has no skills: --event events are only logged")
        logged_events = [EventRecord(t, name, "cli") for t, name in pending]
        pending = []
    next_event = 0
    skills_ns = np.zeros(steps if session is not None else 0, dtype=np.int64)
    progress_every = max(1, steps // 50)
    perf_counter_ns = time.perf_counter_ns
    wall_start = time.perf_counter()
    finite = True
    step = 0
    for step in range(steps):
        started = perf_counter_ns()
        ticking = session is None or session.supervisor.running
        qdot = app.tick() if ticking else stand_still(app)
        tick_ns[step] = perf_counter_ns() - started
        if collisions is not None and ticking:
            collisions.record()
        for cc in ccs:
            if cc.wy_global > 0.0:
                stats = task_stats[cc.name]
                error = float(np.sqrt(cc.error @ cc.error))
                stats.sum_squared += error * error
                stats.maximum = max(stats.maximum, error)
                stats.final = error
                stats.active_ticks += 1
        for ranged_output in ranged:
            cc = ccs[ranged_output.cc_index]
            y = float(cc.y[ranged_output.row])
            ranged_output.y_min = min(ranged_output.y_min, y)
            ranged_output.y_max = max(ranged_output.y_max, y)
            outside = abs(float(cc.error[ranged_output.row]))
            if outside > RANGE_TOLERANCE:
                ranged_output.outside_ticks += 1
                ranged_output.outside_max = max(ranged_output.outside_max, outside)
        for slack in _slack_entries(solver):
            if slack.amount <= SLACK_TOLERANCE:
                continue
            label = app.slack_label(slack.level, slack.row, slack.kind)
            slack_ticks[label] = slack_ticks.get(label, 0) + 1
            slack_max[label] = max(slack_max.get(label, 0.0), slack.amount)
        for vkc in vkcs:
            chain = chain_stats[vkc.name]
            chain.residual_max = max(chain.residual_max, vkc.residual)
            chain.iterations_max = max(chain.iterations_max, vkc.iterations)
            chain.near_singular_ticks += vkc.near_singular
        if series_every and step % series_every == 0:
            row = [app.time - app.dt, *robots.q.tolist(), *qdot.tolist()]
            for cc in ccs:
                row += [float(np.linalg.norm(cc.error)), cc.wy_global, *cc.y.tolist(),
                        *cc.yd.tolist()]
            if app.estimator is not None:
                row += app.estimator.series_row()
            if collisions is not None:
                row += collisions.series_row()
            series.append(row)
        if session is not None:
            # the sub-FSM part of the iTaSC Running state, after the algorithm coordination
            while next_event < len(pending) and (
                pending[next_event][0] <= app.time + EVENT_TIME_TOLERANCE
            ):
                session.post_event(pending[next_event][1], "cli")
                next_event += 1
            step_started = perf_counter_ns()
            session.supervisor.step(app.time)
            step_ns = perf_counter_ns() - step_started
            skills_ns[step] = step_ns
            tick_ns[step] += step_ns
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
    fsm: dict[str, list[dict[str, Any]]] = {
        "fsm_trace": [],
        "events": [record.to_dict() for record in logged_events],
    }
    skills_us: dict[str, float] | None = None
    if session is not None:
        if next_event < len(pending):
            late = ", ".join(f"{t:g}:{name}" for t, name in pending[next_event:])
            warnings.append(f"events after the end of the run were not sent: {late}")
        session.stop()
        fsm = session.report()
        step_us = skills_ns[:done] / 1e3
        skills_us = {
            "median": float(np.median(step_us)),
            "p99": float(np.percentile(step_us, 99)),
            "max": float(step_us.max()),
        }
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
        "joint_limits": app.joint_limits is not None,
        "ranges": {
            name: {
                "range": [
                    stats.low if math.isfinite(stats.low) else None,
                    stats.high if math.isfinite(stats.high) else None,
                ],
                "y_min": stats.y_min,
                "y_max": stats.y_max,
                "outside_max": stats.outside_max,
                "outside_ticks": stats.outside_ticks,
            }
            for name, stats in range_stats.items()
        },
        "slacks": {
            name: {"ticks": slack_ticks[name], "max": slack_max[name]} for name in slack_ticks
        },
        "finite": finite,
        "estimation": app.estimator.report() if app.estimator is not None else {},
        "measurements": (
            app.estimator.measurement_report() if app.estimator is not None else {}
        ),
        "collisions": collisions.report() if collisions is not None else {},
        "skills_us": skills_us,
        "fsm_trace": fsm["fsm_trace"],
        "events": fsm["events"],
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
    ]
    skills = report.get("skills_us")
    if skills:
        lines.append(
            f"skills (supervisor step, part of the tick): median {skills['median']:.1f} us, "
            f"p99 {skills['p99']:.1f} us, max {skills['max']:.1f} us; "
            f"{len(report['fsm_trace'])} state changes, {len(report['events'])} events"
        )
    lines += [
        f"loop closure residual max: {report['loop_closure_residual_max']:.2e}",
        f"limit saturations: {report['limit_saturations']['total']}"
        + ("" if report.get("joint_limits") else " (joint limits not enforced by the solver)"),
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
