"""The real-time runner: states, single steps, deadline statistics, faults, commands."""

from __future__ import annotations

import ctypes
import gc
import sys
import threading
import time
from concurrent.futures import Future
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from backend_helpers import wait_for

from backend.commands import CommandError, CommandQueue
from backend.runner import IDLE_GUARD_S, Runner, tighten_timer_slack
from backend.state import RunState, TickStatistics
from studio.project.io import build_application, load_project

TRACE_LINE = Path(__file__).resolve().parents[2] / "projects" / "trace_line"
#: ``prctl`` option that reads the calling thread's timer slack [ns] (linux/prctl.h)
_PR_GET_TIMERSLACK = 30


@pytest.fixture
def runner() -> Any:
    spec = load_project(TRACE_LINE)
    runner = Runner(build_application(spec, TRACE_LINE), spec)
    runner.start_thread()
    yield runner
    runner.shutdown()


def call(runner: Runner, action: Any, timeout: float = 20.0) -> Any:
    future: Future[Any] = runner.commands.submit("test", action)
    return future.result(timeout)


def test_statistics_count_late_ticks_and_worst_lateness() -> None:
    stats = TickStatistics()
    stats.record(1e-4, -1e-3)
    stats.record(3e-3, 1e-3)
    stats.record(2e-4, 5e-4)
    assert (stats.ticks, stats.late_ticks) == (3, 2)
    assert stats.worst_lateness_s == pytest.approx(1e-3)
    assert stats.tick_time_max_s == pytest.approx(3e-3)
    assert stats.late_fraction == pytest.approx(2 / 3)
    copy = stats.copy()
    stats.record(1.0, 1.0)
    assert copy.ticks == 3


def test_queue_is_fifo_and_never_blocks_submitters() -> None:
    queue = CommandQueue()
    futures = [queue.submit(str(i), lambda _r, i=i: i) for i in range(3)]
    assert len(queue) == 3
    names = [queue.get_nowait().name for _ in range(3)]  # type: ignore[union-attr]
    assert names == ["0", "1", "2"]
    assert queue.get(timeout=0.01) is None
    assert not any(f.done() for f in futures)


def test_start_runs_in_real_time_and_stop_holds_still(runner: Runner) -> None:
    call(runner, Runner.start)
    wait_for(lambda: runner.latest is not None and runner.latest.snapshot.steps > 100)
    call(runner, Runner.stop)
    frame = runner.latest
    assert frame is not None and frame.state is RunState.IDLE
    assert frame.stats.ticks >= 100
    assert np.all(frame.snapshot.qdot == 0.0)
    steps = frame.snapshot.steps
    # no ticks while stopped
    assert call(runner, lambda r: r.app.steps) == steps


def test_single_steps_pause(runner: Runner) -> None:
    call(runner, lambda r: r.step(5))
    assert call(runner, lambda r: (r.state, r.app.steps)) == (RunState.PAUSED, 5)
    with pytest.raises(CommandError):
        call(runner, lambda r: r.step(0))


def test_command_errors_reach_the_caller(runner: Runner) -> None:
    def fail(_runner: Runner) -> None:
        raise CommandError("nope", code="conflict")

    with pytest.raises(CommandError, match="nope"):
        call(runner, fail)
    assert runner.alive


def test_a_fault_in_a_tick_stops_the_robots_and_enters_error(runner: Runner) -> None:
    def arm_fault(r: Runner) -> None:
        cc = r.app.ccs["CC_TraceLine"]
        original = cc.update

        def update(t: float, q: Any) -> None:
            if r.app.steps >= 20:
                raise RuntimeError("injected fault")
            original(t, q)

        cc.update = update  # type: ignore[method-assign]

    call(runner, arm_fault)
    call(runner, Runner.start)
    frame = wait_for(lambda: runner.latest if runner.latest.state is RunState.ERROR else None)
    assert frame.error.message == "injected fault"
    assert frame.error.tick == 20
    assert frame.error.kind == "RuntimeError"
    assert np.all(frame.snapshot.qdot == 0.0)
    with pytest.raises(CommandError, match="reset"):
        call(runner, Runner.start)
    spec = load_project(TRACE_LINE)
    fresh = build_application(spec, TRACE_LINE)
    call(runner, lambda r: r.reset_run(fresh, spec))
    assert runner.latest is not None
    assert runner.latest.state is RunState.IDLE and runner.latest.error is None
    call(runner, lambda r: r.step(3))
    assert runner.latest.state is RunState.PAUSED


