"""The three levels of the manual's skills and the :class:`Supervisor` that runs them.

Levels (machines), in the order every event is delivered to them:

1. the **application FSM** (``application``): components outside iTaSC and iTaSC as a whole;
2. the **iTaSC FSM** (``itasc``): scene, robots, solver; its ``Running`` state holds the
   composite-task FSM (the user's behaviour, ``skills/composite_task.yaml``) as sub-states;
3. one **task FSM** per task (named after the task file): its ``Running`` state holds the
   task's running FSM (``skills/tasks/<task>.yaml``) as sub-states.

Each level has the lifecycle ``Idle → Configuring → Configured → Starting → Started →
Running → Stopping → Stopped`` and an ``Emergency`` state that ``e_emergency`` (a priority
event) reaches from anywhere. The deployment order follows from lifecycle events only::

    configure(): e_configure → application Configuring → e_configureITaSC
                 → itasc Configuring → e_configureTasks → each task Configuring → (e_done)
                 → task Configured → e_<task>Configured … → itasc Configured (when_all)
                 → e_ITaSCConfigured → application Configured
    start():     e_start → … → e_startTasks → tasks Started → e_<task>Started …
                 → itasc Started → e_ITaSCStarted → application Started → (e_done)
                 → application Running → e_runITaSC → itasc Running → e_runTasks
                 → tasks Running; the composite-task FSM's initial state is entered.
    stop():      e_stop → … → e_stopTasks → tasks Stopping → (e_done) → Stopped
                 → e_<task>Stopped … → itasc Stopped → e_ITaSCStopped → application Stopped

Every lifecycle state's entry calls ``context.lifecycle(level, machine, state)`` first.
"""

from __future__ import annotations

import copy
from collections import deque
from collections.abc import Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from studio.skills.actions import (
    Action,
    ActionExecutor,
    Call,
    Deactivate,
    Send,
    SetGain,
    SetSetpoint,
    SetWeights,
    StartGenerator,
    StopGenerator,
    with_task,
)
from studio.skills.context import SkillContext
from studio.skills.errors import Issue, SkillError, SkillFileError, SourcePos
from studio.skills.fsm import DONE, EMERGENCY, MachineRun, State, StateMachine, TraceEntry
from studio.skills.monitors import MonitorState

if TYPE_CHECKING:
    from studio.application import Application

__all__ = [
    "LIFECYCLE",
    "RESERVED_STATES",
    "EventRecord",
    "SkillNames",
    "Supervisor",
    "application_fsm",
    "check_skills",
    "itasc_fsm",
    "lifecycle_events",
    "task_fsm",
]

#: The lifecycle states of every level, in order.
LIFECYCLE = (
    "Configuring",
    "Configured",
    "Starting",
    "Started",
    "Running",
    "Stopping",
    "Stopped",
)
#: State names the levels use themselves (user sub-FSMs must not use them).
RESERVED_STATES = frozenset({"Idle", *LIFECYCLE, "Emergency"})
#: Most events delivered per step before the supervisor gives up (an event loop).
MAX_EVENTS_PER_STEP = 10_000


@dataclass(frozen=True)
class CancelRamps(Action):
    """Internal: drop every running ``Wy_global`` ramp (the iTaSC level's Emergency entry,
    so that no ramp raises a weight again after the emergency switched the tasks off).
    Skill files cannot name it."""


def _hook(level: str, machine: str, state: str) -> Call:
    def call(context: SkillContext) -> None:
        context.lifecycle(level, machine, state)

    call.__name__ = f"lifecycle({level}, {machine}, {state})"
    return Call(fn=call)


def _lifecycle_states(
    machine: StateMachine, level: str, entries: Mapping[str, Sequence[Action]]
) -> dict[str, State]:
    """Add Idle, the lifecycle states and Emergency with their hooks and entry actions."""
    states: dict[str, State] = {}
    for name in ("Idle", *LIFECYCLE, "Emergency"):
        actions: list[Action] = [] if name == "Idle" else [_hook(level, machine.name, name)]
        actions.extend(entries.get(name, ()))
        actions.extend(machine.lifecycle_actions.get(name, ()))
        states[name] = machine.state(name, entry=actions)
    machine.initial = "Idle"
    machine.on_any(EMERGENCY, "Emergency")
    return states


