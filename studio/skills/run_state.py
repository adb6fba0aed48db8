"""The run state of a supervisor, as plain data (:meth:`Supervisor.snapshot`,
:meth:`Supervisor.restore`).

A supervisor loaded again from skill files whose machines are the same (a rename of a CC
or VKC the skills name loads them from the renamed texts; the skill editor saved files
that did not change) continues the old one's run instead of starting from ``Idle``. The
two have the same machines (same states, transitions and monitors, in the same order), so
the run-time state maps one to one by *names*:

* per machine (``application``, ``itasc``, each task FSM): whether it started, its active
  state configuration (root → innermost), each active state's entry time ``t_entry`` [s]
  (so ``after`` transitions and ``time_in_state`` go on counting ``t − t_entry``), its
  event memory (the events seen since entry, for ``when_all``) and its visit serials (a
  monitor re-arms when its scope's visit changes);
* each monitor: since when its condition holds (``true_since`` [s]) and whether it fired in
  the current visit of its scope;
* each running ``Wy_global`` ramp: ``(t0, T, w0, w1)`` so that
  ``Wy_global(t) = w0 + (w1 − w0)·(t − t0)/T`` continues exactly;
* the supervisor's clock ``now``, its started flag, events queued but not yet handled, and
  the trace and event log (the run's history, for reports and the studio's timeline).

Nothing else is carried: actions and guards are code of the new machines, and what the
actions did to the application (weights, generators, gains) lives in the constraint-
controllers, which an edit keeps. Restoring into a supervisor whose machines differ raises
:class:`~studio.skills.errors.SkillError` (the caller then starts afresh).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = [
    "EventRecord",
    "MachineSnapshot",
    "MonitorSnapshot",
    "QueuedSnapshot",
    "RampSnapshot",
    "SupervisorSnapshot",
    "TraceEntry",
]


@dataclass(frozen=True, slots=True)
class TraceEntry:
    """One state change of one FSM."""

    time: float
    level: str
    machine: str
    trigger: str
    source: str | None
    target: str
    exited: tuple[str, ...]
    entered: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "time": self.time,
            "level": self.level,
            "machine": self.machine,
            "trigger": self.trigger,
            "source": self.source,
            "target": self.target,
            "exited": list(self.exited),
            "entered": list(self.entered),
        }


@dataclass(frozen=True, slots=True)
class EventRecord:
    """One raised event: when, what, and who raised it (``user``, ``monitor:<name>``,
    ``<machine>:<state>``, ``supervisor``); ``target`` is set for machine-local events."""

    time: float
    name: str
    source: str
    target: str | None = None

    def to_dict(self) -> dict[str, Any]:
        record: dict[str, Any] = {"time": self.time, "name": self.name, "source": self.source}
        if self.target is not None:
            record["target"] = self.target
        return record


@dataclass(frozen=True, slots=True)
class MachineSnapshot:
    """One machine's run state; the tuples run from the root (index 0) to the innermost
    active state, ``active`` names the states below the root."""

    name: str
    started: bool
    active: tuple[str, ...]
    entered_at: tuple[float, ...]
    memory: tuple[frozenset[str], ...]
    visit: tuple[int, ...]
    visits: int


@dataclass(frozen=True, slots=True)
class MonitorSnapshot:
    """One armed monitor: ``true_since`` [s] (None: its condition is false), ``fired`` in
    the current visit of its scope, ``visit`` the serial of that visit (None: disarmed)."""

    machine: str
    name: str
    true_since: float | None
    fired: bool
    visit: int | None


@dataclass(frozen=True, slots=True)
class RampSnapshot:
    """A running ``Wy_global`` ramp of ``task``: from ``start`` at ``start_time`` [s] to
    ``goal`` over ``duration`` [s]."""

    task: str
    start_time: float
    duration: float
    start: float
    goal: float


@dataclass(frozen=True, slots=True)
class QueuedSnapshot:
    """An event raised but not yet handled (``target``: machine-local, e.g. ``e_done``)."""

    name: str
    target: str | None
    priority: bool


@dataclass(frozen=True, slots=True)
class SupervisorSnapshot:
    """Everything of a supervisor's run that a rebuilt one continues from."""

    started: bool
    now: float
    machines: tuple[MachineSnapshot, ...]
    monitors: tuple[MonitorSnapshot, ...]
    ramps: tuple[RampSnapshot, ...]
    queued: tuple[QueuedSnapshot, ...]
    trace: tuple[TraceEntry, ...]
    events: tuple[EventRecord, ...]
