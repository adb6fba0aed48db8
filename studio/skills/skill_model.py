"""The skill files as a structured model, for editors: machines, states, transitions, actions.

A skill folder (``docs/skills.md``) holds the composite-task FSM (``composite_task.yaml``)
and one running FSM per task (``tasks/<file>.yaml``). :class:`SkillModel` lists them as
:class:`MachineModel` s whose states, transitions, monitors and actions mirror the file
format key for key, so that the model converts to the file's plain data and back without
loss (:func:`machine_from_data`, :func:`machine_to_data`). Actions are
``{"action": kind, "args": {...}}`` with the kinds of the action vocabulary
(:data:`studio.skills.actions.ACTION_KINDS`); ``send``'s event is ``args.event``.

Nothing here checks the FSMs: the engine does (:mod:`studio.skills.skill_checks`), on the
YAML the model would be written as, so every problem has a file position.
"""

from __future__ import annotations

import re
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

__all__ = [
    "ActionModel",
    "MachineKind",
    "MachineModel",
    "MonitorModel",
    "SkillModel",
    "StateModel",
    "TransitionModel",
    "action_from_data",
    "action_to_data",
    "machine_from_data",
    "machine_to_data",
    "task_file_name",
]

MachineKind = Literal["composite_task", "task"]
#: Where a machine's file may be: the composite file or a file in ``tasks/``.
FILE_PATTERN = r"^(composite_task\.yaml|tasks/[A-Za-z0-9_][A-Za-z0-9_.-]{0,80}\.yaml)$"

_FORBID = ConfigDict(extra="forbid")


class ActionModel(BaseModel):
    """One action: its kind (``send``, ``activate``, ...) and its parameters."""

    model_config = _FORBID
    action: str = Field(min_length=1, max_length=64, examples=["activate"])
    args: dict[str, Any] = Field(
        default_factory=dict,
        examples=[{"ramp": 0.5}],
        description="the action's parameters (GET /api/skills/catalogue lists them); "
        "send: {event}",
    )


class TransitionModel(BaseModel):
    """A transition of a state (or of the machine: "from anywhere")."""

    model_config = _FORBID
    target: str | None = Field(default=None, max_length=200)
    event: str | None = Field(default=None, max_length=200)
    when_all: list[str] = Field(default_factory=list, max_length=100)
    after: float | None = Field(default=None, description="[s] since the source was entered")
    guard: str | None = Field(default=None, max_length=2000)
    actions: list[ActionModel] = Field(default_factory=list, max_length=100)


class StateModel(BaseModel):
    """A state with its actions, sub-states and outgoing transitions."""

    model_config = _FORBID
    name: str = Field(max_length=200)
    initial: str | None = Field(default=None, max_length=200)
    final: bool = False
    end: bool = Field(default=False, description="an intended end: the FSM rests here on "
                      "purpose, its work done (no warning; unlike final, raises no e_done)")
    entry: list[ActionModel] = Field(default_factory=list, max_length=100)
    exit: list[ActionModel] = Field(default_factory=list, max_length=100)
    do: list[ActionModel] = Field(default_factory=list, max_length=100)
    states: list[StateModel] = Field(default_factory=list, max_length=200)
    transitions: list[TransitionModel] = Field(default_factory=list, max_length=200)


class MonitorModel(BaseModel):
    """A monitor: raises ``raise`` once ``when`` holds (while ``state`` is active)."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True)
    name: str = Field(max_length=200)
    when: str = Field(max_length=2000)
    raise_: str = Field(alias="raise", max_length=200)
    state: str | None = Field(default=None, max_length=200)


class MachineModel(BaseModel):
    """One skill file: the composite-task FSM or a task's running FSM."""

    model_config = _FORBID
    file: str = Field(
        pattern=FILE_PATTERN,
        examples=["tasks/trace_on_table.yaml"],
        description="relative to the skills folder",
    )
    kind: MachineKind
    name: str = Field(max_length=200)
    task: str | None = Field(default=None, max_length=200, description="task files: the CC")
    initial: str | None = Field(default=None, max_length=200)
    external_events: list[str] = Field(default_factory=list, max_length=200)
    priority_events: list[str] = Field(default_factory=list, max_length=200)
    states: list[StateModel] = Field(default_factory=list, max_length=200)
    transitions: list[TransitionModel] = Field(
        default_factory=list, max_length=200, description="from anywhere"
    )
    monitors: list[MonitorModel] = Field(default_factory=list, max_length=200)


class SkillModel(BaseModel):
    """Every skill file of a project."""

    model_config = _FORBID
    machines: list[MachineModel] = Field(default_factory=list, max_length=100)


def task_file_name(machine_name: str) -> str:
    """The file of a new task FSM: ``TraceOnTable`` → ``tasks/trace_on_table.yaml``."""
    snake = re.sub(r"(?<=[a-z0-9])([A-Z])", r"_\1", machine_name).lower()
    snake = re.sub(r"[^a-z0-9_]+", "_", snake).strip("_") or "task"
    return f"tasks/{snake}.yaml"


# --------------------------------------------------------------------- file data → model
def _strings(value: Any) -> list[str]:
    if isinstance(value, list):
        return [str(v) for v in value if v is not None]
    return [str(value)] if value is not None else []


def _list(value: Any) -> list[Any]:
    return value if isinstance(value, list) else []


def action_from_data(item: Any) -> ActionModel:
    """An action of a file (``{send: e_x}``, ``{activate: CC_x}``, ``{activate: {ramp: 1}}``)."""
    if not isinstance(item, dict) or len(item) != 1:
        return ActionModel(action="?", args={"value": item})
    ((kind, value),) = item.items()
    if kind == "send":
        return ActionModel(action="send", args={"event": value})
    if isinstance(value, dict):
        return ActionModel(action=str(kind), args=dict(value))
    if value is None:
        return ActionModel(action=str(kind))
    return ActionModel(action=str(kind), args={"task": value})