def application_fsm() -> StateMachine:
    """The application level: drives the iTaSC FSM."""
    machine = StateMachine("application")
    s = _lifecycle_states(
        machine,
        "application",
        {
            "Configuring": [Send("e_configureITaSC")],
            "Configured": [Send("e_applicationConfigured")],
            "Starting": [Send("e_startITaSC")],
            "Started": [Send(DONE)],
            "Running": [Send("e_runITaSC")],
            "Stopping": [Send("e_stopITaSC")],
            "Stopped": [Send("e_applicationStopped")],
        },
    )
    s["Idle"].on("e_configure", "Configuring")
    s["Configuring"].on("e_ITaSCConfigured", "Configured")
    s["Configured"].on("e_start", "Starting")
    s["Starting"].on("e_ITaSCStarted", "Started")
    s["Started"].on(DONE, "Running")
    s["Running"].on("e_stop", "Stopping")
    s["Stopping"].on("e_ITaSCStopped", "Stopped")
    return machine


def itasc_fsm(task_names: Sequence[str], composite: StateMachine | None = None) -> StateMachine:
    """The iTaSC level: waits for all task FSMs (event memory); Running holds ``composite``."""
    machine = StateMachine("itasc")
    if composite is not None:
        machine.lifecycle_actions = {k: list(v) for k, v in composite.lifecycle_actions.items()}
    s = _lifecycle_states(
        machine,
        "itasc",
        {
            "Emergency": [CancelRamps()],
            "Configuring": [Send("e_configureTasks")],
            "Configured": [Send("e_ITaSCConfigured")],
            "Starting": [Send("e_startTasks")],
            "Started": [Send("e_ITaSCStarted")],
            "Running": [Send("e_runTasks")],
            "Stopping": [Send("e_stopTasks")],
            "Stopped": [Send("e_ITaSCStopped")],
        },
    )
    for waiting, done, suffix in (
        ("Configuring", "Configured", "Configured"),
        ("Starting", "Started", "Started"),
        ("Stopping", "Stopped", "Stopped"),
    ):
        if task_names:
            s[waiting].when_all([f"e_{name}{suffix}" for name in task_names], done)
        else:
            s[waiting].entry.append(Send(DONE))
            s[waiting].on(DONE, done)
    s["Idle"].on("e_configureITaSC", "Configuring")
    s["Configured"].on("e_startITaSC", "Starting")
    s["Started"].on("e_runITaSC", "Running")
    s["Running"].on("e_stopITaSC", "Stopping")
    if composite is not None:
        machine.embed("Running", composite)
    return machine


def task_fsm(running: StateMachine) -> StateMachine:
    """A task level FSM named after ``running``; its Running state holds ``running``'s states.

    When ``running.task`` names a constraint-controller, Stopping stops its generator and
    switches it off, and Emergency does so at once.
    """
    machine = StateMachine(running.name, task=running.task)
    machine.lifecycle_actions = {
        k: [with_task(a, running.task) for a in v] for k, v in running.lifecycle_actions.items()
    }
    safe: list[Action] = []
    if running.task is not None:
        safe = [StopGenerator(running.task), Deactivate(running.task)]
    s = _lifecycle_states(
        machine,
        "task",
        {
            "Configuring": [Send(DONE)],
            "Configured": [Send(f"e_{running.name}Configured")],
            "Starting": [Send(DONE)],
            "Started": [Send(f"e_{running.name}Started")],
            "Stopping": [*safe, Send(DONE)],
            "Stopped": [Send(f"e_{running.name}Stopped")],
            "Emergency": list(safe),
        },
    )
    # lifecycle extra actions must run before the state's e_done: move Send(DONE) last
    for name in ("Configuring", "Starting", "Stopping"):
        entry = s[name].entry
        entry.sort(key=lambda a: isinstance(a, Send) and a.event == DONE)
    s["Idle"].on("e_configureTasks", "Configuring")
    s["Configuring"].on(DONE, "Configured")
    s["Configured"].on("e_startTasks", "Starting")
    s["Starting"].on(DONE, "Started")
    s["Started"].on("e_runTasks", "Running")
    s["Running"].on("e_stopTasks", "Stopping")
    s["Stopping"].on(DONE, "Stopped")
    if running.states:
        machine.embed("Running", running)
    return machine


