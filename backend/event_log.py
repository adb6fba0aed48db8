"""The runner's event log: the events sent to a session, numbered, the newest kept."""

from __future__ import annotations

import collections
import time

from backend.state import EventRecord

__all__ = ["EVENTS_PER_FRAME", "EVENT_LOG_SIZE", "EventLog"]

#: Events kept in the log.
EVENT_LOG_SIZE = 500
#: Events carried in every live frame.
EVENTS_PER_FRAME = 20


class EventLog:
    """The last :data:`EVENT_LOG_SIZE` events, written by the control thread only.

    Readers in other threads take :attr:`records` (an immutable copy, replaced on every
    event) or :attr:`tail` (the last :data:`EVENTS_PER_FRAME`, carried in each frame)."""

    def __init__(self) -> None:
        self._events: collections.deque[EventRecord] = collections.deque(
            maxlen=EVENT_LOG_SIZE)
        self._seq = 0
        #: every event kept, oldest first
        self.records: tuple[EventRecord, ...] = ()
        #: the newest :data:`EVENTS_PER_FRAME` events
        self.tail: tuple[EventRecord, ...] = ()

    def add(self, name: str, sim_time: float, tick: int, source: str) -> EventRecord:
        """Log the event ``name`` from ``source`` taken at simulated time ``sim_time`` [s]
        after ``tick`` ticks; its record (numbered 1, 2, …)."""
        self._seq += 1
        record = EventRecord(self._seq, name, sim_time, tick, time.time(), source)
        self._events.append(record)
        self.records = tuple(self._events)
        self.tail = self.records[-EVENTS_PER_FRAME:]
        return record
