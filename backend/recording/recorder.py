"""The recorder of a session's runs, and the replay cursor.

The runner hands every published frame to :meth:`Recorder.on_publish` (in the control
thread: a comparison and, every :data:`RECORD_PERIOD_S` of simulated time, one append to a
ring buffer). The buffer keeps the last :data:`RECORDING_FRAMES` frames (at 25 Hz of
simulated time: the last 4 minutes of a run, about 8 kB per frame for two Panda arms, so
at most ~60 MB); older frames are dropped. A reset (simulated time going back) starts a new
recording. Frames are immutable copies (:class:`backend.state.LiveFrame`), so recording
copies nothing.

While a cursor is set (:meth:`Recorder.scrub`), the 3D view shows the recorded frame at the
cursor instead of the live one; the studio's timeline reads the same frame's values
(:meth:`Recorder.sample`). Breakpoints on FSM states (entered) and events (taken) pause the
run at the first publication that shows them.
"""

from __future__ import annotations

import bisect
import collections
import threading
import weakref
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from backend.record_period import RECORD_PERIOD_S, recording_bucket
from backend.recording.format import (
    RECORDING_FORMAT,
    RECORDING_VERSION,
    event_from_dict,
    event_to_dict,
    frame_from_dict,
    frame_to_dict,
    task_to_dict,
)
from backend.session import Session
from backend.state import EventRecord, LiveFrame, RunState

#: Frames kept (the ring buffer's cap): 6000 × 0.04 s = 4 minutes of simulated time.
RECORDING_FRAMES = 6000
#: Events kept with a recording.
RECORDING_EVENTS = 2000
#: Points of a replayed trail: one every this much simulated time [s].
TRAIL_PERIOD_S = 0.2


@dataclass(frozen=True)
class Breakpoints:
    """What pauses a run: FSM states entered (``fsm:State`` as the frames name them, or
    ``State`` in any FSM), events taken (by name)."""

    states: frozenset[str] = frozenset()
    events: frozenset[str] = frozenset()

    def has_state(self, qualified: str) -> bool:
        """Whether entering ``qualified`` (``fsm:State``) is a breakpoint."""
        return qualified in self.states or qualified.split(":", 1)[-1] in self.states


@dataclass
class BreakpointHit:
    """The last breakpoint that paused the run."""

    kind: str
    name: str
    t: float


@dataclass
class _Source:
    """A recording: frames (oldest first) and events."""

    frames: list[LiveFrame] = field(default_factory=list)
    events: list[EventRecord] = field(default_factory=list)
    project: str = ""
    rate_hz: float = 0.0

    def times(self) -> list[float]:
        return [f.snapshot.time for f in self.frames]