def lifecycle_events(task_names: Iterable[str]) -> set[str]:
    """Every event the levels raise or accept themselves."""
    events = {
        "e_configure",
        "e_start",
        "e_stop",
        EMERGENCY,
        DONE,
        "e_configureITaSC",
        "e_ITaSCConfigured",
        "e_applicationConfigured",
        "e_startITaSC",
        "e_ITaSCStarted",
        "e_runITaSC",
        "e_stopITaSC",
        "e_ITaSCStopped",
        "e_applicationStopped",
        "e_configureTasks",
        "e_startTasks",
        "e_runTasks",
        "e_stopTasks",
    }
    for name in task_names:
        events |= {f"e_{name}Configured", f"e_{name}Started", f"e_{name}Stopped"}
    return events


# ---------------------------------------------------------------------------------- names
@dataclass(frozen=True)
class SkillNames:
    """The names skills may refer to: CCs (with their outputs), features, joints.

    ``features`` are ``VKC.name``, ``joints`` ``Robot.joint``. A ``None`` collection is not
    checked.
    """

    ccs: Mapping[str, Sequence[str]] | None = None
    features: Collection[str] | None = None
    joints: Collection[str] | None = None

    @classmethod
    def from_application(cls, app: Application) -> SkillNames:
        return cls(
            ccs={name: list(cc.output_names) for name, cc in app.ccs.items()},
            features={f"{v}.{f}" for v, vkc in app.vkcs.items() for f in vkc.feature_names},
            joints=set(app.scene.joint_names()),
        )


def _near(name: str, known: Iterable[str]) -> str:
    listed = sorted(known)
    shown = ", ".join(listed[:12]) + (", …" if len(listed) > 12 else "")
    return shown or "none"


def _check_names(machine: StateMachine, names: SkillNames) -> list[Issue]:
    issues: list[Issue] = []
    ccs = names.ccs
    for action, where in machine.all_actions():
        task = action.task_name if hasattr(action, "task") else None
        if hasattr(action, "task") and task is None:
            task = machine.task
            if task is None:
                issues.append(
                    Issue(
                        f"{where}: {type(action).__name__} names no task (give task:, or set "
                        "task: at the top of a task file)",
                        action.pos,
                    )
                )
                continue
        if ccs is None or task is None:
            continue
        if task not in ccs:
            issues.append(
                Issue(
                    f"{where}: unknown task {task!r} (constraint-controllers: {_near(task, ccs)})",
                    action.pos,
                )
            )
            continue
        m = len(ccs[task])
        message = _payload_problem(action, m)
        if message:
            issues.append(Issue(f"{where}: {message}", action.pos))
    checks: list[tuple[Any, SourcePos | None, str]] = []
    for item in machine.monitors:
        checks.append((item.condition, item.pos, f"monitor {item.name!r}"))
    for state in machine.states.values():
        for transition in state.transitions:
            if transition.guard is not None:
                checks.append(
                    (
                        transition.guard,
                        transition.guard_pos,
                        f"guard of a transition from {state.name!r}",
                    )
                )
    for transition in machine.root.transitions:
        if transition.guard is not None:
            checks.append(
                (transition.guard, transition.guard_pos, "guard of a transition from anywhere")
            )
    for condition, pos, what in checks:
        for ref in condition.refs:
            at = pos.shifted(ref.offset) if pos is not None else None
            problem = _ref_problem(ref.kind, ref.name, names)
            if problem:
                issues.append(Issue(f"{what}: {problem}", at))
    return issues