def _actions(value: Any) -> list[ActionModel]:
    return [action_from_data(item) for item in _list(value)]


def _transition_from_data(item: Any) -> TransitionModel:
    data = item if isinstance(item, dict) else {}
    after = data.get("after")
    return TransitionModel(
        target=_opt_str(data.get("target")),
        event=_opt_str(data.get("event")),
        when_all=_strings(data.get("when_all")),
        after=float(after) if isinstance(after, int | float) and not isinstance(after, bool)
        else None,
        guard=_opt_str(data.get("guard")),
        actions=_actions(data.get("actions")),
    )


def _opt_str(value: Any) -> str | None:
    return None if value is None else str(value)


def _state_from_data(item: Any) -> StateModel:
    data = item if isinstance(item, dict) else {}
    return StateModel(
        name=str(data.get("name", "")),
        initial=_opt_str(data.get("initial")),
        final=data.get("final") is True,
        end=data.get("end") is True,
        entry=_actions(data.get("entry")),
        exit=_actions(data.get("exit")),
        do=_actions(data.get("do")),
        states=[_state_from_data(s) for s in _list(data.get("states"))],
        transitions=[_transition_from_data(t) for t in _list(data.get("transitions"))],
    )


def machine_from_data(file: str, kind: MachineKind, data: Any) -> MachineModel:
    """The model of one skill file's plain data (best effort: the engine checks it)."""
    fields = data if isinstance(data, dict) else {}
    found = fields.get("events")
    events: dict[str, Any] = found if isinstance(found, dict) else {}
    stem = file.rsplit("/", 1)[-1].removesuffix(".yaml")
    monitors = []
    for item in _list(fields.get("monitors")):
        entry = item if isinstance(item, dict) else {}
        monitors.append(
            MonitorModel.model_validate(
                {
                    "name": str(entry.get("name", "")),
                    "when": str(entry.get("when", "")),
                    "raise": str(entry.get("raise", "")),
                    "state": _opt_str(entry.get("state")),
                }
            )
        )
    return MachineModel(
        file=file,
        kind=kind,
        name=str(fields.get("name") or stem),
        task=_opt_str(fields.get("task")),
        initial=_opt_str(fields.get("initial")),
        external_events=_strings(events.get("external")),
        priority_events=_strings(events.get("priority")),
        states=[_state_from_data(s) for s in _list(fields.get("states"))],
        transitions=[_transition_from_data(t) for t in _list(fields.get("transitions"))],
        monitors=monitors,
    )


# --------------------------------------------------------------------- model → file data
def _scalar_or_list(value: Any) -> Any:
    """One-element lists of numbers are written as the number (``kp: 2.0``)."""
    if isinstance(value, list) and len(value) == 1 and isinstance(value[0], int | float):
        return value[0]
    return value


def action_to_data(action: ActionModel) -> dict[str, Any]:
    """The file form of an action: ``{send: e_x}``, ``{activate: {ramp: 0.5}}``."""
    if action.action == "send":
        return {"send": action.args.get("event")}
    args = {k: _scalar_or_list(v) for k, v in action.args.items() if v is not None}
    return {action.action: args}


def transition_to_data(transition: TransitionModel) -> dict[str, Any]:
    """A transition's keys in the file's order: triggers first, then target and actions."""
    data: dict[str, Any] = {}
    if transition.event is not None:
        data["event"] = transition.event
    if transition.when_all:
        data["when_all"] = list(transition.when_all)
    if transition.after is not None:
        data["after"] = transition.after
    if transition.guard is not None:
        data["guard"] = transition.guard
    if transition.target is not None:
        data["target"] = transition.target
    if transition.actions:
        data["actions"] = [action_to_data(a) for a in transition.actions]
    return data


def state_to_data(state: StateModel) -> dict[str, Any]:
    """A state's keys in the file's order (empty lists and defaults left out)."""
    data: dict[str, Any] = {"name": state.name}
    if state.initial is not None:
        data["initial"] = state.initial
    if state.final:
        data["final"] = True
    if state.end:
        data["end"] = True
    for key in ("entry", "exit", "do"):
        actions: list[ActionModel] = getattr(state, key)
        if actions:
            data[key] = [action_to_data(a) for a in actions]
    if state.states:
        data["states"] = [state_to_data(s) for s in state.states]
    if state.transitions:
        data["transitions"] = [transition_to_data(t) for t in state.transitions]
    return data


def monitor_to_data(monitor: MonitorModel) -> dict[str, Any]:
    """A monitor's keys in the file's order."""
    data: dict[str, Any] = {"name": monitor.name, "when": monitor.when, "raise": monitor.raise_}
    if monitor.state is not None:
        data["state"] = monitor.state
    return data


def machine_to_data(machine: MachineModel) -> dict[str, Any]:
    """The plain data of a skill file for ``machine`` (a new file's content)."""
    data: dict[str, Any] = {"format": 1, "kind": machine.kind, "name": machine.name}
    if machine.task is not None:
        data["task"] = machine.task
    events: dict[str, Any] = {}
    if machine.external_events:
        events["external"] = list(machine.external_events)
    if machine.priority_events:
        events["priority"] = list(machine.priority_events)
    if events:
        data["events"] = events
    if machine.initial is not None:
        data["initial"] = machine.initial
    data["states"] = [state_to_data(s) for s in machine.states]
    if machine.transitions:
        data["transitions"] = [transition_to_data(t) for t in machine.transitions]
    if machine.monitors:
        data["monitors"] = [monitor_to_data(m) for m in machine.monitors]
    return data
