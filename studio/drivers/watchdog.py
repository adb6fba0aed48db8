"""The watchdog of a driver: it counts the robot's servo ticks that found no new command.

The loop feeds the watchdog with every command (:meth:`Watchdog.feed`); the robot's servo
clock calls :meth:`Watchdog.servo_tick` once per servo period. A servo tick that finds a
command written since the previous one resets the count; one that finds none adds one
missed tick. At ``limit`` missed ticks in a row the watchdog trips (once, until
:meth:`Watchdog.reset`): the driver then stops the robot and faults. Counting the robot's
own ticks, not wall-clock time, makes "within the configured ticks" exact whatever the
load of the machine.

A simulated (lockstep) driver has one servo tick per :meth:`~RobotDriver.advance`; a
hardware driver calls ``servo_tick`` from its own clock, e.g. a :class:`ServoThread`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable


class Watchdog:
    """Missed servo ticks in a row, tripping at ``limit``.

    Attributes:
        limit: missed ticks in a row that trip it (≥ 1).
        missed: missed ticks in a row so far.
        tripped: whether it tripped (latched until :meth:`reset`).
    """

    def __init__(self, limit: int) -> None:
        if limit < 1:
            raise ValueError(f"the watchdog needs a limit of at least 1 tick, got {limit}")
        self.limit = int(limit)
        self.missed = 0
        self.tripped = False
        self._fed = True

    def feed(self) -> None:
        """A new command arrived."""
        self._fed = True

    def servo_tick(self) -> bool:
        """One servo tick; True exactly when this tick trips the watchdog."""
        if self._fed:
            self._fed = False
            self.missed = 0
            return False
        self.missed += 1
        if self.missed >= self.limit and not self.tripped:
            self.tripped = True
            return True
        return False

    def feed_and_tick(self) -> None:
        """A command, then one servo tick (a lockstep robot's tick): the same as
        :meth:`feed` followed by :meth:`servo_tick`, which then never trips."""
        self._fed = False
        self.missed = 0

    def reset(self) -> None:
        """Start counting afresh (on start)."""
        self.missed = 0
        self.tripped = False
        self._fed = True


class ServoThread:
    """Calls ``tick(t)`` every ``period_s`` of wall-clock time in a daemon thread (a
    hardware driver's servo clock, for its watchdog and its state polling).

    ``t`` is seconds since :meth:`start` on ``clock``. Ticks that the thread itself
    could not keep (a loaded machine) are skipped, not caught up.
    """

    def __init__(self, tick: Callable[[float], None], period_s: float,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if not period_s > 0:
            raise ValueError(f"the servo period must be > 0 s, got {period_s}")
        self.tick = tick
        self.period_s = float(period_s)
        self.clock = clock
        self.ticks = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Start ticking (no-op when running)."""
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="itasc-servo", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 1.0) -> None:
        """Stop ticking and wait for the thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None

    def _run(self) -> None:
        start = self.clock()
        next_tick = start + self.period_s
        while not self._stop.wait(max(0.0, next_tick - self.clock())):
            now = self.clock()
            self.ticks += 1
            self.tick(now - start)
            next_tick += self.period_s
            if next_tick < now:  # behind: skip the lost slots
                next_tick = now + self.period_s