def _payload_problem(action: Action, m: int) -> str:
    if isinstance(action, SetSetpoint) and len(action.value) != m:
        return f"set_setpoint needs {m} values (one per output), got {len(action.value)}"
    if isinstance(action, SetWeights) and len(action.weights) not in (1, m):
        return f"set_weights needs 1 or {m} values, got {len(action.weights)}"
    if isinstance(action, SetGain) and len(action.kp) not in (1, m):
        return f"set_gain needs 1 or {m} values, got {len(action.kp)}"
    if isinstance(action, StartGenerator) and action.trajectory is not None:
        from studio.tasks.trajectories import trajectory_from_spec

        try:
            trajectory_from_spec(action.trajectory, m)
        except ValueError as error:
            return str(error)
    return ""


def _ref_problem(kind: str, name: str, names: SkillNames) -> str:
    if kind in ("error", "y"):
        if names.ccs is None:
            return ""
        cc, _, output = name.partition(".")
        if cc not in names.ccs:
            return f"unknown constraint-controller {cc!r} (known: {_near(cc, names.ccs)})"
        outputs = names.ccs[cc]
        if output and output not in outputs:
            return f"CC {cc!r} has no output {output!r} (outputs: {', '.join(outputs)})"
        if kind == "y" and not output and len(outputs) != 1:
            return f"y({name}) needs an output: y({cc}.{outputs[0]})"
        return ""
    if kind == "feature":
        if names.features is not None and name not in names.features:
            return f"unknown feature coordinate {name!r} (known: {_near(name, names.features)})"
        return ""
    if kind == "joint" and names.joints is not None and name not in names.joints:
        return f"unknown joint {name!r} (known: {_near(name, names.joints)})"
    return ""


def check_skills(
    composite: StateMachine | None,
    tasks: Sequence[StateMachine],
    names: SkillNames | None = None,
) -> list[Issue]:
    """All problems of a skill set: each FSM's structure, reserved and duplicate names,
    events that nothing raises, and (with ``names``) unknown tasks, signals and payloads."""
    machines = [m for m in (composite, *tasks) if m is not None]
    issues: list[Issue] = []
    seen: dict[str, StateMachine] = {}
    for task in tasks:
        if task.name in seen or task.name in ("application", "itasc"):
            issues.append(Issue(f"duplicate task FSM name {task.name!r}", task.pos))
        seen[task.name] = task
    raised = lifecycle_events(t.name for t in tasks)
    for machine in machines:
        raised |= machine.raised_events() | machine.external_events | machine.priority_events
    for machine in machines:
        issues.extend(machine.check())
        for state in machine.states.values():
            if state.name in RESERVED_STATES:
                issues.append(
                    Issue(
                        f"state name {state.name!r} is reserved for the lifecycle "
                        f"({', '.join(sorted(RESERVED_STATES))})",
                        state.pos,
                    )
                )
        for event, pos, transition in machine.used_events():
            if event == DONE:
                if not _done_possible(machine, transition.source):
                    issues.append(
                        Issue(
                            f"unknown event {DONE!r}: state {transition.source.name!r} has "
                            "no final sub-state and no action of this FSM sends e_done",
                            pos,
                        )
                    )
                continue
            if event not in raised:
                issues.append(
                    Issue(
                        f"unknown event {event!r}: nothing raises it (no send action or monitor; "
                        "declare it under events: external: if the user sends it)",
                        pos,
                    )
                )
        issues.extend(_check_names(machine, names or SkillNames()))
    return issues


def _done_possible(machine: StateMachine, source: State) -> bool:
    if any(child.final for child in source.children):
        return True
    return any(isinstance(a, Send) and a.event == DONE for a, _ in machine.all_actions())


# ------------------------------------------------------------------------------ supervisor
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
