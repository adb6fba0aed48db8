"""What the runner publishes: run state, tick statistics, events and the live frame.

These are plain, immutable values (or copied at publication), so that readers in other
threads (REST handlers, WebSocket clients, the 3D view) never see the control thread's
working copies.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from studio.snapshot import EngineSnapshot


class RunState(enum.StrEnum):
    """The life cycle of a session's runner."""

    IDLE = "idle"  #: loaded or stopped; ``start`` runs it
    RUNNING = "running"  #: ticking in real time
    PAUSED = "paused"  #: halted mid-run (or after a single step); ``start`` resumes
    ERROR = "error"  #: a tick raised; the robots stand still until ``reset``


@dataclass(frozen=True, slots=True)
class ErrorInfo:
    """Why a session is in the ``error`` state."""

    message: str
    tick: int
    time: float
    kind: str

    @classmethod
    def of(cls, error: BaseException, tick: int, time: float) -> ErrorInfo:
        """The error state ``error`` left after ``tick`` ticks, at simulated ``time`` [s]."""
        kind = type(error).__name__
        return cls(message=str(error) or kind, tick=tick, time=time, kind=kind)


@dataclass(frozen=True, slots=True)
class EventRecord:
    """An event sent to the session (to the skills once they exist).

    Attributes:
        seq: number of the event in the session (1, 2, ...), to deduplicate in streams.
        name: the event's name (``e_start``).
        time: simulated time [s] at which the runner took it.
        tick: ticks done when the runner took it.
        wall_time: UNIX time [s] at which the runner took it.
        source: who sent it (``api``, ``viewer``, ``skills``).
    """

    seq: int
    name: str
    time: float
    tick: int
    wall_time: float
    source: str = "api"


@dataclass(slots=True)
class TickStatistics:
    """Deadline statistics of the real-time runner since the session was loaded or reset.

    A tick is *late* when it finishes after its deadline (its start slot plus one period);
    ``worst_lateness_s`` is the largest such overshoot. When the runner falls more than a
    few periods behind (the machine stalled) it skips the lost slots instead of ticking in
    a burst, and counts them in ``skipped_periods`` (the tick after the stall counts as late
    by the whole stall).
    """

    ticks: int = 0
    late_ticks: int = 0
    worst_lateness_s: float = 0.0
    skipped_periods: int = 0
    tick_time_sum_s: float = 0.0
    tick_time_max_s: float = 0.0
    #: CPU time of the ticks [s] (the control thread's): their wall time less this is
    #: what they waited (for the GIL, or for a CPU)
    tick_cpu_sum_s: float = 0.0
    #: publications and their wall time [s] in the control thread (snapshot, listeners)
    publications: int = 0
    publish_time_sum_s: float = 0.0

    def record_publication(self, seconds: float) -> None:
        """Count one publication that took ``seconds`` in the control thread."""
        self.publications += 1
        self.publish_time_sum_s += seconds

    @property
    def publish_time_mean_s(self) -> float:
        """Mean wall time of a publication in the control thread [s]."""
        return self.publish_time_sum_s / self.publications if self.publications else 0.0

    def record(self, tick_time_s: float, lateness_s: float, cpu_time_s: float = 0.0) -> None:
        """Count one tick that took ``tick_time_s`` (``cpu_time_s`` of it on a CPU) and
        finished ``lateness_s`` after its deadline (negative: early)."""
        self.ticks += 1
        self.tick_time_sum_s += tick_time_s
        self.tick_cpu_sum_s += cpu_time_s
        if tick_time_s > self.tick_time_max_s:
            self.tick_time_max_s = tick_time_s
        if lateness_s > 0.0:
            self.late_ticks += 1
            if lateness_s > self.worst_lateness_s:
                self.worst_lateness_s = lateness_s

    @property
    def late_fraction(self) -> float:
        """Late ticks over ticks (0 when none ran)."""
        return self.late_ticks / self.ticks if self.ticks else 0.0

    @property
    def missed_fraction(self) -> float:
        """Deadlines missed (late ticks plus skipped slots) over deadlines due."""
        due = self.ticks + self.skipped_periods
        return (self.late_ticks + self.skipped_periods) / due if due else 0.0

    @property
    def tick_time_mean_s(self) -> float:
        """Mean compute time of a tick [s]."""
        return self.tick_time_sum_s / self.ticks if self.ticks else 0.0

    @property
    def tick_cpu_mean_s(self) -> float:
        """Mean CPU time of a tick [s] (the control thread's own work)."""
        return self.tick_cpu_sum_s / self.ticks if self.ticks else 0.0

    def copy(self) -> TickStatistics:
        """An independent copy (for publication)."""
        return TickStatistics(
            self.ticks,
            self.late_ticks,
            self.worst_lateness_s,
            self.skipped_periods,
            self.tick_time_sum_s,
            self.tick_time_max_s,
            self.tick_cpu_sum_s,
            self.publications,
            self.publish_time_sum_s,
        )


@dataclass(frozen=True, slots=True)
class LiveFrame:
    """Everything a live client sees at one instant; published by the runner.

    Attributes:
        seq: increases with every publication.
        wall_time: UNIX time [s] of the publication (stream latency = receipt − this).
        state: the runner's state.
        error: the fault, in the ``error`` state.
        rate_hz: the control rate.
        stats: deadline statistics.
        snapshot: the engine's state.
        events: the most recent events, oldest first.
        fsm_states: active FSM states (empty until the skills engine plugs in).
        scene_version: increases whenever the scene's structure or a pose was edited.
    """

    seq: int
    wall_time: float
    state: RunState
    error: ErrorInfo | None
    rate_hz: float
    stats: TickStatistics
    snapshot: EngineSnapshot
    events: tuple[EventRecord, ...]
    fsm_states: tuple[str, ...]
    scene_version: int
