"""Reading the nodes of one skill file (PyYAML's node API) into states, transitions,
monitors and actions, every problem kept with its ``file:line:column``
(:func:`studio.skills.files.read_skill_file` drives it)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import yaml

from studio.skills.actions import (
    ACTION_KINDS,
    Action,
    Activate,
    Deactivate,
    Send,
    SetGain,
    SetSetpoint,
    SetWeights,
    StartGenerator,
    StopGenerator,
)
from studio.skills.errors import Issue, SourcePos
from studio.skills.expressions import Condition, ExpressionError, parse_condition
from studio.skills.fsm import State, StateMachine
from studio.skills.levels import LIFECYCLE

__all__ = ["ACTION_FIELDS", "FILE_KEYS", "LIFECYCLE_KEYS", "REQUIRED_FIELDS", "SkillFileReader",
           "is_null"]

FILE_KEYS = {
    "format",
    "kind",
    "name",
    "task",
    "description",
    "initial",
    "events",
    "states",
    "transitions",
    "monitors",
    "lifecycle",
}
_STATE_KEYS = {
    "name",
    "description",
    "initial",
    "final",
    "end",
    "entry",
    "exit",
    "do",
    "states",
    "transitions",
}
_TRANSITION_KEYS = {"target", "event", "when_all", "after", "guard", "actions", "description"}
_MONITOR_KEYS = {"name", "when", "raise", "state", "description"}
LIFECYCLE_KEYS = (*LIFECYCLE, "Emergency")
ACTION_FIELDS: dict[str, set[str]] = {
    "send": set(),
    "activate": {"task", "weight", "ramp"},
    "deactivate": {"task", "ramp"},
    "set_weights": {"task", "weights"},
    "set_gain": {"task", "kp"},
    "set_setpoint": {"task", "value"},
    "start_generator": {"task", "trajectory"},
    "stop_generator": {"task"},
}
REQUIRED_FIELDS: dict[str, set[str]] = {
    "set_weights": {"weights"},
    "set_gain": {"kp"},
    "set_setpoint": {"value"},
}

_constructor = yaml.SafeLoader("")


class SkillFileReader:
    """Turns a YAML node tree into FSM objects, collecting issues instead of raising."""

    def __init__(self, file: str) -> None:
        self.file = file
        self.issues: list[Issue] = []

    def pos(self, node: yaml.Node) -> SourcePos:
        return SourcePos(self.file, node.start_mark.line + 1, node.start_mark.column + 1)

    def text_pos(self, node: yaml.Node) -> SourcePos:
        """Where the text of a scalar starts (after an opening quote)."""
        pos = self.pos(node)
        style = getattr(node, "style", None)
        return pos.shifted(1) if style in ('"', "'") else pos

    def problem(self, message: str, node: yaml.Node | None) -> None:
        self.issues.append(Issue(message, self.pos(node) if node is not None else None))

    # basic shapes ---------------------------------------------------------------------------
    def mapping(
        self,
        node: yaml.Node,
        what: str,
        allowed: set[str],
        required: Sequence[str] = (),
    ) -> dict[str, tuple[yaml.Node, yaml.Node]] | None:
        if not isinstance(node, yaml.MappingNode):
            self.problem(f"{what} must be a mapping (key: value)", node)
            return None
        found: dict[str, tuple[yaml.Node, yaml.Node]] = {}
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else None
            if not isinstance(key, str):
                self.problem(f"{what}: keys must be names", key_node)
                continue
            if key in found:
                self.problem(f"{what}: duplicate key {key!r}", key_node)
                continue
            if key not in allowed:
                self.problem(
                    f"{what}: unknown key {key!r} (allowed: {', '.join(sorted(allowed))})", key_node
                )
                continue
            found[key] = (key_node, value_node)
        for key in required:
            if key not in found:
                self.problem(f"{what}: missing key {key!r}", node)
        return found

    def sequence(self, node: yaml.Node, what: str) -> list[yaml.Node]:
        if is_null(node):
            return []
        if not isinstance(node, yaml.SequenceNode):
            self.problem(f"{what} must be a list", node)
            return []
        return list(node.value)

    def string(self, node: yaml.Node, what: str) -> str | None:
        is_string = isinstance(node, yaml.ScalarNode) and node.tag == "tag:yaml.org,2002:str"
        if is_string and node.value.strip():
            return str(node.value)
        self.problem(f"{what} must be a non-empty string", node)
        return None

    def value(self, node: yaml.Node) -> Any:
        return _constructor.construct_object(node, deep=True)

    def number(self, node: yaml.Node, what: str, *, minimum: float | None = 0.0) -> float | None:
        value = self.value(node) if isinstance(node, yaml.ScalarNode) else None
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
        ):
            self.problem(f"{what} must be a number", node)
            return None
        if minimum is not None and value < minimum:
            self.problem(f"{what} must be ≥ {minimum:g}, got {value}", node)
            return None
        return float(value)

    def numbers(self, node: yaml.Node, what: str) -> tuple[float, ...] | None:
        value = self.value(node)
        items = value if isinstance(value, list) else [value]
        if not items or any(
            isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v)
            for v in items
        ):
            self.problem(f"{what} must be a number or a list of numbers", node)
            return None
        return tuple(float(v) for v in items)

    def boolean(self, node: yaml.Node, what: str) -> bool:
        value = self.value(node)
        if not isinstance(value, bool):
            self.problem(f"{what} must be true or false", node)
            return False
        return value

    def condition(self, node: yaml.Node, what: str, *, allow_for: bool) -> Condition | None:
        text = self.string(node, what)
        if text is None:
            return None
        try:
            return parse_condition(text, allow_for=allow_for)
        except ExpressionError as error:
            at = self.text_pos(node).shifted(error.offset)
            self.issues.append(Issue(f"{what}: {error.message} in {text!r}", at))
            return None

    # actions --------------------------------------------------------------------------------
    def actions(self, node: yaml.Node, what: str) -> list[Action]:
        found: list[Action] = []
        for item in self.sequence(node, what):
            action = self.action(item, what)
            if action is not None:
                found.append(action)
        return found

    def action(self, node: yaml.Node, what: str) -> Action | None:
        if not isinstance(node, yaml.MappingNode) or len(node.value) != 1:
            kinds = ", ".join(ACTION_KINDS)
            self.problem(f"{what}: an action is a mapping with one key ({kinds})", node)
            return None
        key_node, value_node = node.value[0]
        kind = key_node.value if isinstance(key_node, yaml.ScalarNode) else None
        if kind not in ACTION_KINDS:
            self.problem(
                f"{what}: unknown action {kind!r} (actions: {', '.join(ACTION_KINDS)})", key_node
            )
            return None
        pos = self.pos(key_node)
        if kind == "send":
            event = self.string(value_node, "send")
            return Send(event, pos=pos) if event is not None else None
        fields: dict[str, tuple[yaml.Node, yaml.Node]] = {}
        if isinstance(value_node, yaml.ScalarNode) and not is_null(value_node):
            task_name = self.string(value_node, f"{kind}: task")
            if task_name is None:
                return None
            fields = {"task": (value_node, value_node)}
        elif not is_null(value_node):
            read = self.mapping(
                value_node,
                f"action {kind}",
                ACTION_FIELDS[kind],
                sorted(REQUIRED_FIELDS.get(kind, ())),
            )
            if read is None:
                return None
            fields = read
        elif REQUIRED_FIELDS.get(kind):
            self.problem(
                f"action {kind}: missing key(s) {', '.join(sorted(REQUIRED_FIELDS[kind]))}",
                value_node,
            )
            return None
        task: str | None = None
        if "task" in fields:
            task = self.string(fields["task"][1], f"{kind}: task")
        builders: dict[str, Callable[[], Action | None]] = {
            "activate": lambda: Activate(
                task,
                weight=self._opt_number(fields, "weight", 1.0, kind),
                ramp=self._opt_number(fields, "ramp", 0.0, kind),
                pos=pos,
            ),
            "deactivate": lambda: Deactivate(
                task, ramp=self._opt_number(fields, "ramp", 0.0, kind), pos=pos
            ),
            "set_weights": lambda: self._vector_action(SetWeights, fields, "weights", task, pos),
            "set_gain": lambda: self._vector_action(SetGain, fields, "kp", task, pos),
            "set_setpoint": lambda: self._vector_action(SetSetpoint, fields, "value", task, pos),
            "start_generator": lambda: self._start(fields, task, pos),
            "stop_generator": lambda: StopGenerator(task, pos=pos),
        }
        return builders[kind]()

    def _opt_number(
        self, fields: dict[str, tuple[yaml.Node, yaml.Node]], key: str, default: float, kind: str
    ) -> float:
        if key not in fields:
            return default
        value = self.number(fields[key][1], f"{kind}: {key}")
        return default if value is None else value

    def _vector_action(
        self,
        cls: type[SetWeights] | type[SetGain] | type[SetSetpoint],
        fields: dict[str, tuple[yaml.Node, yaml.Node]],
        key: str,
        task: str | None,
        pos: SourcePos,
    ) -> Action | None:
        values = self.numbers(fields[key][1], key)
        if values is None:
            return None
        return cls(task, values, pos=pos)

    def _start(
        self, fields: dict[str, tuple[yaml.Node, yaml.Node]], task: str | None, pos: SourcePos
    ) -> Action | None:
        spec = None
        if "trajectory" in fields:
            node = fields["trajectory"][1]
            spec = self.value(node)
            if not isinstance(spec, dict):
                self.problem("start_generator: trajectory must be a mapping (type: ...)", node)
                return None
        return StartGenerator(task, spec, pos=pos)

    # states and transitions -----------------------------------------------------------------
    def states(self, parent: State, node: yaml.Node) -> None:
        for item in self.sequence(node, "states"):
            fields = self.mapping(item, "state", _STATE_KEYS, ["name"])
            if fields is None or "name" not in fields:
                continue
            name = self.string(fields["name"][1], "state name")
            if name is None:
                continue
            state = parent.state(
                name,
                final=self.boolean(fields["final"][1], "final") if "final" in fields else False,
                end=self.boolean(fields["end"][1], "end") if "end" in fields else False,
                entry=self.actions(fields["entry"][1], "entry") if "entry" in fields else (),
                exit=self.actions(fields["exit"][1], "exit") if "exit" in fields else (),
                do=self.actions(fields["do"][1], "do") if "do" in fields else (),
                pos=self.pos(fields["name"][1]),
            )
            if "states" in fields:
                self.states(state, fields["states"][1])
            if "initial" in fields:
                initial_node = fields["initial"][1]
                state.initial = self.string(initial_node, "initial")
                state.initial_pos = self.pos(initial_node)
            elif state.children:
                state.initial = state.children[0].name
            if "transitions" in fields:
                self.transitions(state, fields["transitions"][1])

    def transitions(self, source: State, node: yaml.Node) -> None:
        for item in self.sequence(node, "transitions"):
            fields = self.mapping(item, "transition", _TRANSITION_KEYS)
            if fields is None:
                continue
            target = target_pos = None
            if "target" in fields:
                target = self.string(fields["target"][1], "target")
                target_pos = self.pos(fields["target"][1])
            event = event_pos = None
            if "event" in fields:
                event = self.string(fields["event"][1], "event")
                event_pos = self.pos(fields["event"][1])
            when_all: list[str] = []
            if "when_all" in fields:
                when_node = fields["when_all"][1]
                event_pos = event_pos or self.pos(when_node)
                for entry in self.sequence(when_node, "when_all"):
                    name = self.string(entry, "when_all event")
                    if name is not None:
                        when_all.append(name)
            after = None
            if "after" in fields:
                after = self.number(fields["after"][1], "after [s]")
                if after is None:
                    continue
            guard = guard_pos = None
            if "guard" in fields:
                guard = self.condition(fields["guard"][1], "guard", allow_for=False)
                guard_pos = self.text_pos(fields["guard"][1])
                if guard is None:
                    continue
            actions = self.actions(fields["actions"][1], "actions") if "actions" in fields else []
            source.transition(
                target,
                event=event,
                guard=guard,
                when_all=when_all,
                after=after,
                actions=actions,
                pos=self.pos(item),
                target_pos=target_pos,
                event_pos=event_pos,
                guard_pos=guard_pos,
            )

    def monitors(self, machine: StateMachine, node: yaml.Node) -> None:
        for item in self.sequence(node, "monitors"):
            fields = self.mapping(item, "monitor", _MONITOR_KEYS, ["name", "when", "raise"])
            if fields is None or not {"name", "when", "raise"} <= fields.keys():
                continue
            name = self.string(fields["name"][1], "monitor name")
            condition = self.condition(fields["when"][1], "monitor", allow_for=True)
            event = self.string(fields["raise"][1], "raise")
            state = self.string(fields["state"][1], "state") if "state" in fields else None
            if name is None or condition is None or event is None:
                continue
            machine.monitor(
                name, condition, event, state=state, pos=self.text_pos(fields["when"][1])
            )


def is_null(node: yaml.Node) -> bool:
    return isinstance(node, yaml.ScalarNode) and node.tag == "tag:yaml.org,2002:null"