def test_events_are_logged_with_sequence_numbers(runner: Runner) -> None:
    first = call(runner, lambda r: r.post_event("e_a"))
    second = call(runner, lambda r: r.post_event("e_b", "viewer"))
    assert (first.seq, second.seq) == (1, 2)
    assert [e.name for e in runner.latest.events] == ["e_a", "e_b"]  # type: ignore[union-attr]
    assert second.source == "viewer"


def test_shutdown_refuses_pending_commands() -> None:
    spec = load_project(TRACE_LINE)
    runner = Runner(build_application(spec, TRACE_LINE), spec)
    future = runner.commands.submit("late", lambda r: 1)
    runner.shutdown()
    with pytest.raises(CommandError):
        future.result(1)


def test_missed_deadlines_count_skipped_slots() -> None:
    stats = TickStatistics(ticks=98, late_ticks=1, skipped_periods=2)
    assert stats.missed_fraction == pytest.approx(3 / 100)
    assert TickStatistics().missed_fraction == 0.0


def test_a_stall_is_late_by_its_length_and_skips_slots() -> None:
    """A fake clock that jumps 50 ms once: that tick is late by it, the slots are skipped."""
    spec = load_project(TRACE_LINE)
    now = [0.0]

    def fake_sleep(seconds: float) -> None:
        now[0] += seconds
        time.sleep(0)

    runner = Runner(
        build_application(spec, TRACE_LINE), spec, clock=lambda: now[0], sleep=fake_sleep
    )
    original_tick = runner._tick

    def tick() -> bool:
        if runner.app.steps == 5:
            now[0] += 0.050
        now[0] += 0.0001
        return original_tick()

    runner._tick = tick  # type: ignore[method-assign]
    runner.start_thread()
    try:
        call(runner, Runner.start)
        wait_for(lambda: runner.stats.ticks >= 20)
        call(runner, Runner.stop)
    finally:
        runner.shutdown()
    assert runner.stats.skipped_periods >= 20
    assert runner.stats.worst_lateness_s >= 0.045
    assert runner.stats.late_ticks >= 1


def test_ticks_never_start_before_their_slot(runner: Runner) -> None:
    """The runner wakes ``wake_margin_s`` early but waits out the rest: each tick starts at
    or after its slot (``_next_start`` is the slot of the tick under way)."""
    assert runner.wake_margin_s > 0.0 and runner.skills is None
    early: list[float] = []
    original = runner.app.tick

    def tick() -> Any:
        early.append(runner._next_start - time.perf_counter())
        return original()

    runner.app.tick = tick  # type: ignore[method-assign]
    call(runner, Runner.start)
    wait_for(lambda: len(early) >= 200)
    call(runner, Runner.stop)
    assert max(early) <= 0.0


def test_idle_wait_points_past_the_next_tick() -> None:
    """Other threads ask how long to wait so that their work falls between two ticks."""
    spec = load_project(TRACE_LINE)
    now = [10.0]
    runner = Runner(build_application(spec, TRACE_LINE), spec, clock=lambda: now[0])
    assert runner.idle_wait(1.0) == 0.0  # not running: never wait
    runner.start()  # the next slot is now (10 s)
    runner.stats.record(0.0004, -0.001)  # mean tick time 0.4 ms
    now[0] = 10.0 - 0.0012  # 1.2 ms before the slot
    assert runner.idle_wait(0.001) == 0.0
    assert runner.idle_wait(0.0015) == pytest.approx(0.0012 + 0.0004 + IDLE_GUARD_S)
    now[0] = 10.0 + 0.0001  # the tick is under way
    assert runner.idle_wait(0.0001) == pytest.approx(0.0004 + IDLE_GUARD_S)
    runner.stop()
    assert runner.idle_wait(1.0) == 0.0


def test_a_run_freezes_the_objects_built_before_it(runner: Runner) -> None:
    gc.unfreeze()
    assert gc.get_freeze_count() == 0
    call(runner, Runner.start)
    call(runner, Runner.stop)
    assert gc.get_freeze_count() > 1000
    gc.unfreeze()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl is Linux's")
def test_the_control_thread_gets_a_tight_timer_slack() -> None:
    libc = ctypes.CDLL(None)
    seen: list[int] = []

    def in_thread() -> None:
        seen.append(int(libc.prctl(_PR_GET_TIMERSLACK, 0, 0, 0, 0)))
        assert tighten_timer_slack(2000)
        seen.append(int(libc.prctl(_PR_GET_TIMERSLACK, 0, 0, 0, 0)))

    thread = threading.Thread(target=in_thread)
    thread.start()
    thread.join()
    assert seen[0] != 2000 and seen[1] == 2000
