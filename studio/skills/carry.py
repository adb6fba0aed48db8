"""Carry a running supervisor's state across a rebuild of the application.

A structural edit (a rename, a Configure of a gain) rebuilds the application and with it
a new :class:`~studio.skills.levels.Supervisor` from the same skill files. Without this
module the new supervisor would start from ``Idle`` and a running skill would jump back to
its initial state. When the skill files are unchanged the two supervisors have the same
machines (same states, transitions and monitors, in the same order), so the run-time state
maps one to one by *names*:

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
controllers, which the session carries itself. Restoring into a supervisor whose machines
differ raises :class:`~studio.skills.errors.SkillError` (the caller then starts afresh).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from studio.skills.errors import SkillError
from studio.skills.fsm import MachineRun, State, TraceEntry
from studio.skills.levels import EventRecord, Supervisor

__all__ = ["MachineSnapshot", "MonitorSnapshot", "SupervisorSnapshot", "restore", "snapshot"]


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


def _machine_snapshot(run: MachineRun) -> MachineSnapshot:
    chain = run.chain
    return MachineSnapshot(
        name=run.machine.name,
        started=run.started,
        active=tuple(s.name for s in chain[1:]),
        entered_at=tuple(run.entered_at[id(s)] for s in chain),
        memory=tuple(frozenset(run.memory[id(s)]) for s in chain),
        visit=tuple(run.visit[id(s)] for s in chain),
        visits=run._visits,
    )


def snapshot(
    supervisor: Supervisor, renames: Mapping[str, str] | None = None
) -> SupervisorSnapshot:
    """The run state of ``supervisor`` (see the module docstring for what it holds);
    ``renames`` (old → new) renames the CCs of its running ramps (a renamed CC whose
    references in the skills were renamed with it)."""
    names = dict(renames or {})
    queued = [
        QueuedSnapshot(q.name, None if q.target is None else q.target.machine.name, q.priority)
        for q in (*supervisor._priority, *supervisor._queue)
    ]
    return SupervisorSnapshot(
        started=supervisor._started,
        now=supervisor.now,
        machines=tuple(_machine_snapshot(run) for run in supervisor.runs),
        monitors=tuple(
            MonitorSnapshot(
                armed.run.machine.name,
                armed.state.monitor.name,
                armed.state.true_since,
                armed.state.fired,
                armed.visit,
            )
            for armed in supervisor._monitors
        ),
        ramps=tuple(
            RampSnapshot(names.get(task, task), r.start_time, r.duration, r.start, r.goal)
            for task, r in supervisor.executor.ramps.items()
        ),
        queued=tuple(queued),
        trace=tuple(supervisor.trace),
        events=tuple(supervisor.events),
    )


def _chain(run: MachineRun, saved: MachineSnapshot) -> list[State]:
    """The states of ``run``'s machine that ``saved`` names active, root first."""
    if not saved.started:
        return []
    machine = run.machine
    chain: list[State] = [machine.root]
    for name in saved.active:
        state = machine.states.get(name)
        if state is None or state.parent is not chain[-1]:
            raise SkillError(f"machine {machine.name!r} has no state {name!r} under "
                             f"{chain[-1].name!r}: the skills changed")
        chain.append(state)
    return chain


def _restore_machine(run: MachineRun, saved: MachineSnapshot, chain: list[State]) -> None:
    run._timed = None
    run._visits = saved.visits
    run.started = saved.started
    run.chain = chain
    run.entered_at = {id(s): t for s, t in zip(chain, saved.entered_at, strict=True)}
    run.memory = {id(s): set(m) for s, m in zip(chain, saved.memory, strict=True)}
    run.visit = {id(s): v for s, v in zip(chain, saved.visit, strict=True)}


def restore(supervisor: Supervisor, saved: SupervisorSnapshot) -> None:
    """Make the fresh ``supervisor`` (built from the same skill files as the snapshot's)
    continue the snapshot's run; raises :class:`SkillError` when its machines differ."""
    from studio.skills.actions import _Ramp
    from studio.skills.levels import _Queued

    if [run.machine.name for run in supervisor.runs] != [m.name for m in saved.machines]:
        raise SkillError("the skills' machines changed: their run cannot be carried over")
    if [(a.run.machine.name, a.state.monitor.name) for a in supervisor._monitors] != [
        (m.machine, m.name) for m in saved.monitors
    ]:
        raise SkillError("the skills' monitors changed: their run cannot be carried over")
    chains = [_chain(run, m) for run, m in zip(supervisor.runs, saved.machines, strict=True)]
    for run, machine, chain in zip(supervisor.runs, saved.machines, chains, strict=True):
        _restore_machine(run, machine, chain)
    for armed, monitor in zip(supervisor._monitors, saved.monitors, strict=True):
        armed.state.true_since = monitor.true_since
        armed.state.fired = monitor.fired
        armed.visit = monitor.visit
    supervisor.executor.ramps = {
        r.task: _Ramp(r.start_time, r.duration, r.start, r.goal) for r in saved.ramps
    }
    by_name = {run.machine.name: run for run in supervisor.runs}
    supervisor._priority.clear()
    supervisor._queue.clear()
    for q in saved.queued:
        queued = _Queued(q.name, None if q.target is None else by_name[q.target], q.priority)
        (supervisor._priority if q.priority else supervisor._queue).append(queued)
    supervisor._started = saved.started
    supervisor.now = saved.now
    supervisor.trace[:] = saved.trace
    supervisor.events[:] = saved.events
