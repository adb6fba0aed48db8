"""The real-time runner: one thread that owns an application and ticks it on deadlines.

The thread waits for each tick's slot (:class:`~backend.tick_pacing.TickPacer`: the slot
grid, the deadlines), drains the command queue, ticks, and records how late the tick
finished. Every few ticks (:class:`~backend.publish_schedule.PublishSchedule`) it
publishes a :class:`~backend.state.LiveFrame` by swapping one reference: readers take the
latest frame and never block the thread. Events go to an :class:`~backend.event_log.EventLog`.

Threads that do much Python work (the 3D view, the live stream's encoding) ask
:meth:`Runner.idle_wait` before each piece of it, and so run while the control thread
sleeps instead of making its next tick wait for the GIL. Work that must not compete with
the ticks at all (the loop process's frame encoding) is :class:`IdleWork`: the control
thread itself does it after a tick, in the time left before it must wait for the next slot.

While not running the thread waits on the command queue instead. An exception inside a
tick stops the robots (zero velocity), records the message and the tick number, and puts
the runner in ``error`` until it is given a new application (reset).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any

import numpy as np

from backend.commands import CommandError, CommandQueue, Prepare, submit_prepared
from backend.event_log import EVENT_LOG_SIZE, EventLog
from backend.publish_schedule import PUBLISH_HZ, PublishSchedule
from backend.realtime import (
    SWITCH_INTERVAL_S,
    TIMER_SLACK_NS,
    favour_control_thread,
    freeze_long_lived_objects,
    make_thread_realtime,
    take_control_thread_realtime,
    tighten_timer_slack,
)
from backend.runner_hooks import IdleWork, SkillsHook
from backend.state import ErrorInfo, EventRecord, LiveFrame, RunState, TickStatistics
from backend.tick_pacing import IDLE_GUARD_S, WAKE_MARGIN_S, TickPacer, sleep_until_idle
from studio.application import Application
from studio.project.schema import ProjectSpec
from studio.snapshot import SnapshotTaker
from studio.spatial import FloatArray

logger = logging.getLogger(__name__)

__all__ = ["EVENT_LOG_SIZE", "IDLE_GUARD_S", "PUBLISH_HZ", "SWITCH_INTERVAL_S",
           "TIMER_SLACK_NS", "WAKE_MARGIN_S", "IdleWork", "Runner", "SkillsHook",
           "favour_control_thread", "freeze_long_lived_objects", "make_thread_realtime",
           "tighten_timer_slack"]

#: Ticks one ``step`` command may ask for.
MAX_STEPS = 1000


class Runner:
    """Owns an application and its run; all mutation happens in its own thread.

    Args:
        app: a configured application.
        spec: the project it was built from (kept in step with live edits).
        clock: a monotonic clock [s] (tests may replace it, with ``sleep``).
        sleep: sleeps for a time [s] of ``clock``.
        realtime: ask the OS for real-time scheduling of the runner thread.
        skills: the project's skills (FSMs), or None: the CCs' ``active`` flags decide.
        wake_margin_s: wake this long before each slot and wait out the rest holding the
            GIL (0: sleep right up to the slot).
    """

    #: the web side reads this runner's own application (a loop process has a twin)
    has_twin = False

    def __init__(
        self,
        app: Application,
        spec: ProjectSpec,
        *,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
        realtime: bool = False,
        skills: SkillsHook | None = None,
        wake_margin_s: float = WAKE_MARGIN_S,
    ) -> None:
        self.commands = CommandQueue()
        #: the slot grid of the run and the waits around it
        self.pacer = TickPacer(clock, sleep, wake_margin_s)
        self.realtime = realtime
        #: whether the OS granted real-time scheduling to the runner thread
        self.realtime_active = False
        #: with ``realtime``: pin the runner thread to a CPU of its own and lift the other
        #: threads below it (:func:`~backend.realtime.take_control_thread_realtime`)
        self.pin_cpu = True
        self.lift_web_threads = True
        self.control_cpu: int | None = None  # the CPU it got, if any
        self.skills: SkillsHook | None = skills
        self._skills_started = False
        self.state = RunState.IDLE
        self.error: ErrorInfo | None = None
        self.stats = TickStatistics()
        self.events = EventLog()
        self.scene_version = 0
        self._frame_seq = 0
        self.latest: LiveFrame | None = None
        #: set after every publication: lets the 3D view work right after a tick, in the
        #: runner's idle time, instead of competing with the next tick for the GIL
        self.published = threading.Event()
        #: whether published snapshots carry the VKCs' joint frames (the 3D view asks)
        self.draw_chains = False
        #: called with every published frame, in the runner thread (the run recorder)
        self.publish_listeners: list[Callable[[LiveFrame], None]] = []
        #: done by the runner thread in its idle time (:class:`IdleWork`)
        self.idle_work: list[IdleWork] = []
        #: set once the runner thread has asked for its scheduling (``realtime_active``,
        #: ``control_cpu`` are final then)
        self.scheduling_done = threading.Event()
        self._shutdown = threading.Event()
        self._thread: threading.Thread | None = None
        self.app = app
        self.spec = spec
        self.taker = SnapshotTaker(app)
        self.publish_schedule = PublishSchedule()
        self.install(app, spec, skills=skills)

    @property
    def clock(self) -> Callable[[], float]:
        """The runner's monotonic clock [s] (``time.perf_counter`` unless a test's)."""
        return self.pacer.clock

    @property
    def wake_margin_s(self) -> float:
        """The runner wakes this long [s] before each slot and waits out the rest holding
        the GIL."""
        return self.pacer.wake_margin_s

    @property
    def _next_start(self) -> float:
        """The slot of the tick under way (or of the next one between ticks)."""
        return self.pacer.next_start

    @property
    def event_log(self) -> tuple[EventRecord, ...]:
        """An immutable copy of the event log, replaced on every event (for readers in
        other threads)."""
        return self.events.records

    # ------------------------------------------------------------------------ lifecycle
    def start_thread(self) -> None:
        """Start the runner thread (idle until a ``start`` command)."""
        if self._thread is not None:
            return
        self._shutdown.clear()
        self._thread = threading.Thread(target=self._loop, name="itasc-runner", daemon=True)
        self._thread.start()

    def shutdown(self, timeout: float = 5.0) -> None:
        """Stop the thread (pending commands are refused)."""
        self._shutdown.set()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None
        self.commands.refuse_waiting(CommandError("the session is shutting down",
                                                  code="unavailable"))

    def submit(
        self, name: str, action: Callable[..., Any], prepare: Prepare | None = None
    ) -> Future[Any]:
        """Queue ``action(runner)`` from any thread; with ``prepare``, first run
        ``prepare(runner)`` in a thread of its own (outside the control thread) and queue
        ``action(runner, prepared)``. Returns the future of the action's result."""
        if prepare is None:
            return self.commands.submit(name, action)
        return submit_prepared(self.commands, name, action, prepare, self)

    @property
    def native_thread_id(self) -> int | None:
        """The kernel's id of the runner thread (None: not started)."""
        return None if self._thread is None else self._thread.native_id

    @property
    def alive(self) -> bool:
        """Whether the runner thread is running."""
        return self._thread is not None and self._thread.is_alive()

    # ------------------------------------------------------- actions (runner thread only)
    def install(
        self, app: Application, spec: ProjectSpec, *, skills: SkillsHook | None = None
    ) -> None:
        """Take over a (re)built application and its skills (started on the next start)."""
        self.app = app
        self.spec = spec
        self.skills = skills
        self._skills_started = False
        self.taker = SnapshotTaker(app)
        self.publish_schedule.set_rate(app.rate_hz)
        self.scene_version += 1
        self.publish()

    def structure_changed(self, spec: ProjectSpec) -> None:
        """The application was edited in place to run ``spec``: the snapshots follow its
        new structure and the scene version moves on (the 3D view redraws)."""
        self.spec = spec
        self.taker = SnapshotTaker(self.app)
        self.scene_version += 1

    def replace_skills(self, skills: SkillsHook | None) -> None:
        """Run ``skills`` from now (a running session starts them at once; skills that
        continue a carried-over run start as a no-op). The scene version moves on: what the
        studio shows of the skills (their FSMs, the skills-off banner) is asked again."""
        self.skills = skills
        self._skills_started = False
        self.scene_version += 1
        if self.state is RunState.RUNNING:
            self._start_skills()

    def reset_run(
        self, app: Application, spec: ProjectSpec, skills: SkillsHook | None = None
    ) -> None:
        """Replace the application by a fresh one and clear the error and statistics."""
        self.install(app, spec, skills=skills)
        self.state = RunState.IDLE
        self.error = None
        self.stats = TickStatistics()
        self.publish()

    def start(self) -> None:
        """Run in real time from now (from ``idle`` or ``paused``)."""
        if self.state is RunState.ERROR:
            raise CommandError(
                f"the session is in error ({self.error.message if self.error else ''}); "
                "reset it first",
                code="conflict",
            )
        self._start_skills()
        if self.state is not RunState.RUNNING:
            freeze_long_lived_objects()
            self.state = RunState.RUNNING
            self.pacer.restart()

    def _start_skills(self) -> None:
        """Configure and start the FSMs before the first tick of a run."""
        if self.skills is None or self._skills_started:
            return
        try:
            self.skills.start()
        except Exception as error:  # invalid skills must not take the server down
            raise CommandError(f"the skills did not start: {error}", code="conflict") from error
        self._skills_started = True

    def _refuse_in_error(self) -> None:
        if self.state is RunState.ERROR:
            raise CommandError("the session is in error; reset it first", code="conflict")

    def stop(self) -> None:
        """Stop running (``idle``); the robots stand still where they are."""
        if self.state is RunState.ERROR:
            return
        self.state = RunState.IDLE
        self._hold_still()

    def pause(self) -> None:
        """Halt a run (``paused``); ``start`` resumes it."""
        self._refuse_in_error()
        self.state = RunState.PAUSED
        self._hold_still()

    def step(self, count: int = 1) -> None:
        """Run ``count`` ticks at once (not in real time) and stay ``paused``."""
        self._refuse_in_error()
        if not 1 <= count <= MAX_STEPS:
            raise CommandError(f"count must be 1 to {MAX_STEPS}", path="count")
        self._start_skills()
        self.state = RunState.PAUSED
        for _ in range(count):
            if not self._tick():
                break
        if self.state is RunState.PAUSED:
            self._hold_still()

    def post_event(self, name: str, source: str = "api") -> EventRecord:
        """Hand an event to the skills engine (if one is plugged in) and log it."""
        if self.skills is not None:
            try:
                self.skills.post_event(name, source)
            except ValueError as error:  # SkillError: e.g. e_done from outside
                raise CommandError(str(error), path="name") from error
        return self.events.add(name, self.app.time, self.app.steps, source)

    def publish(self) -> None:
        """Publish a new live frame (a reference swap; readers never block); its cost (the
        snapshot and the listeners, e.g. the loop process's encoding) is counted in the
        statistics of the next frame."""
        started = time.perf_counter()
        self._frame_seq += 1
        self.latest = LiveFrame(
            seq=self._frame_seq,
            wall_time=time.time(),
            state=self.state,
            error=self.error,
            rate_hz=self.app.rate_hz,
            stats=self.stats.copy(),
            snapshot=self.taker.take(links=True, chains=self.draw_chains),
            events=self.events.tail,
            fsm_states=self.skills.active_states() if self.skills is not None else (),
            scene_version=self.scene_version,
        )
        for listener in self.publish_listeners:
            listener(self.latest)
        self.published.set()
        self.stats.record_publication(time.perf_counter() - started)

    # ------------------------------------------------------- other threads: idle windows
    def idle_wait(self, needed_s: float) -> float:
        """How long [s] a thread should sleep before doing ``needed_s`` of GIL-holding work,
        so that the work falls in the control thread's sleep (0: now is fine; always when
        not running): :meth:`TickPacer.idle_wait` with the mean tick time (after which
        the caller asks again). Safe from any thread."""
        if self.state is not RunState.RUNNING:
            return 0.0
        return self.pacer.idle_wait(needed_s, self.stats.tick_time_mean_s)

    def wait_for_idle(self, needed_s: float, *, limit_s: float = 0.01) -> None:
        """Sleep (without the GIL) until :meth:`idle_wait` says ``needed_s`` of work fits
        before the next tick, or ``limit_s`` has passed; for threads, not coroutines."""
        sleep_until_idle(self.idle_wait, needed_s, limit_s)

    def time_left(self) -> float:
        """Control thread: the time [s] until it must wait for its next slot (the slot
        less the wake margin; infinite when not running)."""
        if self.state is not RunState.RUNNING:
            return math.inf
        return self.pacer.time_left()

    def _publish_if_due(self) -> None:
        """After a tick while running: publish if the schedule says so
        (:class:`PublishSchedule`: due, and time for it before the next wake-up)."""
        if self.publish_schedule.publish_now(self.app.steps, self.app.rate_hz,
                                             self.time_left,
                                             self.stats.publish_time_mean_s):
            self.publish()

    def _do_idle_work(self) -> None:
        for work in self.idle_work:
            work.do_idle_work(self.time_left)

    # ----------------------------------------------------------------------------- loop
    def _hold_still(self) -> None:
        """Zero the applied joint velocities (the robots stand still)."""
        self.app.hold()

    def _step(self) -> FloatArray:
        """The control step: one tick of the skills (which tick the application) or of the
        application. The one place where the loop advances the engine: reading and writing
        real robots belongs around this call."""
        return self.skills.tick() if self.skills is not None else self.app.tick()

    def _tick(self) -> bool:
        """One tick; on an exception, stop the robots and enter ``error``."""
        try:
            qdot = self._step()
            if not np.all(np.isfinite(qdot)):
                raise FloatingPointError("the solver returned non-finite joint velocities")
        except Exception as error:  # any fault of the engine must leave the server up
            logger.exception("tick %d failed", self.app.steps)
            self._hold_still()
            self.state = RunState.ERROR
            self.error = ErrorInfo.of(error, self.app.steps, self.app.time)
            self.publish()
            return False
        return True

    def _drain(self) -> bool:
        """Execute every waiting command (each followed by a publication); whether there
        was any."""
        any_command = False
        while (command := self.commands.get_nowait()) is not None:
            command.execute(self, self.publish)
            any_command = True
        return any_command

    def _loop(self) -> None:
        if self.realtime:  # backend.realtime: why
            self.realtime_active, self.control_cpu = take_control_thread_realtime(
                pin_cpu=self.pin_cpu, lift_others=self.lift_web_threads)
        self.scheduling_done.set()
        tighten_timer_slack()
        pacer = self.pacer
        while not self._shutdown.is_set():
            if self.state is not RunState.RUNNING:
                self._do_idle_work()
                command = self.commands.get(timeout=0.05)
                if command is not None:
                    command.execute(self, self.publish)
                    self._drain()
                continue
            period = self.app.dt
            pacer.wait_for_slot()
            if self._drain() and self.state is not RunState.RUNNING:
                continue
            pacer.start_tick()
            if not self._tick():
                continue
            pacer.finish_tick(self.stats, period)
            self._publish_if_due()
            self._do_idle_work()
