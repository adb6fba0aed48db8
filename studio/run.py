"""Headless runs: tick an application faster than real time and report what happened.

The run loop lives here; the statistics it gathers in :mod:`studio.run_statistics`, the CSV
time series, the progress line and the summary in :mod:`studio.run_output`.

The report (a JSON-ready dict) holds, at least: ``project``, ``rate_hz``, ``duration_s``,
``steps``, ``tick_us`` {``median``, ``p99``, ``max``}, ``tasks`` {CC name: {``priority``,
``active_s``, ``outputs`` {output: {``unit``, ``rms_error``, ``max_error``, ``final_error``}},
``by_unit`` {``m`` or ``rad``: {``rms_error``, ``max_error``, ``final_error``}}}} (errors
``yd − y`` in SI units, angles wrapped, counted while the CC is active; the norm is taken
per unit kind only, never over metres and radians together; a CC whose outputs share one
unit also has the three figures at its top level: :mod:`studio.run_statistics`),
``loop_closure_residual_max``, ``limit_saturations``, ``drivers`` (per robot its driver's
``type``, ``status`` and ``fault``: docs/drivers.md), ``fsm_trace`` and ``events``.

With skills (a :class:`~studio.skills.Supervisor`, see :mod:`studio.skills.project`) the run
configures and starts the FSMs, and each control tick is ``app.tick()`` while the iTaSC FSM
is Running (otherwise the robots stand still) followed by ``supervisor.step(app.time)``;
events given as ``(T, NAME)`` are sent just before the first step at a time ≥ T, so that
step handles them. ``fsm_trace`` (every state change) and ``events`` (every event raised,
with its time and source) then come from the supervisor, ``tick_us`` includes the
supervisor step, and ``skills_us`` {``median``, ``p99``, ``max``} is the step alone.
``skills_end`` {machine: {``state``, ``done``}} says where each machine's skill states rested
when the run ended (before the FSMs were stopped): ``done`` when that state is ``final`` or
an intended end (``end: true``), else the machine was still waiting there.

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

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from studio.application import Application
from studio.collision.report import CollisionStatistics
from studio.run_output import (
    ProgressCallback,
    SeriesRecorder,
    format_summary,
    terminal_progress,
    write_csv,
)
from studio.run_statistics import (
    RANGE_TOLERANCE,
    SLACK_TOLERANCE,
    ChainStatistics,
    SlackStatistics,
    TaskStatistics,
    duration_summary,
    range_statistics,
)
from studio.skills.levels import EventRecord, Supervisor
from studio.skills.project import ProjectSkills, stand_still

__all__ = [
    "EVENT_TIME_TOLERANCE",
    "RANGE_TOLERANCE",
    "SLACK_TOLERANCE",
    "ProgressCallback",
    "RunResult",
    "format_summary",
    "run_application",
    "terminal_progress",
    "write_series",
]

#: Tolerance [s] of "an event's time has come" (ticks are at multiples of dt).
EVENT_TIME_TOLERANCE = 1e-9


@dataclass
class RunResult:
    """What a headless run produced: the report and, if asked for, the time series."""

    report: dict[str, Any]
    series_header: list[str] = field(default_factory=list)
    series: list[list[float]] = field(default_factory=list)


def write_series(path: Path, result: RunResult) -> None:
    """Write the time series of a run as CSV (one row per recorded tick)."""
    write_csv(path, result.series_header, result.series)


def _checked_events(events: Sequence[tuple[float, str]]) -> list[tuple[float, str]]:
    pending = sorted(((float(t), str(name)) for t, name in events), key=lambda e: e[0])
    for t, name in pending:
        if not (math.isfinite(t) and t >= 0.0) or not name:
            raise ValueError(f"invalid event {t}:{name!r} (time ≥ 0 s and a name)")
    return pending


class _Statistics:
    """Everything a run counts after each tick."""

    def __init__(self, app: Application) -> None:
        self.app = app
        self.tasks = [TaskStatistics(cc) for cc in app.ccs.values()]
        self.ranges = range_statistics(app)
        self._ranges = list(self.ranges.values())
        self.slacks = SlackStatistics(app)
        self.chains = {name: ChainStatistics() for name in app.vkcs}
        self._chains = [(vkc, self.chains[vkc.name]) for vkc in app.vkcs.values()]

    def record(self) -> None:
        for task in self.tasks:
            task.record()
        for ranged in self._ranges:
            ranged.record()
        self.slacks.record()
        for vkc, chain in self._chains:
            chain.residual_max = max(chain.residual_max, vkc.residual)
            chain.iterations_max = max(chain.iterations_max, vkc.iterations)
            chain.near_singular_ticks += vkc.near_singular

    def report(self) -> dict[str, Any]:
        app = self.app
        robots = app.robots
        assert robots is not None
        joint_names = app.scene.joint_names()
        return {
            "tasks": {task.cc.name: task.report(app.rate_hz) for task in self.tasks},
            "loop_closure_residual_max": max(
                (chain.residual_max for chain in self.chains.values()), default=0.0
            ),
            "loop_closure": {name: chain.report() for name, chain in self.chains.items()},
            "limit_saturations": {
                "total": robots.total_saturations,
                "velocity": {
                    joint_names[i]: int(c)
                    for i, c in enumerate(robots.velocity_saturations) if c
                },
                "position": {
                    joint_names[i]: int(c)
                    for i, c in enumerate(robots.position_saturations) if c
                },
            },
            "joint_limits": app.joint_limits is not None,
            "drivers": robots.report(),
            "ranges": {name: ranged.report() for name, ranged in self.ranges.items()},
            "slacks": self.slacks.report(),
        }

    def warnings(self) -> list[str]:
        return [
            f"VKC {name!r} was near a singularity for {chain.near_singular_ticks} ticks"
            for name, chain in self.chains.items()
            if chain.near_singular_ticks
        ] + [
            f"robot {fault.robot!r}: {fault.driver} driver fault at t = {fault.time:.4f} s: "
            f"{fault.message}"
            for fault in self.app.driver_faults
        ]


def _report(
    app: Application,
    project_name: str,
    done: int,
    wall_s: float,
    tick_ns: np.ndarray[Any, Any],
    statistics: _Statistics,
) -> dict[str, Any]:
    """The report's keys that come from the application and the statistics."""
    return {
        "project": project_name,
        "rate_hz": app.rate_hz,
        "duration_s": done / app.rate_hz,
        "steps": done,
        "solver": app.solver.name if app.solver is not None else "",
        "wall_s": wall_s,
        "tick_us": duration_summary(tick_ns),
        **statistics.report(),
        "estimation": app.estimator.report() if app.estimator is not None else {},
        "measurements": (
            app.estimator.measurement_report() if app.estimator is not None else {}
        ),
    }


