"""Skill files (YAML): loading with positions, and validation that reports every problem.

A skill set lives in a folder (``<project>/skills/``)::

    skills/composite_task.yaml      the composite-task FSM (iTaSC Running sub-states)
    skills/tasks/<task>.yaml        one running FSM per task (task Running sub-states)

The format is described in ``docs/skills.md``. Files are read with PyYAML's node API
(``yaml.compose``) so that every problem is reported as ``file:line:column``; problems are
collected over all files and raised together as one :class:`SkillFileError`. Nothing in a
file is ever evaluated as Python: conditions go through :mod:`studio.skills.expressions`,
actions are the vocabulary of :mod:`studio.skills.actions`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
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
from studio.skills.context import SkillContext
from studio.skills.errors import Issue, SkillFileError, SourcePos
from studio.skills.expressions import Condition, ExpressionError, parse_condition
from studio.skills.fsm import State, StateMachine
from studio.skills.levels import LIFECYCLE, SkillNames, Supervisor, check_skills

__all__ = [
    "COMPOSITE_FILE",
    "TASKS_DIR",
    "SkillSet",
    "load_skills",
    "read_skill_file",
]

COMPOSITE_FILE = "composite_task.yaml"
TASKS_DIR = "tasks"
FORMAT = 1

_FILE_KEYS = {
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
    "entry",
    "exit",
    "do",
    "states",
    "transitions",
}
_TRANSITION_KEYS = {"target", "event", "when_all", "after", "guard", "actions", "description"}
_MONITOR_KEYS = {"name", "when", "raise", "state", "description"}
_LIFECYCLE_KEYS = (*LIFECYCLE, "Emergency")
_ACTION_FIELDS: dict[str, set[str]] = {
    "send": set(),
    "activate": {"task", "weight", "ramp"},
    "deactivate": {"task", "ramp"},
    "set_weights": {"task", "weights"},
    "set_gain": {"task", "kp"},
    "set_setpoint": {"task", "value"},
    "start_generator": {"task", "trajectory"},
    "stop_generator": {"task"},
}
_REQUIRED_FIELDS: dict[str, set[str]] = {
    "set_weights": {"weights"},
    "set_gain": {"kp"},
    "set_setpoint": {"value"},
}

_constructor = yaml.SafeLoader("")


class _Reader:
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
        if _is_null(node):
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
        if isinstance(value_node, yaml.ScalarNode) and not _is_null(value_node):
            task_name = self.string(value_node, f"{kind}: task")
            if task_name is None:
                return None
            fields = {"task": (value_node, value_node)}
        elif not _is_null(value_node):
            read = self.mapping(
                value_node,
                f"action {kind}",
                _ACTION_FIELDS[kind],
                sorted(_REQUIRED_FIELDS.get(kind, ())),
            )
            if read is None:
                return None
            fields = read
        elif _REQUIRED_FIELDS.get(kind):
            self.problem(
                f"action {kind}: missing key(s) {', '.join(sorted(_REQUIRED_FIELDS[kind]))}",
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


def _is_null(node: yaml.Node) -> bool:
    return isinstance(node, yaml.ScalarNode) and node.tag == "tag:yaml.org,2002:null"


def read_skill_file(
    path: str | Path, kind: str, *, text: str | None = None, name: str | None = None
) -> tuple[StateMachine | None, list[Issue]]:
    """Read one skill file (``kind`` ``composite_task`` or ``task``); problems are returned,
    not raised (structure only: use :func:`load_skills` for the whole check)."""
    file = str(path)
    reader = _Reader(file)
    if text is None:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except OSError as error:
            return None, [Issue(f"cannot read the file: {error.strerror}", SourcePos(file, 1, 1))]
    try:
        document = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        at = SourcePos(file, mark.line + 1, mark.column + 1) if mark else SourcePos(file, 1, 1)
        return None, [Issue(f"YAML syntax: {error.problem or error}", at)]
    if document is None:
        return None, [Issue("the file is empty", SourcePos(file, 1, 1))]
    fields = reader.mapping(document, "skill file", _FILE_KEYS, ["format", "states"])
    if fields is None:
        return None, reader.issues
    if "format" in fields:
        version = reader.value(fields["format"][1])
        if version != FORMAT:
            reader.problem(
                f"unsupported format {version!r} (this studio reads {FORMAT})", fields["format"][1]
            )
    if "kind" in fields:
        declared = reader.string(fields["kind"][1], "kind")
        if declared is not None and declared != kind:
            reader.problem(
                f"kind must be {kind!r} for this file, got {declared!r}", fields["kind"][1]
            )
    machine_name = name or Path(file).stem
    if "name" in fields:
        machine_name = reader.string(fields["name"][1], "name") or machine_name
    task = None
    if "task" in fields:
        if kind != "task":
            reader.problem(
                "task: belongs in task files (skills/tasks/<task>.yaml)", fields["task"][0]
            )
        task = reader.string(fields["task"][1], "task")
    machine = StateMachine(machine_name, task=task)
    machine.pos = reader.pos(document)
    if "events" in fields:
        events = reader.mapping(fields["events"][1], "events", {"external", "priority"})
        for key, target in (
            ("external", machine.external_events),
            ("priority", machine.priority_events),
        ):
            if events is not None and key in events:
                for entry in reader.sequence(events[key][1], f"events: {key}"):
                    event = reader.string(entry, f"{key} event")
                    if event is not None:
                        target.add(event)
                        machine.external_pos.setdefault(event, reader.pos(entry))
    if "states" in fields:
        reader.states(machine.root, fields["states"][1])
    if "initial" in fields:
        machine.root.initial = reader.string(fields["initial"][1], "initial")
        machine.root.initial_pos = reader.pos(fields["initial"][1])
    if "transitions" in fields:
        reader.transitions(machine.root, fields["transitions"][1])
    if "monitors" in fields:
        reader.monitors(machine, fields["monitors"][1])
    if "lifecycle" in fields:
        lifecycle = reader.mapping(fields["lifecycle"][1], "lifecycle", set(_LIFECYCLE_KEYS))
        for key, (_, value) in (lifecycle or {}).items():
            machine.lifecycle_actions[key] = reader.actions(value, f"lifecycle {key}")
    return machine, reader.issues


@dataclass
class SkillSet:
    """The FSMs of a skill folder: the composite task and the task running FSMs."""

    composite: StateMachine | None = None
    tasks: list[StateMachine] = field(default_factory=list)
    files: list[str] = field(default_factory=list)

    def supervisor(self, context: SkillContext, names: SkillNames | None = None) -> Supervisor:
        """A :class:`Supervisor` running these skills on ``context``."""
        return Supervisor(context, self.composite, self.tasks, names)


def load_skills(
    directory: str | Path | None = None,
    *,
    composite: str | Path | None = None,
    tasks: Sequence[str | Path] = (),
    names: SkillNames | None = None,
    texts: Mapping[str, str] | None = None,
) -> SkillSet:
    """Load and validate a skill set: ``directory`` (``composite_task.yaml`` and
    ``tasks/*.yaml``) or explicit files. Raises :class:`SkillFileError` with every problem.

    ``texts`` replaces the contents of some files of ``directory`` (by path relative to it,
    e.g. ``tasks/x.yaml``) without writing them; positions still name the files."""
    overrides = dict(texts or {})
    composite_path = Path(composite) if composite is not None else None
    task_paths = [Path(p) for p in tasks]
    if directory is not None:
        folder = Path(directory)
        if composite_path is None and (folder / COMPOSITE_FILE).is_file():
            composite_path = folder / COMPOSITE_FILE
        if not task_paths and (folder / TASKS_DIR).is_dir():
            task_paths = sorted((folder / TASKS_DIR).glob("*.yaml"))
    issues: list[Issue] = []
    skills = SkillSet()
    def text_of(path: Path) -> str | None:
        if directory is None or not overrides:
            return None
        try:
            relative = path.relative_to(Path(directory)).as_posix()
        except ValueError:
            return None
        return overrides.get(relative)

    if composite_path is not None:
        machine, found = read_skill_file(
            composite_path, "composite_task", text=text_of(composite_path)
        )
        issues.extend(found)
        skills.composite = machine
        skills.files.append(str(composite_path))
    for path in task_paths:
        machine, found = read_skill_file(path, "task", text=text_of(path))
        issues.extend(found)
        if machine is not None:
            skills.tasks.append(machine)
        skills.files.append(str(path))
    issues.extend(check_skills(skills.composite, skills.tasks, names))
    if issues:
        raise SkillFileError(_sorted(issues))
    return skills


def _sorted(issues: list[Issue]) -> list[Issue]:
    """Issues by file and position (those without a position last), duplicates removed."""
    unique = list(dict.fromkeys(issues))
    return sorted(
        unique,
        key=lambda i: (
            i.pos is None,
            *((i.pos.file, i.pos.line, i.pos.column) if i.pos else ("", 0, 0)),
        ),
    )
