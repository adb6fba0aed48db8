"""The :class:`Supervisor`: it owns the three levels (:mod:`studio.skills.lifecycle`), queues
and delivers events, runs monitors and ramps, once per control tick."""

from __future__ import annotations

import copy
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from studio.skills.actions import (
    Action,
    ActionExecutor,
    Ramp,
    Send,
)
from studio.skills.context import SkillContext
from studio.skills.errors import Issue, SkillError, SkillFileError
from studio.skills.fsm import DONE, EMERGENCY, StateMachine
from studio.skills.fsm_run import MachineRun
from studio.skills.monitors import MonitorState

if TYPE_CHECKING:
    pass

from studio.skills.lifecycle import CancelRamps, application_fsm, itasc_fsm, task_fsm
from studio.skills.names import SkillNames, check_skills, name_issues
from studio.skills.run_state import (
    EventRecord,
    MonitorSnapshot,
    QueuedSnapshot,
    RampSnapshot,
    SupervisorSnapshot,
    TraceEntry,
)

#: Most events delivered per step before the supervisor gives up (an event loop).
MAX_EVENTS_PER_STEP = 10_000

__all__ = ["MAX_EVENTS_PER_STEP", "EventRecord", "Supervisor"]


@dataclass(slots=True)
class _Queued:
    name: str
    target: MachineRun | None
    priority: bool


@dataclass
class _Armed:
    run: MachineRun
    state: MonitorState
    visit: int | None = None


