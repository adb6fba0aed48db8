"""The three levels of the manual's skills as FSMs: their lifecycles and how they nest.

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

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from studio.skills.actions import (
    Action,
    Call,
    Deactivate,
    Send,
    StopGenerator,
    with_task,
)
from studio.skills.context import SkillContext
from studio.skills.fsm import DONE, EMERGENCY, State, StateMachine

if TYPE_CHECKING:
    pass

__all__ = ["LIFECYCLE", "RESERVED_STATES", "CancelRamps", "application_fsm", "itasc_fsm",
           "lifecycle_events", "task_fsm"]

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
