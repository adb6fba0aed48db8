"""The slot grid of a real-time run: when each tick starts, when it must end, how late it
was, and how much time is left before the control thread must wait for the next slot.

Tick k starts at its slot ``t0 + k · dt`` and must finish by its deadline
``t0 + (k + 1) · dt``. The control thread sleeps until :data:`WAKE_MARGIN_S` before the
slot and waits out the rest holding the GIL (a wake-up from ``sleep`` is 50-150 µs late on
a loaded VM, and the GIL may be busy), so no tick starts before its slot and no other
thread takes the interpreter at the slot. A tick that starts more than
:data:`RESYNC_PERIODS` periods behind its slot (a stall) restarts the grid there: the
slots it swallowed are skipped instead of ticked in a burst.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from backend.state import TickStatistics

__all__ = ["IDLE_GUARD_S", "RESYNC_PERIODS", "WAKE_MARGIN_S", "TickPacer", "sleep_until_idle"]

#: Falling this many periods behind makes the runner skip slots instead of catching up.
RESYNC_PERIODS = 10
#: The runner wakes this long [s] before a tick's slot and waits out the rest holding the
#: GIL (a wake-up from ``sleep`` is 50-150 µs late on a loaded VM, and the GIL may be busy).
WAKE_MARGIN_S = 0.00015
#: Extra time [s] after a tick's slot that :meth:`TickPacer.idle_wait` adds to the mean
#: tick time before it looks again (the wake-up and the publication after a tick).
IDLE_GUARD_S = 0.0002


class TickPacer:
    """The slot of the next (or current) tick on a clock, and the waits around it.

    Args:
        clock: a monotonic clock [s] (tests may replace it, with ``sleep``).
        sleep: sleeps for a time [s] of ``clock``.
        wake_margin_s: wake this long before each slot and wait out the rest holding the
            GIL (0: sleep right up to the slot).
    """

    def __init__(self, clock: Callable[[], float], sleep: Callable[[float], None],
                 wake_margin_s: float = WAKE_MARGIN_S) -> None:
        self.clock = clock
        self.sleep = sleep
        self.wake_margin_s = wake_margin_s
        #: the slot [s of ``clock``] of the tick under way, or of the next one between ticks
        self.next_start = 0.0
        self._started = 0.0
        self._cpu_started = 0.0

    def restart(self) -> None:
        """Start the grid now (a run starts or resumes)."""
        self.next_start = self.clock()

    def wait_for_slot(self) -> None:
        """Sleep until the wake margin before the next slot, then wait out the margin
        holding the GIL; never longer than twice the margin of real time (a clock that
        only moves with ``sleep`` cannot hang the loop)."""
        wait = self.next_start - self.clock()
        if wait > self.wake_margin_s:
            self.sleep(wait - self.wake_margin_s)
        if self.wake_margin_s <= 0.0:
            return
        give_up = time.perf_counter() + 2.0 * self.wake_margin_s
        clock = self.clock
        slot = self.next_start
        while clock() < slot and time.perf_counter() < give_up:
            pass

    def start_tick(self) -> None:
        """A tick starts now (its wall and CPU time are measured from here)."""
        self._started = self.clock()
        self._cpu_started = time.thread_time()

    def finish_tick(self, stats: TickStatistics, period: float) -> None:
        """Count the tick started last in ``stats`` against its deadline (its slot +
        ``period`` [s]), and move the grid to the next slot (after a stall: the tick's
        start + ``period``)."""
        finished = self.clock()
        started = self._started
        deadline = self.next_start + period
        stats.record(finished - started, finished - deadline,
                     time.thread_time() - self._cpu_started)
        behind = started - self.next_start
        if behind > RESYNC_PERIODS * period:
            # a stall: the slots it swallowed are skipped, the grid restarts here
            stats.skipped_periods += math.floor(behind / period)
            self.next_start = started + period
        else:
            self.next_start = deadline

    def time_left(self) -> float:
        """The time [s] until the control thread must wait for its next slot (the slot
        less the wake margin)."""
        return self.next_start - self.wake_margin_s - self.clock()

    def idle_wait(self, needed_s: float, tick_mean_s: float) -> float:
        """How long [s] another thread should sleep before doing ``needed_s`` of
        GIL-holding work, so that the work falls in the control thread's sleep (0: now).

        The window before the next slot ``t_slot`` is ``t_slot − now``; when it is shorter
        than ``needed_s`` (or the tick is under way) the answer is the rest of that window
        plus the mean tick time ``tick_mean_s`` plus :data:`IDLE_GUARD_S`, after which the
        caller asks again. Safe from any thread (reads two floats)."""
        window = self.next_start - self.clock()
        if window >= needed_s:
            return 0.0
        return max(window, 0.0) + tick_mean_s + IDLE_GUARD_S


def sleep_until_idle(idle_wait: Callable[[float], float], needed_s: float,
                     limit_s: float) -> None:
    """Sleep (without the GIL) until ``idle_wait(needed_s)`` (:meth:`TickPacer.idle_wait`
    as the runner answers it) says ``needed_s`` [s] of work fits before the next tick, or
    ``limit_s`` [s] has passed; for threads, not coroutines."""
    waited = 0.0
    while waited < limit_s and (delay := idle_wait(needed_s)) > 0.0:
        delay = min(delay, limit_s - waited)
        time.sleep(delay)
        waited += delay