class Recorder:
    """Records a session's runs (see the module's docstring).

    Args:
        session: the session (its runner's publications are recorded from now on).
    """

    def __init__(self, session: Session) -> None:
        self.session = session
        self._frames: collections.deque[LiveFrame] = collections.deque(maxlen=RECORDING_FRAMES)
        self._events: collections.deque[EventRecord] = collections.deque(
            maxlen=RECORDING_EVENTS)
        self._bucket = -1
        self._last_time = -1.0
        self._last_event = 0
        self._last_states: tuple[str, ...] = ()
        self._lock = threading.Lock()
        self._cursor: float | None = None
        self._imported: _Source | None = None
        self._shown: tuple[Any, LiveFrame] | None = None
        self.breakpoints = Breakpoints()
        self.last_hit: BreakpointHit | None = None

    # --------------------------------------------------------- control thread (hot-ish)
    def on_publish(self, frame: LiveFrame) -> None:
        """Record ``frame`` when a new recording period began; check the breakpoints."""
        snapshot = frame.snapshot
        if snapshot.time < self._last_time:  # a reset: a new recording
            self._frames.clear()
            self._events.clear()
            self._bucket = -1
        self._last_time = snapshot.time
        bucket = recording_bucket(snapshot.steps, frame.rate_hz)
        if bucket != self._bucket:
            self._bucket = bucket
            self._frames.append(frame)
        new_events = [e for e in frame.events if e.seq > self._last_event]
        if new_events:
            self._last_event = new_events[-1].seq
            self._events.extend(new_events)
        entered = [s for s in frame.fsm_states if s not in self._last_states]
        self._last_states = frame.fsm_states
        if frame.state is RunState.RUNNING and (entered or new_events):
            self._check_breakpoints(snapshot.time, entered, new_events)

    def _check_breakpoints(
        self, t: float, entered: list[str], events: list[EventRecord]
    ) -> None:
        points = self.breakpoints
        hit = next((BreakpointHit("state", s, t) for s in entered if points.has_state(s)),
                   None)
        if hit is None:
            hit = next((BreakpointHit("event", e.name, t) for e in events
                        if e.name in points.events), None)
        if hit is not None:
            self.last_hit = hit
            self.session.submit(f"breakpoint: {hit.kind} {hit.name}", lambda r: r.pause())

    # ------------------------------------------------------------------ the recording
    def source(self) -> _Source:
        """What the timeline shows: an imported recording, else the live one."""
        if self._imported is not None:
            return self._imported
        return _Source(list(self._frames), list(self._events),
                       self.session.spec.name, self.session.frame.rate_hz)

    @property
    def imported(self) -> bool:
        return self._imported is not None

    def frame_at(self, t: float, source: _Source | None = None) -> LiveFrame | None:
        """The recorded frame at ``t`` [s]: the first one at or after it, i.e. what the
        live view showed from ``t`` on (the last one after the recording's end); None
        without frames. Frames are recorded at the first publication of each
        :data:`RECORD_PERIOD_S`, so this is the live frame of the first publication at or
        after ``t`` when ``t`` is a multiple of the period."""
        source = source or self.source()
        if not source.frames:
            return None
        index = bisect.bisect_left(source.times(), t - 1e-9)
        return source.frames[min(index, len(source.frames) - 1)]

    # ------------------------------------------------------------------------ replay
    @property
    def replaying(self) -> bool:
        return self._cursor is not None

    @property
    def cursor(self) -> float | None:
        return self._cursor

    def scrub(self, t: float | None) -> LiveFrame | None:
        """Show the recording at ``t`` [s] (None: back to live); the frame shown."""
        with self._lock:
            self._cursor = t
            self._shown = None
        return None if t is None else self.shown_frame()

    def shown_frame(self) -> LiveFrame | None:
        """The frame the 3D view shows while replaying (None: live)."""
        with self._lock:
            cursor, imported = self._cursor, self._imported
            if cursor is None:
                return None
            key = (cursor, id(imported))
            if self._shown is not None and self._shown[0] == key:
                return self._shown[1]
        frame = self.frame_at(cursor)
        if frame is not None:
            with self._lock:
                self._shown = (key, frame)
        return frame

    def trail_snapshots(self, t: float) -> list[Any]:
        """Snapshots up to ``t``, one every :data:`TRAIL_PERIOD_S` (a replayed trail)."""
        result: list[Any] = []
        last = -np.inf
        for frame in self.source().frames:
            time = frame.snapshot.time
            if time > t + 1e-9:
                break
            if time - last >= TRAIL_PERIOD_S - 1e-9:
                result.append(frame.snapshot)
                last = time
        return result

    # ------------------------------------------------------------------- read & export
    def summary(self) -> dict[str, Any]:
        """The recording's extent and the replay's state."""
        source = self.source()
        times = source.times()
        hit = self.last_hit
        return {
            "frames": len(times), "cap": RECORDING_FRAMES, "period_s": RECORD_PERIOD_S,
            "t_start": times[0] if times else None, "t_end": times[-1] if times else None,
            "imported": self.imported, "project": source.project,
            "replaying": self.replaying, "cursor": self._cursor,
            "breakpoints": {"states": sorted(self.breakpoints.states),
                            "events": sorted(self.breakpoints.events)},
            "last_hit": None if hit is None else {"kind": hit.kind, "name": hit.name, "t": hit.t},
        }

    def sample(self, t: float) -> dict[str, Any] | None:
        """What the recording shows at ``t``: time, run and FSM states, q, every CC's
        outputs, and the events taken up to then (the last 20)."""
        source = self.source()
        frame = self.frame_at(t, source)
        if frame is None:
            return None
        s = frame.snapshot
        events = [event_to_dict(e) for e in source.events if e.time <= s.time + 1e-9][-20:]
        return {"t": s.time, "steps": s.steps, "state": str(frame.state),
                "fsm": list(frame.fsm_states), "q": s.q.tolist(),
                "tasks": [task_to_dict(task) for task in s.tasks], "events": events}

    def series(self, task: str, every: int = 1) -> dict[str, Any]:
        """A CC's recorded ``y`` and ``yd`` over time (every ``every``-th frame)."""
        t: list[float] = []
        y: list[list[float]] = []
        yd: list[list[float]] = []
        outputs: list[str] = []
        for frame in self.source().frames[::max(1, every)]:
            found = next((x for x in frame.snapshot.tasks if x.name == task), None)
            if found is None:
                continue
            outputs = list(found.outputs)
            t.append(frame.snapshot.time)
            y.append(found.y.tolist())
            yd.append(found.yd.tolist())
        return {"task": task, "outputs": outputs, "t": t, "y": y, "yd": yd}

    def export(self) -> dict[str, Any]:
        """The recording as a JSON document (see :mod:`backend.recording.format`)."""
        source = self.source()
        return {
            "format": RECORDING_FORMAT, "version": RECORDING_VERSION,
            "project": source.project, "rate_hz": source.rate_hz,
            "frames": [frame_to_dict(f) for f in source.frames],
            "events": [event_to_dict(e) for e in source.events],
        }

    def open(self, document: dict[str, Any]) -> int:
        """Re-open an exported recording (the timeline then shows it); frames read.

        Raises:
            ValueError: not a recording of this format.
        """
        if (not isinstance(document, dict) or document.get("format") != RECORDING_FORMAT
                or document.get("version") != 1):
            raise ValueError(f"not an {RECORDING_FORMAT} document of version 1")
        try:
            rate = float(document["rate_hz"])
            frames = [frame_from_dict(f, rate) for f in document["frames"]]
            events = [event_from_dict(e) for e in document.get("events", [])]
        except (KeyError, TypeError, ValueError, AttributeError, ArithmeticError) as error:
            raise ValueError(f"the recording cannot be read: {error!r:.200}") from error
        with self._lock:
            self._imported = _Source(frames, events, str(document.get("project", "")), rate)
            self._shown = None
        return len(frames)

    def close_imported(self) -> None:
        """Back to the live recording."""
        with self._lock:
            self._imported = None
            self._shown = None


_RECORDERS: weakref.WeakKeyDictionary[Session, Recorder] = weakref.WeakKeyDictionary()
_RECORDERS_LOCK = threading.Lock()


def recorder_for(session: Session) -> Recorder:
    """The recorder of ``session`` (created, and subscribed to its runner, on first use)."""
    with _RECORDERS_LOCK:
        recorder = _RECORDERS.get(session)
        if recorder is None:
            recorder = _RECORDERS[session] = Recorder(session)
            session.runner.publish_listeners.append(recorder.on_publish)
        return recorder