def _event_warnings(
    session: ProjectSkills | None, pending: list[tuple[float, str]]
) -> tuple[list[str], list[EventRecord], list[tuple[float, str]]]:
    """Warnings about the events to send, the events only logged (no skills) and those
    still to send."""
    if session is not None:
        unknown = sorted({name for _, name in pending} - session.known_events)
        if unknown:
            return (
                [f"no skill waits for the event(s) {', '.join(unknown)}: they change nothing"],
                [],
                pending,
            )
        return [], [], pending
    if pending:
        return (
            ["the project has no skills: --event events are only logged"],
            [EventRecord(t, name, "cli") for t, name in pending],
            [],
        )
    return [], [], []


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
    run = _HeadlessRun(app, max(1, round(duration_s * app.rate_hz)), series_rate_hz,
                       _checked_events(events), skills)
    wall_start = time.perf_counter()
    done = run.loop(progress, wall_start)
    if progress is not None:
        progress(done, run.steps, time.perf_counter() - wall_start)
    report = _report(app, project_name, done, time.perf_counter() - wall_start,
                     run.tick_ns[:done], run.statistics)
    report.update(run.finish(done))
    if run.recorder is None:
        return RunResult(report)
    return RunResult(report, run.recorder.header, run.recorder.rows)


class _HeadlessRun:
    """The state of one headless run: what it records each tick and the events to send."""

    def __init__(self, app: Application, steps: int, series_rate_hz: float | None,
                 pending: list[tuple[float, str]], skills: Supervisor | None) -> None:
        self.app = app
        self.steps = steps
        self.session = ProjectSkills(app, skills) if skills is not None else None
        if self.session is not None:
            self.session.start()
        self.statistics = _Statistics(app)
        self.recorder = SeriesRecorder(app) if series_rate_hz is not None else None
        self.collisions = (
            CollisionStatistics(app.collisions, list(app.ccs.values()), app.dt)
            if app.collisions.active
            else None
        )
        if self.collisions is not None and self.recorder is not None:
            self.recorder.header += self.collisions.series_header()
        self.series_every = (
            max(1, round(app.rate_hz / series_rate_hz)) if series_rate_hz is not None else 0
        )
        self.warnings, self.logged_events, self.pending = _event_warnings(self.session, pending)
        self.next_event = 0
        self.tick_ns = np.zeros(steps, dtype=np.int64)
        self.skills_ns = np.zeros(steps if self.session is not None else 0, dtype=np.int64)
        self.finite = True

    def loop(self, progress: ProgressCallback | None, wall_start: float) -> int:
        """Tick until the end (or non-finite joint velocities); the number of ticks done."""
        app, session, statistics = self.app, self.session, self.statistics
        recorder, collisions, tick_ns = self.recorder, self.collisions, self.tick_ns
        progress_every = max(1, self.steps // 50)
        perf_counter_ns = time.perf_counter_ns
        step = 0
        for step in range(self.steps):
            started = perf_counter_ns()
            ticking = session is None or session.supervisor.running
            qdot = app.tick() if ticking else stand_still(app)
            tick_ns[step] = perf_counter_ns() - started
            statistics.record()
            if collisions is not None and ticking:
                collisions.record()
            if recorder is not None and step % self.series_every == 0:
                recorder.record(qdot, collisions.series_row() if collisions is not None else ())
            if session is not None:
                tick_ns[step] += self.step_skills(session, step)
            if not np.all(np.isfinite(qdot)):
                self.finite = False
                self.warnings.append(
                    f"non-finite joint velocities at t = {app.time:.4f} s; run stopped")
                break
            if progress is not None and step % progress_every == 0:
                progress(step, self.steps, time.perf_counter() - wall_start)
        return step + 1

    def step_skills(self, session: ProjectSkills, step: int) -> int:
        """Send the events whose time has come, then step the supervisor (the sub-FSM part
        of the iTaSC Running state, after the algorithm coordination); its time [ns]."""
        pending, time_now = self.pending, self.app.time + EVENT_TIME_TOLERANCE
        while self.next_event < len(pending) and pending[self.next_event][0] <= time_now:
            session.post_event(pending[self.next_event][1], "cli")
            self.next_event += 1
        session.forward_driver_faults()  # e_emergency for a driver that stopped its robot
        started = time.perf_counter_ns()
        session.supervisor.step(self.app.time)
        step_ns = time.perf_counter_ns() - started
        self.skills_ns[step] = step_ns
        return step_ns

    def finish(self, done: int) -> dict[str, Any]:
        """Stop the skills; the report's keys of the run itself (warnings, FSM trace, …)."""
        warnings = self.warnings + self.statistics.warnings()
        fsm: dict[str, list[dict[str, Any]]] = {
            "fsm_trace": [],
            "events": [record.to_dict() for record in self.logged_events],
        }
        skills_us: dict[str, float] | None = None
        skills_end: dict[str, dict[str, Any]] = {}
        if self.session is not None:
            if self.next_event < len(self.pending):
                late = ", ".join(f"{t:g}:{name}" for t, name in self.pending[self.next_event:])
                warnings.append(f"events after the end of the run were not sent: {late}")
            skills_end = self.session.skill_ends()  # before the FSMs are stopped
            self.session.stop()
            fsm = self.session.report()
            skills_us = duration_summary(self.skills_ns[:done])
        return {
            "finite": self.finite,
            "collisions": self.collisions.report() if self.collisions is not None else {},
            "skills_us": skills_us,
            "fsm_trace": fsm["fsm_trace"],
            "events": fsm["events"],
            "skills_end": skills_end,
            "warnings": warnings,
        }
