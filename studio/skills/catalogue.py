"""What a skill editor may offer, taken from the engine itself (never a list kept by hand).

* :func:`action_catalogue`: the action vocabulary (:data:`ACTION_KINDS`) with each action's
  parameters, their types (``event``, ``task``, ``number``, ``numbers``, ``trajectory``),
  defaults and whether they are required — read from the action dataclasses and the file
  reader's keys;
* :func:`trajectory_catalogue`: the trajectory types of ``trajectory_from_spec`` with their
  required and optional keys;
* :func:`lifecycle_machines`: the application and iTaSC level FSMs (states and
  transitions) as the supervisor builds them, to show read-only;
* :func:`event_catalogue`: the events known for a skill model: declared external, sent by
  actions, raised by monitors, the levels' lifecycle events and the per-task ones, and the
  events that transitions wait for.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

from studio.skills.actions import ACTION_KINDS
from studio.skills.files import ACTION_FIELDS, REQUIRED_FIELDS
from studio.skills.fsm import DONE, EMERGENCY, StateMachine, Transition
from studio.skills.levels import application_fsm, itasc_fsm, lifecycle_events
from studio.skills.skill_model import ActionModel, MachineModel, SkillModel, StateModel
from studio.tasks.trajectories.spec import trajectory_keys

__all__ = [
    "action_catalogue",
    "event_catalogue",
    "lifecycle_machines",
    "trajectory_catalogue",
]

#: Parameter types by the annotation of the action dataclass field.
_TYPES = {
    "float": "number",
    "tuple[float, ...]": "numbers",
    "Mapping[str, Any] | None": "trajectory",
}


def _parameter_type(field: dataclasses.Field[Any]) -> str:
    if field.name == "event":
        return "event"
    if field.name == "task":
        return "task"
    return _TYPES.get(str(field.type), "value")


def action_catalogue() -> list[dict[str, Any]]:
    """Every action a skill file may use: ``{name, doc, parameters: [{name, type, required,
    default}]}``; ``send``'s one parameter is ``event``, ``task`` defaults to the task
    file's CC."""
    entries: list[dict[str, Any]] = []
    for kind, cls in ACTION_KINDS.items():
        allowed = {"event"} if kind == "send" else ACTION_FIELDS[kind]
        required = {"event"} if kind == "send" else REQUIRED_FIELDS.get(kind, set())
        parameters = []
        for field in dataclasses.fields(cls):
            if field.name not in allowed:
                continue
            default: Any = None
            if field.default is not dataclasses.MISSING:
                default = field.default
                if isinstance(default, tuple):
                    default = list(default)
            parameters.append(
                {
                    "name": field.name,
                    "type": _parameter_type(field),
                    "required": field.name in required,
                    "default": default if field.name not in required else None,
                }
            )
        doc = (cls.__doc__ or "").strip().split("\n\n")[0].replace("\n", " ")
        entries.append({"name": kind, "doc": doc, "parameters": parameters})
    return entries


def trajectory_catalogue() -> dict[str, dict[str, list[str]]]:
    """Trajectory types (``start_generator``'s ``trajectory.type``) and their keys."""
    return trajectory_keys()


def _transition(transition: Transition) -> dict[str, Any]:
    return {
        "event": transition.event,
        "when_all": list(transition.when_all),
        "after": transition.after,
        "target": transition.target,
    }


def _level(machine: StateMachine, level: str) -> dict[str, Any]:
    return {
        "name": machine.name,
        "level": level,
        "initial": machine.initial,
        "states": [
            {"name": s.name, "transitions": [_transition(t) for t in s.transitions]}
            for s in machine.root.children
        ],
        "transitions": [_transition(t) for t in machine.root.transitions],
    }


def lifecycle_machines(task_names: Sequence[str]) -> list[dict[str, Any]]:
    """The application and iTaSC FSMs (without the composite task: the iTaSC ``Running``
    state holds it), states and transitions as the supervisor builds them."""
    return [
        _level(application_fsm(), "application"),
        _level(itasc_fsm(list(task_names)), "itasc"),
    ]


def _walk(states: Sequence[StateModel]) -> list[StateModel]:
    found: list[StateModel] = []
    for state in states:
        found.append(state)
        found.extend(_walk(state.states))
    return found


def _sends(actions: Sequence[ActionModel]) -> list[str]:
    return [
        str(a.args["event"])
        for a in actions
        if a.action == "send" and isinstance(a.args.get("event"), str) and a.args["event"]
    ]


def _machine_sends(machine: MachineModel) -> list[tuple[str, str | None]]:
    found: list[tuple[str, str | None]] = []
    for state in _walk(machine.states):
        for actions in (state.entry, state.exit, state.do):
            found.extend((event, state.name) for event in _sends(actions))
        for transition in state.transitions:
            found.extend((event, state.name) for event in _sends(transition.actions))
    for transition in machine.transitions:
        found.extend((event, None) for event in _sends(transition.actions))
    return found


def event_catalogue(model: SkillModel) -> dict[str, Any]:
    """The events of ``model``: where each comes from and who waits for it.

    Returns:
        ``external`` (declared, sent by the user), ``sent`` ([{event, machine, state}]),
        ``monitors`` ([{event, machine, monitor}]), ``lifecycle`` (the levels' own events),
        ``per_task`` ({task FSM: [e_<task>Configured, ...]}), ``priority``, ``listened``
        ([{event, machine, state}]: transitions waiting for it; state None = from
        anywhere) and ``known`` (every event something raises, sorted).
    """
    tasks = [m.name for m in model.machines if m.kind == "task"]
    per_task = {name: sorted(lifecycle_events([name]) - lifecycle_events([])) for name in tasks}
    sent: list[dict[str, Any]] = [
        {"event": event, "machine": m.name, "state": state}
        for m in model.machines
        for event, state in _machine_sends(m)
    ]
    monitors: list[dict[str, Any]] = [
        {"event": mon.raise_, "machine": m.name, "monitor": mon.name}
        for m in model.machines
        for mon in m.monitors
    ]
    external = sorted({e for m in model.machines for e in m.external_events})
    priority = sorted({EMERGENCY, *(e for m in model.machines for e in m.priority_events)})
    listened: list[dict[str, Any]] = []
    for m in model.machines:
        for state in _walk(m.states):
            for transition in state.transitions:
                for event in [transition.event, *transition.when_all]:
                    if event:
                        listened.append({"event": event, "machine": m.name, "state": state.name})
        for transition in m.transitions:
            for event in [transition.event, *transition.when_all]:
                if event:
                    listened.append({"event": event, "machine": m.name, "state": None})
    lifecycle = sorted(lifecycle_events([]))
    known = sorted(
        {*external, *priority, *lifecycle, *(e["event"] for e in sent)}
        | {str(e["event"]) for e in monitors}
        | {e for events in per_task.values() for e in events}
    )
    return {
        "external": external,
        "sent": sent,
        "monitors": monitors,
        "lifecycle": lifecycle,
        "per_task": per_task,
        "priority": priority,
        "listened": listened,
        "known": [e for e in known if e != DONE] + [DONE],
    }