@dataclass
class Supervisor:
    """Owns the three levels and runs them; call :meth:`step` once per control tick.

    Args:
        context: what the FSMs act on (:class:`~studio.skills.context.ApplicationContext`).
        composite: the composite-task FSM (sub-states of the iTaSC ``Running`` state).
        tasks: the task running FSMs (sub-states of their task FSM's ``Running`` state).
        names: check tasks and signals against these names.

    The given FSMs are copied; invalid skills raise :class:`SkillFileError` listing all
    problems.
    """

    context: SkillContext
    composite: StateMachine | None = None
    tasks: Sequence[StateMachine] = ()
    names: SkillNames | None = None
    trace: list[TraceEntry] = field(default_factory=list, init=False)
    events: list[EventRecord] = field(default_factory=list, init=False)

    def __post_init__(self) -> None:
        issues = check_skills(self.composite, self.tasks, self.names)
        if issues:
            raise SkillFileError(issues)
        composite = copy.deepcopy(self.composite)
        tasks = [copy.deepcopy(t) for t in self.tasks]
        self.now = self.context.time()
        self.executor = ActionExecutor(self.context, self._raise_global)
        self.machines: dict[str, StateMachine] = {
            "application": application_fsm(),
            "itasc": itasc_fsm([t.name for t in tasks], composite),
        }
        for task in tasks:
            self.machines[task.name] = task_fsm(task)
        self.runs: list[MachineRun] = []
        for name, machine in self.machines.items():
            level = name if name in ("application", "itasc") else "task"
            self.runs.append(self._make_run(machine, level))
        self._by_name = {run.machine.name: run for run in self.runs}
        self._queue: deque[_Queued] = deque()
        self._priority: deque[_Queued] = deque()
        self._monitors = [
            _Armed(run, MonitorState(m)) for run in self.runs for m in run.machine.monitors
        ]
        self._started = False

    def _make_run(self, machine: StateMachine, level: str) -> MachineRun:
        holder: list[MachineRun] = []

        def raise_local(name: str, source: str) -> None:
            self._raise(name, source, holder[0])

        def run_action(action: Action, now: float, source: str) -> None:
            if isinstance(action, Send) and action.event == DONE:
                raise_local(DONE, source)
            elif isinstance(action, CancelRamps):
                self.executor.ramps.clear()
            else:
                self.executor.run(action, now, source)

        run = MachineRun(
            machine,
            level,
            run_action=run_action,
            signal=self.context.signal,
            raise_local=raise_local,
            record=self.trace.append,
        )
        holder.append(run)
        return run

    # events ---------------------------------------------------------------------------------
    def _raise_global(self, name: str, source: str) -> None:
        self._raise(name, source, None)

    def _raise(
        self, name: str, source: str, target: MachineRun | None, time: float | None = None
    ) -> None:
        if name == DONE and target is None:
            raise SkillError(f"{source}: e_done can only be raised inside an FSM")
        when = self.now if time is None else time
        self.events.append(
            EventRecord(when, name, source, None if target is None else target.machine.name)
        )
        priority = any(name in run.machine.priority_events for run in self.runs)
        queued = _Queued(name, target, priority)
        (self._priority if priority else self._queue).append(queued)

    def send(self, event: str, source: str = "user") -> None:
        """Queue ``event`` for all FSMs (logged at ``context.time()``); it is handled at the
        next :meth:`step` (or lifecycle call)."""
        if event == DONE:
            raise SkillError("e_done is local to an FSM and cannot be sent from outside")
        self._raise(event, source, None, self.context.time())

    def _ensure_started(self) -> None:
        if not self._started:
            self._started = True
            for run in self.runs:
                run.start(self.now)

    def _process(self, now: float) -> None:
        """Handle queued events and time events until nothing more happens (see docs)."""
        delivered = 0
        while True:
            while self._priority or self._queue:
                queued = self._priority.popleft() if self._priority else self._queue.popleft()
                targets = self.runs if queued.target is None else [queued.target]
                for run in targets:
                    run.handle(queued.name, now, priority=queued.priority)
                delivered += 1
                if delivered > MAX_EVENTS_PER_STEP:
                    raise SkillError(
                        f"more than {MAX_EVENTS_PER_STEP} events in one step: an event loop? "
                        f"(last: {queued.name!r})"
                    )
            fired = False
            for run in self.runs:
                if run.time_step(now):
                    fired = True
                    break
            if not fired:
                return
            delivered += 1
            if delivered > MAX_EVENTS_PER_STEP:
                raise SkillError("time transitions fire without end in one step")

    def _lifecycle(self, event: str, expected: str) -> None:
        self.now = self.context.time()
        self._ensure_started()
        self._raise(event, "supervisor", None)
        self._process(self.now)
        state = self._by_name["application"].active
        if state != [expected]:
            raise SkillError(
                f"{event}: the application FSM is in {'/'.join(state)}, not {expected} "
                f"(active states: {self.active_states()})"
            )

    def configure(self) -> None:
        """Send ``e_configure``: every level configures (application FSM → Configured)."""
        self._lifecycle("e_configure", "Configured")

    def start(self) -> None:
        """Send ``e_start``: every level starts and runs (application FSM → Running)."""
        self._lifecycle("e_start", "Running")

    def stop(self) -> None:
        """Send ``e_stop``: every level stops (application FSM → Stopped)."""
        self._lifecycle("e_stop", "Stopped")

    def emergency(self, source: str = "user") -> None:
        """Raise ``e_emergency`` and handle it at once: every level goes to Emergency."""
        self.now = self.context.time()
        self._ensure_started()
        self._raise(EMERGENCY, source, None)
        self._process(self.now)

    def step(self, t: float) -> None:
        """One supervisor step at time ``t`` [s] (once per control tick, after the solver):

        1. queued events, then time events, until quiet; 2. monitors (their events are
        handled at once, as in 1); 3. do-actions of the active states (events they raise wait
        for the next step); 4. ``Wy_global`` ramps move to ``t``.
        """
        self.now = float(t)
        self._ensure_started()
        self._process(self.now)
        fired = False
        for armed in self._monitors:
            fired |= self._update_monitor(armed)
        if fired:
            self._process(self.now)
        for run in self.runs:
            run.do_actions(self.now)
        self.executor.advance(self.now)

    def _update_monitor(self, armed: _Armed) -> bool:
        run = armed.run
        item = armed.state.monitor
        scope = run.machine.states[item.state] if item.state is not None else run.machine.root
        visit = run.visit.get(id(scope))
        if visit is None or not run.started:
            armed.state.reset()
            armed.visit = None
            return False
        if visit != armed.visit:
            armed.state.reset()
            armed.visit = visit
        if armed.state.update(self.now, run.env(scope, self.now)):
            self._raise(item.event, f"monitor:{item.name}", None)
            return True
        return False

    # introspection --------------------------------------------------------------------------
    def active_states(self) -> dict[str, list[str]]:
        """Active states of every machine (``application``, ``itasc``, each task), outermost
        first."""
        return {run.machine.name: run.active for run in self.runs}

    def skill_ends(self) -> dict[str, dict[str, Any]]:
        """Per machine whose skill states are active: ``{"state": path, "done": bool}``,
        done when it rests in a final state or an intended end (``end``), so a report can
        tell "done" from "still in a state that waits" (see :meth:`MachineRun.skill_end`)."""
        ends: dict[str, dict[str, Any]] = {}
        for run in self.runs:
            end = run.skill_end()
            if end is not None:
                ends[run.machine.name] = {"state": end[0], "done": end[1]}
        return ends

    def machine(self, name: str) -> MachineRun:
        return self._by_name[name]

    @property
    def running(self) -> bool:
        """Whether the iTaSC FSM is Running: the application should tick now."""
        return self._by_name["itasc"].is_active("Running")

    @property
    def in_emergency(self) -> bool:
        return any(run.is_active("Emergency") for run in self.runs)

    def report(self) -> dict[str, list[dict[str, Any]]]:
        """``fsm_trace`` and ``events`` for the run report."""
        return {
            "fsm_trace": [entry.to_dict() for entry in self.trace],
            "events": [record.to_dict() for record in self.events],
        }

    # run state ------------------------------------------------------------------------------
    def name_issues(self, names: SkillNames) -> list[Issue]:
        """The skills' references (tasks, signals, payloads) that ``names`` lack (after an
        edit of the application the skills run on)."""
        return name_issues([m for m in (self.composite, *self.tasks) if m is not None], names)

    def snapshot(self, renames: Mapping[str, str] | None = None) -> SupervisorSnapshot:
        """The run state (:mod:`studio.skills.run_state`); ``renames`` (old → new) renames
        the CCs of running ramps (a renamed CC whose references were renamed with it)."""
        names = dict(renames or {})
        return SupervisorSnapshot(
            started=self._started,
            now=self.now,
            machines=tuple(run.snapshot() for run in self.runs),
            monitors=tuple(
                MonitorSnapshot(a.run.machine.name, a.state.monitor.name, a.state.true_since,
                                a.state.fired, a.visit)
                for a in self._monitors
            ),
            ramps=tuple(
                RampSnapshot(names.get(task, task), r.start_time, r.duration, r.start, r.goal)
                for task, r in self.executor.ramps.items()
            ),
            queued=tuple(
                QueuedSnapshot(q.name, None if q.target is None else q.target.machine.name,
                               q.priority)
                for q in (*self._priority, *self._queue)
            ),
            trace=tuple(self.trace),
            events=tuple(self.events),
        )

    def restore(self, saved: SupervisorSnapshot) -> None:
        """Continue the run of ``saved`` (taken from a supervisor of the same skill files);
        raises :class:`SkillError` when the machines or monitors differ (nothing changes)."""
        if [run.machine.name for run in self.runs] != [m.name for m in saved.machines]:
            raise SkillError("the skills' machines changed: their run cannot be carried over")
        if [(a.run.machine.name, a.state.monitor.name) for a in self._monitors] != [
            (m.machine, m.name) for m in saved.monitors
        ]:
            raise SkillError("the skills' monitors changed: their run cannot be carried over")
        before = [run.snapshot() for run in self.runs]
        try:
            for run, machine in zip(self.runs, saved.machines, strict=True):
                run.restore(machine)
        except SkillError:
            for run, machine in zip(self.runs, before, strict=True):
                run.restore(machine)
            raise
        for armed, monitor in zip(self._monitors, saved.monitors, strict=True):
            armed.state.true_since = monitor.true_since
            armed.state.fired = monitor.fired
            armed.visit = monitor.visit
        self.executor.ramps = {
            r.task: Ramp(r.start_time, r.duration, r.start, r.goal) for r in saved.ramps
        }
        self._priority.clear()
        self._queue.clear()
        for q in saved.queued:
            target = None if q.target is None else self._by_name[q.target]
            (self._priority if q.priority else self._queue).append(
                _Queued(q.name, target, q.priority))
        self._started = saved.started
        self.now = saved.now
        self.trace[:] = saved.trace
        self.events[:] = saved.events

