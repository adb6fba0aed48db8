"""The control thread's idle work (:class:`backend.runner_hooks.IdleWork`): done after each
tick in the time left before the next slot's wake-up, never past it; the publication rate
at 1 kHz. A fake clock: no wall-clock time is asserted."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from pathlib import Path
from typing import Any

from backend_helpers import wait_for

from backend.record_period import recording_bucket
from backend.runner import PUBLISH_HZ, Runner
from studio.project.io import build_application, load_project

TRACE_LINE = Path(__file__).resolve().parents[2] / "projects" / "trace_line"
#: fake compute time of one tick [s]
TICK_S = 0.0002


def call(runner: Runner, action: Any, timeout: float = 20.0) -> Any:
    future: Future[Any] = runner.commands.submit("test", action)
    return future.result(timeout)


class FakeTime:
    """A clock that moves only when the runner sleeps, ticks or works."""

    def __init__(self) -> None:
        self.now = 100.0

    def clock(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += seconds
        time.sleep(0)


class TimedWork:
    """Idle work whose pieces take ``cost_s`` of fake time each, done while they fit."""

    def __init__(self, fake: FakeTime, cost_s: float) -> None:
        self.fake = fake
        self.cost_s = cost_s
        self.calls: list[tuple[int, float]] = []  # (thread, time left when called)
        self.pieces = 0  # while running (with a deadline)

    def do_idle_work(self, time_left: Callable[[], float]) -> None:
        self.calls.append((threading.get_native_id(), time_left()))
        if math.isinf(time_left()):  # not running: one piece
            self.fake.now += self.cost_s
            return
        while time_left() >= self.cost_s:
            self.fake.now += self.cost_s
            self.pieces += 1


def _fake_runner(fake: FakeTime) -> Runner:
    spec = load_project(TRACE_LINE)
    runner = Runner(build_application(spec, TRACE_LINE), spec, clock=fake.clock,
                    sleep=fake.sleep)
    original = runner._tick

    def tick() -> bool:
        fake.now += TICK_S
        return original()

    runner._tick = tick  # type: ignore[method-assign]
    return runner


def _run(runner: Runner, ticks: int) -> int | None:
    """Run ``ticks`` ticks; the runner thread's kernel id."""
    runner.start_thread()
    thread_id = runner.native_thread_id
    try:
        call(runner, Runner.start)
        wait_for(lambda: runner.stats.ticks >= ticks)
        call(runner, Runner.stop)
    finally:
        runner.shutdown()
    return thread_id


def test_idle_work_fills_the_time_before_the_next_wake_up_and_no_more() -> None:
    """Work that fits runs after every tick in the control thread, and no tick is late;
    a piece longer than the time left is never started."""
    fake = FakeTime()
    runner = _fake_runner(fake)
    period = runner.app.dt
    # the time after a tick: the period less the tick (started up to the margin early)
    fits = TimedWork(fake, 0.5 * (period - TICK_S - 2 * runner.wake_margin_s))
    too_long = TimedWork(fake, period - TICK_S + runner.wake_margin_s)
    runner.idle_work += [fits, too_long]
    control_thread = _run(runner, 200)
    running = [(thread, left) for thread, left in fits.calls if not math.isinf(left)]
    assert len(running) >= runner.stats.ticks - 1
    assert {thread for thread, _ in fits.calls} == {control_thread}
    assert fits.pieces >= runner.stats.ticks  # at least one piece after each tick
    assert too_long.pieces == 0
    assert all(left < too_long.cost_s for _, left in too_long.calls if not math.isinf(left))
    assert runner.stats.late_ticks == 0 and runner.stats.skipped_periods == 0


def test_idle_work_runs_without_a_deadline_while_not_running() -> None:
    """After a command in ``idle`` the work sees no deadline (``time_left`` infinite)."""
    fake = FakeTime()
    runner = _fake_runner(fake)
    work = TimedWork(fake, 0.001)
    runner.idle_work.append(work)
    runner.start_thread()
    try:
        call(runner, Runner.publish)
        wait_for(lambda: any(math.isinf(left) for _, left in work.calls))
    finally:
        runner.shutdown()
    assert runner.time_left() == math.inf


def test_at_1_khz_frames_are_published_at_a_bounded_rate_and_every_recording_period_has_one(
) -> None:
    """At 1 kHz the runner publishes every ``1000 / PUBLISH_HZ`` ticks (the stream's
    maximum rate is 120 Hz), and the first tick of each recording period is published."""
    fake = FakeTime()
    spec = load_project(TRACE_LINE).model_copy(update={"rate_hz": 1000.0})
    runner = Runner(build_application(spec, TRACE_LINE), spec, clock=fake.clock,
                    sleep=fake.sleep)
    published: list[int] = []
    runner.publish_listeners.append(lambda frame: published.append(frame.snapshot.steps))
    _run(runner, 400)
    running = [steps for steps in published if steps > 0]
    steps = runner.stats.ticks
    assert len(running) <= steps * PUBLISH_HZ / 1000.0 + 3  # + start, stop
    buckets = {recording_bucket(s, 1000.0) for s in running}
    assert buckets >= set(range(1, recording_bucket(running[-2], 1000.0)))
    assert all(recording_bucket(s, 1000.0) * 40 in running
               for s in running[:-2] if recording_bucket(s, 1000.0) > 0)


def test_a_publication_waits_for_a_tick_that_leaves_time_but_a_recording_period_s_first_never(
) -> None:
    """At 1 kHz publications fall due every 8 ticks; when the tick that makes one due runs
    so long that the publication would push the next tick past its slot, the frame is
    published after the next tick instead, except on a recording period's first tick
    (every 40 ticks), which the run's recording keeps and is always published."""
    fake = FakeTime()
    spec = load_project(TRACE_LINE).model_copy(update={"rate_hz": 1000.0})
    runner = Runner(build_application(spec, TRACE_LINE), spec, clock=fake.clock,
                    sleep=fake.sleep)
    every = round(1000.0 / PUBLISH_HZ)
    period_ticks = round(1000.0 * 0.04)
    original = runner._tick

    def tick() -> bool:
        if runner.app.steps % every == every - 1:  # the tick that makes one due: long
            fake.now += 0.99 * runner.app.dt
        return original()

    runner._tick = tick  # type: ignore[method-assign]
    published: list[int] = []
    runner.publish_listeners.append(lambda frame: published.append(frame.snapshot.steps))
    _run(runner, 6 * period_ticks)
    running = [steps for steps in published[:-1] if steps > 0]  # the stop's frame last
    last = running[-1]
    firsts = [k * period_ticks for k in range(1, last // period_ticks + 1)]
    assert set(firsts) <= set(running)  # a recording period's first: on time
    postponed = [k * every for k in range(1, last // every) if k * every not in firsts]
    assert postponed and not set(postponed) & set(running)
    assert all(steps + 1 in running for steps in postponed)  # right after the next tick
    assert runner.stats.late_ticks == 0
